//! The MPC cueing stage: legs inside the stroke (checked by the platform's own
//! inverse kinematics), continuity, washout to neutral on lost input, the
//! fallback to the classical washout, gain changes mid-run, determinism and
//! config errors. (No
//! allocation per step: tests/perception.rs, which has the counting allocator.)

use cueing::perception::{FidelityStream, MotionSample, VestibularModel};
use cueing::{
    AircraftInput, CueInput, CueOutput, CueingConfig, MotionLimits, MpcConfig, MpcCueing, MpcGains,
    PerceptionConfig, Retune, WashoutConfig, WashoutGains, head_motion,
};
use platform::{ConfigError, PlatformConfig, PlatformModel};
use proptest::prelude::*;

const G: f64 = platform::GRAVITY_MPS2;

fn reference() -> PlatformModel {
    PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid")
}

/// The rig a config file describes.
fn model_of(text: &str) -> PlatformModel {
    PlatformConfig::from_toml(text)
        .expect("parses")
        .validate()
        .expect("valid")
}

/// The default `[envelope]`.
fn envelope() -> MotionLimits {
    MotionLimits {
        pose: [0.2, 0.2, 0.05, 0.14, 0.14, 0.14],
        velocity: [0.5, 0.5, 0.4, 0.6, 0.6, 0.8],
        acceleration: [5.0, 5.0, 5.0, 6.0, 6.0, 6.0],
    }
}

/// What `fly` and `cue` give the MPC by default: the washout's axis limits,
/// the `[envelope]`'s velocity and acceleration.
fn shipped_limits() -> MotionLimits {
    MotionLimits {
        pose: WashoutConfig::default().workspace.axis_limits(),
        ..envelope()
    }
}

/// An envelope wide enough that the legs, not the box, bind.
fn wide_envelope() -> MotionLimits {
    MotionLimits {
        pose: [0.8, 0.8, 0.4, 0.4, 0.4, 0.4],
        velocity: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        acceleration: [8.0, 8.0, 8.0, 8.0, 8.0, 8.0],
    }
}

fn mpc(config: &MpcConfig, limits: &MotionLimits) -> MpcCueing {
    MpcCueing::new(&WashoutConfig::default(), config, &reference(), limits).expect("mpc")
}

#[path = "support/aggressive.rs"]
mod support;

#[path = "support/clarabel_qp.rs"]
mod clarabel_qp;

fn aggressive(k: usize) -> AircraftInput {
    AircraftInput::Running(support::aggressive_motion(k))
}

fn run(
    stage: &mut MpcCueing,
    steps: usize,
    input: impl Fn(usize) -> AircraftInput,
) -> Vec<CueOutput> {
    (0..steps).map(|k| stage.step_input(&input(k))).collect()
}

/// The largest change per step of position, velocity and acceleration over all axes.
fn largest_changes(outputs: &[CueOutput]) -> [f64; 3] {
    largest_changes_over(outputs, |_| true)
}

/// As [`largest_changes`], over the steps `k` for which `counted(k)`: the
/// change from output `k` to `k + 1`, which step `k`'s jerk makes.
fn largest_changes_over(outputs: &[CueOutput], counted: impl Fn(usize) -> bool) -> [f64; 3] {
    let mut largest = [0.0f64; 3];
    for (k, pair) in outputs.windows(2).enumerate() {
        if !counted(k) {
            continue;
        }
        let (a, b) = (&pair[0].reference, &pair[1].reference);
        for axis in 0..6 {
            largest[0] = largest[0].max((b.pose[axis] - a.pose[axis]).abs());
            largest[1] = largest[1].max((b.twist[axis] - a.twist[axis]).abs());
            largest[2] = largest[2].max((b.twist_rate[axis] - a.twist_rate[axis]).abs());
        }
    }
    largest
}

/// The least spare stroke (m) of any leg of `model` over `outputs`, by inverse
/// kinematics.
fn least_spare_stroke(model: &PlatformModel, outputs: &[CueOutput]) -> f64 {
    let [min_m, max_m] = model.stroke_m();
    outputs
        .iter()
        .flat_map(|output| {
            let legs = model
                .inverse_kinematics(&output.reference.pose)
                .expect("every pose reachable");
            legs.lengths_m
                .iter()
                .map(|length| (length - min_m).min(max_m - length))
                .collect::<Vec<_>>()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn legs_stay_inside_the_stroke_less_the_margin_on_aggressive_input() {
    let margin = WashoutConfig::default().workspace.stroke_margin_m;
    let limits = wide_envelope();
    let mut stage = mpc(&MpcConfig::default(), &limits);
    let outputs = run(&mut stage, 6000, aggressive);
    let spare = least_spare_stroke(&reference(), &outputs);
    let largest_pose: Vec<f64> = (0..6)
        .map(|axis| {
            outputs
                .iter()
                .map(|o| o.reference.pose[axis].abs())
                .fold(0.0, f64::max)
        })
        .collect();
    eprintln!(
        "least spare stroke {spare:.5} m (margin {margin}), largest |pose| {largest_pose:?}, fallbacks {}, legs braked on {} steps, iterations {:?}",
        stage.fallback_steps(),
        stage.leg_limited_steps(),
        stage.solver_iterations()
    );
    // The legs bind: the platform comes within 5 mm of the margin ...
    assert!(
        spare < margin + 0.005,
        "the legs never came near the margin"
    );
    // ... and never closer than the margin (the MPC keeps 1 mm more for the
    // error of its linearisation).
    assert!(spare >= margin, "a leg came {spare} m from its stroke end");
    // The QP holds the leg limiter's own speed and acceleration limits, so the
    // limiter after it has nothing to brake (on this input, not even after a
    // fallback). With the actuators' looser limits in the QP it braked on 261
    // to 697 steps and bent the pose up to 6.5 mm past its limit.
    assert_eq!(stage.leg_limited_steps(), 0);
    for output in &outputs {
        for axis in 0..6 {
            assert!(output.reference.pose[axis].abs() <= limits.pose[axis] * (1.0 + 1e-4));
        }
    }
}

/// The steep hexapod of `configs/`, with an envelope wider than its legs allow.
#[test]
fn legs_stay_inside_the_stroke_on_another_rig() {
    let text = include_str!("../../configs/steep-hexapod.toml");
    let model = model_of(text);
    // The default washout box does not fit this rig; a smaller one does.
    let mut washout = WashoutConfig::default();
    washout.workspace.translation_limit_m = [0.1, 0.1, 0.03];
    washout.workspace.rotation_limit_rad = [0.08; 3];
    washout.tilt.angle_limit_rad = 0.07;
    let margin = washout.workspace.stroke_margin_m;
    let mut stage =
        MpcCueing::new(&washout, &MpcConfig::default(), &model, &wide_envelope()).expect("mpc");
    let outputs = run(&mut stage, 6000, aggressive);
    let spare = least_spare_stroke(&model, &outputs);
    eprintln!("steep hexapod: least spare stroke {spare:.5} m (margin {margin})");
    assert!(
        spare < margin + 0.005,
        "the legs never came near the margin"
    );
    assert!(spare >= margin, "a leg came {spare} m from its stroke end");
}

#[test]
fn references_are_continuous_and_inside_the_envelope() {
    let limits = envelope();
    let mut stage = mpc(&MpcConfig::default(), &limits);
    let outputs = run(&mut stage, 6000, aggressive);
    let [dp, dv, da] = largest_changes(&outputs);
    eprintln!(
        "largest change per step: pose {dp:.5}, rate {dv:.5}, acceleration {da:.5}; fallbacks {}",
        stage.fallback_steps()
    );
    let dt = stage.dt_s();
    // Position and velocity move no faster than the envelope allows (with 5%
    // for Euler rates against angular velocity), and the acceleration is
    // continuous: on this input, far beyond the envelope, it changed by at most
    // 1.75 m/s^2 (rad/s^2) in a step (the washout's property test allows 4).
    let fastest = limits.velocity.iter().copied().fold(0.0, f64::max);
    let hardest = limits.acceleration.iter().copied().fold(0.0, f64::max);
    assert!(dp <= 1.05 * fastest * dt, "{dp}");
    assert!(dv <= 1.05 * hardest * dt, "{dv}");
    assert!(da < 2.0, "{da}");
    for output in &outputs {
        for axis in 0..6 {
            assert!(
                output.reference.pose[axis].abs() <= limits.pose[axis] * 1.001,
                "{output:?}"
            );
        }
    }
}

#[test]
fn a_sustained_surge_or_sway_is_tilted_in_below_perception_and_held() {
    // Surge tilts in pitch (twist 4) towards +asin(s f/g), sway in roll (twist
    // 3) towards -asin(s f/g), with s the axis's specific-force scale;
    // translation is x (0) and y (1). The tilt's rotation, through the canal
    // model the scores use (not the MPC's own copy), stays under the axis's
    // perception threshold.
    let thresholds = PerceptionConfig::default().thresholds();
    for (force_axis, rotation_axis, translation_axis, sign) in [(0, 4, 0, 1.0), (1, 3, 1, -1.0)] {
        let mut stage = mpc(&MpcConfig::default(), &envelope());
        let mut force = [0.0, 0.0, -G];
        force[force_axis] = 1.0;
        let step = AircraftInput::Running(CueInput {
            specific_force_mps2: force,
            angular_velocity_rad_s: [0.0; 3],
        });
        let outputs = run(&mut stage, 3000, |_| step);
        let last = outputs.last().unwrap().reference;
        let scale = MpcConfig::default().specific_force_scale[force_axis];
        let expected = sign * (scale / G).asin();
        let fastest_tilt = outputs
            .iter()
            .map(|o| o.reference.twist[rotation_axis].abs())
            .fold(0.0, f64::max);
        let mut pilot = VestibularModel::new(stage.dt_s(), &[0.0, 0.0, -G]).expect("model");
        let most_felt = outputs
            .iter()
            .map(|o| {
                let w = &o.reference.twist;
                pilot
                    .step(&[0.0, 0.0, -G], &[w[3], w[4], w[5]])
                    .angular_velocity_rad_s[rotation_axis - 3]
                    .abs()
            })
            .fold(0.0, f64::max);
        let threshold = thresholds[rotation_axis];
        eprintln!(
            "force axis {force_axis}, after 30 s: tilt {:.4} rad (asin(f/g) {expected:.4}), translation {:.4} m; fastest tilt rate {fastest_tilt:.4} rad/s, felt at most {most_felt:.4} rad/s (threshold {threshold})",
            last.pose[rotation_axis], last.pose[translation_axis]
        );
        assert!((last.pose[rotation_axis] - expected).abs() < 0.1 * expected.abs());
        assert!(most_felt < threshold, "{most_felt} against {threshold}");
        assert!(last.pose[translation_axis].abs() < 0.02);
        assert_eq!(stage.fallback_steps(), 0);
    }
}

/// Seconds of wrong-sign cue in `axis` (0 surge, 1 sway), scored as `cue`
/// scores a flight, over `steps` while the aircraft's specific force there is
/// `force(t)` beyond 1 g.
fn wrong_sign_seconds(
    config: &MpcConfig,
    axis: usize,
    steps: usize,
    force: impl Fn(f64) -> f64,
) -> f64 {
    let mut stage = mpc(config, &shipped_limits());
    let head = WashoutConfig::default().head_position_m;
    let mut fidelity = FidelityStream::new(stage.dt_s()).expect("stream");
    for k in 0..steps {
        let mut specific_force = [0.0, 0.0, -G];
        specific_force[axis] = force(k as f64 * stage.dt_s());
        let input = CueInput {
            specific_force_mps2: specific_force,
            angular_velocity_rad_s: [0.0; 3],
        };
        let output = stage.step_input(&AircraftInput::Running(input));
        let aircraft = MotionSample {
            specific_force_mps2: input.specific_force_mps2,
            angular_velocity_rad_s: input.angular_velocity_rad_s,
        };
        fidelity
            .push(&aircraft, &head_motion(&output.reference, &head))
            .expect("finite");
    }
    assert_eq!(stage.fallback_steps(), 0);
    let scores = fidelity.finish().expect("samples").scores;
    [scores.fx, scores.fy][axis].wrong_sign_s
}

/// As [`wrong_sign_seconds`], for 40 s of a swing as in a dutch roll or
/// turbulence: 1 m/s^2 at `frequency_rad_s`.
fn wrong_sign_in_a_swing(config: &MpcConfig, axis: usize, frequency_rad_s: f64) -> f64 {
    wrong_sign_seconds(config, axis, 4000, |t| (frequency_rad_s * t).sin())
}

#[test]
fn a_swinging_force_is_forecast_to_swing_back_and_never_cued_the_wrong_way() {
    // Held constant over the horizon, each swing is planned for as if it
    // lasted: the platform tilts for it, slowly, and is still tilted when the
    // aircraft's force has reversed. Forecast to return to its sustained
    // level (here about 0), the swing is cued by translation, in phase. (In
    // the 0.2 m box of `envelope()`, smaller than what ships, 0.28 s and
    // 0.80 s remain at 2.5 rad/s, against 10.4 s and 11.4 s held.)
    let forecast = MpcConfig::default();
    let held = MpcConfig {
        specific_force_forecast_decay_per_s: [0.0; 3],
        ..forecast
    };
    for axis in [0, 1] {
        for frequency_rad_s in [2.5, 5.0] {
            let with_forecast = wrong_sign_in_a_swing(&forecast, axis, frequency_rad_s);
            let without = wrong_sign_in_a_swing(&held, axis, frequency_rad_s);
            eprintln!(
                "axis {axis}, {frequency_rad_s} rad/s: wrong-sign {with_forecast:.2} s forecast, {without:.2} s held"
            );
            assert!(without > 5.0, "{without}");
            assert_eq!(with_forecast, 0.0);
        }
    }
}

#[test]
fn a_force_that_falls_back_is_not_forecast_to_return() {
    // A swerve on the ground roll, as in the corpus's take-off: the sway builds
    // to 3 m/s^2 over 6 s, holds for 2 s and falls back over 10 s. With the
    // sustained level a plain low-pass of the force, the plan holds the tilt
    // for a level the force has left, and the tilt, taken out below the roll
    // threshold, is felt the wrong way at the end (0.22 s; the washout 0.24 s).
    // Followed back at once, the level leaves no wrong-sign second.
    let swerve = |t: f64| -> f64 {
        -3.0 * match t {
            t if t < 2.0 => 0.0,
            t if t < 8.0 => (t - 2.0) / 6.0,
            t if t < 10.0 => 1.0,
            t if t < 20.0 => 1.0 - (t - 10.0) / 10.0,
            _ => 0.0,
        }
    };
    let shipped = MpcConfig::default();
    let plain = MpcConfig {
        specific_force_sustained_release_s: shipped.specific_force_sustained_time_constant_s,
        ..shipped
    };
    let released = wrong_sign_seconds(&shipped, 1, 3000, swerve);
    let held = wrong_sign_seconds(&plain, 1, 3000, swerve);
    eprintln!("wrong-sign sway: {released:.2} s followed back, {held:.2} s a plain low-pass");
    assert!(held > 0.1, "{held}");
    assert_eq!(released, 0.0);
}

#[test]
fn lost_input_takes_the_platform_home() {
    let mut stage = mpc(&MpcConfig::default(), &envelope());
    let _ = run(&mut stage, 1000, aggressive);
    let outputs = run(&mut stage, 6000, |_| AircraftInput::Lost);
    let [dp, dv, da] = largest_changes(&outputs);
    let last = outputs.last().unwrap().reference;
    eprintln!(
        "after 60 s lost: |pose| {:.2e}, largest change per step {dp:.5} {dv:.5} {da:.5}",
        last.pose.norm()
    );
    assert!(last.pose.norm() < 1e-3 && last.twist.norm() < 1e-3);
    assert!(da < 0.5);
    let mut steps = 0;
    while !stage.settled_at_neutral(1e-12) && steps < 200_000 {
        stage.step_input(&AircraftInput::Lost);
        steps += 1;
    }
    assert!(
        stage.settled_at_neutral(1e-12),
        "not settled after {steps} more steps"
    );
}

/// 60 s of aggressive input with a one-change budget, so that nearly every
/// step falls back; also whether each step fell back.
fn all_fallback(limits: &MotionLimits) -> (MpcCueing, Vec<CueOutput>, Vec<bool>) {
    let config = MpcConfig {
        max_iterations: 1,
        ..MpcConfig::default()
    };
    let mut stage = mpc(&config, limits);
    let mut fell_back = Vec::with_capacity(6000);
    let outputs = (0..6000)
        .map(|k| {
            let before = stage.fallback_steps();
            let output = stage.step_input(&aggressive(k));
            fell_back.push(stage.fallback_steps() > before);
            output
        })
        .collect();
    (stage, outputs, fell_back)
}

#[test]
fn a_tiny_iteration_budget_falls_back_to_the_classical_washout_without_a_jump() {
    let limits = envelope();
    let (stage, outputs, fell_back) = all_fallback(&limits);
    let [dp, dv, da] = largest_changes_over(&outputs, |k| fell_back[k]);
    let [_, _, da_solved] = largest_changes_over(&outputs, |k| !fell_back[k]);
    eprintln!(
        "fallbacks {} of 6000; largest change per fallback step {dp:.5} {dv:.5} {da:.5}; largest acceleration change per solved step {da_solved:.5}",
        stage.fallback_steps()
    );
    assert!(stage.fallback_steps() > 5000);
    let dt = stage.dt_s();
    // The classical washout moves the pose at up to 1.26 m/s on this input (its
    // legs, steep on this rig, at under their 0.8 m/s limit): no faster than that.
    assert!(dp <= 1.05 * 1.3 * dt, "{dp}");
    assert!(da < 0.5, "{da}");
    // A step solved between fallbacks (one whose kept constraints leave a
    // single change to make) turns no faster than the MPC does on this input.
    assert!(da_solved < 2.0, "{da_solved}");
    // The follower brakes each axis inside its pose limits, and the leg guard
    // keeps every leg inside the stroke less the margin.
    for output in &outputs {
        for (value, limit) in output.reference.pose.iter().zip(limits.pose) {
            assert!(value.abs() <= limit * (1.0 + 1e-9), "{output:?}");
        }
    }
    let margin = WashoutConfig::default().workspace.stroke_margin_m;
    let spare = least_spare_stroke(&reference(), &outputs);
    eprintln!(
        "least spare stroke {spare:.5} m; legs braked on {} steps",
        stage.leg_limited_steps()
    );
    assert!(spare >= margin, "a leg came {spare} m from its stroke end");
}

/// Nearly every step falling back, with an envelope wider than the legs
/// allow: the leg guard, not the box, keeps the follower's legs inside the
/// stroke.
#[test]
fn a_fallback_follower_keeps_the_legs_inside_the_stroke_when_the_box_does_not() {
    let (stage, outputs, fell_back) = all_fallback(&wide_envelope());
    let margin = WashoutConfig::default().workspace.stroke_margin_m;
    let spare = least_spare_stroke(&reference(), &outputs);
    let [dp, dv, da] = largest_changes_over(&outputs, |k| fell_back[k]);
    eprintln!(
        "wide envelope, all but {} steps fall back: least spare stroke {spare:.5} m; legs braked on {} steps; largest change per fallback step {dp:.5} {dv:.5} {da:.5}",
        6000 - stage.fallback_steps(),
        stage.leg_limited_steps()
    );
    assert!(stage.fallback_steps() > 5900);
    assert!(spare >= margin, "a leg came {spare} m from its stroke end");
    assert!(da < 1.0, "{da}");
}

/// The dual active-set solver against clarabel, a maintained interior-point
/// solver written independently, on the QPs of real steps with the legs
/// binding: both feasible, the same optimum.
#[test]
fn the_qp_solver_agrees_with_clarabel_on_real_steps() {
    let mut stage = mpc(&MpcConfig::default(), &wide_envelope());
    stage.record_qps();
    let (mut compared, mut with_active) = (0, 0);
    let (mut worst_objective, mut worst_move, mut worst_violation) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..3000 {
        stage.step_input(&aggressive(k));
        if k % 30 != 29 {
            continue;
        }
        let qp = stage.last_qp().expect("recorded");
        let ours = qp
            .solution
            .as_ref()
            .expect("this input solves within the budget");
        let (theirs, _) = clarabel_qp::solve_with_clarabel(qp)
            .unwrap_or_else(|status| panic!("step {k}: clarabel: {status:?}"));
        let (objective, reference) = (qp.objective(ours), qp.objective(&theirs));
        worst_objective =
            worst_objective.max((objective - reference).abs() / reference.abs().max(1e-12));
        let scale = theirs.iter().fold(0.0f64, |m, u| m.max(u.abs())).max(1e-9);
        let moved = ours
            .iter()
            .zip(&theirs)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        worst_move = worst_move.max(moved / scale);
        worst_violation = worst_violation.max(qp.largest_violation(ours));
        compared += 1;
        if qp.largest_violation(&theirs) > -1e-6 {
            with_active += 1;
        }
    }
    eprintln!(
        "{compared} QPs, {with_active} with constraints active: objective off by at most {worst_objective:.2e} (relative), moves by {worst_move:.2e} of the largest, constraints violated by at most {worst_violation:.2e}"
    );
    assert!(with_active > compared / 4, "the constraints bind");
    assert!(worst_objective < 1e-6, "{worst_objective}");
    assert!(worst_move < 5e-3, "{worst_move}");
    assert!(worst_violation < 1e-8, "{worst_violation}");
}

/// The hobby crank-arm rig on the aggressive input: by the rig's own inverse
/// kinematics, every reference's arms inside their limits less the margin and
/// every rod within the leg limiter's share of its reach, which binds first, so
/// that the limiter has nothing to brake.
#[test]
fn arms_and_rods_stay_inside_their_limits_on_a_crank_arm_rig() {
    let text = include_str!("../../configs/crank-arm-hobby.toml");
    let model = model_of(text);
    let washout = WashoutConfig::from_toml(text).expect("washout");
    let limits = MotionLimits {
        pose: washout.workspace.axis_limits(),
        velocity: [0.2, 0.2, 0.2, 0.5, 0.5, 0.5],
        acceleration: [3.0, 3.0, 3.0, 5.0, 5.0, 5.0],
    };
    let mut stage = MpcCueing::new(&washout, &MpcConfig::default(), &model, &limits).expect("mpc");
    let outputs = run(&mut stage, 6000, aggressive);
    let margin = washout.workspace.arm_angle_margin_rad;
    let arms = model.crank_arms().expect("crank arms");
    let mut least_spare = f64::INFINITY;
    let mut most_reach = 0.0f64;
    let mut fastest = 0.0f64;
    let mut previous: Option<platform::LegVector> = None;
    for output in &outputs {
        let kinematics = model
            .arm_angles(&output.reference.pose)
            .expect("every pose reachable");
        for (arm, angle) in arms.arms().iter().zip(kinematics.angles_rad.iter()) {
            let [low, high] = arm.limits_rad();
            least_spare = least_spare.min((angle - low).min(high - angle));
        }
        most_reach = most_reach.max(kinematics.reach_used.amax());
        if let Some(previous) = previous {
            fastest = fastest.max((kinematics.angles_rad - previous).amax() / stage.dt_s());
        }
        previous = Some(kinematics.angles_rad);
    }
    let [dp, dv, da] = largest_changes(&outputs);
    eprintln!(
        "crank arms: least spare angle {least_spare:.4} rad (margin {margin}), rods at most {most_reach:.4} of their reach, fastest arm {fastest:.3} rad/s; fallbacks {}, arms braked on {} steps; largest change per step {dp:.5} {dv:.5} {da:.5}",
        stage.fallback_steps(),
        stage.leg_limited_steps()
    );
    assert!(least_spare >= margin, "{least_spare}");
    assert!(most_reach > 0.6, "the rods' reach binds: {most_reach}");
    assert!(
        most_reach <= cueing::leg_limits::ROD_REACH_LIMIT,
        "{most_reach}"
    );
    assert!(
        fastest <= washout.workspace.arm_speed_limit_rad_s * 1.001,
        "{fastest}"
    );
    assert!(stage.fallback_steps() < 60, "{}", stage.fallback_steps());
    assert!(
        stage.leg_limited_steps() < 60,
        "{}",
        stage.leg_limited_steps()
    );
}

#[test]
fn two_runs_are_identical_to_the_bit() {
    let input = |k: usize| match k {
        2000..2300 => AircraftInput::Paused,
        3000..3100 => AircraftInput::Lost,
        3100..3110 => AircraftInput::Running(CueInput {
            specific_force_mps2: [f64::NAN, 0.0, -G],
            angular_velocity_rad_s: [0.0; 3],
        }),
        _ => aggressive(k),
    };
    let mut first = mpc(&MpcConfig::default(), &envelope());
    let mut second = mpc(&MpcConfig::default(), &envelope());
    let a = run(&mut first, 5000, input);
    let b = run(&mut second, 5000, input);
    let bits = |outputs: &[CueOutput]| -> Vec<u64> {
        outputs
            .iter()
            .flat_map(|o| {
                o.reference
                    .pose
                    .iter()
                    .chain(o.reference.twist.iter())
                    .chain(o.reference.twist_rate.iter())
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(first.rejected_inputs(), 10);
    assert_eq!(first.fallback_steps(), second.fallback_steps());
}

#[test]
fn config_errors_name_the_key() {
    let expect_key = |text: &str, key: &str| {
        let error = CueingConfig::from_toml(text)
            .and_then(|config| config.validate().map(|()| config))
            .expect_err(text);
        assert!(error.to_string().contains(key), "{error} should name {key}");
    };
    expect_key("[cueing]\nalgorithm = \"fancy\"", "fancy");
    expect_key("[cueing]\nalgorithm = \"fancy\"", "algorithm");
    expect_key("[cueing.mpc]\nblocks = 0", "cueing.mpc.blocks");
    expect_key("[cueing.mpc]\nhorizon_s = -1.0", "cueing.mpc.horizon_s");
    expect_key(
        "[cueing.mpc]\njerk_weight = [1.0, 1.0, 0.0, 1.0, 1.0, 1.0]",
        "cueing.mpc.jerk_weight[2]",
    );
    expect_key(
        "[cueing.mpc]\nfirst_block_s = 0.5\nblocks = 10",
        "cueing.mpc.first_block_s",
    );
    expect_key("[cueing.mpc]\nhorizon = 3.0", "horizon");
    expect_key(
        "[cueing.mpc]\nangular_velocity_dead_zone_rad_s = [0.05, 0.0, 0.04]",
        "cueing.mpc.angular_velocity_dead_zone_rad_s[1]",
    );
    expect_key(
        "[cueing.mpc]\nangular_velocity_excess_weight = [1e5, 1e5, -1.0]",
        "cueing.mpc.angular_velocity_excess_weight[2]",
    );
    expect_key(
        "[cueing.mpc]\nspecific_force_forecast_decay_per_s = [1.0, -2.0, 0.0]",
        "cueing.mpc.specific_force_forecast_decay_per_s[1]",
    );
    expect_key(
        "[cueing.mpc]\nspecific_force_sustained_time_constant_s = [0.0, 1.0, 1.0]",
        "cueing.mpc.specific_force_sustained_time_constant_s[0]",
    );
    expect_key(
        "[cueing.mpc]\nspecific_force_sustained_release_s = [0.1, 0.1, 0.0]",
        "cueing.mpc.specific_force_sustained_release_s[2]",
    );
    let parsed = CueingConfig::from_toml("[cueing]\nalgorithm = \"mpc\"\n[cueing.mpc]\nblocks = 8")
        .expect("valid");
    assert_eq!(parsed.algorithm, cueing::Algorithm::Mpc);
    assert_eq!(parsed.mpc.blocks, 8);
    let bad = MpcConfig {
        max_iterations: 0,
        ..MpcConfig::default()
    };
    match MpcCueing::new(&WashoutConfig::default(), &bad, &reference(), &envelope()) {
        Err(ConfigError::OutOfRange { key, .. }) => assert_eq!(key, "cueing.mpc.max_iterations"),
        other => panic!("expected an out-of-range max_iterations, got {other:?}"),
    }
}

#[test]
fn blocks_fill_the_horizon_growing_from_the_first() {
    let config = MpcConfig::default();
    let lengths = config.block_lengths_s();
    assert_eq!(lengths.len(), config.blocks);
    assert!((lengths.iter().sum::<f64>() - config.horizon_s).abs() < 1e-9);
    assert!((lengths[0] - config.first_block_s).abs() < 1e-9);
    assert!(lengths.windows(2).all(|pair| pair[1] > pair[0]));
}

/// Bolder gains than the shipped ones, every kind moved: scales, weights, the
/// forecast and the washout terms.
fn bolder_gains() -> MpcGains {
    let mut gains = MpcGains::of(&MpcConfig::default());
    gains.specific_force_scale = [1.5, 1.2, 0.3];
    gains.specific_force_weight = [135.0, 90.0, 5.0];
    gains.specific_force_forecast_decay_per_s = [1.0, 1.5, 2.0];
    gains.specific_force_sustained_time_constant_s = [2.0, 3.4, 1.0];
    gains.specific_force_sustained_release_s = [0.05, 0.3, 0.1];
    gains.angular_velocity_scale = [0.3, 1.0, 0.2];
    gains.angular_velocity_weight = [300.0, 50.0, 40.0];
    gains.position_weight = [0.06, 0.06, 4.0, 0.3, 0.3, 5.0];
    gains.velocity_weight = [0.1, 0.1, 2.0, 0.5, 0.5, 0.5];
    gains
}

#[test]
fn a_gain_change_keeps_the_motion_continuous_and_the_legs_inside_the_stroke() {
    // Aggressive input with the legs binding; bolder gains at 15 s, the
    // shipped ones back at 35 s. Against runs on either set of gains alone:
    // the same output up to the change; in the second after each change no
    // larger step of position, velocity or acceleration than the larger of
    // theirs over the whole run; the legs inside the stroke less the margin.
    let margin = WashoutConfig::default().workspace.stroke_margin_m;
    let limits = wide_envelope();
    let shipped = MpcConfig::default();
    let bolder = bolder_gains();
    let mut alone = mpc(&shipped, &limits);
    let shipped_run = run(&mut alone, 6000, aggressive);
    let mut bold = mpc(&bolder.applied_to(&shipped), &limits);
    let bold_run = run(&mut bold, 6000, aggressive);
    let mut stage = mpc(&shipped, &limits);
    let mut to_bolder =
        Retune::mpc(stage.washout_config(), stage.config(), &bolder).expect("valid");
    let mut back = Retune::mpc(
        stage.washout_config(),
        stage.config(),
        &MpcGains::of(&shipped),
    )
    .expect("valid");
    let changed: Vec<CueOutput> = (0..6000)
        .map(|k| {
            if k == 1500 {
                assert!(stage.retune(&mut to_bolder));
                assert_eq!(stage.gains(), bolder);
            }
            if k == 3500 {
                assert!(stage.retune(&mut back));
                assert_eq!(stage.gains(), MpcGains::of(&shipped));
            }
            stage.step_input(&aggressive(k))
        })
        .collect();
    assert_eq!(
        changed[..=1500],
        shipped_run[..=1500],
        "nothing moves before"
    );
    let shipped_largest = largest_changes(&shipped_run);
    let bold_largest = largest_changes(&bold_run);
    let largest = largest_changes(&changed);
    let around_changes = largest_changes_over(&changed, |k| {
        (1500..1600).contains(&k) || (3500..3600).contains(&k)
    });
    let spare = least_spare_stroke(&reference(), &changed);
    eprintln!(
        "largest steps (pose, velocity, acceleration) {largest:?}, in the second after each change {around_changes:?}; \
         alone: shipped {shipped_largest:?}, bolder {bold_largest:?}; least spare stroke {spare:.5} m; \
         fallbacks {} (alone {}, {})",
        stage.fallback_steps(),
        alone.fallback_steps(),
        bold.fallback_steps()
    );
    for kind in 0..3 {
        let bound = shipped_largest[kind].max(bold_largest[kind]);
        assert!(
            around_changes[kind] <= bound,
            "{kind}: {around_changes:?} against {bound}"
        );
    }
    assert!(spare >= margin, "a leg came {spare} m from its stroke end");
    assert!(stage.fallback_steps() <= 2 + alone.fallback_steps().max(bold.fallback_steps()));
    // The change is in force: after the first, the run follows the bolder
    // gains' plan, whose pose differs from the shipped one's.
    let moved = (1600..3500)
        .map(|k| (changed[k].reference.pose - shipped_run[k].reference.pose).amax())
        .fold(0.0, f64::max);
    assert!(moved > 0.01, "the bolder gains changed nothing: {moved}");
}

#[test]
fn a_gain_change_for_another_config_or_algorithm_is_ignored_and_bad_gains_name_the_key() {
    let limits = shipped_limits();
    let mut stage = mpc(&MpcConfig::default(), &limits);
    let washout = *stage.washout_config();
    let mut classical = Retune::new(&washout, &WashoutGains::of(&washout)).expect("valid");
    assert!(!stage.retune(&mut classical), "a washout change");
    let longer = MpcConfig {
        horizon_s: 4.0,
        ..MpcConfig::default()
    };
    let mut other = Retune::mpc(&washout, &longer, &bolder_gains()).expect("valid");
    assert!(!stage.retune(&mut other), "made for another horizon");
    assert_eq!(stage.gains(), MpcGains::of(&MpcConfig::default()));

    let mut gains = bolder_gains();
    gains.specific_force_weight[1] = -3.0;
    let error = Retune::mpc(&washout, stage.config(), &gains)
        .expect_err("a negative weight")
        .to_string();
    assert!(
        error.contains("cueing.mpc.specific_force_weight[1]") && error.contains("-3"),
        "{error}"
    );
    gains.specific_force_weight[1] = f64::NAN;
    let error = Retune::mpc(&washout, stage.config(), &gains)
        .expect_err("NaN")
        .to_string();
    assert!(
        error.contains("cueing.mpc.specific_force_weight[1]"),
        "{error}"
    );
}

/// Any gains a tuner may set, from a tenth to ten times the shipped weights,
/// scales up to twice, and forecasts from held to fast.
fn any_mpc_gains() -> impl Strategy<Value = MpcGains> {
    let factor = || prop::array::uniform3(-1.0f64..1.0).prop_map(|e| e.map(|e| 10f64.powf(e)));
    let factor6 = || prop::array::uniform6(-1.0f64..1.0).prop_map(|e| e.map(|e| 10f64.powf(e)));
    (
        prop::array::uniform3(0.0f64..2.0),
        factor(),
        prop::array::uniform3(0.0f64..10.0),
        prop::array::uniform3(0.1f64..10.0),
        prop::array::uniform3(0.01f64..10.0),
        prop::array::uniform3(0.0f64..2.0),
        factor(),
        factor6(),
        factor6(),
    )
        .prop_map(
            |(
                scale,
                force_weight,
                decay,
                sustained,
                release,
                rate_scale,
                rate_weight,
                position,
                velocity,
            )| {
                let shipped = MpcGains::of(&MpcConfig::default());
                let times = |a: &[f64], b: &[f64]| -> Vec<f64> {
                    a.iter().zip(b).map(|(a, b)| a * b).collect()
                };
                let three = |v: Vec<f64>| [v[0], v[1], v[2]];
                let six = |v: Vec<f64>| std::array::from_fn(|i| v[i]);
                MpcGains {
                    specific_force_scale: scale,
                    specific_force_weight: three(times(
                        &shipped.specific_force_weight,
                        &force_weight,
                    )),
                    specific_force_forecast_decay_per_s: decay,
                    specific_force_sustained_time_constant_s: sustained,
                    specific_force_sustained_release_s: release,
                    angular_velocity_scale: rate_scale,
                    angular_velocity_weight: three(times(
                        &shipped.angular_velocity_weight,
                        &rate_weight,
                    )),
                    position_weight: six(times(&shipped.position_weight, &position)),
                    velocity_weight: six(times(&shipped.velocity_weight, &velocity)),
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Whatever valid gains a tuner picks, and whenever, on aggressive input
    /// with the legs binding: every reference stays inside the stroke less
    /// its margin and under the leg speed limit.
    #[test]
    fn any_valid_gain_change_keeps_the_legs_inside_the_stroke_and_speed_limit(
        gains in any_mpc_gains(),
        at in 100usize..1500,
        start in 0usize..3000,
    ) {
        let model = reference();
        let workspace = WashoutConfig::default().workspace;
        let mut stage = mpc(&MpcConfig::default(), &wide_envelope());
        let mut retune = Retune::mpc(stage.washout_config(), stage.config(), &gains).expect("valid gains");
        let [min_m, max_m] = model.stroke_m();
        let margin = workspace.stroke_margin_m;
        for k in 0..at + 600 {
            if k == at {
                prop_assert!(stage.retune(&mut retune));
            }
            let output = stage.step_input(&aggressive(start + k));
            let kinematics = model.legs(&output.reference.pose);
            let legs = kinematics.lengths_m;
            prop_assert!(
                legs.iter().all(|l| *l >= min_m + margin - 1e-9 && *l <= max_m - margin + 1e-9),
                "step {k}: legs {legs:?}"
            );
            let leg_speed = kinematics.leg_velocities(&output.reference.twist).amax();
            prop_assert!(leg_speed <= workspace.leg_speed_limit_mps + 1e-9, "step {k}: leg speed {leg_speed}");
        }
        prop_assert_eq!(stage.gains(), gains);
    }
}
