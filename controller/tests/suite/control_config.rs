//! Controller config: scheme names, gain validation and the FDO stability bound.

use controller::{ControllerConfig, Scheme, gamma_stability_bound};
use nalgebra::Matrix4;
use platform::{ConfigError, REFERENCE_HEXAPOD_TOML};

#[test]
fn scheme_names_parse_case_insensitively_and_unknown_names_fail() {
    for scheme in Scheme::ALL {
        assert_eq!(scheme.name().parse::<Scheme>(), Ok(scheme));
        assert_eq!(scheme.name().to_lowercase().parse::<Scheme>(), Ok(scheme));
    }
    let error = "PID".parse::<Scheme>().unwrap_err();
    assert!(
        error
            .to_string()
            .contains("expected one of CTC, CTCRTS, FDORTS, FDORTS-DP")
    );
}

/// Largest real part of the roots of `s (s + sigma)(s^2 + gd s + gp) + gamma gp`.
fn slowest_root(sigma: f64, gd: f64, gp: f64, gamma: f64) -> f64 {
    let a3 = gd + sigma;
    let a2 = gp + sigma * gd;
    let a1 = sigma * gp;
    let a0 = gamma * gp;
    let companion = Matrix4::new(
        -a3, -a2, -a1, -a0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0,
    );
    companion
        .complex_eigenvalues()
        .iter()
        .map(|root| root.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn gamma_bound_matches_the_documented_values_and_the_roots() {
    assert!((gamma_stability_bound(20.0, 10.0, 100.0) - 155.6).abs() < 0.1);
    assert!((gamma_stability_bound(5.0, 10.0, 100.0) - 38.9).abs() < 0.1);
    for (sigma, gd, gp) in [(20.0, 10.0, 100.0), (5.0, 10.0, 100.0), (50.0, 30.0, 900.0)] {
        let bound = gamma_stability_bound(sigma, gd, gp);
        assert!(slowest_root(sigma, gd, gp, 0.98 * bound) < 0.0);
        assert!(slowest_root(sigma, gd, gp, 1.02 * bound) > 0.0);
    }
}

#[test]
fn gains_are_validated_with_the_key_and_the_bound() {
    let mut config = ControllerConfig::default();
    config.validate().expect("defaults are valid");
    config.disturbance_observer.gamma = 200.0;
    match config.validate().unwrap_err() {
        ConfigError::OutOfRange {
            key,
            value,
            expected,
        } => {
            assert_eq!(key, "controller.disturbance_observer.gamma");
            assert_eq!(value, "200");
            assert!(expected.contains("Routh bound"), "{expected}");
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
    let mut config = ControllerConfig::default();
    config.computed_torque.kp = f64::NAN;
    let error = config.validate().unwrap_err();
    assert!(
        error.to_string().contains("controller.computed_torque.kp"),
        "{error}"
    );
}

#[test]
fn the_reference_config_carries_the_paper_gains() {
    let config = ControllerConfig::from_toml(REFERENCE_HEXAPOD_TOML).expect("parses");
    assert_eq!(config, ControllerConfig::default());
    assert_eq!(config.computed_torque.kp, 1000.0);
    assert_eq!(config.computed_torque.kd, 100.0);
    assert_eq!(config.velocity_observer.gd, 10.0);
    assert_eq!(config.velocity_observer.gp, 100.0);
    // A bad gain in the file is an error when the table is validated.
    let text = REFERENCE_HEXAPOD_TOML.replacen("gamma = 100.0", "gamma = 160.0", 1);
    let error = ControllerConfig::from_toml(&text)
        .expect("parses")
        .validate()
        .unwrap_err();
    assert!(
        error
            .to_string()
            .contains("controller.disturbance_observer.gamma")
    );
    let text = REFERENCE_HEXAPOD_TOML.replacen("kp = 1000.0", "k_p = 1000.0", 1);
    let error = ControllerConfig::from_toml(&text).unwrap_err().to_string();
    assert!(
        error.contains("k_p") && error.contains("[controller]"),
        "{error}"
    );
}

#[test]
fn fdorts_m_keys_in_their_old_table_are_refused_with_where_they_went() {
    let old = "[controller.disturbance_observer]\nmass_adaptation_gain = 50.0\n";
    let error = controller::ControllerConfig::from_toml(old).expect_err("old place");
    let text = error.to_string();
    assert!(
        text.contains("controller.disturbance_observer.mass_adaptation_gain"),
        "{text}"
    );
    assert!(text.contains("[controller.fdorts_m]"), "{text}");
    let new = "[controller.fdorts_m]\nmass_adaptation_gain = 50.0\n";
    let config = controller::ControllerConfig::from_toml(new).expect("new place");
    assert_eq!(config.fdorts_m.mass_adaptation_gain, 50.0);
}
