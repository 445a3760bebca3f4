//! Real-time trajectory shaping under actuator saturation (paper eqs. 21-26).
//!
//! Each tick the shaper asks for the pull-back acceleration (eq. 26)
//! `a = Xddot_ref + A_d (Xdot_ref - Xdot_mod) + A_p (X_ref - X_mod)`
//! and the leg forces it needs at the modified state, `F = J^-T (M a + H)`. Written
//! with `Zddot = a + M^-1 H` and `T = M^-1 J^T` (eq. 21), `Zddot = T F`: the forces are
//! the coordinates of `Zddot` in the basis of T's columns (eqs. 23-24). Where a leg's
//! force is over its budget `u_max - |d^_i|`, the acceleration is brought back:
//!
//! - [`ShapingMode::PerLeg`], the paper's eq. 25: each offending coordinate is scaled
//!   to the budget, `F_mod = clamp(F, -budget, budget)`, and `a_mod = M^-1 (J^T F_mod - H)`.
//!   This is also the least change of the leg forces, but it turns the acceleration.
//!   (Eq. 24 as printed projects onto each `t_i` separately; that equals the true
//!   coordinate only when the columns are orthogonal, so the exact coordinates are used.)
//! - [`ShapingMode::DirectionPreserving`]: the largest `s` in `[0, 1]` with
//!   `|s J^-T M a + J^-T H| <= budget` on every leg, and `a_mod = s a`. The
//!   acceleration keeps its direction and only loses magnitude. If gravity alone
//!   is over budget (s = 0 is not enough) it falls back to per-leg clamping.
//! - [`ShapingMode::LeastDistortion`]: `a_mod = a + delta` with the `delta` that
//!   minimises `delta' W delta`, `W = diag(m, m, m, I_xx, I_yy, I_zz)`, subject to
//!   `|F + J^-T M delta| <= budget` on every leg: the QP of
//!   [`super::force_allocation`], applied to the shaped motion rather than to the
//!   law's forces. It may turn the acceleration, but changes it least by the
//!   payload's kinetic-energy measure. If the QP fails it falls back to per-leg
//!   clamping.
//!
//! Then `X_mod` and `Xdot_mod` integrate `a_mod` (semi-implicit Euler).

use serde::{Deserialize, Serialize};

use super::force_allocation::ForceAllocation;

use platform::{
    EulerSines, LegVector, PlatformModel, Pose, Twist, advance_pose_with, pose_difference_as_twist,
};
use platform::{KinematicsError, LegKinematics, TaskTrajectory};

/// How an over-budget acceleration is brought back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShapingMode {
    /// Scale each over-budget leg force to its budget (paper eq. 25).
    PerLeg,
    /// Scale the whole acceleration, keeping its direction.
    DirectionPreserving,
    /// The acceleration nearest the wanted one, in the payload's kinetic-energy
    /// metric, whose forces are within budget (a QP).
    LeastDistortion,
}

/// Pull-back gains of eq. 26 and the force reserve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaperConfig {
    /// `A_p` (1/s^2).
    pub ap: f64,
    /// `A_d` (1/s).
    pub ad: f64,
    /// Force held back from each leg's budget for the feedback terms (N).
    pub reserve_n: f64,
}

impl Default for ShaperConfig {
    fn default() -> Self {
        Self {
            ap: 100.0,
            ad: 20.0,
            reserve_n: 100.0,
        }
    }
}

/// What one shaping step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedReference {
    /// The controller's `X_d`: the modified pose, twist and acceleration.
    pub trajectory: TaskTrajectory,
    /// Leg forces the pull-back acceleration would need (N).
    pub required_force_n: LegVector,
    /// Leg forces the shaped acceleration needs (N): inside the budget.
    pub shaped_force_n: LegVector,
    /// True when the acceleration had to be reduced.
    pub limited: bool,
}

/// The shaper's state: the modified trajectory `X_mod`, `Xdot_mod`.
#[derive(Debug, Clone)]
pub struct TrajectoryShaper {
    mode: ShapingMode,
    config: ShaperConfig,
    pose: Pose,
    twist: Twist,
    /// The QP of [`ShapingMode::LeastDistortion`].
    allocation: Option<ForceAllocation>,
}

impl TrajectoryShaper {
    /// Starts the modified trajectory at `pose`, at rest, for `model`'s payload.
    pub fn new(
        model: &PlatformModel,
        mode: ShapingMode,
        config: ShaperConfig,
        pose: &Pose,
    ) -> Self {
        let allocation = match mode {
            ShapingMode::LeastDistortion => ForceAllocation::new(model),
            ShapingMode::PerLeg | ShapingMode::DirectionPreserving => None,
        };
        Self {
            mode,
            config,
            pose: *pose,
            twist: Twist::zeros(),
            allocation,
        }
    }

    /// Puts the modified trajectory on `trajectory`'s pose and twist.
    pub fn start_on(&mut self, trajectory: &TaskTrajectory) {
        self.pose = trajectory.pose;
        self.twist = trajectory.twist;
    }

    pub fn mode(&self) -> ShapingMode {
        self.mode
    }

    /// Shapes one tick of `reference` within `budget_n` per leg (already net of the
    /// disturbance estimate), then advances the modified trajectory by `dt_s`.
    pub fn step(
        &mut self,
        model: &PlatformModel,
        reference: &TaskTrajectory,
        budget_n: &LegVector,
        dt_s: f64,
    ) -> Result<ShapedReference, KinematicsError> {
        self.step_with_legs(model, reference, budget_n, dt_s)
            .map(|(shaped, _)| shaped)
    }

    /// As [`Self::step`], with the inverse kinematics at the shaped pose, which the
    /// control law needs too.
    pub fn step_with_legs(
        &mut self,
        model: &PlatformModel,
        reference: &TaskTrajectory,
        budget_n: &LegVector,
        dt_s: f64,
    ) -> Result<(ShapedReference, LegKinematics), KinematicsError> {
        let sines = EulerSines::of_pose(&self.pose);
        let legs = model.legs_with(&self.pose, &sines);
        let wanted = reference.twist_rate
            + self.config.ad * (reference.twist - self.twist)
            + self.config.ap * pose_difference_as_twist(&sines, &self.pose, &reference.pose);
        let (dynamic_force, bias_force) = model.leg_forces_for(&legs, &self.twist, &wanted)?;
        let required = dynamic_force + bias_force;
        let budget = budget_n.map(|budget| (budget - self.config.reserve_n).max(0.0));
        let within = |force: &LegVector| (0..6).all(|leg| force[leg].abs() <= budget[leg]);

        let (acceleration, shaped_force, limited) = if within(&required) {
            (wanted, required, false)
        } else {
            let least = match (self.mode, self.allocation.as_mut()) {
                (ShapingMode::LeastDistortion, Some(allocation)) => {
                    let per_acceleration = model.leg_forces_per_acceleration(&legs)?;
                    allocation
                        .allocate_within(&required, &budget, |axis| {
                            per_acceleration.column(axis).into_owned()
                        })
                        .map(|(forces, change)| (wanted + Twist::from(change), forces))
                }
                _ => None,
            };
            let scale = match self.mode {
                ShapingMode::DirectionPreserving => {
                    direction_scale(&dynamic_force, &bias_force, &budget)
                }
                ShapingMode::PerLeg | ShapingMode::LeastDistortion => None,
            };
            match (least, scale) {
                (Some((acceleration, forces)), _) => (acceleration, forces, true),
                (None, Some(scale)) => (wanted * scale, dynamic_force * scale + bias_force, true),
                (None, None) => {
                    let clamped =
                        LegVector::from_fn(|leg, _| required[leg].clamp(-budget[leg], budget[leg]));
                    let wrench = legs.wrench_from_leg_forces(&clamped);
                    (
                        model.twist_rate(&legs.rotation, &self.twist, &wrench),
                        clamped,
                        true,
                    )
                }
            }
        };

        let shaped = ShapedReference {
            trajectory: TaskTrajectory {
                pose: self.pose,
                twist: self.twist,
                twist_rate: acceleration,
            },
            required_force_n: required,
            shaped_force_n: shaped_force,
            limited,
        };
        self.twist += acceleration * dt_s;
        self.pose = advance_pose_with(&sines, &self.pose, &self.twist, dt_s);
        Ok((shaped, legs))
    }
}

/// The largest `s` in `[0, 1]` with `|s dynamic + bias| <= budget` on every leg, or
/// `None` when `bias` alone is over budget somewhere.
fn direction_scale(dynamic: &LegVector, bias: &LegVector, budget: &LegVector) -> Option<f64> {
    let mut scale: f64 = 1.0;
    for leg in 0..6 {
        if bias[leg].abs() > budget[leg] {
            return None;
        }
        let limit = if dynamic[leg] > 0.0 {
            (budget[leg] - bias[leg]) / dynamic[leg]
        } else if dynamic[leg] < 0.0 {
            (-budget[leg] - bias[leg]) / dynamic[leg]
        } else {
            1.0
        };
        scale = scale.min(limit);
    }
    Some(scale.max(0.0))
}
