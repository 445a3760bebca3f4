//! What the pilot feels on the platform: specific force and angular velocity at the
//! head, in platform axes, from a platform trajectory.

use nalgebra::Vector3;
use platform::{GRAVITY_MPS2, TaskTrajectory, rotation_from_euler};

use crate::perception::MotionSample;

/// Motion at the head, `head_m` in the moving frame, for the platform moving along
/// `trajectory`: `f = R^T (a_head - g)` with
/// `a_head = vdot + omegadot x (R h) + omega x (omega x (R h))`, and `R^T omega`.
pub fn head_motion(trajectory: &TaskTrajectory, head_m: &[f64; 3]) -> MotionSample {
    let pose = &trajectory.pose;
    let rotation = rotation_from_euler(pose[3], pose[4], pose[5]);
    let arm = rotation * Vector3::from(*head_m);
    let omega = Vector3::new(
        trajectory.twist[3],
        trajectory.twist[4],
        trajectory.twist[5],
    );
    let omega_dot = Vector3::new(
        trajectory.twist_rate[3],
        trajectory.twist_rate[4],
        trajectory.twist_rate[5],
    );
    let acceleration = Vector3::new(
        trajectory.twist_rate[0],
        trajectory.twist_rate[1],
        trajectory.twist_rate[2],
    ) + omega_dot.cross(&arm)
        + omega.cross(&omega.cross(&arm));
    let gravity = Vector3::new(0.0, 0.0, GRAVITY_MPS2);
    let specific_force = rotation.transpose() * (acceleration - gravity);
    let body_rate = rotation.transpose() * omega;
    MotionSample {
        specific_force_mps2: specific_force.into(),
        angular_velocity_rad_s: body_rate.into(),
    }
}
