//! The washout stage: washout to neutral, tilt coordination, filter responses,
//! workspace safety and continuity under any input.

use std::f64::consts::PI;

use cueing::filters::{rotational_washout, second_order_low_pass, translational_washout};
use cueing::{AircraftInput, CueInput, CueOutput, Washout, WashoutConfig};
use platform::ConfigError;
use proptest::prelude::*;

#[path = "support/reference.rs"]
mod reference_model;
use reference_model::reference;

fn surge(force_mps2: f64) -> CueInput {
    CueInput {
        specific_force_mps2: [force_mps2, 0.0, -platform::GRAVITY_MPS2],
        angular_velocity_rad_s: [0.0; 3],
    }
}

#[test]
fn a_sustained_surge_moves_the_platform_then_washes_out_to_a_tilt() {
    let config = WashoutConfig::default();
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let force = 1.0;
    let outputs: Vec<CueOutput> = (0..4000)
        .map(|step| {
            let input = if step >= 100 {
                surge(force)
            } else {
                CueInput::AT_REST
            };
            washout.step(&input)
        })
        .collect();
    let furthest = outputs
        .iter()
        .map(|o| o.reference.pose[0])
        .fold(0.0, f64::max);
    assert!(
        furthest > 0.005,
        "the platform should surge forward, reached {furthest} m"
    );
    let last = outputs.last().expect("outputs");
    // Washed out: back at neutral in translation, still.
    assert!(
        last.reference.pose.fixed_rows::<3>(0).amax() < 1e-3,
        "{:?}",
        last.reference.pose
    );
    assert!(last.reference.twist.amax() < 1e-4);
    // Tilted to reproduce the sustained force: pitch = asin(f / g).
    let expected = (force / platform::GRAVITY_MPS2).asin();
    assert!(
        (last.tilt_rad[1] - expected).abs() < 1e-3 * expected + 1e-6,
        "tilt {}",
        last.tilt_rad[1]
    );
    assert!((last.reference.pose[4] - expected).abs() < 1e-3 * expected + 1e-6);
    assert!(last.tilt_rad[0].abs() < 1e-9 && last.reference.pose[3].abs() < 1e-9);
    // The tilt never turns faster than its limit.
    let limit = config.tilt.rate_limit_rad_s;
    let fastest = outputs
        .iter()
        .map(|o| o.tilt_rate_rad_s[1].abs())
        .fold(0.0, f64::max);
    assert!(
        fastest <= limit * (1.0 + 1e-12),
        "tilt rate {fastest} over {limit}"
    );
    assert!(
        fastest > 0.9 * limit,
        "the tilt should use its rate limit, reached {fastest}"
    );
}

#[test]
fn a_large_sustained_force_tilts_only_to_the_angle_limit() {
    let config = WashoutConfig::default();
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let mut last = washout.step(&surge(5.0));
    for _ in 0..6000 {
        last = washout.step(&surge(5.0));
    }
    assert!((last.tilt_rad[1] - config.tilt.angle_limit_rad).abs() < 1e-3);
    assert!(last.reference.pose[4] <= config.workspace.rotation_limit_rad[1]);
}

/// Steady-state amplitude and phase of `filter`'s output `pick` for a unit sine at `w`.
fn measured_response(mut step: impl FnMut(f64) -> f64, w: f64, dt: f64) -> (f64, f64) {
    let period = 2.0 * PI / w;
    let settle = (40.0 * period).max(60.0);
    let steps = ((settle + 4.0 * period) / dt) as usize;
    let (mut sin_sum, mut cos_sum, mut count) = (0.0, 0.0, 0.0);
    for k in 0..steps {
        let t = k as f64 * dt;
        // Input held over [t, t + dt): sample at the middle for a fair comparison.
        let output = step((w * (t + dt / 2.0)).sin());
        if t >= settle {
            let t_out = t + dt;
            sin_sum += output * (w * t_out).sin();
            cos_sum += output * (w * t_out).cos();
            count += 1.0;
        }
    }
    let (a, b) = (2.0 * sin_sum / count, 2.0 * cos_sum / count);
    (a.hypot(b), b.atan2(a))
}

fn complex_gain(numerator: &[f64], denominator: &[f64], w: f64) -> (f64, f64) {
    // Polynomials in s, highest power first, at s = j w.
    let evaluate = |coefficients: &[f64]| {
        let (mut re, mut im) = (0.0, 0.0);
        for c in coefficients {
            let (r, i) = (re * 0.0 - im * w, re * w + im * 0.0);
            re = r + c;
            im = i;
        }
        (re, im)
    };
    let (nr, ni) = evaluate(numerator);
    let (dr, di) = evaluate(denominator);
    let magnitude = nr.hypot(ni) / dr.hypot(di);
    (magnitude, ni.atan2(nr) - di.atan2(dr))
}

fn assert_matches(name: &str, measured: (f64, f64), expected: (f64, f64)) {
    let phase_error = (measured.1 - expected.1 + PI).rem_euclid(2.0 * PI) - PI;
    assert!(
        (measured.0 / expected.0 - 1.0).abs() < 0.01,
        "{name}: gain {} vs {}",
        measured.0,
        expected.0
    );
    assert!(
        phase_error.abs() < 0.01,
        "{name}: phase {} vs {}",
        measured.1,
        expected.1
    );
}

#[test]
fn filters_match_their_transfer_functions() {
    let dt = 0.001;
    for w in [0.3, 1.0, 3.0, 10.0] {
        let (wn, zeta, wb) = (2.5, 0.8, 0.5);
        let mut filter = translational_washout(wn, zeta, wb, dt);
        let measured = measured_response(
            |u| {
                filter.step(u);
                filter.state()[1]
            },
            w,
            dt,
        );
        // s / ((s^2 + 2 zeta wn s + wn^2)(s + wb))
        let denominator = [
            1.0,
            2.0 * zeta * wn + wb,
            wn * wn + 2.0 * zeta * wn * wb,
            wn * wn * wb,
        ];
        assert_matches(
            &format!("translational at {w} rad/s"),
            measured,
            complex_gain(&[1.0, 0.0], &denominator, w),
        );

        let mut filter = rotational_washout(1.0, 1.0, dt);
        let measured = measured_response(
            |u| {
                filter.step(u);
                filter.state()[1]
            },
            w,
            dt,
        );
        assert_matches(
            &format!("rotational at {w} rad/s"),
            measured,
            complex_gain(&[1.0, 0.0], &[1.0, 2.0, 1.0], w),
        );

        let mut filter = second_order_low_pass(5.0, 1.0, dt);
        let measured = measured_response(
            |u| {
                filter.step(u);
                filter.state()[0]
            },
            w,
            dt,
        );
        assert_matches(
            &format!("tilt low-pass at {w} rad/s"),
            measured,
            complex_gain(&[25.0], &[1.0, 10.0, 25.0], w),
        );
    }
}

fn any_input() -> impl Strategy<Value = CueInput> {
    let value = prop_oneof![
        8 => -30.0..30.0f64,
        1 => Just(f64::NAN),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ];
    (
        prop::array::uniform3(value.clone()),
        prop::array::uniform3(value),
    )
        .prop_map(|(f, w)| CueInput {
            specific_force_mps2: f,
            angular_velocity_rad_s: w,
        })
}

/// Running motion mostly, with pauses and gaps in the input.
fn any_aircraft_input() -> impl Strategy<Value = AircraftInput> {
    prop_oneof![
        6 => any_input().prop_map(AircraftInput::Running),
        1 => Just(AircraftInput::Paused),
        1 => Just(AircraftInput::Lost),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever comes in, running, paused or lost, every reference is inside the
    /// stroke less its margin and under the leg speed limit, inside the axis
    /// limits while no leg brakes, finite, and continuous; non-finite inputs are
    /// counted.
    #[test]
    fn references_stay_inside_the_workspace_and_continuous(
        inputs in prop::collection::vec((any_aircraft_input(), 1usize..250), 1..20),
    ) {
        let model = reference();
        let config = WashoutConfig::default();
        let mut washout = Washout::new(&config, &model).expect("washout");
        let [min_m, max_m] = model.stroke_m();
        let margin = config.workspace.stroke_margin_m;
        let (shortest, longest) = (min_m + margin, max_m - margin);
        let box_limits = config.workspace.axis_limits();
        let mut expected_rejections = 0;
        let mut previous: Option<CueOutput> = None;
        let dt = washout.dt_s();
        for (input, hold) in inputs {
            let finite = match &input {
                AircraftInput::Running(motion) => motion.specific_force_mps2.iter().chain(&motion.angular_velocity_rad_s).all(|v| v.is_finite()),
                AircraftInput::Paused | AircraftInput::Lost => true,
            };
            for _ in 0..hold {
                if !finite { expected_rejections += 1; }
                let braked_before = washout.leg_limited_steps();
                let output = washout.step_input(&input);
                let reference = &output.reference;
                let legs_braking = washout.leg_limited_steps() > braked_before;
                prop_assert!(reference.pose.iter().chain(reference.twist.iter()).chain(reference.twist_rate.iter()).all(|v| v.is_finite()));
                // Each axis inside its soft limit while the legs follow; while a
                // leg brakes the pose bends, and only the legs' limits hold.
                if !legs_braking {
                    for (axis, (value, limit)) in reference.pose.iter().zip(box_limits).enumerate() {
                        prop_assert!(value.abs() < limit, "axis {axis} at {value}, limit {limit}");
                    }
                }
                // Inside the stroke less the margin, and under the leg speed limit,
                // by the model's own inverse kinematics.
                let kinematics = model.legs(&reference.pose);
                let legs = kinematics.lengths_m;
                prop_assert!(legs.iter().all(|l| *l >= shortest - 1e-9 && *l <= longest + 1e-9), "legs {legs:?}");
                let leg_speed = kinematics.leg_velocities(&reference.twist).amax();
                prop_assert!(leg_speed <= config.workspace.leg_speed_limit_mps + 1e-9, "leg speed {leg_speed}");
                if let Some(before) = previous {
                    // Position and velocity move by at most what their rates allow.
                    let moved = (reference.pose - before.reference.pose).amax();
                    let speed = before.reference.twist.amax().max(reference.twist.amax()) + 1.0;
                    prop_assert!(moved <= speed * dt * 1.5, "jumped {moved} in one step");
                    let accelerated = (reference.twist - before.reference.twist).amax();
                    let bound = (before.reference.twist_rate.amax().max(reference.twist_rate.amax()) + 1.0) * dt * 1.5;
                    prop_assert!(accelerated <= bound, "velocity jumped {accelerated}");
                    // Acceleration changes by a bounded amount per step, however the
                    // input jumps. The worst reversal of the limited inputs through the
                    // 50 ms smoothing moves it by 0.4 (1 - e^-0.2) / 0.05 = 1.45 rad/s^2
                    // (rotation) or 4 (1 - e^-0.2) = 0.73 m/s^2 (translation) in one
                    // 10 ms step; braking in the soft limiter's band adds to that. The
                    // worst seen over 1500 random runs was 3.2 per step. Unsmoothed, a
                    // 1e300 spike would pass straight through.
                    let jerked = (reference.twist_rate - before.reference.twist_rate).amax();
                    prop_assert!(jerked < 4.0, "acceleration jumped {jerked} in one step");
                }
                previous = Some(output);
            }
        }
        prop_assert_eq!(washout.rejected_inputs(), expected_rejections);
    }
}

#[test]
fn a_workspace_the_legs_cannot_have_is_an_error() {
    // Neutral legs are 1.876 m on a [1.6, 2.4] m stroke: 0.276 m from the short end.
    let mut config = WashoutConfig::default();
    config.workspace.stroke_margin_m = 0.3;
    match Washout::new(&config, &reference()) {
        Err(ConfigError::Inconsistent { key, reason }) => {
            assert_eq!(key, "washout.workspace.stroke_margin_m");
            assert!(reason.contains("leg 1 is 1.8763 m at neutral"), "{reason}");
        }
        other => panic!("expected a workspace error, got {other:?}"),
    }
    let mut config = WashoutConfig::default();
    config.workspace.leg_speed_limit_mps = 2.5;
    match Washout::new(&config, &reference()) {
        Err(ConfigError::OutOfRange { key, value, .. }) => {
            assert_eq!(
                (key.as_str(), value.as_str()),
                ("washout.workspace.leg_speed_limit_mps", "2.5")
            );
        }
        other => panic!("expected a leg speed error, got {other:?}"),
    }
}

#[test]
fn bad_values_name_their_key() {
    let mut config = WashoutConfig::default();
    config.translational.damping[1] = f64::NAN;
    let error = config.validate().unwrap_err();
    assert!(
        error
            .to_string()
            .contains("washout.translational.damping[1]"),
        "{error}"
    );
    let mut config = WashoutConfig::default();
    config.tilt.angle_limit_rad = 0.5;
    let error = config.validate().unwrap_err();
    assert!(
        error.to_string().contains("washout.tilt.angle_limit_rad"),
        "{error}"
    );
    let error = WashoutConfig::from_toml("[washout]\nrate_hz = 100.0\nrat_hz = 3").unwrap_err();
    assert!(error.to_string().contains("rat_hz"), "{error}");
}

#[test]
fn two_runs_are_identical() {
    let run = || {
        let mut washout = Washout::new(&WashoutConfig::default(), &reference()).expect("washout");
        (0..500)
            .map(|k| {
                let t = f64::from(k) * 0.01;
                washout.step(&CueInput {
                    specific_force_mps2: [
                        2.0 * (t * 1.3).sin(),
                        (t * 0.7).cos(),
                        -9.8 + (t * 2.1).sin(),
                    ],
                    angular_velocity_rad_s: [0.1 * (t * 0.9).sin(), 0.05, -0.02 * t.cos()],
                })
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn the_reference_config_documents_the_defaults() {
    let file = platform::parse_file(platform::REFERENCE_HEXAPOD_TOML).expect("parses");
    assert!(
        file.contains_key("washout"),
        "the reference config has a [washout] table"
    );
    let config = WashoutConfig::from_toml(platform::REFERENCE_HEXAPOD_TOML).expect("parses");
    assert_eq!(config, WashoutConfig::default());
}

/// A take-off's sustained surge in a climbing right turn.
fn climbing_turn(t: f64) -> CueInput {
    CueInput {
        specific_force_mps2: [3.0, 0.4 * (0.7 * t).sin(), -platform::GRAVITY_MPS2 * 1.1],
        angular_velocity_rad_s: [0.15 * (0.9 * t).sin(), 0.05, 0.08],
    }
}

/// The largest `|twist_rate|` per axis over `outputs`, and the largest change of
/// it from one step to the next.
fn acceleration_figures(outputs: &[CueOutput]) -> ([f64; 6], f64) {
    let mut largest = [0.0f64; 6];
    let mut largest_step = 0.0f64;
    for pair in outputs.windows(2) {
        for (axis, value) in pair[1].reference.twist_rate.iter().enumerate() {
            largest[axis] = largest[axis].max(value.abs());
        }
        largest_step =
            largest_step.max((pair[1].reference.twist_rate - pair[0].reference.twist_rate).amax());
    }
    (largest, largest_step)
}

/// A pause: the platform holds where it is, goes gently to neutral, and blends
/// back on resume, with no acceleration beyond the command envelope's (5 m/s^2
/// translation, 6 rad/s^2 rotation, the `[envelope]` defaults) and no step in
/// acceleration: from one 10 ms step to the next it changes by less than 1% of
/// the envelope's limit at the pause, and by less than 4% on the resume, whose
/// blend into a surge 0.3 m out ramps the acceleration at up to 15.5 m/s^3.
#[test]
fn a_pause_holds_then_goes_to_neutral_and_a_resume_blends_back_smoothly() {
    let config = WashoutConfig::default();
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let dt = washout.dt_s();
    let steps = |seconds: f64| (seconds / dt).round() as usize;
    let (run_s, pause_s, resume_run_s) = (3.0, 6.0, 5.0);
    let mut outputs = Vec::new();
    let mut aircraft_t = 0.0;
    for k in 0..steps(run_s + pause_s + resume_run_s) {
        let t = k as f64 * dt;
        let input = if (run_s..run_s + pause_s).contains(&t) {
            AircraftInput::Paused
        } else {
            aircraft_t += dt;
            AircraftInput::Running(climbing_turn(aircraft_t))
        };
        outputs.push(washout.step_input(&input));
    }
    let (pause, resume) = (steps(run_s), steps(run_s + pause_s));
    let at_pause = outputs[pause].reference.pose;
    // Held: within a few centimetres and milliradians of where the pause found it,
    // and still, half a second in.
    let held = &outputs[pause + steps(0.8)].reference;
    let drift = (held.pose - at_pause).amax();
    assert!(drift < 0.03, "drifted {drift} while holding");
    assert!(
        held.twist.amax() < 0.02,
        "still moving {}",
        held.twist.amax()
    );
    // Then at neutral well before the resume.
    let before_resume = &outputs[resume - 1].reference;
    assert!(before_resume.pose.amax() < 1e-3, "{:?}", before_resume.pose);
    // No acceleration step at either end, and nothing beyond the envelope.
    let (running, running_step) = acceleration_figures(&outputs[steps(0.5)..pause]);
    let (around_pause, pause_step) = acceleration_figures(&outputs[pause - 10..pause + steps(2.0)]);
    let (around_resume, resume_step) =
        acceleration_figures(&outputs[resume - 10..resume + steps(3.0)]);
    let envelope = [5.0, 5.0, 5.0, 6.0, 6.0, 6.0];
    eprintln!(
        "running: largest acceleration {running:.3?}, largest step {running_step:.4}; \
         pause: {around_pause:.3?}, step {pause_step:.4}; resume: {around_resume:.3?}, step {resume_step:.4}"
    );
    for axis in 0..6 {
        assert!(around_pause[axis] < envelope[axis], "pause axis {axis}");
        assert!(around_resume[axis] < envelope[axis], "resume axis {axis}");
    }
    assert!(pause_step < 0.05, "pause step {pause_step}");
    assert!(resume_step < 0.2, "resume step {resume_step}");
}

/// A paused washout's filters stand still: once the resume blend is over, its
/// references are those of a washout that never paused, bit for bit.
#[test]
fn after_a_resume_the_cue_goes_on_where_it_stopped() {
    let config = WashoutConfig::default();
    let model = reference();
    let mut paused = Washout::new(&config, &model).expect("washout");
    let mut unpaused = Washout::new(&config, &model).expect("washout");
    let dt = paused.dt_s();
    let (run, pause, after) = (300, 450, 500);
    let resume_steps = (config.hold.resume_s / dt).round() as usize;
    for k in 0..run + after {
        let input = climbing_turn(k as f64 * dt);
        if k == run {
            for _ in 0..pause {
                paused.step_input(&AircraftInput::Paused);
            }
        }
        let a = paused.step(&input);
        let b = unpaused.step(&input);
        if k >= run + resume_steps {
            assert_eq!(a.reference, b.reference, "step {k}");
        }
    }
}

/// Input lost: the same hold, while the filters settle on an aircraft at rest,
/// so a returning stream starts from rest rather than from the old motion.
#[test]
fn lost_input_holds_then_goes_to_neutral_and_starts_again_from_rest() {
    let config = WashoutConfig::default();
    let model = reference();
    let mut washout = Washout::new(&config, &model).expect("washout");
    let mut fresh = Washout::new(&config, &model).expect("washout");
    let dt = washout.dt_s();
    for k in 0..300 {
        washout.step(&climbing_turn(k as f64 * dt));
    }
    // Two minutes: the slowest filter (0.2 rad/s) settles to 1e-9 in about that.
    let mut last = None;
    for _ in 0..12_000 {
        last = Some(washout.step_input(&AircraftInput::Lost));
    }
    let last = last.expect("steps");
    assert!(
        last.reference.pose.amax() < 1e-6,
        "{:?}",
        last.reference.pose
    );
    for _ in 0..12_000 {
        fresh.step(&CueInput::AT_REST);
    }
    // Once blended back, it cues like a washout that only ever saw rest.
    let resume_steps = (config.hold.resume_s / dt).round() as usize;
    for k in 0..resume_steps + 200 {
        let input = climbing_turn(k as f64 * dt);
        let (a, b) = (washout.step(&input), fresh.step(&input));
        if k >= resume_steps {
            let difference = (a.reference.pose - b.reference.pose).amax();
            assert!(difference < 1e-9, "step {k}: {difference}");
        }
    }
}

#[test]
fn a_lost_input_settles_at_neutral_and_then_stays_there() {
    let config = WashoutConfig::default();
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let manoeuvre = CueInput {
        specific_force_mps2: [1.5, -0.8, -platform::GRAVITY_MPS2 - 1.0],
        angular_velocity_rad_s: [0.1, -0.05, 0.2],
    };
    for _ in 0..500 {
        washout.step(&manoeuvre);
    }
    assert!(!washout.settled_at_neutral(1e-12));
    let tolerance = 1e-12;
    let mut lost_steps = 0;
    while !washout.settled_at_neutral(tolerance) {
        washout.step_input(&AircraftInput::Lost);
        lost_steps += 1;
        assert!(lost_steps < 20_000, "not settled after 200 s");
    }
    // The hold's second, the move to neutral and the slowest filter (0.5 rad/s).
    eprintln!("settled after {} s", lost_steps as f64 * washout.dt_s());
    assert!(lost_steps > 300, "settled after only {lost_steps} steps");
    let before = washout.clone();
    for _ in 0..1000 {
        let output = washout.step_input(&AircraftInput::Lost);
        let reference = output.reference;
        assert!(reference.pose.amax() <= tolerance, "{:?}", reference.pose);
        assert!(reference.twist.amax() <= tolerance);
        assert!(reference.twist_rate.amax() <= tolerance);
        assert!(washout.settled_at_neutral(tolerance));
    }
    // Resuming after the extra steps is resuming without them, to the tolerance.
    let mut skipped = before;
    for _ in 0..400 {
        let stepped = washout.step(&manoeuvre).reference;
        let jumped = skipped.step(&manoeuvre).reference;
        assert!((stepped.pose - jumped.pose).amax() < 1e-9);
        assert!((stepped.twist_rate - jumped.twist_rate).amax() < 1e-9);
    }
    // Paused input holds the filters: a pause is not a settled loss.
    let mut paused = Washout::new(&config, &reference()).expect("washout");
    for _ in 0..300 {
        paused.step(&manoeuvre);
    }
    for _ in 0..10_000 {
        paused.step_input(&AircraftInput::Paused);
    }
    assert!(!paused.settled_at_neutral(tolerance));
}

/// A case the property test above found (2000 cases): wild input, pauses and
/// rejected values, then a leg braking at its stroke limit when the hold
/// finished fading back to the washout. The washout took its attitude from the
/// braked pose once the hold followed, and from its own output before, so
/// its rotational rates jumped (the twist changed by 0.019 in a step whose
/// accelerations allowed 0.0187).
#[test]
fn the_attitude_stays_continuous_when_the_hold_rejoins_with_a_leg_braking() {
    let running = |f: [f64; 3], w: [f64; 3]| {
        AircraftInput::Running(CueInput {
            specific_force_mps2: f,
            angular_velocity_rad_s: w,
        })
    };
    let nan = f64::NAN;
    let inputs = [
        (
            running(
                [22.433910289039463, 0.0, 0.0],
                [0.0, 17.811641057259706, 19.22343803575603],
            ),
            38,
        ),
        (
            running(
                [8.979013729985244, 5.256300826370192, -17.995050970288037],
                [-23.61761699067912, -12.476135877428549, 6.55902101251906],
            ),
            96,
        ),
        (running([0.0, 0.0, 0.0], [0.0, 0.0, nan]), 166),
        (running([nan, 0.0, 0.0], [0.0; 3]), 68),
        (AircraftInput::Paused, 141),
        (running([nan, 0.0, 0.0], [0.0; 3]), 15),
        (running([0.0, nan, 0.0], [0.0; 3]), 4),
        (running([0.0, 0.0, nan], [0.0; 3]), 142),
        (AircraftInput::Paused, 89),
        (
            running(
                [-19.07373116400697, 4.438834788125614, 1e300],
                [-18.713124713656153, -13.08489173324814, 1.1436114188131505],
            ),
            202,
        ),
    ];
    let model = reference();
    let mut washout = Washout::new(&WashoutConfig::default(), &model).expect("washout");
    let dt = washout.dt_s();
    let mut previous: Option<CueOutput> = None;
    let mut worst_share = 0.0f64;
    for (input, steps) in inputs {
        for _ in 0..steps {
            let output = washout.step_input(&input);
            if let Some(before) = previous {
                let changed = (output.reference.twist - before.reference.twist).amax();
                let rates = before
                    .reference
                    .twist_rate
                    .amax()
                    .max(output.reference.twist_rate.amax());
                worst_share = worst_share.max(changed / ((rates + 1.0) * dt * 1.5));
            }
            previous = Some(output);
        }
    }
    eprintln!(
        "legs braked on {} steps; largest twist change {worst_share:.3} of the bound",
        washout.leg_limited_steps()
    );
    assert!(washout.leg_limited_steps() > 50, "no leg braked");
    assert!(
        worst_share <= 1.0,
        "the twist changed {worst_share} times the bound"
    );
}
