//! The Stewart-platform model: geometry, mass properties, and the pose and twist
//! conventions shared by the kinematics and dynamics.
//!
//! Frames (docs/conventions.md, section "Frames"): base frame x forward, y right,
//! z down, origin at the centre of the base joint plane. The moving frame's origin
//! is at the centre of the platform joint plane; at the neutral pose it sits at
//! `[0, 0, -neutral_height]`.

use nalgebra::{Matrix3, Vector3, Vector6};

/// Standard gravity (m/s^2), along +z of the inertial (base) frame.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// Platform pose relative to neutral: `[x, y, z, roll, pitch, yaw]` in m and rad,
/// base-frame axes, Euler angles in ZYX order (R = Rz(yaw) Ry(pitch) Rx(roll)).
pub type Pose = Vector6<f64>;

/// Platform twist `[v; omega]`: velocity of the moving-frame origin (m/s) and
/// angular velocity (rad/s), both in base-frame axes. This is the `Xdot` of the
/// paper's Jacobian; its time derivative is the `Xddot` of eq. 1.
pub type Twist = Vector6<f64>;

/// A task-space trajectory point: pose relative to neutral, twist and twist rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TaskTrajectory {
    pub pose: Pose,
    pub twist: Twist,
    pub twist_rate: Twist,
}

/// Leg quantities, one entry per leg (lengths in m, speeds in m/s, forces in N).
pub type LegVector = Vector6<f64>;

/// Geometry and mass properties of a six-legged Stewart platform, validated.
///
/// Build one with [`crate::PlatformConfig::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformModel {
    pub(crate) name: String,
    pub(crate) base_joints_m: [Vector3<f64>; 6],
    pub(crate) platform_joints_m: [Vector3<f64>; 6],
    pub(crate) neutral_height_m: f64,
    pub(crate) stroke_m: [f64; 2],
    pub(crate) force_limit_n: f64,
    pub(crate) velocity_limit_mps: f64,
    pub(crate) mass_kg: f64,
    pub(crate) centre_of_mass_m: Vector3<f64>,
    pub(crate) inertia_kg_m2: Matrix3<f64>,
    pub(crate) inverse_inertia: Matrix3<f64>,
    pub(crate) gravity_mps2: f64,
    /// The crank arms of a rotary rig; `None` for linear legs. For a rotary rig
    /// the base joints are the arms' pivots and `stroke_m` is the pivot-to-joint
    /// distance an arm and its rod can span, `[|rod - arm|, rod + arm]`.
    pub(crate) crank_arms: Option<crate::crank_arm::CrankArms>,
    /// What the config left out that the force path needs; its values are NaN.
    pub(crate) missing_force_data: Option<ForceData>,
}

/// The force controller and the commands that run it, as errors name them.
pub const FORCE_CONTROLLER_USERS: &str = "the force controller (`replay` and `paper`; `fly`, `listen` and `serve` run position-driven rigs on a simulated position-driven base)";

/// What only the force-driven path (the paper's controller and the plant
/// simulator) needs from a config.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceData {
    /// The `[payload]` table.
    Payload,
    /// `actuators.force_limit_n`.
    ForceLimit,
}

impl ForceData {
    /// The config key.
    pub fn key(self) -> &'static str {
        match self {
            Self::Payload => "payload",
            Self::ForceLimit => "actuators.force_limit_n",
        }
    }

    /// What the key must hold.
    pub fn expected(self) -> &'static str {
        match self {
            Self::Payload => "a [payload] table: mass_kg, centre_of_mass_m, inertia_kg_m2",
            Self::ForceLimit => "the per-leg force limit in N",
        }
    }
}

impl PlatformModel {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        name: String,
        base_joints_m: [Vector3<f64>; 6],
        platform_joints_m: [Vector3<f64>; 6],
        neutral_height_m: f64,
        stroke_m: [f64; 2],
        force_limit_n: f64,
        velocity_limit_mps: f64,
        mass_kg: f64,
        centre_of_mass_m: Vector3<f64>,
        inertia_kg_m2: Matrix3<f64>,
        gravity_mps2: f64,
    ) -> Self {
        let inverse_inertia = inertia_kg_m2
            .try_inverse()
            .unwrap_or_else(Matrix3::identity);
        Self {
            name,
            base_joints_m,
            platform_joints_m,
            neutral_height_m,
            stroke_m,
            force_limit_n,
            velocity_limit_mps,
            mass_kg,
            centre_of_mass_m,
            inertia_kg_m2,
            inverse_inertia,
            gravity_mps2,
            crank_arms: None,
            missing_force_data: None,
        }
    }

    /// This model without the force data `missing` names (its values are NaN).
    pub(crate) fn with_missing_force_data(mut self, missing: Option<ForceData>) -> Self {
        self.missing_force_data = missing;
        self
    }

    /// Whether the force controller and the plant simulator can drive this rig:
    /// linear legs, a payload and a force limit.
    pub fn is_force_driven(&self) -> bool {
        self.crank_arms.is_none() && self.missing_force_data.is_none()
    }

    /// What the config left out that the force path needs, if anything.
    pub fn missing_force_data(&self) -> Option<ForceData> {
        self.missing_force_data
    }

    /// Fails, saying that `user` needs it, when the config has no payload or no
    /// force limit, or when the rig has crank arms: the force controller and the
    /// plant simulator drive linear legs by force.
    pub fn check_force_driven(&self, user: &str) -> Result<(), crate::ConfigError> {
        if self.crank_arms.is_none() && self.missing_force_data.is_none() {
            return Ok(());
        }
        if self.crank_arms.is_some() {
            return Err(crate::ConfigError::Inconsistent {
                key: "actuators.kind".into(),
                reason: format!(
                    "{user} drives linear legs by force; this rig has crank arms (kind = \"rotary\"), which are position-driven"
                ),
            });
        }
        match self.missing_force_data {
            None => Ok(()),
            Some(missing) => Err(crate::ConfigError::Missing {
                key: missing.key().into(),
                expected: format!(
                    "{}: {user} needs it (position-driven rigs may leave it out)",
                    missing.expected()
                ),
            }),
        }
    }

    /// This model driven by crank arms instead of linear legs.
    pub(crate) fn with_crank_arms(mut self, arms: crate::crank_arm::CrankArms) -> Self {
        self.crank_arms = Some(arms);
        self
    }

    /// Checks that the neutral pose is inside the stroke and not singular.
    pub(crate) fn check_neutral(&self) -> Result<(), String> {
        if self.crank_arms.is_some() {
            let arms = self
                .arm_angles(&Pose::zeros())
                .map_err(|error| format!("at the neutral pose, {error}"))?;
            return check_condition(&arms.jacobian);
        }
        let legs = self.legs(&Pose::zeros());
        for (leg, length) in legs.lengths_m.iter().enumerate() {
            if !(self.stroke_m[0]..=self.stroke_m[1]).contains(length) {
                return Err(format!(
                    "leg {} is {length:.4} m long at the neutral pose, outside the stroke [{}, {}] m",
                    leg + 1,
                    self.stroke_m[0],
                    self.stroke_m[1]
                ));
            }
        }
        check_condition(&legs.jacobian)
    }

    /// A copy of this model whose payload is off this one's: the mass and the
    /// inertia scaled by `1 + mass_error` and `1 + inertia_error`, the centre of
    /// mass moved by `centre_of_mass_offset_m` (moving frame). Scaling keeps the
    /// inertia physical; errors at or below -1 are the caller's to refuse.
    pub fn with_payload_error(
        &self,
        mass_error: f64,
        centre_of_mass_offset_m: &Vector3<f64>,
        inertia_error: f64,
    ) -> Self {
        let copy = Self::new(
            self.name.clone(),
            self.base_joints_m,
            self.platform_joints_m,
            self.neutral_height_m,
            self.stroke_m,
            self.force_limit_n,
            self.velocity_limit_mps,
            self.mass_kg * (1.0 + mass_error),
            self.centre_of_mass_m + centre_of_mass_offset_m,
            self.inertia_kg_m2 * (1.0 + inertia_error),
            self.gravity_mps2,
        );
        Self {
            crank_arms: self.crank_arms,
            missing_force_data: self.missing_force_data,
            ..copy
        }
    }

    /// A copy of this model with a different gravity (m/s^2); 0 turns gravity off.
    pub fn with_gravity(mut self, gravity_mps2: f64) -> Self {
        self.gravity_mps2 = gravity_mps2;
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    /// Base joints `b_i` in the base frame (m).
    pub fn base_joints_m(&self) -> &[Vector3<f64>; 6] {
        &self.base_joints_m
    }
    /// Platform joints `a_i` in the moving frame (m).
    pub fn platform_joints_m(&self) -> &[Vector3<f64>; 6] {
        &self.platform_joints_m
    }
    /// Height of the moving-frame origin above the base-frame origin at neutral (m).
    pub fn neutral_height_m(&self) -> f64 {
        self.neutral_height_m
    }
    /// Moving-frame origin in the base frame at the neutral pose (m).
    pub fn neutral_position_m(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.neutral_height_m)
    }
    /// Joint-to-joint leg length limits `[min, max]` (m).
    pub fn stroke_m(&self) -> [f64; 2] {
        self.stroke_m
    }
    /// Per-leg actuator force limit `u_max` (N), either sign.
    pub fn force_limit_n(&self) -> f64 {
        self.force_limit_n
    }
    /// Per-leg speed limit (m/s).
    pub fn velocity_limit_mps(&self) -> f64 {
        self.velocity_limit_mps
    }
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
    /// Centre of mass `c` in the moving frame (m).
    pub fn centre_of_mass_m(&self) -> Vector3<f64> {
        self.centre_of_mass_m
    }
    /// Inertia `I_c` about the centre of mass, moving-frame axes (kg m^2).
    pub fn inertia_kg_m2(&self) -> Matrix3<f64> {
        self.inertia_kg_m2
    }
    pub fn gravity_mps2(&self) -> f64 {
        self.gravity_mps2
    }
}

/// Fails if the neutral Jacobian's condition number is not finite or above 1e4.
fn check_condition(jacobian: &nalgebra::Matrix6<f64>) -> Result<(), String> {
    let singular_values = jacobian.singular_values();
    let condition = singular_values.max() / singular_values.min();
    if !condition.is_finite() || condition > 1e4 {
        return Err(format!(
            "the Jacobian at the neutral pose is singular or nearly so (condition number {condition:.3e})"
        ));
    }
    Ok(())
}

/// Sines and cosines of ZYX Euler angles, computed once for everything a pose needs:
/// its rotation, `E` and `E^-1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerSines {
    /// `(sin, cos)` of roll, pitch and yaw.
    roll: (f64, f64),
    pitch: (f64, f64),
    yaw: (f64, f64),
}

impl EulerSines {
    pub fn new(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self {
            roll: roll.sin_cos(),
            pitch: pitch.sin_cos(),
            yaw: yaw.sin_cos(),
        }
    }

    /// Of the angles of `pose`.
    pub fn of_pose(pose: &Pose) -> Self {
        Self::new(pose[3], pose[4], pose[5])
    }

    /// `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn rotation(&self) -> Matrix3<f64> {
        let ((sr, cr), (sp, cp), (sy, cy)) = (self.roll, self.pitch, self.yaw);
        Matrix3::new(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        )
    }

    /// `E`, with `omega = E [roll_rate, pitch_rate, yaw_rate]`, omega in base-frame
    /// axes. Roll does not enter it.
    pub fn rate_matrix(&self) -> Matrix3<f64> {
        let ((sp, cp), (sy, cy)) = (self.pitch, self.yaw);
        Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
    }

    /// `E^-1 omega`: the Euler-angle rates. Singular at pitch = +-90 degrees, which
    /// no platform reaches.
    pub fn rates_from_angular_velocity(&self, omega: &Vector3<f64>) -> Vector3<f64> {
        let ((sp, cp), (sy, cy)) = (self.pitch, self.yaw);
        let roll_rate = (cy * omega.x + sy * omega.y) / cp;
        Vector3::new(
            roll_rate,
            -sy * omega.x + cy * omega.y,
            omega.z + sp * roll_rate,
        )
    }
}

/// Rotation matrix of ZYX Euler angles: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rotation_from_euler(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    EulerSines::new(roll, pitch, yaw).rotation()
}

/// ZYX Euler angles `[roll, pitch, yaw]` of a rotation matrix.
pub fn euler_from_rotation(rotation: &Matrix3<f64>) -> Vector3<f64> {
    let pitch = (-rotation[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = rotation[(2, 1)].atan2(rotation[(2, 2)]);
    let yaw = rotation[(1, 0)].atan2(rotation[(0, 0)]);
    Vector3::new(roll, pitch, yaw)
}

/// The matrix `E` with `omega = E [roll_rate, pitch_rate, yaw_rate]` for ZYX Euler
/// angles, omega in base-frame axes ([`EulerSines::rate_matrix`]).
pub fn euler_rate_matrix(pitch: f64, yaw: f64) -> Matrix3<f64> {
    EulerSines::new(0.0, pitch, yaw).rate_matrix()
}

/// The inverse of [`euler_rate_matrix`]: `[roll_rate, pitch_rate, yaw_rate] = E^-1 omega`.
pub fn euler_rates_from_angular_velocity(
    pitch: f64,
    yaw: f64,
    omega: &Vector3<f64>,
) -> Vector3<f64> {
    EulerSines::new(0.0, pitch, yaw).rates_from_angular_velocity(omega)
}

/// Converts a pose rate `[xdot, ydot, zdot, roll_rate, pitch_rate, yaw_rate]` at
/// `pose` into the twist `[v; omega]`.
pub fn twist_from_pose_rate(pose: &Pose, pose_rate: &Vector6<f64>) -> Twist {
    let euler_rates = Vector3::new(pose_rate[3], pose_rate[4], pose_rate[5]);
    let omega = euler_rate_matrix(pose[4], pose[5]) * euler_rates;
    Twist::new(
        pose_rate[0],
        pose_rate[1],
        pose_rate[2],
        omega.x,
        omega.y,
        omega.z,
    )
}

/// The pose a small time `dt` later when moving with `twist` (explicit Euler in
/// the pose coordinates).
pub fn advance_pose(pose: &Pose, twist: &Twist, dt: f64) -> Pose {
    // Roll does not enter `E^-1`.
    advance_pose_with(&EulerSines::new(0.0, pose[4], pose[5]), pose, twist, dt)
}

/// [`advance_pose`] with the sines of `pose` already at hand.
pub fn advance_pose_with(sines: &EulerSines, pose: &Pose, twist: &Twist, dt: f64) -> Pose {
    let omega = Vector3::new(twist[3], twist[4], twist[5]);
    let euler_rates = sines.rates_from_angular_velocity(&omega);
    pose + Pose::new(
        twist[0],
        twist[1],
        twist[2],
        euler_rates.x,
        euler_rates.y,
        euler_rates.z,
    ) * dt
}

/// The twist-space image of a small pose difference `to - from`: the position part
/// as it is, the Euler-angle part mapped through `E` at `from` (`from_sines`).
pub fn pose_difference_as_twist(from_sines: &EulerSines, from: &Pose, to: &Pose) -> Twist {
    let difference = to - from;
    let euler = Vector3::new(difference[3], difference[4], difference[5]);
    let angular = from_sines.rate_matrix() * euler;
    Twist::new(
        difference[0],
        difference[1],
        difference[2],
        angular.x,
        angular.y,
        angular.z,
    )
}

/// The skew-symmetric matrix `[v]x` with `[v]x w = v x w`.
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}
