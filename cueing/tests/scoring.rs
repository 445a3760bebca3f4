//! Perception-based scores: unit-gain models with the 1 g removed, threshold
//! counts by hand on synthetic signals, pooling, and the `[perception]` table.
//! Expected values are derived here from the transfer functions and the
//! literature, not taken from the crate.

use cueing::PerceptionConfig;
use cueing::perception::{
    CanalParams, FidelityStream, MotionSample, Otolith, OtolithParams, PerceptionError,
    SemicircularCanal, VestibularParams,
};
use cueing::scoring::{Cue, Scores, classify};

const G: f64 = 9.80665;
const DT: f64 = 0.01;

// Reid and Nahon (1985) thresholds, written out here.
const F_TH: [f64; 3] = [0.17, 0.17, 0.28];
const W_TH_DEG: [f64; 3] = [3.0, 3.6, 2.6];

fn sample(force: [f64; 3], rate: [f64; 3]) -> MotionSample {
    MotionSample {
        specific_force_mps2: force,
        angular_velocity_rad_s: rate,
    }
}

fn rest() -> MotionSample {
    sample([0.0, 0.0, -G], [0.0; 3])
}

/// A stream fed `n` copies of one pair.
fn constant_stream(n: usize, aircraft: MotionSample, platform: MotionSample) -> FidelityStream {
    let mut stream = FidelityStream::new(DT).unwrap();
    for _ in 0..n {
        stream.push(&aircraft, &platform).unwrap();
    }
    stream
}

fn close(actual: f64, expected: f64, tolerance: f64, what: &str) {
    assert!(
        (actual - expected).abs() <= tolerance,
        "{what}: {actual} against {expected} (tolerance {tolerance})"
    );
}

#[test]
fn the_defaults_are_reid_and_nahon() {
    let config = PerceptionConfig::default();
    assert_eq!(config.specific_force_threshold_mps2, F_TH);
    for (axis, deg) in W_TH_DEG.iter().enumerate() {
        close(
            config.angular_velocity_threshold_rad_s[axis],
            deg.to_radians(),
            1e-15,
            "rotation threshold",
        );
    }
    assert_eq!(config.weights(), [1.0; 6]);
}

#[test]
fn a_force_step_through_the_normalised_otolith_settles_at_the_step() {
    let params = OtolithParams {
        gain: 1.0,
        ..OtolithParams::YOUNG_MEIRY
    };
    let mut otolith = Otolith::new(DT, &params, 0.0).unwrap();
    let step = 0.8;
    let mut last = 0.0;
    let mut peak: f64 = 0.0;
    for _ in 0..(120.0 / DT) as usize {
        last = otolith.step(step);
        peak = peak.max(last);
    }
    // Unit static gain: the step itself after 120 s (22 tau_L).
    close(last, step, 1e-6, "settled");
    // Young and Meiry's lead: the early peak is above the step (at most
    // tau_a / tau_L = 2.48 times it).
    assert!(
        peak > 1.5 * step && peak < 13.2 / 5.33 * step,
        "peak {peak}"
    );
}

#[test]
fn a_constant_rotation_through_the_canal_decays_with_tau_l() {
    // Adaptation pushed out of the way, the canal is tau_L s / (tau_L s + 1)
    // between 1/tau_L and 1/tau_S: unit mid-band gain, decay with tau_L = 5.73 s.
    let params = CanalParams {
        tau_a_s: 1e7,
        ..CanalParams::TELBAN_CARDULLO
    };
    let mut canal = SemicircularCanal::new(DT, &params, 0.0).unwrap();
    let rate = 0.1;
    let outputs: Vec<f64> = (0..=2_000).map(|_| canal.step(rate)).collect();
    // Unit mid-band gain: just after the onset (5 tau_S in) it reads the rate.
    close(outputs[3], rate, 0.01 * rate, "onset");
    for k in [200usize, 573, 1_146, 2_000] {
        let t = k as f64 * DT;
        let expected = rate * (-t / 5.73).exp();
        close(outputs[k], expected, 0.01 * expected, &format!("t = {t}"));
    }
}

#[test]
fn an_aircraft_at_rest_and_a_platform_at_neutral_both_read_zero() {
    let stream = constant_stream(500, rest(), rest());
    let scores = stream.finish().unwrap().scores;
    for (name, axis) in Scores::NAMES.iter().zip(scores.axes()) {
        assert!(axis.rms_aircraft.abs() < 1e-12, "{name}: {axis:?}");
        assert!(axis.rms_platform.abs() < 1e-12, "{name}: {axis:?}");
        assert!(axis.rms_error.abs() < 1e-12, "{name}");
        assert_eq!(axis.correlation, 1.0, "{name}");
        assert_eq!(
            [axis.wrong_sign_s, axis.missing_s, axis.false_s],
            [0.0; 3],
            "{name}"
        );
    }
    assert!(scores.overall < 1e-10, "{}", scores.overall);
    // The old report keeps the 1 g, at the otolith's DC gain of 0.4.
    let report = stream.finish().unwrap();
    close(
        report.specific_force.z.rms_aircraft,
        0.4 * G,
        1e-9,
        "old fz",
    );
}

#[test]
fn classify_by_hand() {
    let th = 0.17;
    assert_eq!(classify(0.5, -0.5, th), Cue::WrongSign);
    assert_eq!(classify(-0.2, 0.18, th), Cue::WrongSign);
    assert_eq!(classify(0.5, 0.3, th), Cue::Agrees);
    assert_eq!(classify(-0.5, -0.3, th), Cue::Agrees);
    assert_eq!(classify(0.5, 0.1, th), Cue::Missing);
    assert_eq!(
        classify(0.5, -0.17, th),
        Cue::Missing,
        "at the threshold is not above"
    );
    assert_eq!(classify(0.1, 0.3, th), Cue::False);
    assert_eq!(classify(0.0, -0.3, th), Cue::False);
    assert_eq!(
        classify(0.1, -0.1, th),
        Cue::Agrees,
        "both below: nothing felt"
    );
}

#[test]
fn wrong_sign_missing_and_false_seconds_by_hand() {
    // Constant inputs from the first sample: each model starts at steady state,
    // so the unit-gain perceived signal is the input less 1 g at every sample.
    let up = |fx: f64, fz: f64| sample([fx, 0.0, -G + fz], [0.0; 3]);
    // 1.00 s of surge cued backwards, 0.50 s of surge not cued, 0.30 s of a
    // surge cue the aircraft does not have, 0.20 s cued right. Heave: 0.3 m/s^2
    // (above 0.28) on the aircraft in the first part only, platform at 0.
    let parts = [
        (100, up(0.5, 0.3), up(-0.5, 0.0)),
        (50, up(0.5, 0.0), up(0.1, 0.0)),
        (30, up(0.1, 0.0), up(0.3, 0.0)),
        (20, up(0.5, 0.0), up(0.4, 0.0)),
    ];
    let mut pooled: Option<FidelityStream> = None;
    for (n, a, p) in parts {
        let stream = constant_stream(n, a, p);
        match &mut pooled {
            Some(pooled) => pooled.merge(&stream).unwrap(),
            None => pooled = Some(stream),
        }
    }
    let report = pooled.unwrap().finish().unwrap();
    assert_eq!(report.samples, 200);
    let s = report.scores;
    close(s.fx.wrong_sign_s, 1.0, 1e-12, "fx wrong sign");
    close(s.fx.missing_s, 0.5, 1e-12, "fx missing");
    close(s.fx.false_s, 0.3, 1e-12, "fx false");
    close(s.fz.missing_s, 1.0, 1e-12, "fz missing");
    assert_eq!([s.fz.wrong_sign_s, s.fz.false_s], [0.0, 0.0]);
    for axis in [&s.fy, &s.p, &s.q, &s.r] {
        assert_eq!([axis.wrong_sign_s, axis.missing_s, axis.false_s], [0.0; 3]);
    }
    close(s.wrong_sign_s, 1.0, 1e-12, "total wrong sign");
    close(s.missing_s, 1.5, 1e-12, "total missing");
    close(s.false_s, 0.3, 1e-12, "total false");
    // RMS error by hand: errors 1.0, 0.4, 0.2, 0.1 m/s^2 over 100, 50, 30, 20.
    let fx_error = ((100.0 * 1.0 + 50.0 * 0.16 + 30.0 * 0.04 + 20.0 * 0.01) / 200.0f64).sqrt();
    close(s.fx.rms_error, fx_error, 1e-9, "fx rms error");
    close(
        s.fx.normalised_error,
        fx_error / 0.17,
        1e-9,
        "fx / threshold",
    );
    let fz_error = (100.0 * 0.09 / 200.0f64).sqrt();
    close(s.fz.rms_error, fz_error, 1e-9, "fz rms error");
    // Overall: sqrt(mean over six equal weights of (error / threshold)^2).
    let overall = (((fx_error / 0.17).powi(2) + (fz_error / 0.28).powi(2)) / 6.0).sqrt();
    close(s.overall, overall, 1e-9, "overall");
}

#[test]
fn pooled_streams_give_the_pooled_correlation() {
    // Two clusters of constant pairs, (0.5, 0.4) and (-0.5, -0.3): pooled, the
    // perceived surge of the platform is an increasing function of the
    // aircraft's, so Pearson's r is 1, and the means and errors pool.
    let mut a = constant_stream(
        70,
        sample([0.5, 0.0, -G], [0.0; 3]),
        sample([0.4, 0.0, -G], [0.0; 3]),
    );
    let b = constant_stream(
        30,
        sample([-0.5, 0.0, -G], [0.0; 3]),
        sample([-0.3, 0.0, -G], [0.0; 3]),
    );
    a.merge(&b).unwrap();
    let s = a.finish().unwrap().scores;
    close(s.fx.correlation, 1.0, 1e-9, "pooled correlation");
    close(
        s.fx.rms_error,
        ((70.0 * 0.01 + 30.0 * 0.04) / 100.0f64).sqrt(),
        1e-9,
        "pooled error",
    );
    close(s.fx.rms_aircraft, 0.5, 1e-9, "pooled rms aircraft");
    // Streams that do not match are refused.
    let other = FidelityStream::with_config(
        DT,
        &VestibularParams::default(),
        &PerceptionConfig {
            specific_force_threshold_mps2: [0.1; 3],
            ..PerceptionConfig::default()
        },
    )
    .unwrap();
    assert!(matches!(
        a.merge(&other),
        Err(PerceptionError::Incompatible { .. })
    ));
    assert!(matches!(
        a.merge(&FidelityStream::new(0.02).unwrap()),
        Err(PerceptionError::Incompatible { .. })
    ));
}

#[test]
fn a_yaw_step_is_a_missing_cue_until_the_canal_has_washed_it_out() {
    // At rest 1 s, then 0.2 rad/s of yaw; the platform stays at neutral. The
    // perceived yaw is 0.2 times the canal's step response, which is above the
    // 2.6 deg/s threshold until it decays through it.
    let rate = 0.2;
    let threshold = 2.6f64.to_radians();
    let seconds = 40.0;
    let mut stream = FidelityStream::new(DT).unwrap();
    for k in 0..(seconds / DT) as usize {
        let r = if k >= 100 { rate } else { 0.0 };
        stream
            .push(&sample([0.0, 0.0, -G], [0.0, 0.0, r]), &rest())
            .unwrap();
    }
    let s = stream.finish().unwrap().scores;
    // The step response of tau_L tau_a s^2 / ((tau_L s + 1)(tau_S s + 1)(tau_a s + 1)),
    // by partial fractions; count the samples above threshold.
    let poles = [-1.0 / 5.73, -1.0 / 0.005, -1.0 / 80.0];
    let response = |t: f64| -> f64 {
        (0..3)
            .map(|i| {
                let others: f64 = (0..3)
                    .filter(|&j| j != i)
                    .map(|j| poles[i] - poles[j])
                    .product();
                (1.0 / 0.005) * poles[i] / others * (poles[i] * t).exp()
            })
            .sum()
    };
    let above = (0..((seconds - 1.0) / DT) as usize)
        .filter(|&k| (rate * response(k as f64 * DT)).abs() > threshold)
        .count();
    let expected_s = above as f64 * DT;
    assert!(expected_s > 7.0 && expected_s < 7.6, "{expected_s}");
    close(s.r.missing_s, expected_s, 0.02, "yaw missing");
    assert_eq!([s.r.wrong_sign_s, s.r.false_s], [0.0, 0.0]);
    close(s.r.rms_platform, 0.0, 1e-12, "platform yaw");
}

#[test]
fn thresholds_are_read_from_the_perception_table() {
    let text = "[perception]\n\
                specific_force_threshold_mps2 = [0.1, 0.2, 0.3]\n\
                angular_velocity_threshold_rad_s = [0.01, 0.02, 0.03]\n\
                specific_force_weight = [1.0, 0.0, 2.0]\n";
    let config = PerceptionConfig::from_toml(text).unwrap();
    config.validate().unwrap();
    assert_eq!(config.specific_force_threshold_mps2, [0.1, 0.2, 0.3]);
    assert_eq!(config.angular_velocity_threshold_rad_s, [0.01, 0.02, 0.03]);
    assert_eq!(config.weights(), [1.0, 0.0, 2.0, 1.0, 1.0, 1.0]);
    // Absent, the defaults.
    assert_eq!(
        PerceptionConfig::from_toml("[washout]\n").unwrap(),
        PerceptionConfig::default()
    );
    // The thresholds change the counts: 0.15 m/s^2 of surge is below Reid and
    // Nahon's 0.17 but above 0.1.
    let surge = sample([0.15, 0.0, -G], [0.0; 3]);
    let mut stream =
        FidelityStream::with_config(DT, &VestibularParams::default(), &config).unwrap();
    for _ in 0..100 {
        stream.push(&surge, &rest()).unwrap();
    }
    let s = stream.finish().unwrap().scores;
    close(s.fx.missing_s, 1.0, 1e-12, "custom threshold");
    assert_eq!(s.fx.threshold, 0.1);
    assert_eq!(s.fy.weight, 0.0);
    // Weighted: fx error 0.15 / 0.1 with weight 1 over a total weight of 6.
    close(
        s.overall,
        (1.5f64.powi(2) / 6.0).sqrt(),
        1e-9,
        "weighted overall",
    );
    let s = constant_stream(100, surge, rest()).finish().unwrap().scores;
    assert_eq!(s.fx.missing_s, 0.0);
}

#[test]
fn bad_thresholds_are_errors_naming_the_key() {
    let cases = [
        (
            "specific_force_threshold_mps2 = [0.17, 0.0, 0.28]",
            "perception.specific_force_threshold_mps2[1]",
        ),
        (
            "specific_force_threshold_mps2 = [0.17, 0.17, -1.0]",
            "perception.specific_force_threshold_mps2[2]",
        ),
        (
            "angular_velocity_threshold_rad_s = [nan, 0.06, 0.05]",
            "perception.angular_velocity_threshold_rad_s[0]",
        ),
        (
            "angular_velocity_threshold_rad_s = [0.05, 0.06, 3.0]",
            "perception.angular_velocity_threshold_rad_s[2]",
        ),
        (
            "angular_velocity_weight = [1.0, -1.0, 1.0]",
            "perception.angular_velocity_weight[1]",
        ),
        (
            "specific_force_weight = [0.0, 0.0, 0.0]\nangular_velocity_weight = [0.0, 0.0, 0.0]",
            "perception.specific_force_weight",
        ),
    ];
    for (line, key) in cases {
        let text = format!("[perception]\n{line}\n");
        let config = PerceptionConfig::from_toml(&text).unwrap();
        let error = config.validate().unwrap_err().to_string();
        assert!(error.contains(key), "{line}: {error}");
        // The stream refuses it too.
        let error = FidelityStream::with_config(DT, &VestibularParams::default(), &config)
            .unwrap_err()
            .to_string();
        assert!(error.contains(key), "{line}: {error}");
    }
    let error = PerceptionConfig::from_toml("[perception]\nthreshold = 1.0\n")
        .unwrap_err()
        .to_string();
    assert!(error.contains("threshold"), "{error}");
    let error =
        PerceptionConfig::from_toml("[perception]\nspecific_force_threshold_mps2 = [0.1]\n")
            .unwrap_err()
            .to_string();
    assert!(error.contains("specific_force_threshold_mps2"), "{error}");
}

#[test]
fn the_reference_config_writes_out_the_defaults() {
    let config = PerceptionConfig::from_toml(platform::REFERENCE_HEXAPOD_TOML).unwrap();
    config.validate().unwrap();
    assert_eq!(config, PerceptionConfig::default());
}

/// What `push` returns is the pair as scored: a constant pair, on which both
/// models start at steady state, comes back at unit gain with the 1 g removed.
#[test]
fn push_returns_the_pair_at_unit_gain_without_the_1_g() {
    let mut stream = FidelityStream::new(DT).unwrap();
    let aircraft = sample([1.5, -0.5, -G - 2.0], [0.1, -0.2, 0.3]);
    let platform = sample([0.25, 0.0, -G], [0.0, 0.05, 0.0]);
    for _ in 0..3 {
        let scored = stream.push(&aircraft, &platform).unwrap();
        // The canals perceive no constant rotation (no static gain).
        let expected_aircraft = [1.5, -0.5, -2.0, 0.0, 0.0, 0.0];
        let expected_platform = [0.25, 0.0, 0.0, 0.0, 0.0, 0.0];
        for channel in 0..6 {
            close(
                scored.aircraft[channel],
                expected_aircraft[channel],
                1e-9,
                "aircraft",
            );
            close(
                scored.platform[channel],
                expected_platform[channel],
                1e-9,
                "platform",
            );
        }
    }
}
