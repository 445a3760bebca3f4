//! Computed-torque control in joint space (paper eq. 13).

use serde::{Deserialize, Serialize};

use platform::JointSpaceDynamics;
use platform::LegVector;

/// Desired leg motion: `x_d`, `xdot_d`, `xddot_d` (m, m/s, m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegTrajectory {
    pub position_m: LegVector,
    pub velocity_mps: LegVector,
    pub acceleration_mps2: LegVector,
}

/// Proportional and derivative gains, equal for every leg (1/s^2 and 1/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComputedTorqueGains {
    /// `K_P` (1/s^2); the paper uses 1000.
    pub kp: f64,
    /// `K_D` (1/s); the paper uses 100.
    pub kd: f64,
}

impl Default for ComputedTorqueGains {
    fn default() -> Self {
        Self {
            kp: 1000.0,
            kd: 100.0,
        }
    }
}

/// The control law of eq. 13:
/// `u = M_l [xddot_d - K_D (x2^ - xdot_d) - K_P (x1 - x_d) - Omega^] + H_l`.
/// Plain CTC is the same law with `Omega^ = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComputedTorque {
    gains: ComputedTorqueGains,
}

impl ComputedTorque {
    pub fn new(gains: ComputedTorqueGains) -> Self {
        Self { gains }
    }

    /// Leg forces (N) before saturation. `disturbance_mps2` is `Omega^`, the
    /// disturbance estimate as leg accelerations.
    pub fn step(
        &self,
        dynamics: &JointSpaceDynamics,
        desired: &LegTrajectory,
        measured_length_m: &LegVector,
        velocity_estimate_mps: &LegVector,
        disturbance_mps2: &LegVector,
    ) -> LegVector {
        let command = self.acceleration_command(
            desired,
            measured_length_m,
            velocity_estimate_mps,
            disturbance_mps2,
        );
        dynamics.mass * command + dynamics.bias
    }

    /// The bracket of eq. 13, `xddot_d - K_D (x2^ - xdot_d) - K_P (x1 - x_d) - Omega^`
    /// (m/s^2): the leg acceleration that `M_l` turns into force.
    pub fn acceleration_command(
        &self,
        desired: &LegTrajectory,
        measured_length_m: &LegVector,
        velocity_estimate_mps: &LegVector,
        disturbance_mps2: &LegVector,
    ) -> LegVector {
        let ComputedTorqueGains { kp, kd } = self.gains;
        desired.acceleration_mps2
            - kd * (velocity_estimate_mps - desired.velocity_mps)
            - kp * (measured_length_m - desired.position_m)
            - disturbance_mps2
    }
}
