//! Config validation: every bad value is an error that names the key, the value and
//! what was expected; nothing panics.

use platform::{ConfigError, PlatformConfig, REFERENCE_HEXAPOD_TOML};
use proptest::prelude::*;

fn with(replace: &str, by: &str) -> String {
    assert!(
        REFERENCE_HEXAPOD_TOML.contains(replace),
        "fixture lacks {replace}"
    );
    REFERENCE_HEXAPOD_TOML.replacen(replace, by, 1)
}

fn error_of(text: &str) -> ConfigError {
    match PlatformConfig::from_toml(text) {
        Err(error) => error,
        Ok(config) => config.validate().expect_err("config should be rejected"),
    }
}

#[test]
fn reference_config_validates_to_the_documented_rig() {
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    assert_eq!(model.stroke_m(), [1.6, 2.4]);
    assert_eq!(model.force_limit_n(), 2000.0);
    assert_eq!(model.mass_kg(), 45.2);
    let neutral = model.legs(&platform::Pose::zeros()).lengths_m;
    assert!(
        neutral.iter().all(|l| (l - 1.8763).abs() < 1e-4),
        "{neutral:?}"
    );
    // Leg 1 is the front-left leg.
    let base = model.base_joints_m()[0];
    assert!(base.x > 0.0 && base.y < 0.0);
}

#[test]
fn the_shipped_file_is_the_built_in_config() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/reference-hexapod.toml"
    );
    let from_file = PlatformConfig::from_file(std::path::Path::new(path)).expect("reads");
    assert_eq!(from_file, PlatformConfig::reference_hexapod());
}

#[test]
fn a_misspelt_key_is_an_error_naming_it() {
    let error = error_of(&with("mass_kg = 45.2", "mass_kgs = 45.2"));
    let message = error.to_string();
    assert!(matches!(error, ConfigError::Parse { .. }));
    assert!(message.contains("mass_kgs"), "{message}");
}

#[test]
fn a_missing_table_is_reported_as_missing() {
    let text = platform::REFERENCE_HEXAPOD_TOML;
    let start = text.find("[actuators]").expect("actuators table");
    let end = text.find("[payload]").expect("next table");
    let without = format!("{}{}", &text[..start], &text[end..]);
    let error = PlatformConfig::from_toml(&without).unwrap_err();
    assert!(
        matches!(&error, ConfigError::Missing { key, .. } if key == "actuators"),
        "{error}"
    );
    assert!(error.to_string().starts_with("config has no `actuators`"));
}

#[test]
fn payload_and_force_limit_are_needed_only_by_the_force_path() {
    let text = platform::REFERENCE_HEXAPOD_TOML;
    let start = text.find("[payload]").expect("payload table");
    let end = start + text[start..].find("\n[controller]").expect("next table");
    let without = format!("{}{}", &text[..start], &text[end..]);
    let model = PlatformConfig::from_toml(&without)
        .and_then(|config| config.validate())
        .expect("a position-driven rig needs no payload");
    assert!(!model.is_force_driven());
    let error = model
        .check_force_driven(platform::PLANT_USERS)
        .expect_err("the plant needs the payload");
    assert_eq!(
        error.to_string(),
        format!(
            "config has no `payload`: expected a [payload] table: mass_kg, centre_of_mass_m, inertia_kg_m2: {} needs it (position-driven rigs may leave it out)",
            platform::PLANT_USERS
        )
    );
    let model = PlatformConfig::from_toml(&with("force_limit_n = 2000.0", ""))
        .and_then(|config| config.validate())
        .expect("a position-driven rig needs no force limit");
    let error = model
        .check_force_driven(platform::FORCE_CONTROLLER_USERS)
        .expect_err("the controller needs the force limit");
    assert!(
        error.to_string().contains("`actuators.force_limit_n`")
            && error.to_string().contains("the force controller"),
        "{error}"
    );
}

#[test]
fn a_payload_the_legs_can_barely_hold_is_refused() {
    // 900 kg on the reference hexapod's 2000 N legs: about 1500 N each at rest.
    let message = error_of(&with("mass_kg = 45.2", "mass_kg = 900.0")).to_string();
    assert!(
        message.contains("payload.mass_kg")
            && message.contains("over 50% of the 2000 N force limit"),
        "{message}"
    );
    // A heavier but holdable payload passes.
    let model = PlatformConfig::from_toml(&with("mass_kg = 45.2", "mass_kg = 300.0"))
        .expect("parses")
        .validate()
        .expect("300 kg is holdable");
    let holding = model
        .static_leg_forces(&model.legs(&platform::Pose::zeros()))
        .expect("regular");
    assert!(holding.amax() < 0.5 * model.force_limit_n());
}

#[test]
fn arrays_have_their_exact_length() {
    for (from, to, key) in [
        (
            "centre_of_mass_m = [0.0, 0.0, -0.25]",
            "centre_of_mass_m = [0.0, 0.0, -0.25, 7.0]",
            "centre_of_mass_m",
        ),
        (
            "centre_of_mass_m = [0.0, 0.0, -0.25]",
            "centre_of_mass_m = [0.0, 0.0]",
            "centre_of_mass_m",
        ),
    ] {
        let message = error_of(&with(from, to)).to_string();
        assert!(
            message.contains(key) && message.contains("length"),
            "{message}"
        );
    }
}

#[test]
fn a_missing_key_is_an_error_naming_it() {
    let error = error_of(&with("min_length_m = 1.6", ""));
    assert!(
        matches!(&error, ConfigError::Missing { key, .. } if key == "actuators.min_length_m"),
        "{error}"
    );
}

#[test]
fn out_of_range_values_name_key_value_and_range() {
    let cases = [
        ("mass_kg = 45.2", "mass_kg = -1.0", "payload.mass_kg", "-1"),
        ("mass_kg = 45.2", "mass_kg = nan", "payload.mass_kg", "NaN"),
        (
            "force_limit_n = 2000.0",
            "force_limit_n = inf",
            "actuators.force_limit_n",
            "inf",
        ),
        (
            "max_length_m = 2.4",
            "max_length_m = 1.5",
            "actuators.max_length_m",
            "1.5",
        ),
        (
            "base_radius_m = 0.9",
            "base_radius_m = 0.0",
            "geometry.circular.base_radius_m",
            "0",
        ),
        (
            "platform_pair_half_spacing_deg = 12.0",
            "platform_pair_half_spacing_deg = 75.0",
            "geometry.circular.platform_pair_half_spacing_deg",
            "75",
        ),
        (
            "neutral_height_m = 1.8",
            "neutral_height_m = 0.0",
            "geometry.neutral_height_m",
            "0",
        ),
        (
            "centre_of_mass_m = [0.0, 0.0, -0.25]",
            "centre_of_mass_m = [0.0, nan, -0.25]",
            "payload.centre_of_mass_m[1]",
            "NaN",
        ),
    ];
    for (replace, by, key, value) in cases {
        let error = error_of(&with(replace, by));
        match &error {
            ConfigError::OutOfRange {
                key: k,
                value: v,
                expected,
            } => {
                assert_eq!(k, key);
                assert_eq!(v, value);
                assert!(expected.starts_with("a number in ["), "{expected}");
            }
            other => panic!("{by}: expected OutOfRange, got {other:?}"),
        }
        assert!(error.to_string().contains(key));
    }
}

#[test]
fn inconsistent_geometry_is_an_error() {
    // Neutral legs (1.876 m) outside the stroke.
    let error = error_of(&with("min_length_m = 1.6", "min_length_m = 1.9"));
    assert!(error.to_string().contains("outside the stroke"), "{error}");
    // Both layouts at once.
    let both =
        format!("{REFERENCE_HEXAPOD_TOML}\n[geometry.joints]\nbase_m = []\nplatform_m = []\n");
    assert!(error_of(&both).to_string().contains("exactly one of"));
}

#[test]
fn explicit_joints_need_six_of_each() {
    let circular_start = REFERENCE_HEXAPOD_TOML
        .find("[geometry.circular]")
        .expect("table");
    let circular_end = REFERENCE_HEXAPOD_TOML.find("[actuators]").expect("table");
    let explicit = |base: &str| {
        format!(
            "{}[geometry.joints]\nbase_m = {base}\nplatform_m = {base}\n\n{}",
            &REFERENCE_HEXAPOD_TOML[..circular_start],
            &REFERENCE_HEXAPOD_TOML[circular_end..]
        )
    };
    let error = error_of(&explicit("[[1.0, 0.0, 0.0]]"));
    assert_eq!(
        error,
        ConfigError::OutOfRange {
            key: "geometry.joints.base_m".into(),
            value: "1 joints".into(),
            expected: "exactly 6 joints".into(),
        }
    );
    // All platform joints at one point: no leg has a moment arm, so J is singular.
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let base: Vec<String> = model
        .base_joints_m()
        .iter()
        .map(|j| format!("[{:e}, {:e}, 0.0]", j.x, j.y))
        .collect();
    let singular = format!(
        "{}[geometry.joints]\nbase_m = [{}]\nplatform_m = [{}]\n\n{}",
        &REFERENCE_HEXAPOD_TOML[..circular_start],
        base.join(", "),
        ["[0.0, 0.0, 0.0]"; 6].join(", "),
        &REFERENCE_HEXAPOD_TOML[circular_end..]
    );
    let error = error_of(&singular);
    assert!(error.to_string().contains("singular"), "{error}");
    // The reference geometry written out joint by joint gives the same model.
    let list = |joints: &[nalgebra::Vector3<f64>; 6]| {
        let rows: Vec<String> = joints
            .iter()
            .map(|j| format!("[{:e}, {:e}, {:e}]", j.x, j.y, j.z))
            .collect();
        format!("[{}]", rows.join(", "))
    };
    let text = format!(
        "{}[geometry.joints]\nbase_m = {}\nplatform_m = {}\n\n{}",
        &REFERENCE_HEXAPOD_TOML[..circular_start],
        list(model.base_joints_m()),
        list(model.platform_joints_m()),
        &REFERENCE_HEXAPOD_TOML[circular_end..]
    );
    let explicit_model = PlatformConfig::from_toml(&text)
        .expect("parses")
        .validate()
        .expect("valid");
    assert_eq!(explicit_model.base_joints_m(), model.base_joints_m());
}

#[test]
fn impossible_inertia_is_an_error() {
    let error = error_of(&with(
        "[[12.7, 0.0, 0.0], [0.0, 14.6, 0.0], [0.0, 0.0, 13.1]]",
        "[[12.7, 1.0, 0.0], [0.0, 14.6, 0.0], [0.0, 0.0, 13.1]]",
    ));
    assert!(error.to_string().contains("symmetric"), "{error}");
    let error = error_of(&with(
        "[[12.7, 0.0, 0.0], [0.0, 14.6, 0.0], [0.0, 0.0, 13.1]]",
        "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 13.1]]",
    ));
    assert!(error.to_string().contains("triangle inequality"), "{error}");
    let error = error_of(&with(
        "[[12.7, 0.0, 0.0], [0.0, 14.6, 0.0], [0.0, 0.0, 13.1]]",
        "[[12.7, 0.0, 0.0], [0.0, -14.6, 0.0], [0.0, 0.0, 13.1]]",
    ));
    assert!(error.to_string().contains("positive definite"), "{error}");
}

proptest! {
    /// Any number in any numeric slot gives a model or an error, never a panic.
    #[test]
    fn any_value_in_any_slot_never_panics(slot in 0usize..9, value in prop_oneof![any::<f64>(), -5.0..5.0f64]) {
        let keys = [
            "neutral_height_m = 1.8",
            "base_radius_m = 0.9",
            "base_pair_half_spacing_deg = 12.0",
            "platform_radius_m = 0.7",
            "min_length_m = 1.6",
            "max_length_m = 2.4",
            "force_limit_n = 2000.0",
            "velocity_limit_mps = 2.0",
            "mass_kg = 45.2",
        ];
        let key = keys[slot].split(" = ").next().expect("key");
        let literal = if value.is_nan() { "nan".to_string() } else if value.is_infinite() {
            if value > 0.0 { "inf".into() } else { "-inf".into() }
        } else { format!("{value:e}") };
        let text = with(keys[slot], &format!("{key} = {literal}"));
        let _ = PlatformConfig::from_toml(&text).map(|config| config.validate());
    }
}
