//! FDORTS-M: the payload mass error is adapted from the observation error.

use std::f64::consts::PI;

use controller::Scheme;
use nalgebra::Vector3;
use platform::{PlantConfig, Pose, TaskTrajectory};

use crate::support::{ClosedLoop, reference};

/// Heave z = 0.03 (1 - cos 2 pi t) m and surge x = 0.02 (1 - cos 2 pi t) m:
/// translation only, so the force the plant needs is `(1 + mass error)` times
/// the model's exactly (rotational inertia plays no part).
fn translation(time_s: f64) -> TaskTrajectory {
    let w = 2.0 * PI;
    let (s, c) = (w * time_s).sin_cos();
    let amplitudes = [0.02, 0.0, 0.03, 0.0, 0.0, 0.0];
    TaskTrajectory {
        pose: Pose::from_fn(|i, _| amplitudes[i] * (1.0 - c)),
        twist: Pose::from_fn(|i, _| amplitudes[i] * w * s),
        twist_rate: Pose::from_fn(|i, _| amplitudes[i] * w * w * c),
    }
}

#[test]
fn the_mass_estimate_converges_to_the_plants_mass_error() {
    let model = reference();
    for mass_error in [0.1, -0.1] {
        let plant = model.with_payload_error(mass_error, &Vector3::zeros(), 0.0);
        let mut closed = ClosedLoop::with_plant(
            plant,
            model.clone(),
            PlantConfig::default(),
            Scheme::FdoRtsMass.features(),
        );
        // The fuzzy weights take a share of the force error first and hand it
        // over as the motion goes on: -0.066 after 6 s, -0.0997 after 30 s.
        for tick in 0..30_000 {
            let output = closed
                .tick(&translation(f64::from(tick) * 1e-3))
                .expect("step");
            assert_eq!(output.saturated_mask, 0, "saturated at tick {tick}");
        }
        // The plant needs (1 + mass_error) times the model's force; the
        // estimate carries `mass_estimate` times it as a disturbance, so it
        // should settle at -mass_error.
        let estimate = closed.controller.mass_estimate();
        eprintln!("mass error {mass_error}: estimate {estimate:.4}");
        assert!(
            (estimate + mass_error).abs() < 0.02,
            "mass error {mass_error}: estimate {estimate}"
        );
    }
}

#[test]
fn without_a_mass_error_the_estimate_stays_near_zero_and_other_schemes_have_none() {
    let model = reference();
    let mut closed = ClosedLoop::new(
        model.clone(),
        PlantConfig::default(),
        Scheme::FdoRtsMass.features(),
    );
    for tick in 0..3000 {
        closed
            .tick(&translation(f64::from(tick) * 1e-3))
            .expect("step");
    }
    let estimate = closed.controller.mass_estimate();
    assert!(estimate.abs() < 0.005, "{estimate}");
    let mut paper = ClosedLoop::new(model, PlantConfig::default(), Scheme::FdoRts.features());
    for tick in 0..500 {
        paper
            .tick(&translation(f64::from(tick) * 1e-3))
            .expect("step");
    }
    assert_eq!(paper.controller.mass_estimate(), 0.0);
}

#[test]
fn a_mass_gain_over_the_routh_bound_is_refused_naming_the_key() {
    let model = reference();
    let mut config = controller::ControllerConfig::default();
    config.fdorts_m.mass_adaptation_gain = 4100.0; // 700 + 4100 > 4723.2
    let lengths = model
        .inverse_kinematics(&Pose::zeros())
        .expect("ik")
        .lengths_m;
    let error = controller::Controller::new(model.clone(), config, Scheme::FdoRtsMass, &lengths)
        .expect_err("over the bound");
    let text = error.to_string();
    assert!(text.contains("fdorts_m.mass_adaptation_gain"), "{text}");
    assert!(text.contains("4723.18"), "{text}");
    // The paper's schemes do not use it, so the same config is theirs to run.
    assert!(controller::Controller::new(model, config, Scheme::FdoRts, &lengths).is_ok());
}
