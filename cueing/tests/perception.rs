//! Vestibular perception model: step and frequency responses against the
//! continuous transfer functions, and the fidelity report.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;

use cueing::perception::{
    CanalParams, FidelityReport, FidelityStream, MotionSample, Otolith, OtolithParams,
    PerceptionError, SemicircularCanal, VestibularModel, VestibularParams, fidelity,
    fidelity_with_params,
};
use nalgebra::Complex;
use proptest::prelude::*;

const G: f64 = 9.80665;

// Literature values, written out here so the tests do not trust the crate's constants.
const OTO_K: f64 = 0.4;
const OTO_TAU_A: f64 = 13.2;
const OTO_TAU_L: f64 = 5.33;
const OTO_TAU_S: f64 = 0.66;
const SCC_TAU_L: f64 = 5.73;
const SCC_TAU_S: f64 = 0.005;
const SCC_TAU_A: f64 = 80.0;

// ---------------------------------------------------------------------------
// Allocation counting, per thread so parallel tests do not interfere.

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|count| count.set(count.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, pointer: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(pointer, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

// ---------------------------------------------------------------------------
// Analytic references, derived independently of the crate (time-constant form).

/// Unit step response of K (ta s + 1) / ((tl s + 1)(ts s + 1)), by partial fractions.
fn otolith_step(t: f64) -> f64 {
    let (k, ta, tl, ts) = (OTO_K, OTO_TAU_A, OTO_TAU_L, OTO_TAU_S);
    k * (1.0 - (tl - ta) / (tl - ts) * (-t / tl).exp() - (ts - ta) / (ts - tl) * (-t / ts).exp())
}

/// Unit step response of tl ta s^2 / ((tl s + 1)(ts s + 1)(ta s + 1)):
/// -tl ta sum_i exp(-t / tau_i) / prod_{j != i} (tau_i - tau_j).
fn canal_step(t: f64) -> f64 {
    let taus = [SCC_TAU_L, SCC_TAU_S, SCC_TAU_A];
    let mut sum = 0.0;
    for (i, &ti) in taus.iter().enumerate() {
        let mut product = 1.0;
        for (j, &tj) in taus.iter().enumerate() {
            if i != j {
                product *= ti - tj;
            }
        }
        sum += (-t / ti).exp() / product;
    }
    -SCC_TAU_L * SCC_TAU_A * sum
}

fn lag(tau: f64, s: Complex<f64>) -> Complex<f64> {
    Complex::new(1.0, 0.0) + s * tau
}

fn otolith_h(omega: f64) -> Complex<f64> {
    let s = Complex::new(0.0, omega);
    lag(OTO_TAU_A, s) * OTO_K / (lag(OTO_TAU_L, s) * lag(OTO_TAU_S, s))
}

fn canal_h(omega: f64) -> Complex<f64> {
    let s = Complex::new(0.0, omega);
    s * s * (SCC_TAU_L * SCC_TAU_A) / (lag(SCC_TAU_L, s) * lag(SCC_TAU_S, s) * lag(SCC_TAU_A, s))
}

fn assert_close(actual: f64, expected: f64, rel: f64, abs: f64, what: &str) {
    let tolerance = abs + rel * expected.abs();
    assert!(
        (actual - expected).abs() <= tolerance,
        "{what}: got {actual}, expected {expected} (tolerance {tolerance})"
    );
}

/// Steps a filter with a unit step from 0 and returns the output of call `n`,
/// which is the response at t = n dt.
fn step_outputs(mut step: impl FnMut(f64) -> f64, samples: usize) -> Vec<f64> {
    (0..=samples).map(|_| step(1.0)).collect()
}

// ---------------------------------------------------------------------------
// Otolith

#[test]
fn default_parameters_are_the_cited_values() {
    let oto = OtolithParams::default();
    assert_eq!(
        (oto.gain, oto.tau_a_s, oto.tau_l_s, oto.tau_s_s),
        (OTO_K, OTO_TAU_A, OTO_TAU_L, OTO_TAU_S)
    );
    let scc = CanalParams::default();
    assert_eq!(
        (scc.tau_l_s, scc.tau_s_s, scc.tau_a_s),
        (SCC_TAU_L, SCC_TAU_S, SCC_TAU_A)
    );
}

#[test]
fn otolith_step_settles_at_dc_gain_times_step() {
    for step_size in [1.0, -3.0, 0.25 * G] {
        let mut oto = Otolith::new(0.01, &OtolithParams::default(), 0.0).unwrap();
        let mut last = 0.0;
        for _ in 0..=20_000 {
            last = oto.step(step_size);
        }
        // 200 s is 37 long time constants.
        assert_close(last, OTO_K * step_size, 0.01, 0.0, "otolith steady state");
        assert_close(
            last,
            OTO_K * step_size,
            1e-9,
            0.0,
            "otolith steady state (tight)",
        );
    }
    // Unit DC gain when asked for.
    let unit = OtolithParams {
        gain: 1.0,
        ..OtolithParams::default()
    };
    let mut oto = Otolith::new(0.01, &unit, 0.0).unwrap();
    let mut last = 0.0;
    for _ in 0..=20_000 {
        last = oto.step(2.0);
    }
    assert_close(last, 2.0, 1e-9, 0.0, "unit-gain otolith steady state");
}

#[test]
fn otolith_step_response_matches_partial_fractions() {
    for dt in [0.01, 1.0 / 60.0, 0.002] {
        let mut oto = Otolith::new(dt, &OtolithParams::default(), 0.0).unwrap();
        let outputs = step_outputs(|u| oto.step(u), (40.0 / dt) as usize);
        for t in [0.0, 0.1, 0.33, 0.66, 1.0, 2.0, 5.33, 10.0, 20.0, 40.0] {
            let n = (t / dt).round() as usize;
            let expected = otolith_step(n as f64 * dt);
            assert_close(
                outputs[n],
                expected,
                1e-6,
                1e-12,
                &format!("otolith step at {t} s (dt {dt})"),
            );
        }
        // No instantaneous jump (relative degree 1): starts at 0 with slope
        // K tau_a / (tau_L tau_S), rises with tau_S to near K tau_a / tau_L, then
        // decays with tau_L to K.
        assert_eq!(outputs[0], 0.0);
        let slope = outputs[1] / dt;
        assert_close(
            slope,
            OTO_K * OTO_TAU_A / (OTO_TAU_L * OTO_TAU_S),
            0.02,
            0.0,
            "otolith initial slope",
        );
        let peak = outputs.iter().copied().fold(f64::MIN, f64::max);
        assert!(
            peak > 0.75 && peak < OTO_K * OTO_TAU_A / OTO_TAU_L,
            "peak {peak}"
        );
        // Long-time decay: (y - K) shrinks by e over tau_L once tau_S has died out.
        let n1 = (15.0 / dt).round() as usize;
        let n2 = ((15.0 + OTO_TAU_L) / dt).round() as usize;
        let ratio = (outputs[n2] - OTO_K) / (outputs[n1] - OTO_K);
        let expected_ratio = (-((n2 - n1) as f64 * dt) / OTO_TAU_L).exp();
        assert_close(ratio, expected_ratio, 1e-6, 0.0, "otolith tau_L decay");
    }
}

#[test]
fn otolith_starts_at_steady_state_without_transient() {
    let mut oto = Otolith::new(0.01, &OtolithParams::default(), -G).unwrap();
    assert_close(oto.output(), -OTO_K * G, 1e-14, 0.0, "initial output");
    for _ in 0..10_000 {
        let y = oto.step(-G);
        assert_close(y, -OTO_K * G, 1e-12, 0.0, "rest output");
    }
    oto.settle(1.5);
    assert_close(oto.output(), OTO_K * 1.5, 1e-14, 0.0, "settled output");
}

// ---------------------------------------------------------------------------
// Semicircular canals

#[test]
fn canal_step_response_matches_partial_fractions() {
    for dt in [0.001, 0.01] {
        let mut scc = SemicircularCanal::new(dt, &CanalParams::default(), 0.0).unwrap();
        let outputs = step_outputs(|u| scc.step(u), (500.0 / dt) as usize);
        for t in [0.01, 0.1, 1.0, SCC_TAU_L, 10.0, 20.0, 50.0, 200.0, 500.0] {
            let n = (t / dt).round() as usize;
            let expected = canal_step(n as f64 * dt);
            assert_close(
                outputs[n],
                expected,
                1e-6,
                1e-9,
                &format!("canal step at {t} s (dt {dt})"),
            );
        }
        assert_eq!(outputs[0], 0.0);
        // Rises to about 1 within a few tau_S ...
        let at = |t: f64| outputs[(t / dt).round() as usize];
        assert!(
            at(0.1) > 0.95 && at(0.1) < 1.0,
            "canal at 0.1 s: {}",
            at(0.1)
        );
        let peak = outputs.iter().copied().fold(f64::MIN, f64::max);
        assert!(peak > 0.97 && peak <= 1.0, "canal peak {peak}");
        // ... decays with tau_L (the adaptation term adds a slow offset, about
        // -0.077 exp(-t / tau_a), which the reference includes) ...
        assert_close(
            at(SCC_TAU_L),
            canal_step(SCC_TAU_L),
            1e-6,
            1e-9,
            "canal at tau_L",
        );
        assert!((at(SCC_TAU_L) - 0.325).abs() < 0.005);
        // ... undershoots (post-rotation aftereffect from adaptation) ...
        assert!(
            at(20.0) < 0.0 && at(20.0) > -0.05,
            "canal at 20 s: {}",
            at(20.0)
        );
        // ... and is about zero after 200 s.
        assert!(at(200.0).abs() < 0.01, "canal at 200 s: {}", at(200.0));
        assert!(at(500.0).abs() < 2e-4, "canal at 500 s: {}", at(500.0));
    }
}

#[test]
fn canal_constant_rotation_is_not_perceived_when_settled() {
    let mut scc = SemicircularCanal::new(0.01, &CanalParams::default(), 0.3).unwrap();
    for _ in 0..10_000 {
        assert!(scc.step(0.3).abs() < 1e-12);
    }
    // Stopping a long steady rotation gives the opposite sensation.
    let mut min = 0.0_f64;
    for _ in 0..100 {
        min = min.min(scc.step(0.0));
    }
    assert!(min < -0.25, "post-rotation sensation {min}");
}

// ---------------------------------------------------------------------------
// Independent check: RK4 on the controllable canonical form, arbitrary input.

fn rk4_response(
    numerator: &[f64],   // b_0 + b_1 s + ..., degree < n
    denominator: &[f64], // a_0 + a_1 s + ... + a_n s^n
    input: &[f64],
    dt: f64,
    substeps: usize,
) -> Vec<f64> {
    let n = denominator.len() - 1;
    let a_n = denominator[n];
    let derivative = |x: &[f64], u: f64| -> Vec<f64> {
        let mut dx = vec![0.0; n];
        dx[..(n - 1)].copy_from_slice(&x[1..n]);
        let top = u - denominator[..n]
            .iter()
            .zip(x)
            .map(|(a, x)| a * x)
            .sum::<f64>();
        dx[n - 1] = top / a_n;
        dx
    };
    let output = |x: &[f64]| -> f64 { numerator.iter().zip(x).map(|(b, x)| b * x).sum() };
    let h = dt / substeps as f64;
    let mut x = vec![0.0; n];
    let mut out = Vec::with_capacity(input.len());
    for &u in input {
        out.push(output(&x));
        for _ in 0..substeps {
            let k1 = derivative(&x, u);
            let x2: Vec<f64> = x.iter().zip(&k1).map(|(x, k)| x + 0.5 * h * k).collect();
            let k2 = derivative(&x2, u);
            let x3: Vec<f64> = x.iter().zip(&k2).map(|(x, k)| x + 0.5 * h * k).collect();
            let k3 = derivative(&x3, u);
            let x4: Vec<f64> = x.iter().zip(&k3).map(|(x, k)| x + h * k).collect();
            let k4 = derivative(&x4, u);
            for i in 0..n {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
    out
}

fn test_input(dt: f64, samples: usize) -> Vec<f64> {
    (0..samples)
        .map(|k| {
            let t = k as f64 * dt;
            let pulse = if (2.0..4.5).contains(&t) { 1.5 } else { 0.0 };
            let offset = if t > 12.0 { -0.4 } else { 0.0 };
            pulse + offset + 0.7 * (1.3 * t).sin() + 0.2 * (7.0 * t).cos()
        })
        .collect()
}

#[test]
fn models_match_rk4_integration_for_arbitrary_input() {
    let dt = 0.01;
    let input = test_input(dt, 3_000);

    let (k, ta, tl, ts) = (OTO_K, OTO_TAU_A, OTO_TAU_L, OTO_TAU_S);
    let reference = rk4_response(&[k, k * ta], &[1.0, tl + ts, tl * ts], &input, dt, 20);
    let mut oto = Otolith::new(dt, &OtolithParams::default(), 0.0).unwrap();
    for (i, (&u, &r)) in input.iter().zip(&reference).enumerate() {
        assert_close(oto.step(u), r, 1e-6, 1e-9, &format!("otolith sample {i}"));
    }

    let (tl, ts, ta) = (SCC_TAU_L, SCC_TAU_S, SCC_TAU_A);
    let denominator = [1.0, tl + ts + ta, tl * ts + tl * ta + ts * ta, tl * ts * ta];
    let reference = rk4_response(&[0.0, 0.0, tl * ta], &denominator, &input, dt, 40);
    let mut scc = SemicircularCanal::new(dt, &CanalParams::default(), 0.0).unwrap();
    for (i, (&u, &r)) in input.iter().zip(&reference).enumerate() {
        assert_close(scc.step(u), r, 1e-6, 1e-8, &format!("canal sample {i}"));
    }
}

// ---------------------------------------------------------------------------
// Frequency response

/// Drives `step` with sin(w t_k), waits `settle_s`, then fits the output over whole
/// periods; returns (amplitude ratio, phase in rad).
fn measure(mut step: impl FnMut(f64) -> f64, dt: f64, hz: f64, settle_s: f64) -> (f64, f64) {
    let omega = 2.0 * PI * hz;
    let settle = (settle_s / dt).round() as usize;
    let per_period = (1.0 / (hz * dt)).round() as usize;
    assert!((per_period as f64 * hz * dt - 1.0).abs() < 1e-9);
    let measured = 4 * per_period;
    let (mut in_phase, mut quadrature) = (0.0, 0.0);
    for k in 0..settle + measured {
        let t = k as f64 * dt;
        let y = step((omega * t).sin());
        if k >= settle {
            in_phase += y * (omega * t).sin();
            quadrature += y * (omega * t).cos();
        }
    }
    let a = 2.0 * in_phase / measured as f64;
    let b = 2.0 * quadrature / measured as f64;
    (a.hypot(b), b.atan2(a))
}

fn wrap(angle: f64) -> f64 {
    (angle + PI).rem_euclid(2.0 * PI) - PI
}

#[test]
fn otolith_frequency_response_matches_transfer_function() {
    let dt = 0.001;
    for hz in [0.05, 0.5, 2.0] {
        let mut oto = Otolith::new(dt, &OtolithParams::default(), 0.0).unwrap();
        let (gain, phase) = measure(|u| oto.step(u), dt, hz, 120.0);
        let h = otolith_h(2.0 * PI * hz);
        assert_close(
            gain,
            h.norm(),
            0.005,
            0.0,
            &format!("otolith |H| at {hz} Hz"),
        );
        // The zero-order hold adds half a sample of delay.
        let expected_phase = h.arg() - PI * hz * dt;
        assert!(
            wrap(phase - expected_phase).abs() < 0.1_f64.to_radians(),
            "otolith phase at {hz} Hz: {} deg, expected {} deg",
            phase.to_degrees(),
            expected_phase.to_degrees()
        );
    }
    // Sanity of the reference: mid-band gain K tau_a / tau_L, DC gain K.
    assert_close(otolith_h(1e-6).norm(), OTO_K, 1e-6, 0.0, "otolith DC");
}

#[test]
fn canal_frequency_response_matches_transfer_function() {
    let dt = 0.001;
    for hz in [0.05, 0.5, 2.0] {
        let mut scc = SemicircularCanal::new(dt, &CanalParams::default(), 0.0).unwrap();
        let (gain, phase) = measure(|u| scc.step(u), dt, hz, 1_000.0);
        let h = canal_h(2.0 * PI * hz);
        assert_close(gain, h.norm(), 0.005, 0.0, &format!("canal |H| at {hz} Hz"));
        let expected_phase = h.arg() - PI * hz * dt;
        assert!(
            wrap(phase - expected_phase).abs() < 0.1_f64.to_radians(),
            "canal phase at {hz} Hz: {} deg, expected {} deg",
            phase.to_degrees(),
            expected_phase.to_degrees()
        );
    }
    // Mid-band gain about 1.
    assert_close(
        canal_h(2.0 * PI * 1.0).norm(),
        1.0,
        0.05,
        0.0,
        "canal mid-band",
    );
}

// ---------------------------------------------------------------------------
// Three-axis model

#[test]
fn vestibular_model_at_rest_has_no_transient_and_axes_are_independent() {
    let dt = 0.01;
    let rest = [0.0, 0.0, -G];
    let mut model = VestibularModel::new(dt, &rest).unwrap();
    assert_eq!(model.dt_s(), dt);
    for _ in 0..5_000 {
        let p = model.step(&rest, &[0.0; 3]);
        assert!(p.specific_force_mps2[0] == 0.0 && p.specific_force_mps2[1] == 0.0);
        assert_close(p.specific_force_mps2[2], -OTO_K * G, 1e-12, 0.0, "rest fz");
        assert_eq!(p.angular_velocity_rad_s, [0.0; 3]);
    }
    // A surge step shows only on x, a pitch-rate step only on q, with the per-axis
    // responses.
    let mut outputs = Vec::new();
    for _ in 0..=300 {
        outputs.push(model.step(&[1.0, 0.0, -G], &[0.0, 0.2, 0.0]));
    }
    for (n, p) in outputs.iter().enumerate() {
        let t = n as f64 * dt;
        assert_close(p.specific_force_mps2[0], otolith_step(t), 1e-6, 1e-12, "fx");
        assert_eq!(p.specific_force_mps2[1], 0.0);
        assert_close(p.specific_force_mps2[2], -OTO_K * G, 1e-12, 0.0, "fz");
        assert_eq!(p.angular_velocity_rad_s[0], 0.0);
        assert_close(
            p.angular_velocity_rad_s[1],
            0.2 * canal_step(t),
            1e-6,
            1e-12,
            "q",
        );
        assert_eq!(p.angular_velocity_rad_s[2], 0.0);
    }
}

#[test]
fn per_axis_parameters_are_used() {
    let mut params = VestibularParams::default();
    params.otolith[1].gain = 1.0;
    let mut model =
        VestibularModel::with_params(0.01, &params, &[1.0, 1.0, 1.0], &[0.0; 3]).unwrap();
    let p = model.step(&[1.0; 3], &[0.0; 3]);
    assert_close(p.specific_force_mps2[0], 0.4, 1e-12, 0.0, "x gain");
    assert_close(p.specific_force_mps2[1], 1.0, 1e-12, 0.0, "y gain");
}

#[test]
fn stepping_does_not_allocate() {
    let mut model = VestibularModel::new(0.005, &[0.0, 0.0, -G]).unwrap();
    let before = allocations();
    let mut sink = 0.0;
    for k in 0..10_000 {
        let t = f64::from(k) * 0.005;
        let p = model.step(&[t.sin(), 0.1, -G], &[0.0, t.cos(), 0.0]);
        sink += p.specific_force_mps2[0] + p.angular_velocity_rad_s[1];
    }
    assert_eq!(allocations(), before, "VestibularModel::step allocated");
    assert!(sink.is_finite());
}

// ---------------------------------------------------------------------------
// Validation

#[test]
fn time_step_is_validated() {
    for dt in [
        0.0,
        -0.01,
        1.0,
        1.5,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ] {
        let error = VestibularModel::new(dt, &[0.0, 0.0, -G]).unwrap_err();
        match &error {
            PerceptionError::InvalidTimeStep { dt_s } => {
                assert!(dt_s.to_bits() == dt.to_bits(), "{dt_s} vs {dt}");
            }
            other => panic!("dt {dt}: unexpected {other:?}"),
        }
        assert!(error.to_string().contains(&dt.to_string()), "{error}");
        assert!(Otolith::new(dt, &OtolithParams::default(), 0.0).is_err());
        assert!(SemicircularCanal::new(dt, &CanalParams::default(), 0.0).is_err());
        assert!(matches!(
            fidelity(dt, &[rest_sample()], &[rest_sample()]),
            Err(PerceptionError::InvalidTimeStep { .. })
        ));
    }
    assert!(VestibularModel::new(0.999, &[0.0, 0.0, -G]).is_ok());
    assert!(VestibularModel::new(1e-5, &[0.0, 0.0, -G]).is_ok());
}

#[test]
fn parameters_and_initial_state_are_validated() {
    let bad_tau = OtolithParams {
        tau_l_s: -1.0,
        ..OtolithParams::default()
    };
    assert!(matches!(
        Otolith::new(0.01, &bad_tau, 0.0),
        Err(PerceptionError::InvalidParameter {
            name: "otolith.tau_l_s",
            ..
        })
    ));
    let equal_poles = CanalParams {
        tau_a_s: SCC_TAU_L,
        ..CanalParams::default()
    };
    assert!(matches!(
        SemicircularCanal::new(0.01, &equal_poles, 0.0),
        Err(PerceptionError::InvalidParameter { .. })
    ));
    let zero_gain = OtolithParams {
        gain: 0.0,
        ..OtolithParams::default()
    };
    assert!(Otolith::new(0.01, &zero_gain, 0.0).is_err());
    match VestibularModel::new(0.01, &[0.0, f64::NAN, -G]) {
        Err(PerceptionError::NonFiniteInitialState { field, .. }) => {
            assert_eq!(field, "specific_force_mps2[1]");
        }
        other => panic!("unexpected {other:?}"),
    }
}

// ---------------------------------------------------------------------------
// Fidelity

fn rest_sample() -> MotionSample {
    MotionSample {
        specific_force_mps2: [0.0, 0.0, -G],
        angular_velocity_rad_s: [0.0; 3],
    }
}

/// Take-off-like run: surge pulse, pitch-up, a wobble in roll and heave; no sway.
fn flight(dt: f64, samples: usize) -> Vec<MotionSample> {
    (0..samples)
        .map(|k| {
            let t = k as f64 * dt;
            let surge = if (1.0..6.0).contains(&t) { 2.5 } else { 0.0 };
            let pitch = if (3.0..5.0).contains(&t) { 0.05 } else { 0.0 };
            MotionSample {
                specific_force_mps2: [surge, 0.0, -G + 0.5 * (0.8 * t).sin()],
                angular_velocity_rad_s: [0.03 * (1.7 * t).sin(), pitch, 0.01 * t.min(2.0)],
            }
        })
        .collect()
}

fn channels(report: &FidelityReport) -> [cueing::perception::ChannelFidelity; 6] {
    [
        report.specific_force.x,
        report.specific_force.y,
        report.specific_force.z,
        report.rotation.x,
        report.rotation.y,
        report.rotation.z,
    ]
}

#[test]
fn identical_motion_has_zero_error_and_unit_correlation() {
    let dt = 0.01;
    let aircraft = flight(dt, 2_000);
    let report = fidelity(dt, &aircraft, &aircraft).unwrap();
    assert_eq!(report.samples, 2_000);
    for (i, c) in channels(&report).iter().enumerate() {
        assert_eq!(c.rms_error, 0.0, "channel {i}");
        assert!((c.correlation - 1.0).abs() < 1e-12, "channel {i}: {c:?}");
        assert_eq!(c.rms_aircraft, c.rms_platform, "channel {i}");
    }
    // The sway channel is constant (zero) on both sides: correlation 1 by definition.
    assert_eq!(report.specific_force.y.rms_aircraft, 0.0);
    assert_eq!(report.specific_force.y.correlation, 1.0);
    // Non-trivial channels really carry signal.
    assert!(report.specific_force.x.rms_aircraft > 0.3);
    assert!(report.rotation.y.rms_aircraft > 0.005);
    // fz at rest is perceived as K times -g.
    assert!((report.specific_force.z.rms_aircraft - OTO_K * G).abs() < 0.05);
}

#[test]
fn the_stream_gives_the_batch_report_bit_for_bit() {
    let dt = 0.01;
    let aircraft = flight(dt, 3_000);
    let platform: Vec<MotionSample> = aircraft
        .iter()
        .map(|s| MotionSample {
            specific_force_mps2: s.specific_force_mps2.map(|v| 0.5 * v),
            angular_velocity_rad_s: s.angular_velocity_rad_s.map(|v| -0.7 * v),
        })
        .collect();
    let mut stream = FidelityStream::new(dt).unwrap();
    assert!(matches!(stream.finish(), Err(PerceptionError::Empty)));
    for (a, p) in aircraft.iter().zip(&platform) {
        stream.push(a, p).unwrap();
    }
    assert_eq!(stream.samples(), 3_000);
    assert_eq!(
        stream.finish().unwrap(),
        fidelity(dt, &aircraft, &platform).unwrap()
    );
    // A non-finite pair is refused with its index, and left out.
    let mut bad = aircraft[0];
    bad.angular_velocity_rad_s[2] = f64::NAN;
    let error = stream.push(&bad, &platform[0]).unwrap_err();
    assert!(
        matches!(
            error,
            PerceptionError::NonFiniteSample {
                sequence: "aircraft",
                index: 3_000,
                ..
            }
        ),
        "{error}"
    );
    assert_eq!(stream.samples(), 3_000);
    assert!(FidelityStream::new(0.0).is_err());
}

#[test]
fn scaled_copy_has_unit_correlation_and_proportional_error() {
    let dt = 0.01;
    let aircraft = flight(dt, 3_000);
    for scale in [0.5, 0.25, 1.5] {
        let platform: Vec<MotionSample> = aircraft
            .iter()
            .map(|s| MotionSample {
                specific_force_mps2: s.specific_force_mps2.map(|v| v * scale),
                angular_velocity_rad_s: s.angular_velocity_rad_s.map(|v| v * scale),
            })
            .collect();
        let report = fidelity(dt, &aircraft, &platform).unwrap();
        for (i, c) in channels(&report).iter().enumerate() {
            if i == 1 {
                continue; // sway is zero on both sides
            }
            assert!((c.correlation - 1.0).abs() < 1e-9, "channel {i}: {c:?}");
            assert_close(
                c.rms_platform,
                scale * c.rms_aircraft,
                1e-9,
                0.0,
                "rms_platform",
            );
            assert_close(
                c.rms_error,
                (1.0 - scale).abs() * c.rms_aircraft,
                1e-9,
                0.0,
                &format!("rms_error channel {i} scale {scale}"),
            );
        }
        assert_eq!(report.specific_force.y.correlation, 1.0);
        assert_eq!(report.specific_force.y.rms_error, 0.0);
    }
}

#[test]
fn correlation_conventions_for_constant_and_inverted_signals() {
    let dt = 0.01;
    let aircraft = flight(dt, 1_500);
    // Platform parked at rest: perceived fx constant (0) while the aircraft's varies.
    let parked = vec![rest_sample(); aircraft.len()];
    let report = fidelity(dt, &aircraft, &parked).unwrap();
    assert_eq!(report.specific_force.x.correlation, 0.0);
    assert_eq!(report.rotation.y.correlation, 0.0);
    assert_close(
        report.specific_force.x.rms_error,
        report.specific_force.x.rms_aircraft,
        1e-12,
        0.0,
        "parked rms error",
    );
    // Both constant but different: 0.
    let tilted = vec![
        MotionSample {
            specific_force_mps2: [1.0, 0.0, -G],
            angular_velocity_rad_s: [0.0; 3],
        };
        aircraft.len()
    ];
    let report = fidelity(dt, &parked, &tilted).unwrap();
    assert_eq!(report.specific_force.x.correlation, 0.0);
    assert_close(
        report.specific_force.x.rms_error,
        OTO_K,
        1e-12,
        0.0,
        "offset",
    );
    assert_eq!(report.specific_force.z.correlation, 1.0);
    // Negated motion: correlation -1.
    let inverted: Vec<MotionSample> = aircraft
        .iter()
        .map(|s| MotionSample {
            specific_force_mps2: s.specific_force_mps2.map(|v| -v),
            angular_velocity_rad_s: s.angular_velocity_rad_s.map(|v| -v),
        })
        .collect();
    let report = fidelity(dt, &aircraft, &inverted).unwrap();
    assert!((report.specific_force.x.correlation + 1.0).abs() < 1e-9);
    assert!((report.rotation.x.correlation + 1.0).abs() < 1e-9);
    // Delay lowers correlation below 1 but keeps it positive.
    let mut delayed = aircraft.clone();
    delayed.rotate_right(20);
    for s in delayed.iter_mut().take(20) {
        *s = aircraft[0];
    }
    let report = fidelity(dt, &aircraft, &delayed).unwrap();
    let r = report.rotation.x.correlation;
    assert!(r > 0.5 && r < 0.999, "delayed roll correlation {r}");
}

#[test]
fn fidelity_starts_each_model_at_its_first_sample() {
    // A platform tilted by a constant offset from the start perceives no transient.
    let dt = 0.01;
    let offset = vec![
        MotionSample {
            specific_force_mps2: [0.0, 2.0, -G],
            angular_velocity_rad_s: [0.0, 0.0, 0.1],
        };
        500
    ];
    let report = fidelity(dt, &offset, &offset).unwrap();
    assert_close(
        report.specific_force.y.rms_aircraft,
        OTO_K * 2.0,
        1e-12,
        0.0,
        "fy",
    );
    assert!(report.rotation.z.rms_aircraft < 1e-12);
    assert_eq!(report.specific_force.y.correlation, 1.0);
}

#[test]
fn fidelity_rejects_bad_input() {
    let dt = 0.01;
    let good = flight(dt, 10);
    assert_eq!(
        fidelity(dt, &good, &good[..9]),
        Err(PerceptionError::LengthMismatch {
            aircraft: 10,
            platform: 9
        })
    );
    assert_eq!(fidelity(dt, &[], &[]), Err(PerceptionError::Empty));

    let mut bad = good.clone();
    bad[3].specific_force_mps2[1] = f64::NAN;
    let error = fidelity(dt, &good, &bad).unwrap_err();
    match &error {
        PerceptionError::NonFiniteSample {
            sequence,
            index,
            field,
            value,
        } => {
            assert_eq!(*sequence, "platform");
            assert_eq!(*index, 3);
            assert_eq!(*field, "specific_force_mps2[1]");
            assert!(value.is_nan());
        }
        other => panic!("unexpected {other:?}"),
    }
    let message = error.to_string();
    assert!(
        message.contains("sample 3") && message.contains("specific_force_mps2[1]"),
        "{message}"
    );

    let mut bad = good.clone();
    bad[7].angular_velocity_rad_s[2] = f64::NEG_INFINITY;
    assert!(matches!(
        fidelity(dt, &bad, &good),
        Err(PerceptionError::NonFiniteSample {
            sequence: "aircraft",
            index: 7,
            field: "angular_velocity_rad_s[2]",
            ..
        })
    ));
    let mut bad = good.clone();
    bad[0].specific_force_mps2[0] = f64::INFINITY;
    assert!(matches!(
        fidelity(dt, &bad, &good),
        Err(PerceptionError::NonFiniteSample { index: 0, .. })
    ));
}

#[test]
fn fidelity_does_not_allocate() {
    let dt = 0.01;
    let aircraft = flight(dt, 1_000);
    let platform: Vec<MotionSample> = aircraft
        .iter()
        .map(|s| MotionSample {
            specific_force_mps2: s.specific_force_mps2.map(|v| 0.7 * v),
            angular_velocity_rad_s: s.angular_velocity_rad_s,
        })
        .collect();
    let before = allocations();
    let report = fidelity(dt, &aircraft, &platform).unwrap();
    assert_eq!(allocations(), before, "fidelity allocated");
    assert_eq!(report.samples, 1_000);
}

#[test]
fn report_serialises_with_the_documented_field_names() {
    let dt = 0.01;
    let aircraft = flight(dt, 300);
    let report = fidelity(dt, &aircraft, &aircraft).unwrap();
    let text = toml::to_string(&report).unwrap();
    let table: toml::Table = text.parse().unwrap();
    let mut top: Vec<&str> = table.keys().map(String::as_str).collect();
    top.sort_unstable();
    assert_eq!(top, ["rotation", "samples", "scores", "specific_force"]);
    let scores = table["scores"].as_table().unwrap();
    let mut names: Vec<&str> = scores.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "false_s",
            "fx",
            "fy",
            "fz",
            "missing_s",
            "overall",
            "p",
            "q",
            "r",
            "wrong_sign_s"
        ]
    );
    let mut fields: Vec<&str> = scores["fx"]
        .as_table()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    fields.sort_unstable();
    assert_eq!(
        fields,
        [
            "correlation",
            "false_s",
            "missing_s",
            "normalised_error",
            "rms_aircraft",
            "rms_error",
            "rms_platform",
            "threshold",
            "weight",
            "wrong_sign_s"
        ]
    );
    assert_eq!(table["samples"].as_integer(), Some(300));
    for group in ["specific_force", "rotation"] {
        let axes = table[group].as_table().unwrap();
        let mut names: Vec<&str> = axes.keys().map(String::as_str).collect();
        names.sort_unstable();
        assert_eq!(names, ["x", "y", "z"]);
        for axis in ["x", "y", "z"] {
            let channel = axes[axis].as_table().unwrap();
            let mut fields: Vec<&str> = channel.keys().map(String::as_str).collect();
            fields.sort_unstable();
            assert_eq!(
                fields,
                ["correlation", "rms_aircraft", "rms_error", "rms_platform"]
            );
        }
    }
    let back: FidelityReport = toml::from_str(&text).unwrap();
    assert_eq!(back, report);
}

#[test]
fn fidelity_with_unit_gain_otoliths_reads_in_mps2() {
    let dt = 0.01;
    let mut params = VestibularParams::default();
    for oto in &mut params.otolith {
        oto.gain = 1.0;
    }
    let aircraft = vec![rest_sample(); 100];
    let report = fidelity_with_params(dt, &params, &aircraft, &aircraft).unwrap();
    assert_close(
        report.specific_force.z.rms_aircraft,
        G,
        1e-12,
        0.0,
        "unit gain fz",
    );
}

fn sample_strategy() -> impl Strategy<Value = MotionSample> {
    (
        prop::array::uniform3(-30.0..30.0_f64),
        prop::array::uniform3(-3.0..3.0_f64),
    )
        .prop_map(|(f, w)| MotionSample {
            specific_force_mps2: f,
            angular_velocity_rad_s: w,
        })
}

proptest! {
    #[test]
    fn fidelity_is_bounded_for_any_finite_motion(
        pairs in prop::collection::vec((sample_strategy(), sample_strategy()), 1..200),
        dt in 0.001..0.1_f64,
    ) {
        let (aircraft, platform): (Vec<_>, Vec<_>) = pairs.into_iter().unzip();
        let report = fidelity(dt, &aircraft, &platform).unwrap();
        prop_assert_eq!(report.samples, aircraft.len() as u64);
        for c in channels(&report) {
            prop_assert!((-1.0..=1.0).contains(&c.correlation), "{:?}", c);
            prop_assert!(c.rms_error >= 0.0 && c.rms_aircraft >= 0.0 && c.rms_platform >= 0.0);
            // Minkowski: rms(p - a) <= rms(p) + rms(a).
            prop_assert!(c.rms_error <= (c.rms_aircraft + c.rms_platform) * (1.0 + 1e-12) + 1e-15);
        }
    }
}

/// The washout stage shares this test binary's counting allocator.
#[test]
fn washout_step_does_not_allocate() {
    let model = platform::PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let mut washout =
        cueing::Washout::new(&cueing::WashoutConfig::default(), &model).expect("washout");
    let before = allocations();
    let mut sink = 0.0;
    for k in 0..10_000 {
        let t = f64::from(k) * 0.01;
        let output = washout.step(&cueing::CueInput {
            specific_force_mps2: [3.0 * t.sin(), f64::NAN.min(t.cos()), -G + t.sin()],
            angular_velocity_rad_s: [0.1 * t.cos(), 0.0, 0.05],
        });
        sink += output.reference.pose[0];
    }
    assert_eq!(allocations(), before, "Washout::step allocated");
    assert!(sink.is_finite());
}

/// The MPC stage shares it too: aggressive input, so constraints enter and
/// leave the QP's active set every step, and a gain change applied mid-run.
#[test]
fn an_mpc_step_does_not_allocate() {
    let model = platform::PlatformConfig::reference_hexapod()
        .validate()
        .expect("valid");
    let limits = cueing::MotionLimits {
        pose: [0.8, 0.8, 0.4, 0.4, 0.4, 0.4],
        velocity: [1.0; 6],
        acceleration: [8.0; 6],
    };
    let config = cueing::MpcConfig::default();
    let mut mpc =
        cueing::MpcCueing::new(&cueing::WashoutConfig::default(), &config, &model, &limits)
            .expect("mpc");
    let input = |k: i32| {
        let t = f64::from(k) * 0.01;
        let sign = if (t / 3.0).floor() as i64 % 2 == 0 {
            1.0
        } else {
            -1.0
        };
        cueing::CueInput {
            specific_force_mps2: [
                6.0 * sign,
                5.0 * (0.7 * t).sin().signum(),
                -G + 6.0 * (2.3 * t).sin(),
            ],
            angular_velocity_rad_s: [0.8 * (1.3 * t).sin(), 0.6 * sign, 0.5],
        }
    };
    let _ = mpc.step(&input(0));
    // A gain change, built before (that allocates) and applied mid-run.
    let mut gains = cueing::MpcGains::of(&config);
    gains.specific_force_weight[0] *= 2.0;
    let mut retune = cueing::Retune::mpc(mpc.washout_config(), &config, &gains).expect("valid");
    let before = allocations();
    let mut sink = 0.0;
    for k in 1..3000 {
        if k == 1500 {
            assert!(mpc.retune(&mut retune));
        }
        sink += mpc.step(&input(k)).reference.pose[0];
    }
    assert_eq!(allocations(), before, "MpcCueing::step or retune allocated");
    assert!(sink.is_finite());
    assert!(mpc.solver_iterations().1 > 5, "the constraints were active");
}
