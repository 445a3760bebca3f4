//! The reference hexapod, validated once per test binary.

use platform::{PlatformConfig, PlatformModel};

pub fn reference() -> PlatformModel {
    static MODEL: std::sync::OnceLock<PlatformModel> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            PlatformConfig::reference_hexapod()
                .validate()
                .expect("valid")
        })
        .clone()
}
