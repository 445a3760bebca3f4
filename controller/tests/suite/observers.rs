//! The velocity observer and the fuzzy disturbance observer, in closed loop.

use controller::{Scheme, SchemeFeatures};
use platform::{LegVector, PlantConfig, Pose, TaskTrajectory};

use crate::support::{ClosedLoop, hold, reference};

#[test]
fn fdo_estimate_converges_to_a_constant_leg_disturbance() {
    let model = reference();
    let plant_config = PlantConfig::default().with_disturbance(1, 100.0, 0.5);
    let mut closed = ClosedLoop::new(model, plant_config, Scheme::FdoRts.features());
    let target = hold(Pose::new(0.1, -0.05, 0.0, 0.0, 0.0, 0.0));
    let mut output = closed.tick(&target).expect("step");
    for _ in 0..5000 {
        output = closed.tick(&target).expect("step");
    }
    let estimate = output.disturbance_estimate_n;
    assert!(
        (estimate[0] - 100.0).abs() < 5.0,
        "leg 1 estimate {estimate:?}"
    );
    for leg in 1..6 {
        assert!(
            estimate[leg].abs() < 5.0,
            "leg {} estimate {estimate:?}",
            leg + 1
        );
    }
    // With the disturbance cancelled, the platform is back on its target.
    let error = (closed.plant.truth().pose - target.pose).amax();
    assert!(error < 1e-3, "pose error {error}");
}

#[test]
fn without_fdo_a_constant_disturbance_leaves_a_tracking_error() {
    let model = reference();
    let plant_config = PlantConfig::default().with_disturbance(1, 100.0, 0.0);
    let mut closed = ClosedLoop::new(model, plant_config, Scheme::CtcRts.features());
    let target = hold(Pose::zeros());
    for _ in 0..3000 {
        closed.tick(&target).expect("step");
    }
    let error = closed.plant.truth().pose.amax();
    assert!(
        error > 3e-3,
        "CTC should not reject the disturbance, error {error}"
    );
}

/// A 0.3 m step in x demands far more than 2000 N for a while. Runs it with the
/// FDO and no shaping, and reports the worst velocity-estimate error (m/s) and the
/// largest disturbance estimate (N) while the true disturbance is zero.
fn observers_under_saturation(saturation_compensation: bool) -> (f64, f64, u32) {
    let model = reference();
    let features = SchemeFeatures {
        shaping: None,
        disturbance_observer: true,
        saturation_compensation,
        force_allocation: false,
        mass_adaptation: false,
    };
    let mut closed = ClosedLoop::new(model, PlantConfig::default(), features);
    let target = TaskTrajectory {
        pose: Pose::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0),
        ..TaskTrajectory::default()
    };
    let mut worst_velocity_error: f64 = 0.0;
    let mut largest_estimate: f64 = 0.0;
    let mut saturated_ticks = 0;
    for _ in 0..1500 {
        let truth_velocity: LegVector = closed.plant.truth().leg_velocities_mps;
        let Ok(output) = closed.tick(&target) else {
            // Lost the platform altogether: as drifted as it gets.
            return (f64::INFINITY, f64::INFINITY, saturated_ticks);
        };
        if output.saturated_mask != 0 {
            saturated_ticks += 1;
        }
        worst_velocity_error =
            worst_velocity_error.max((output.leg_velocity_estimate_mps - truth_velocity).amax());
        largest_estimate = largest_estimate.max(output.disturbance_estimate_n.amax());
    }
    (worst_velocity_error, largest_estimate, saturated_ticks)
}

#[test]
fn saturation_compensated_observers_stay_bounded_where_uncompensated_drift() {
    let (velocity_error, estimate, saturated) = observers_under_saturation(true);
    assert!(saturated > 20, "the step must saturate ({saturated} ticks)");
    assert!(
        velocity_error < 0.02,
        "compensated velocity error {velocity_error} m/s"
    );
    assert!(
        estimate < 50.0,
        "compensated spurious estimate {estimate} N"
    );

    let (velocity_error, estimate, saturated) = observers_under_saturation(false);
    assert!(saturated > 0);
    assert!(
        velocity_error > 0.2,
        "uncompensated velocity error only {velocity_error} m/s"
    );
    assert!(
        estimate > 100.0,
        "uncompensated spurious estimate only {estimate} N"
    );
}
