//! Shared fixtures.

use controller::{PlatformConfig, PlatformModel, Pose};
use proptest::prelude::*;

pub fn reference() -> PlatformModel {
    PlatformConfig::reference_hexapod()
        .validate()
        .expect("reference hexapod is valid")
}

/// Poses around the workspace: +-0.5 m in x and y, +-0.15 m heave, +-0.25 rad,
/// kept to those inside the stroke.
pub fn workspace_pose() -> impl Strategy<Value = Pose> {
    (
        -0.5..0.5f64,
        -0.5..0.5f64,
        -0.15..0.15f64,
        -0.25..0.25f64,
        -0.25..0.25f64,
        -0.25..0.25f64,
    )
        .prop_map(|(x, y, z, roll, pitch, yaw)| Pose::new(x, y, z, roll, pitch, yaw))
        .prop_filter("inside the stroke", |pose| {
            reference().inverse_kinematics(pose).is_ok()
        })
}
