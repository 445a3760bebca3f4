//! Model and plant costs on one control tick. Figures go in docs/PERFORMANCE.md.
//!
//! `cargo bench -p controller --bench platform`

use std::f64::consts::PI;
use std::hint::black_box;

use controller::experiment::PaperExperiment;
use controller::{Controller, ControllerConfig, Scheme};
use criterion::{Criterion, criterion_group, criterion_main};
use platform::{
    ForwardKinematics, LegVector, PlantConfig, PlantSimulator, PlatformConfig, PlatformModel, Pose,
    TaskTrajectory, Twist,
};

fn reference() -> PlatformModel {
    PlatformConfig::reference_hexapod()
        .validate()
        .expect("reference hexapod is valid")
}

/// The paper's reference, x = y = 0.5 sin(2 pi t), sampled at 1 kHz for one period.
fn paper_trajectory() -> Vec<(Pose, Twist)> {
    (0..1000)
        .map(|tick| {
            let t = f64::from(tick) * 1e-3;
            let position = 0.5 * (2.0 * PI * t).sin();
            let speed = PI * (2.0 * PI * t).cos();
            (
                Pose::new(position, position, 0.0, 0.0, 0.0, 0.0),
                Twist::new(speed, speed, 0.0, 0.0, 0.0, 0.0),
            )
        })
        .collect()
}

fn model_at_one_pose(c: &mut Criterion) {
    let model = reference();
    let trajectory = paper_trajectory();
    let mut tick = 0;
    c.bench_function("model/ik_j_jdot_ml_hl", |b| {
        b.iter(|| {
            let (pose, twist) = &trajectory[tick % trajectory.len()];
            tick += 1;
            let legs = model.legs(black_box(pose));
            let dynamics = model.joint_space_dynamics(&legs, black_box(twist));
            black_box((legs, dynamics))
        })
    });
}

fn warm_forward_kinematics(c: &mut Criterion) {
    let model = reference();
    let legs: Vec<LegVector> = paper_trajectory()
        .iter()
        .map(|(pose, _)| model.legs(pose).lengths_m)
        .collect();
    let mut solver = ForwardKinematics::new();
    let mut tick = 0;
    c.bench_function("fk/warm_started", |b| {
        b.iter(|| {
            let lengths = &legs[tick % legs.len()];
            tick += 1;
            black_box(solver.solve(&model, black_box(lengths)))
        })
    });
}

/// One plant step holding the platform at neutral with its static leg forces. Held
/// open loop, the platform drifts into its end stops after a few seconds, so the
/// bench restarts from neutral every 500 steps: it measures free motion. With the
/// default config that is `smooth_substeps` = 1 RK4 step; the second bench
/// uses 4 throughout, as the stiff phases (brakes, end stops) do.
fn plant_step(c: &mut Criterion) {
    let model = reference();
    let hold = model
        .static_leg_forces(&model.legs(&Pose::zeros()))
        .expect("regular");
    let four = PlantConfig {
        substeps: 4,
        smooth_substeps: 4,
        ..PlantConfig::default()
    };
    for (name, config) in [
        ("plant/step_1ms_default", PlantConfig::default()),
        ("plant/step_1ms_4_substeps", four),
    ] {
        let fresh = PlantSimulator::new(model.clone(), config, &Pose::zeros()).expect("plant");
        let mut plant = fresh.clone();
        let mut steps = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                steps += 1;
                if steps % 500 == 0 {
                    plant.clone_from(&fresh);
                }
                black_box(plant.step(black_box(&hold)))
            })
        });
    }
}

/// One controller tick of `scheme`: FK, model, shaper, both observers and the
/// law, on the references and measured legs of a recorded paper-experiment run
/// (from rest, so the first 0.4 s shape over budget).
fn scheme_tick(c: &mut Criterion, scheme: Scheme, name: &str) {
    let model = reference();
    let config = ControllerConfig::default();
    let experiment = PaperExperiment::default();
    let run = experiment
        .run(scheme.name(), &model, &config, scheme.features())
        .expect("experiment runs");
    let inputs: Vec<(TaskTrajectory, LegVector)> = run
        .samples
        .iter()
        .map(|sample| {
            (
                experiment.reference(sample.time_s),
                model.legs(&sample.actual).lengths_m,
            )
        })
        .collect();
    let mut controller = Controller::new(model, config, scheme, &inputs[0].1).expect("controller");
    let mut tick = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (target, measured) = &inputs[tick % inputs.len()];
            tick += 1;
            black_box(controller.step(black_box(target), black_box(measured)))
        })
    });
}

fn fdorts_tick(c: &mut Criterion) {
    scheme_tick(c, Scheme::FdoRts, "controller/fdorts_tick");
}

/// FDORTS-M: with the mass adaptation and the least-distortion shaper's QP.
fn fdorts_m_tick(c: &mut Criterion) {
    scheme_tick(c, Scheme::FdoRtsMass, "controller/fdorts_m_tick");
}

criterion_group!(
    benches,
    model_at_one_pose,
    warm_forward_kinematics,
    plant_step,
    fdorts_tick,
    fdorts_m_tick
);
criterion_main!(benches);
