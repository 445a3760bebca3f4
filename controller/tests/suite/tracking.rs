//! Computed-torque tracking without saturation or disturbance.

use std::f64::consts::PI;

use controller::Scheme;
use platform::{PlantConfig, Pose, TaskTrajectory};

use crate::support::{ClosedLoop, reference};

/// x = 0.05 (1 - cos 2 pi t) m, y = 0.03 (1 - cos 2 pi t) m, yaw = 0.05 (1 - cos 2 pi t)
/// rad: starts at rest, stays far from every limit.
fn gentle(time_s: f64) -> TaskTrajectory {
    let w = 2.0 * PI;
    let (s, c) = (w * time_s).sin_cos();
    let amplitudes = [0.05, 0.03, 0.0, 0.0, 0.0, 0.05];
    let pose = Pose::from_fn(|i, _| amplitudes[i] * (1.0 - c));
    let rate = Pose::from_fn(|i, _| amplitudes[i] * w * s);
    let rate_rate = Pose::from_fn(|i, _| amplitudes[i] * w * w * c);
    // With roll = pitch = 0, omega = yaw rate about z: the pose rate is the twist.
    TaskTrajectory {
        pose,
        twist: rate,
        twist_rate: rate_rate,
    }
}

#[test]
fn ctc_tracks_an_unsaturated_reference_closely() {
    let model = reference();
    let mut closed = ClosedLoop::new(model, PlantConfig::default(), Scheme::Ctc.features());
    let mut worst: f64 = 0.0;
    let mut sum_squares = 0.0;
    let mut count = 0;
    for tick in 0..3000 {
        let time_s = f64::from(tick) * 1e-3;
        let target = gentle(time_s);
        let output = closed.tick(&target).expect("controller step");
        assert_eq!(output.saturated_mask, 0, "saturated at t = {time_s}");
        let error = (closed.plant.truth().pose - gentle(time_s + 1e-3).pose).amax();
        worst = worst.max(error);
        sum_squares += error * error;
        count += 1;
    }
    let rms = (sum_squares / f64::from(count)).sqrt();
    // Bound: 0.5 mm (or mrad) worst case, 0.2 mm RMS, on a 50 mm / 1 Hz reference.
    assert!(worst < 5e-4, "worst pose error {worst}");
    assert!(rms < 2e-4, "RMS pose error {rms}");
}

#[test]
fn every_scheme_holds_neutral_without_moving() {
    let model = reference();
    for scheme in Scheme::ALL {
        let mut closed = ClosedLoop::new(model.clone(), PlantConfig::default(), scheme.features());
        for _ in 0..500 {
            closed
                .tick(&crate::support::hold(Pose::zeros()))
                .expect("step");
        }
        let drift = closed.plant.truth().pose.amax();
        assert!(drift < 1e-6, "{scheme} drifted {drift}");
    }
}
