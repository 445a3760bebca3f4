//! The washout stage: washout to neutral, tilt coordination, filter responses,
//! workspace safety and continuity under any input.

use std::f64::consts::PI;

use controller::ConfigError;
use controller::{PlatformConfig, PlatformModel};
use cueing::filters::{rotational_washout, second_order_low_pass, translational_washout};
use cueing::{CueInput, CueOutput, Washout, WashoutConfig};
use proptest::prelude::*;

fn reference() -> PlatformModel {
    static MODEL: std::sync::OnceLock<PlatformModel> = std::sync::OnceLock::new();
    MODEL
        .get_or_init(|| {
            PlatformConfig::reference_hexapod()
                .validate()
                .expect("valid")
        })
        .clone()
}

fn surge(force_mps2: f64) -> CueInput {
    CueInput {
        specific_force_mps2: [force_mps2, 0.0, -controller::GRAVITY_MPS2],
        angular_velocity_rad_s: [0.0; 3],
    }
}

#[test]
fn a_sustained_surge_moves_the_platform_then_washes_out_to_a_tilt() {
    let config = WashoutConfig::default();
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let force = 0.5;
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
    let expected = (force / controller::GRAVITY_MPS2).asin();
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

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever comes in, every reference is inside the box and the stroke, finite,
    /// and continuous; non-finite inputs are counted.
    #[test]
    fn references_stay_inside_the_workspace_and_continuous(
        inputs in prop::collection::vec((any_input(), 1usize..60), 1..20),
    ) {
        let model = reference();
        let config = WashoutConfig::default();
        let mut washout = Washout::new(&config, &model).expect("washout");
        let [min_m, max_m] = model.stroke_m();
        let box_limits = [
            config.workspace.translation_limit_m[0], config.workspace.translation_limit_m[1],
            config.workspace.translation_limit_m[2], config.workspace.rotation_limit_rad[0],
            config.workspace.rotation_limit_rad[1], config.workspace.rotation_limit_rad[2],
        ];
        let mut expected_rejections = 0;
        let mut previous: Option<CueOutput> = None;
        let dt = washout.dt_s();
        for (input, hold) in inputs {
            let finite = input.specific_force_mps2.iter().chain(&input.angular_velocity_rad_s).all(|v| v.is_finite());
            for _ in 0..hold {
                if !finite { expected_rejections += 1; }
                let output = washout.step(&input);
                let reference = &output.reference;
                prop_assert!(reference.pose.iter().chain(reference.twist.iter()).chain(reference.twist_rate.iter()).all(|v| v.is_finite()));
                for (value, limit) in reference.pose.iter().zip(box_limits) {
                    prop_assert!(value.abs() < limit);
                }
                let legs = model.legs(&reference.pose).lengths_m;
                prop_assert!(legs.iter().all(|l| *l > min_m && *l < max_m), "legs {legs:?}");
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
fn a_box_that_does_not_fit_the_stroke_is_an_error() {
    let mut config = WashoutConfig::default();
    config.workspace.translation_limit_m = [0.5, 0.5, 0.3];
    match Washout::new(&config, &reference()) {
        Err(ConfigError::Inconsistent { reason, .. }) => {
            assert!(
                reason.contains("leg") && reason.contains("shrink washout.workspace"),
                "{reason}"
            );
        }
        other => panic!("expected a workspace error, got {other:?}"),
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
    let error = WashoutConfig::from_toml("rate_hz = 100.0\nrat_hz = 3").unwrap_err();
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
    let table = PlatformConfig::reference_hexapod()
        .washout
        .expect("the reference config has a [washout] table");
    let config: WashoutConfig = table.try_into().expect("parses");
    assert_eq!(config, WashoutConfig::default());
}
