//! The plant's default RK4 sub-steps against a fine integration, in closed loop.

use controller::Scheme;
use controller::experiment::PaperExperiment;
use platform::{LegDisturbance, PlantConfig, PlantSimulator, Pose, TaskTrajectory};

use crate::support::{ClosedLoop, reference};

/// Largest true leg-length difference (m) over `ticks` of `trajectory` between the
/// default plant and one integrated with 64 sub-steps throughout, both with
/// `disturbances` and in closed loop with FDORTS-DP.
fn largest_difference(
    disturbances: &[LegDisturbance],
    ticks: usize,
    trajectory: &dyn Fn(f64) -> TaskTrajectory,
) -> f64 {
    let default = PlantConfig {
        disturbances: disturbances.to_vec(),
        ..PlantConfig::default()
    };
    let fine = PlantConfig {
        substeps: 64,
        smooth_substeps: 64,
        ..default.clone()
    };
    let features = Scheme::FdoRtsDirectionPreserving.features();
    let mut coarse = ClosedLoop::new(reference(), default, features);
    let mut fine = ClosedLoop::new(reference(), fine, features);
    let mut largest: f64 = 0.0;
    for tick in 0..ticks {
        let target = trajectory(tick as f64 * 1e-3);
        coarse.tick(&target).expect("default plant");
        fine.tick(&target).expect("fine plant");
        let difference =
            (coarse.plant.truth().leg_lengths_m - fine.plant.truth().leg_lengths_m).amax();
        largest = largest.max(difference);
    }
    largest
}

/// Six axes of slow sines, as a washout's references move.
fn flight_like(time_s: f64) -> TaskTrajectory {
    let mut trajectory = TaskTrajectory::default();
    for axis in 0..6 {
        let w = 0.7 + 0.45 * axis as f64;
        let amplitude = if axis < 3 { 0.08 } else { 0.05 };
        trajectory.pose[axis] = amplitude * (w * time_s).sin();
        trajectory.twist[axis] = amplitude * w * (w * time_s).cos();
        trajectory.twist_rate[axis] = -amplitude * w * w * (w * time_s).sin();
    }
    trajectory
}

#[test]
fn the_default_sub_steps_match_a_fine_integration_on_the_paper_trajectory() {
    let paper = PaperExperiment::default();
    let difference = largest_difference(&[], 3000, &|time_s| paper.reference(time_s));
    assert!(difference < 1e-10, "{difference:e} m from 64 sub-steps");
}

#[test]
fn a_disturbance_switching_inside_a_period_acts_from_its_edge() {
    // Held by its static forces, a 100 N push starts 0.4 ms into a 1 ms period and
    // stops 0.7 ms into another. A plant stepping every 0.1 ms has both edges on
    // period boundaries; the 1 ms plant must split its periods there to agree.
    let model = reference();
    let start = Pose::new(-0.1, 0.3, 0.0, 0.0, 0.05, 0.0);
    let hold = model
        .static_leg_forces(&model.legs(&start))
        .expect("regular");
    let disturbances = vec![LegDisturbance {
        leg: 1,
        force_n: 100.0,
        start_s: 0.0104,
        end_s: Some(0.0207),
    }];
    let plant = |period_s: f64| {
        let config = PlantConfig {
            control_period_s: period_s,
            disturbances: disturbances.clone(),
            ..PlantConfig::default()
        };
        PlantSimulator::new(model.clone(), config, &start).expect("plant")
    };
    let mut coarse = plant(1e-3);
    let mut aligned = plant(1e-4);
    for _ in 0..30 {
        coarse.step(&hold).expect("coarse");
        for _ in 0..10 {
            aligned.step(&hold).expect("aligned");
        }
    }
    let moved = (aligned.truth().pose - start).amax();
    let difference = (coarse.truth().pose - aligned.truth().pose).amax();
    assert!(
        moved > 1e-6,
        "the push moved the platform by only {moved:e}"
    );
    assert!(
        difference < 1e-6 * moved,
        "{difference:e} apart after a push of {moved:e}"
    );
}

#[test]
fn the_default_sub_steps_match_a_fine_integration_on_slow_six_axis_motion() {
    let difference = largest_difference(&[], 20_000, &flight_like);
    assert!(difference < 1e-10, "{difference:e} m from 64 sub-steps");
}
