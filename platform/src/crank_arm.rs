//! Rotary (crank-arm) actuators: a motor swings an arm whose tip drives a rod to
//! the platform joint. Closed-form inverse kinematics, the Jacobian
//! `d angle / d twist`, and forward kinematics by Newton (docs/platform.md,
//! "Crank-arm rigs").

use nalgebra::{Matrix6, Vector3};

use crate::config::{ActuatorKind, ConfigError};
use crate::kinematics::{ForwardKinematics, KinematicsError, check_finite, check_rotation};
use crate::model::{EulerSines, LegVector, PlatformModel, Pose};

/// The largest share of its reach a crank rig's rod may use in a commanded
/// pose (`|K| / sqrt(M^2 + N^2)`, 1 where the rod stands square to the arm's
/// swing): beyond it the arm angle's slope grows without bound, and the cueing
/// keeps its references within it, leaving the arms room to brake before a rod
/// could not close.
pub const ROD_REACH_LIMIT: f64 = 0.7;

/// Names of arm-angle elements, in order.
pub const ARM_ELEMENTS: [&str; 6] = ["arm 1", "arm 2", "arm 3", "arm 4", "arm 5", "arm 6"];

/// One motor, its arm and its rod, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankArm {
    /// The arm's pivot on the motor shaft, base frame (m).
    pub(crate) motor_m: Vector3<f64>,
    /// Unit shaft axis `u`; angles turn right-handed about it.
    pub(crate) axis: Vector3<f64>,
    /// Unit arm direction at angle zero, `e1`, normal to the axis.
    pub(crate) zero: Vector3<f64>,
    /// `e2 = u x e1`: the arm's direction at +90 degrees.
    pub(crate) quarter: Vector3<f64>,
    pub(crate) arm_m: f64,
    pub(crate) rod_m: f64,
    /// Arm-angle limits `[min, max]` (rad), from the arm's zero.
    pub(crate) limits_rad: [f64; 2],
    /// The branch `sigma` (+1 or -1) of `theta = phi + sigma acos(K / rho)`,
    /// chosen at the neutral pose.
    pub(crate) branch: f64,
}

/// The six crank arms of a rotary rig, actuator by actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankArms {
    pub(crate) arms: [CrankArm; 6],
    /// Largest arm speed (rad/s).
    pub(crate) speed_limit_rad_s: f64,
}

/// The coefficients of `M cos(theta) + N sin(theta) = K` for one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmEquation {
    pub m: f64,
    pub n: f64,
    pub k: f64,
}

impl ArmEquation {
    /// `sqrt(M^2 + N^2)`: the rod closes only if `|K|` is at most this.
    pub fn reach(&self) -> f64 {
        self.m.hypot(self.n)
    }

    /// Both solutions, branch +1 then branch -1, wrapped to (-pi, pi]; `None`
    /// when the rod cannot close.
    pub fn solutions(&self) -> Option<[f64; 2]> {
        let reach = self.reach();
        if self
            .k
            .abs()
            .partial_cmp(&reach)
            .is_none_or(|order| order.is_gt())
            || reach == 0.0
        {
            return None;
        }
        let phi = self.n.atan2(self.m);
        let half = (self.k / reach).clamp(-1.0, 1.0).acos();
        Some([wrap_angle(phi + half), wrap_angle(phi - half)])
    }
}

/// `angle` wrapped to (-pi, pi].
fn wrap_angle(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(std::f64::consts::TAU);
    if wrapped > std::f64::consts::PI {
        wrapped - std::f64::consts::TAU
    } else {
        wrapped
    }
}

impl CrankArm {
    /// The arm tip at `angle_rad`, base frame (m).
    pub fn tip_m(&self, angle_rad: f64) -> Vector3<f64> {
        let (sin, cos) = angle_rad.sin_cos();
        self.motor_m + self.arm_m * (cos * self.zero + sin * self.quarter)
    }

    /// `M cos + N sin = K` for the platform joint at `joint_m` (base frame):
    /// with `L = joint - motor`, `M = 2a L.e1`, `N = 2a L.e2`, `K = |L|^2 + a^2 - r^2`.
    pub fn equation(&self, joint_m: &Vector3<f64>) -> ArmEquation {
        let offset = joint_m - self.motor_m;
        ArmEquation {
            m: 2.0 * self.arm_m * offset.dot(&self.zero),
            n: 2.0 * self.arm_m * offset.dot(&self.quarter),
            k: offset.norm_squared() + self.arm_m * self.arm_m - self.rod_m * self.rod_m,
        }
    }

    pub fn motor_m(&self) -> Vector3<f64> {
        self.motor_m
    }
    pub fn axis(&self) -> Vector3<f64> {
        self.axis
    }
    pub fn zero_direction(&self) -> Vector3<f64> {
        self.zero
    }
    pub fn arm_length_m(&self) -> f64 {
        self.arm_m
    }
    pub fn rod_length_m(&self) -> f64 {
        self.rod_m
    }
    pub fn limits_rad(&self) -> [f64; 2] {
        self.limits_rad
    }
    /// +1 or -1: the branch of the closed-form solution this actuator uses.
    pub fn branch(&self) -> f64 {
        self.branch
    }
}

impl CrankArm {
    /// The branch (+1 or -1) whose angle at the platform joint `joint_m` (base
    /// frame, at neutral) lies within the limits, nearer their middle if both
    /// do; an error naming `actuator` (1-based) when the rod cannot close or
    /// neither angle is within the limits.
    pub(crate) fn neutral_branch(
        &self,
        actuator: usize,
        joint_m: &Vector3<f64>,
    ) -> Result<f64, ConfigError> {
        let equation = self.equation(joint_m);
        let distance_m = (joint_m - self.motor_m).norm();
        let solutions = equation.solutions().ok_or_else(|| ConfigError::Inconsistent {
            key: "actuators.rotary.rod_length_m".into(),
            reason: format!(
                "actuator {actuator}: a {:.4} m arm and a {:.4} m rod cannot reach the platform joint {distance_m:.4} m from the motor at the neutral pose (|K| = {:.6} > sqrt(M^2 + N^2) = {:.6} m^2)",
                self.arm_m,
                self.rod_m,
                equation.k.abs(),
                equation.reach()
            ),
        })?;
        let [min_rad, max_rad] = self.limits_rad;
        let middle = 0.5 * (min_rad + max_rad);
        [(1.0, solutions[0]), (-1.0, solutions[1])]
            .into_iter()
            .filter(|(_, angle)| (min_rad..=max_rad).contains(angle))
            .min_by(|a, b| (a.1 - middle).abs().total_cmp(&(b.1 - middle).abs()))
            .map(|(branch, _)| branch)
            .ok_or_else(|| ConfigError::Inconsistent {
                key: "actuators.rotary.arm_angle_limits_deg".into(),
                reason: format!(
                    "actuator {actuator}: at the neutral pose the arm stands at {:.3} deg (or {:.3} deg on the other branch), outside its limits [{}, {}] deg",
                    solutions[0].to_degrees(),
                    solutions[1].to_degrees(),
                    min_rad.to_degrees(),
                    max_rad.to_degrees()
                ),
            })
    }
}

impl CrankArms {
    pub fn arms(&self) -> &[CrankArm; 6] {
        &self.arms
    }
    pub fn speed_limit_rad_s(&self) -> f64 {
        self.speed_limit_rad_s
    }
}

/// Everything the crank-arm inverse kinematics yields at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmKinematics {
    /// Arm angles from each arm's zero (rad).
    pub angles_rad: LegVector,
    /// Arm tips, base frame (m).
    pub tips_m: [Vector3<f64>; 6],
    /// Platform joints, base frame (m).
    pub joints_m: [Vector3<f64>; 6],
    /// Each rod's `|K| / sqrt(M^2 + N^2)`: how much of its reach it uses; at 1
    /// the rod is square to the arm's swing and the Jacobian row diverges.
    pub reach_used: LegVector,
    /// `d angle / d twist`: row i is `[d_i^T, (q_i x d_i)^T] / (d_i . t_i)`, with
    /// `d_i` the rod (tip to joint) and `t_i = u_i x (tip_i - motor_i)`.
    pub jacobian: Matrix6<f64>,
}

impl PlatformModel {
    /// The crank arms of a rotary rig; `None` for linear legs.
    pub fn crank_arms(&self) -> Option<&CrankArms> {
        self.crank_arms.as_ref()
    }

    /// Linear legs or crank arms.
    pub fn actuator_kind(&self) -> ActuatorKind {
        match self.crank_arms {
            Some(_) => ActuatorKind::Rotary,
            None => ActuatorKind::Linear,
        }
    }

    /// Closed-form crank-arm inverse kinematics at `pose`, checked: the pose
    /// must be finite and sane, every rod must close and every angle lie within
    /// its limits. An error names the actuator.
    pub fn arm_angles(&self, pose: &Pose) -> Result<ArmKinematics, KinematicsError> {
        let arms = self.crank_arms.as_ref().ok_or(KinematicsError::NotRotary)?;
        check_finite("pose", &crate::POSE_ELEMENTS, pose.as_slice())?;
        check_rotation(pose)?;
        let kinematics = self.arm_kinematics(arms, pose, &EulerSines::of_pose(pose))?;
        check_arm_limits(arms, &kinematics.angles_rad)?;
        Ok(kinematics)
    }

    /// The arm angles on each actuator's branch at `pose`, and the Jacobian,
    /// without the angle limits; an error when a rod cannot close.
    pub(crate) fn arm_kinematics(
        &self,
        arms: &CrankArms,
        pose: &Pose,
        sines: &EulerSines,
    ) -> Result<ArmKinematics, KinematicsError> {
        let legs = self.legs_with(pose, sines);
        let mut angles_rad = LegVector::zeros();
        let mut tips_m = [Vector3::zeros(); 6];
        let mut joints_m = [Vector3::zeros(); 6];
        let mut jacobian = Matrix6::zeros();
        let mut reach_used = LegVector::zeros();
        for (index, arm) in arms.arms.iter().enumerate() {
            let joint = legs.position_m + legs.arms_m[index];
            let equation = arm.equation(&joint);
            let solutions = equation
                .solutions()
                .ok_or(KinematicsError::RodCannotClose {
                    actuator: index + 1,
                    k: equation.k,
                    reach: equation.reach(),
                })?;
            let angle = if arm.branch > 0.0 {
                solutions[0]
            } else {
                solutions[1]
            };
            let tip = arm.tip_m(angle);
            let rod = joint - tip;
            let tangent = arm.axis.cross(&(tip - arm.motor_m));
            let along = rod.dot(&tangent);
            if along.abs() <= 1e-12 * rod.norm() * arm.arm_m {
                return Err(KinematicsError::Singular);
            }
            let moment = legs.arms_m[index].cross(&rod);
            for axis in 0..3 {
                jacobian[(index, axis)] = rod[axis] / along;
                jacobian[(index, axis + 3)] = moment[axis] / along;
            }
            angles_rad[index] = angle;
            reach_used[index] = equation.k.abs() / equation.reach();
            tips_m[index] = tip;
            joints_m[index] = joint;
        }
        Ok(ArmKinematics {
            angles_rad,
            tips_m,
            joints_m,
            reach_used,
            jacobian,
        })
    }
}

/// Fails on the first angle outside its arm's limits, naming the actuator.
fn check_arm_limits(arms: &CrankArms, angles_rad: &LegVector) -> Result<(), KinematicsError> {
    for (index, (arm, &angle)) in arms.arms.iter().zip(angles_rad.iter()).enumerate() {
        let [min_rad, max_rad] = arm.limits_rad;
        if !(min_rad..=max_rad).contains(&angle) {
            return Err(KinematicsError::ArmOutOfLimits {
                actuator: index + 1,
                angle_deg: angle.to_degrees(),
                min_deg: min_rad.to_degrees(),
                max_deg: max_rad.to_degrees(),
            });
        }
    }
    Ok(())
}

impl ForwardKinematics {
    /// The pose whose crank arms stand at `angles_rad`: Newton on the arm-angle
    /// residual with the closed-form inverse and its Jacobian, converged to
    /// 1e-12 rad. Angles outside the limits are refused, naming the actuator.
    pub fn solve_arm_angles(
        &mut self,
        model: &PlatformModel,
        angles_rad: &LegVector,
    ) -> Result<Pose, KinematicsError> {
        self.solve_arm_angles_with_jacobian(model, angles_rad)
            .map(|(pose, _)| pose)
    }

    /// As [`Self::solve_arm_angles`], with the arm Jacobian at the solution,
    /// which the last Newton step computed anyway.
    pub(crate) fn solve_arm_angles_with_jacobian(
        &mut self,
        model: &PlatformModel,
        angles_rad: &LegVector,
    ) -> Result<(Pose, Matrix6<f64>), KinematicsError> {
        let arms = model
            .crank_arms
            .as_ref()
            .ok_or(KinematicsError::NotRotary)?;
        check_finite("arm angles", &ARM_ELEMENTS, angles_rad.as_slice())?;
        check_arm_limits(arms, angles_rad)?;
        self.solve_actuators(angles_rad, |pose, sines| {
            let arms = model.arm_kinematics(arms, pose, sines).ok()?;
            Some((arms.angles_rad, arms.jacobian, arms.jacobian))
        })
    }
}
