//! Shared fixtures.

use platform::{PlatformConfig, PlatformModel, Pose};
use proptest::prelude::*;

/// The reference hexapod, parsed once.
pub fn reference() -> PlatformModel {
    static MODEL: std::sync::OnceLock<PlatformModel> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            PlatformConfig::reference_hexapod()
                .validate()
                .expect("reference hexapod is valid")
        })
        .clone()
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
