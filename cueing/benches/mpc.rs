//! One MPC cueing step (model update, QP solve, classical washout alongside),
//! on moderate flying and on aggressive input that keeps constraints active.
//! Besides criterion's mean, prints the distribution of single steps timed one
//! by one (p50, p99, largest) and the solver's active-set changes.
//!
//! `cargo bench -p cueing --bench mpc`

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use cueing::{
    AircraftInput, CueInput, MotionLimits, MpcConfig, MpcCueing, MpcGains, Retune, WashoutConfig,
};
use platform::{GRAVITY_MPS2, PlatformConfig};

/// The default `[envelope]`.
const ENVELOPE: MotionLimits = MotionLimits {
    pose: [0.2, 0.2, 0.05, 0.14, 0.14, 0.14],
    velocity: [0.5, 0.5, 0.4, 0.6, 0.6, 0.8],
    acceleration: [5.0, 5.0, 5.0, 6.0, 6.0, 6.0],
};

fn moderate(k: usize) -> CueInput {
    let t = k as f64 * 0.01;
    CueInput {
        specific_force_mps2: [
            2.0 * (1.3 * t).sin(),
            1.5 * (0.7 * t).cos(),
            -GRAVITY_MPS2 + (2.1 * t).sin(),
        ],
        angular_velocity_rad_s: [0.2 * (0.9 * t).sin(), 0.1 * (0.4 * t).cos(), 0.05],
    }
}

#[path = "../tests/support/aggressive.rs"]
mod support;
use support::aggressive_motion as aggressive;

#[path = "../tests/support/clarabel_qp.rs"]
mod clarabel_qp;

fn stage() -> MpcCueing {
    let model = PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    MpcCueing::new(
        &WashoutConfig::default(),
        &MpcConfig::default(),
        &model,
        &ENVELOPE,
    )
    .expect("mpc")
}

/// Times `steps` single steps and prints their distribution.
fn distribution(name: &str, input: fn(usize) -> CueInput, steps: usize) {
    let mut mpc = stage();
    let mut times_us: Vec<f64> = Vec::with_capacity(steps);
    for k in 0..steps {
        let input = AircraftInput::Running(input(k));
        let started = Instant::now();
        black_box(mpc.step_input(black_box(&input)));
        times_us.push(started.elapsed().as_secs_f64() * 1e6);
    }
    let mean = times_us.iter().sum::<f64>() / steps as f64;
    times_us.sort_by(f64::total_cmp);
    let at = |q: f64| times_us[((steps as f64 * q) as usize).min(steps - 1)];
    let (total, largest) = mpc.solver_iterations();
    println!(
        "mpc/{name}: {steps} steps, mean {mean:.1} us, p50 {:.1} us, p99 {:.1} us, largest {:.1} us; \
         active-set changes {:.2} per step ({:.2} drops), at most {largest}; fallbacks {}",
        at(0.5),
        at(0.99),
        times_us[steps - 1],
        total as f64 / steps as f64,
        mpc.solver_drops() as f64 / steps as f64,
        mpc.fallback_steps()
    );
}

/// The same steps' QPs solved by clarabel instead (set-up and solve, one by
/// one): what the MPC would take with it.
fn clarabel_distribution(name: &str, input: fn(usize) -> CueInput, steps: usize, every: usize) {
    let mut mpc = stage();
    mpc.record_qps();
    let mut times_us = Vec::new();
    let mut iterations = Vec::new();
    for k in 0..steps {
        mpc.step_input(&AircraftInput::Running(input(k)));
        if k % every != 0 {
            continue;
        }
        let qp = mpc.last_qp().expect("recorded").clone();
        let started = Instant::now();
        let solved = clarabel_qp::solve_with_clarabel(black_box(&qp));
        times_us.push(started.elapsed().as_secs_f64() * 1e6);
        iterations.push(solved.map_or(0, |(_, iterations)| iterations));
    }
    let count = times_us.len();
    let mean = times_us.iter().sum::<f64>() / count as f64;
    times_us.sort_by(f64::total_cmp);
    let at = |q: f64| times_us[((count as f64 * q) as usize).min(count - 1)];
    println!(
        "clarabel/{name}: {count} QPs, mean {mean:.1} us, p50 {:.1} us, p99 {:.1} us, largest {:.1} us; \
         {:.1} interior-point iterations per QP, at most {}",
        at(0.5),
        at(0.99),
        times_us[count - 1],
        iterations.iter().sum::<u32>() as f64 / count as f64,
        iterations.iter().max().unwrap_or(&0)
    );
}

/// Building a gain change (the QP's cost and factors, off the loop), applying
/// it (in the loop), and the step after, whose solve starts cold; a second of
/// moderate flying between changes.
fn retune_times(changes: usize) {
    let mut mpc = stage();
    let mut gains = MpcGains::of(mpc.config());
    let (mut build_us, mut apply_us, mut first_step_us) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..changes {
        gains.specific_force_weight[0] = if k % 2 == 0 { 60.0 } else { 45.0 };
        let started = Instant::now();
        let mut retune =
            Retune::mpc(mpc.washout_config(), mpc.config(), black_box(&gains)).expect("valid");
        build_us.push(started.elapsed().as_secs_f64() * 1e6);
        let started = Instant::now();
        assert!(mpc.retune(black_box(&mut retune)));
        apply_us.push(started.elapsed().as_secs_f64() * 1e6);
        let started = Instant::now();
        black_box(mpc.step(&moderate(100 * k)));
        first_step_us.push(started.elapsed().as_secs_f64() * 1e6);
        for j in 1..100 {
            mpc.step(&moderate(100 * k + j));
        }
    }
    for (what, times) in [
        ("build", &mut build_us),
        ("apply", &mut apply_us),
        ("first step after", &mut first_step_us),
    ] {
        times.sort_by(f64::total_cmp);
        println!(
            "mpc/retune {what}: {changes} changes, p50 {:.1} us, largest {:.1} us",
            times[changes / 2],
            times[changes - 1]
        );
    }
}

fn mpc_step(c: &mut Criterion) {
    retune_times(40);
    distribution("moderate", moderate, 20_000);
    distribution("aggressive", aggressive, 20_000);
    clarabel_distribution("moderate", moderate, 20_000, 20);
    clarabel_distribution("aggressive", aggressive, 20_000, 20);
    for (name, input) in [
        ("mpc/step moderate", moderate as fn(usize) -> CueInput),
        ("mpc/step aggressive", aggressive),
    ] {
        let mut mpc = stage();
        let mut tick = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                let input = input(tick % 20_000);
                tick += 1;
                black_box(mpc.step(black_box(&input)))
            })
        });
    }
}

criterion_group!(benches, mpc_step);
criterion_main!(benches);
