//! Inverse kinematics, the Jacobian and its derivative (paper eq. 3), and forward
//! kinematics by Newton-Raphson.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::lu6::Lu6;
use crate::model::{EulerSines, LegVector, PlatformModel, Pose, Twist, euler_from_rotation};

/// A kinematics failure. Every variant names the offending quantity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    #[error("{quantity}: {element} = {value} is not a finite number")]
    NonFinite {
        quantity: &'static str,
        /// Which element: a pose axis (`x` .. `yaw`), a twist axis or a leg (`leg 1` ..).
        element: &'static str,
        value: f64,
    },
    #[error(
        "pose: {element} = {value_rad} rad is out of range: expected a magnitude below {limit_rad:.4} rad"
    )]
    RotationOutOfRange {
        element: &'static str,
        value_rad: f64,
        limit_rad: f64,
    },
    #[error("leg {leg} would be {length_m:.6} m long, outside the stroke [{min_m}, {max_m}] m")]
    OutOfStroke {
        /// 1-based leg number.
        leg: usize,
        length_m: f64,
        min_m: f64,
        max_m: f64,
    },
    #[error(
        "forward kinematics did not converge in {iterations} iterations (largest leg residual {residual_m:.3e} m)"
    )]
    NoConvergence { iterations: usize, residual_m: f64 },
    #[error("the Jacobian is singular at this pose")]
    Singular,
    #[error("this rig has linear legs, not crank arms")]
    NotRotary,
    #[error(
        "actuator {actuator}: the rod cannot close at this pose (|K| = {k:.6} > sqrt(M^2 + N^2) = {reach:.6} m^2)"
    )]
    RodCannotClose {
        /// 1-based actuator number.
        actuator: usize,
        k: f64,
        reach: f64,
    },
    #[error(
        "actuator {actuator}: the arm would be at {angle_deg:.3} deg, outside its limits [{min_deg}, {max_deg}] deg"
    )]
    ArmOutOfLimits {
        /// 1-based actuator number.
        actuator: usize,
        angle_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
}

/// The legs' geometry at one pose, without the Jacobian: what the plant needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// `q_i = R a_i` (m).
    pub arms_m: [Vector3<f64>; 6],
    /// Unit leg vectors `s_i`.
    pub directions: [Vector3<f64>; 6],
    /// Leg lengths `L_i` (m).
    pub lengths_m: LegVector,
}

impl LegGeometry {
    /// Leg speeds `s_i . (v + omega x q_i)` (m/s), the same as `J twist`.
    pub fn leg_velocities(&self, twist: &Twist) -> LegVector {
        let velocity = Vector3::new(twist[0], twist[1], twist[2]);
        let omega = Vector3::new(twist[3], twist[4], twist[5]);
        LegVector::from_fn(|leg, _| {
            self.directions[leg].dot(&(velocity + omega.cross(&self.arms_m[leg])))
        })
    }

    /// Wrench `[sum F_i s_i; sum q_i x F_i s_i]`, the same as `J^T F`.
    pub fn wrench_from_leg_forces(&self, leg_forces_n: &LegVector) -> Twist {
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        for leg in 0..6 {
            let along = self.directions[leg] * leg_forces_n[leg];
            force += along;
            moment += self.arms_m[leg].cross(&along);
        }
        Twist::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }
}

/// Everything the inverse kinematics yields at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegKinematics {
    /// Moving-frame origin `p` in the base frame (m).
    pub position_m: Vector3<f64>,
    /// Orientation `R` of the moving frame.
    pub rotation: Matrix3<f64>,
    /// Platform joints relative to `p`, base-frame axes: `q_i = R a_i` (m).
    pub arms_m: [Vector3<f64>; 6],
    /// Leg lengths `L_i = |p + q_i - b_i|` (m).
    pub lengths_m: LegVector,
    /// Unit leg vectors `s_i`, base joint towards platform joint.
    pub directions: [Vector3<f64>; 6],
    /// `J`, row i = `[s_i^T, (q_i x s_i)^T]`, so `Ldot = J [v; omega]`.
    pub jacobian: Matrix6<f64>,
}

/// `[v; omega]` as its two halves.
fn split_twist(twist: &Twist) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(twist[0], twist[1], twist[2]),
        Vector3::new(twist[3], twist[4], twist[5]),
    )
}

impl LegKinematics {
    /// Leg speeds `Ldot = J twist` (m/s).
    pub fn leg_velocities(&self, twist: &Twist) -> LegVector {
        self.jacobian * twist
    }

    /// `Jdot` for the platform moving with `twist`, paper eq. 3: with the leg angular
    /// velocity `w_i = s_i x (v + omega x q_i) / L_i`, row i is
    /// `[(w_i x s_i)^T, ((omega x q_i) x s_i + q_i x (w_i x s_i))^T]`.
    pub fn jacobian_dot(&self, twist: &Twist) -> Matrix6<f64> {
        let (velocity, omega) = split_twist(twist);
        let mut jacobian_dot = Matrix6::zeros();
        for leg in 0..6 {
            let (direction_rate, angular_part) = self.jacobian_dot_row(leg, &velocity, &omega);
            for axis in 0..3 {
                jacobian_dot[(leg, axis)] = direction_rate[axis];
                jacobian_dot[(leg, axis + 3)] = angular_part[axis];
            }
        }
        jacobian_dot
    }

    /// `Jdot twist` for the platform moving with `twist`, the velocity-product leg
    /// acceleration of eq. 2, without forming `Jdot` (see [`Self::jacobian_dot`]).
    pub fn jacobian_dot_twist(&self, twist: &Twist) -> LegVector {
        let (velocity, omega) = split_twist(twist);
        LegVector::from_fn(|leg, _| {
            let (direction_rate, angular_part) = self.jacobian_dot_row(leg, &velocity, &omega);
            direction_rate.dot(&velocity) + angular_part.dot(&omega)
        })
    }

    /// Row `leg` of `Jdot` (eq. 3) as its translational and angular halves.
    fn jacobian_dot_row(
        &self,
        leg: usize,
        velocity: &Vector3<f64>,
        omega: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let direction = self.directions[leg];
        let arm = self.arms_m[leg];
        let arm_velocity = omega.cross(&arm);
        let leg_omega = direction.cross(&(velocity + arm_velocity)) * self.lengths_m[leg].recip();
        let direction_rate = leg_omega.cross(&direction);
        let angular_part = arm_velocity.cross(&direction) + arm.cross(&direction_rate);
        (direction_rate, angular_part)
    }

    /// Wrench `J^T F` on the platform from leg forces `F` (N, positive extends),
    /// as `[force; moment about p]` in base-frame axes.
    pub fn wrench_from_leg_forces(&self, leg_forces_n: &LegVector) -> Twist {
        self.jacobian.tr_mul(leg_forces_n)
    }
}

impl PlatformModel {
    /// Inverse kinematics at `pose`, without any check. Use it where the pose is
    /// known to be sane (inside the plant and controller); use
    /// [`Self::inverse_kinematics`] for input from outside.
    pub fn legs(&self, pose: &Pose) -> LegKinematics {
        self.legs_with(pose, &EulerSines::of_pose(pose))
    }

    /// [`Self::legs`] with the sines of the pose's angles already at hand.
    pub fn legs_with(&self, pose: &Pose, sines: &EulerSines) -> LegKinematics {
        let position = self.neutral_position_m() + Vector3::new(pose[0], pose[1], pose[2]);
        self.legs_at(&position, &sines.rotation())
    }

    /// Inverse kinematics for the moving frame at `position_m` (base frame, not
    /// relative to neutral) with orientation `rotation`.
    pub fn legs_at(&self, position_m: &Vector3<f64>, rotation: &Matrix3<f64>) -> LegKinematics {
        let geometry = self.leg_geometry_at(position_m, rotation);
        let mut jacobian = Matrix6::zeros();
        for leg in 0..6 {
            let direction = geometry.directions[leg];
            let moment_arm = geometry.arms_m[leg].cross(&direction);
            for axis in 0..3 {
                jacobian[(leg, axis)] = direction[axis];
                jacobian[(leg, axis + 3)] = moment_arm[axis];
            }
        }
        LegKinematics {
            position_m: *position_m,
            rotation: *rotation,
            arms_m: geometry.arms_m,
            lengths_m: geometry.lengths_m,
            directions: geometry.directions,
            jacobian,
        }
    }

    /// Leg lengths, directions and arms for the moving frame at `position_m` with
    /// `rotation`, without the Jacobian.
    pub fn leg_geometry_at(
        &self,
        position_m: &Vector3<f64>,
        rotation: &Matrix3<f64>,
    ) -> LegGeometry {
        let mut arms_m = [Vector3::zeros(); 6];
        let mut directions = [Vector3::zeros(); 6];
        let mut lengths_m = LegVector::zeros();
        for leg in 0..6 {
            let arm = rotation * self.platform_joints_m[leg];
            let leg_vector = position_m + arm - self.base_joints_m[leg];
            let length = leg_vector.norm();
            arms_m[leg] = arm;
            directions[leg] = leg_vector * length.recip();
            lengths_m[leg] = length;
        }
        LegGeometry {
            arms_m,
            directions,
            lengths_m,
        }
    }

    /// Checked inverse kinematics: the pose must be finite and every leg inside the stroke.
    pub fn inverse_kinematics(&self, pose: &Pose) -> Result<LegKinematics, KinematicsError> {
        check_finite("pose", &POSE_ELEMENTS, pose.as_slice())?;
        check_rotation(pose)?;
        let legs = self.legs(pose);
        self.check_stroke(&legs.lengths_m, 0.0)?;
        Ok(legs)
    }

    /// Fails if any leg length is outside the stroke widened by `margin_m`.
    pub fn check_stroke(
        &self,
        lengths_m: &LegVector,
        margin_m: f64,
    ) -> Result<(), KinematicsError> {
        let [min_m, max_m] = self.stroke_m;
        for (index, &length_m) in lengths_m.iter().enumerate() {
            if !(length_m >= min_m - margin_m && length_m <= max_m + margin_m) {
                return Err(KinematicsError::OutOfStroke {
                    leg: index + 1,
                    length_m,
                    min_m,
                    max_m,
                });
            }
        }
        Ok(())
    }
}

/// The largest roll and pitch a pose may have (rad): short of 90 deg, where the
/// ZYX Euler angles are singular and a platform would stand on its side.
pub const MAX_TILT_RAD: f64 = std::f64::consts::FRAC_PI_2 - 1e-3;

/// Refuses roll or pitch at or beyond [`MAX_TILT_RAD`], and a yaw beyond half a
/// turn: such a pose may put every leg inside its stroke and still be one no
/// platform reaches (upside down).
pub fn check_rotation(pose: &Pose) -> Result<(), KinematicsError> {
    for (axis, limit_rad) in [
        (3, MAX_TILT_RAD),
        (4, MAX_TILT_RAD),
        (5, std::f64::consts::PI),
    ] {
        if pose[axis].abs() > limit_rad {
            return Err(KinematicsError::RotationOutOfRange {
                element: POSE_ELEMENTS[axis],
                value_rad: pose[axis],
                limit_rad,
            });
        }
    }
    Ok(())
}

/// Names of pose elements, in order.
pub const POSE_ELEMENTS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
/// Names of twist elements, in order.
pub const TWIST_ELEMENTS: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];
/// Names of leg elements, in order.
pub const LEG_ELEMENTS: [&str; 6] = ["leg 1", "leg 2", "leg 3", "leg 4", "leg 5", "leg 6"];

/// Fails on the first non-finite entry, naming it from `elements`.
pub fn check_finite(
    quantity: &'static str,
    elements: &[&'static str; 6],
    values: &[f64],
) -> Result<(), KinematicsError> {
    match values.iter().position(|value| !value.is_finite()) {
        Some(index) => Err(KinematicsError::NonFinite {
            quantity,
            element: elements[index],
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Forward kinematics by Newton-Raphson on the IK residual, warm-started from a
/// linear extrapolation of the last two solutions (the platform moves smoothly
/// between ticks), then from the last solution, then from neutral.
///
/// Each iteration solves `(J T(X)) dX = L_measured - L(X)`, where `T` maps pose
/// rates to twists (identity for position, [`EulerSines::rate_matrix`] for the angles).
#[derive(Debug, Clone)]
pub struct ForwardKinematics {
    last_pose: Pose,
    /// The solution before `last_pose`, for the extrapolated start.
    previous_pose: Pose,
    tolerance_m: f64,
    max_iterations: usize,
    stroke_margin_m: f64,
}

impl Default for ForwardKinematics {
    fn default() -> Self {
        Self::new()
    }
}

impl ForwardKinematics {
    /// Starts from the neutral pose, converges to a 1e-12 m leg residual in at most
    /// 25 iterations, and rejects legs outside the stroke.
    pub fn new() -> Self {
        Self {
            last_pose: Pose::zeros(),
            previous_pose: Pose::zeros(),
            tolerance_m: 1e-12,
            max_iterations: 25,
            stroke_margin_m: 0.0,
        }
    }

    /// Accepts measured legs up to `margin_m` beyond the stroke, as an end stop
    /// compressed under load reads.
    pub fn with_stroke_margin(mut self, margin_m: f64) -> Self {
        self.stroke_margin_m = margin_m.max(0.0);
        self
    }

    /// Gives up after `iterations` Newton steps (at least one).
    pub fn with_max_iterations(mut self, iterations: usize) -> Self {
        self.max_iterations = iterations.max(1);
        self
    }

    /// Starts the next solve from `pose`.
    pub fn warm_start(&mut self, pose: Pose) {
        self.last_pose = pose;
        self.previous_pose = pose;
    }

    /// The last pose found.
    pub fn last_pose(&self) -> Pose {
        self.last_pose
    }

    /// The pose whose legs have `lengths_m`. On failure the warm start is kept.
    pub fn solve(
        &mut self,
        model: &PlatformModel,
        lengths_m: &LegVector,
    ) -> Result<Pose, KinematicsError> {
        self.solve_with_legs(model, lengths_m).map(|(pose, _)| pose)
    }

    /// As [`Self::solve`], with the inverse kinematics at the solution, which the
    /// last Newton step computed anyway.
    pub fn solve_with_legs(
        &mut self,
        model: &PlatformModel,
        lengths_m: &LegVector,
    ) -> Result<(Pose, LegKinematics), KinematicsError> {
        check_finite("leg lengths", &LEG_ELEMENTS, lengths_m.as_slice())?;
        model.check_stroke(lengths_m, self.stroke_margin_m)?;
        self.solve_actuators(lengths_m, |pose, sines| {
            let legs = model.legs_with(pose, sines);
            Some((legs.lengths_m, legs.jacobian, legs))
        })
    }

    /// The pose at which `evaluate` (the inverse kinematics: actuator values and
    /// their Jacobian to the twist, or `None` out of reach) gives `target`, from
    /// the three starts in turn. On success the warm start moves on.
    pub(crate) fn solve_actuators<K>(
        &mut self,
        target: &LegVector,
        evaluate: impl Fn(&Pose, &EulerSines) -> Option<(LegVector, Matrix6<f64>, K)>,
    ) -> Result<(Pose, K), KinematicsError> {
        let predicted = 2.0 * self.last_pose - self.previous_pose;
        let result = self
            .newton(target, &evaluate, predicted)
            .or_else(|error| {
                if predicted != self.last_pose {
                    self.newton(target, &evaluate, self.last_pose)
                } else {
                    Err(error)
                }
            })
            .or_else(|error| {
                if self.last_pose != Pose::zeros() {
                    self.newton(target, &evaluate, Pose::zeros())
                } else {
                    Err(error)
                }
            });
        if let Ok((pose, _)) = &result {
            self.previous_pose = self.last_pose;
            self.last_pose = *pose;
        }
        result
    }

    /// Newton from `start`, halving a step that made the largest residual grow
    /// or left the reach (out of reach, not finite, or pitch beyond 1.5 rad).
    fn newton<K>(
        &self,
        target: &LegVector,
        evaluate: &impl Fn(&Pose, &EulerSines) -> Option<(LegVector, Matrix6<f64>, K)>,
        start: Pose,
    ) -> Result<(Pose, K), KinematicsError> {
        let mut pose = start;
        let mut residual_m = f64::INFINITY;
        // The largest residual before the last step, and that step.
        let mut last_step: Option<(f64, Pose)> = None;
        for _ in 0..self.max_iterations {
            // A pitch of +-90 degrees is an Euler singularity no platform reaches.
            let evaluated = if pose.iter().all(|value| value.is_finite()) && pose[4].abs() <= 1.5 {
                let sines = EulerSines::of_pose(&pose);
                evaluate(&pose, &sines).map(|(values, jacobian, kinematics)| {
                    (target - values, jacobian, kinematics, sines)
                })
            } else {
                None
            };
            let here_m = evaluated
                .as_ref()
                .map_or(f64::INFINITY, |(residual, ..)| residual.amax());
            if let Some((before_m, step)) = last_step
                && here_m
                    .partial_cmp(&before_m)
                    .is_none_or(|order| order.is_gt())
            {
                let half = step * 0.5;
                pose -= half;
                last_step = Some((before_m, half));
                continue;
            }
            let Some((residual, jacobian, kinematics, sines)) = evaluated else {
                break;
            };
            residual_m = here_m;
            if residual_m <= self.tolerance_m {
                return Ok((pose, kinematics));
            }
            let mut pose_jacobian = jacobian;
            let angular = jacobian.fixed_columns::<3>(3) * sines.rate_matrix();
            pose_jacobian.fixed_columns_mut::<3>(3).copy_from(&angular);
            let step = Lu6::new(&pose_jacobian)
                .ok_or(KinematicsError::Singular)?
                .solve(&residual);
            pose += step;
            last_step = Some((residual_m, step));
        }
        Err(KinematicsError::NoConvergence {
            iterations: self.max_iterations,
            residual_m,
        })
    }
}

/// Pose relative to neutral of a moving frame at `position_m` with `rotation`.
pub fn pose_from_frame(
    model: &PlatformModel,
    position_m: &Vector3<f64>,
    rotation: &Matrix3<f64>,
) -> Pose {
    let offset = position_m - model.neutral_position_m();
    let euler = euler_from_rotation(rotation);
    Pose::new(offset.x, offset.y, offset.z, euler.x, euler.y, euler.z)
}
