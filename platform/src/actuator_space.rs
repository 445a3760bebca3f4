//! Actuator coordinates of either kind of rig, one interface for both: leg
//! lengths (m) of linear legs or arm angles (rad) of crank arms, their Jacobian
//! to the twist, its rate along a twist, and forward kinematics back to a pose.

use nalgebra::Matrix6;

use crate::kinematics::{ForwardKinematics, KinematicsError};
use crate::model::{EulerSines, LegVector, PlatformModel, Pose, Twist, advance_pose};

/// Actuator coordinates at one pose and their Jacobian: `qdot = J twist`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorKinematics {
    /// Leg lengths (m) or arm angles (rad).
    pub positions: LegVector,
    pub jacobian: Matrix6<f64>,
    /// The largest share of its reach any crank rig's rod uses
    /// ([`crate::ArmKinematics::reach_used`]); 0 for linear legs.
    pub reach_used: f64,
}

/// Pose-space step (m or rad) of the central difference that gives a crank
/// rig's `Jdot twist`: far above rounding, its error is of its square.
const JACOBIAN_RATE_STEP: f64 = 1e-6;

impl PlatformModel {
    /// Leg lengths or arm angles at `pose`, without limits; an error when a rod
    /// cannot close.
    pub fn actuator_kinematics(&self, pose: &Pose) -> Result<ActuatorKinematics, KinematicsError> {
        match self.crank_arms.as_ref() {
            None => {
                let legs = self.legs(pose);
                Ok(ActuatorKinematics {
                    positions: legs.lengths_m,
                    jacobian: legs.jacobian,
                    reach_used: 0.0,
                })
            }
            Some(arms) => {
                let kinematics = self.arm_kinematics(arms, pose, &EulerSines::of_pose(pose))?;
                Ok(ActuatorKinematics {
                    positions: kinematics.angles_rad,
                    jacobian: kinematics.jacobian,
                    reach_used: kinematics.reach_used.max(),
                })
            }
        }
    }

    /// `Jdot twist` at `pose` moving with `twist`, so that
    /// `qddot = J twist_rate + Jdot twist`: closed form for legs (paper eq. 3),
    /// a central difference of the Jacobian along the twist for crank arms.
    pub fn actuator_jacobian_dot_twist(
        &self,
        pose: &Pose,
        twist: &Twist,
    ) -> Result<LegVector, KinematicsError> {
        if self.crank_arms.is_none() {
            return Ok(self.legs(pose).jacobian_dot_twist(twist));
        }
        let speed = twist.amax();
        if speed == 0.0 {
            return Ok(LegVector::zeros());
        }
        let dt = JACOBIAN_RATE_STEP / speed;
        let after = self.actuator_kinematics(&advance_pose(pose, twist, dt))?;
        let before = self.actuator_kinematics(&advance_pose(pose, twist, -dt))?;
        Ok((after.jacobian - before.jacobian) * twist / (2.0 * dt))
    }

    /// Each actuator's travel `[min, max]`: the stroke (m) or the arm's angle
    /// limits (rad).
    pub fn actuator_limits(&self) -> [[f64; 2]; 6] {
        match self.crank_arms.as_ref() {
            None => [self.stroke_m; 6],
            Some(arms) => std::array::from_fn(|index| arms.arms[index].limits_rad),
        }
    }

    /// The actuators' speed limit: m/s for legs, rad/s for arms.
    pub fn actuator_speed_limit(&self) -> f64 {
        match self.crank_arms.as_ref() {
            None => self.velocity_limit_mps,
            Some(arms) => arms.speed_limit_rad_s,
        }
    }
}

impl ForwardKinematics {
    /// The pose whose legs or arms stand at `positions` (m or rad), with the
    /// actuator Jacobian there.
    pub fn solve_actuator_positions(
        &mut self,
        model: &PlatformModel,
        positions: &LegVector,
    ) -> Result<(Pose, Matrix6<f64>), KinematicsError> {
        if model.crank_arms.is_none() {
            let (pose, legs) = self.solve_with_legs(model, positions)?;
            return Ok((pose, legs.jacobian));
        }
        self.solve_arm_angles_with_jacobian(model, positions)
    }
}
