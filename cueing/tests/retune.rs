//! Changing the washout's gains mid-run: checked as the config loader checks
//! them, and cross-faded so the reference's position, velocity and
//! acceleration move no more from one step to the next than without a change.

use cueing::{CueInput, CueOutput, Retune, Washout, WashoutConfig, WashoutGains};
use proptest::prelude::*;

#[path = "support/reference.rs"]
mod reference_model;
use reference_model::reference;

/// A take-off's sustained surge in a climbing right turn, with some buffeting.
fn climbing_turn(t: f64) -> CueInput {
    CueInput {
        specific_force_mps2: [
            3.0 + 0.5 * (3.0 * t).sin(),
            0.8 * (0.7 * t).sin(),
            -platform::GRAVITY_MPS2 * (1.1 + 0.05 * (2.0 * t).sin()),
        ],
        angular_velocity_rad_s: [0.15 * (0.9 * t).sin(), 0.05, 0.08 * (0.5 * t).cos()],
    }
}

/// Gentle manoeuvring that keeps the platform clear of its soft limits, so
/// what the reference does is the washout's alone.
fn gentle(t: f64) -> CueInput {
    CueInput {
        specific_force_mps2: [
            0.8 + 0.3 * (3.0 * t).sin(),
            0.3 * (0.7 * t).sin(),
            -platform::GRAVITY_MPS2 * (1.0 + 0.03 * (2.0 * t).sin()),
        ],
        angular_velocity_rad_s: [0.05 * (0.9 * t).sin(), 0.02, 0.03 * (0.5 * t).cos()],
    }
}

/// The largest change from one step to the next of pose, twist and twist
/// rate (each over its six axes).
fn largest_steps(outputs: &[CueOutput]) -> [f64; 3] {
    let mut largest = [0.0f64; 3];
    for pair in outputs.windows(2) {
        let (a, b) = (&pair[0].reference, &pair[1].reference);
        largest[0] = largest[0].max((b.pose - a.pose).amax());
        largest[1] = largest[1].max((b.twist - a.twist).amax());
        largest[2] = largest[2].max((b.twist_rate - a.twist_rate).amax());
    }
    largest
}

/// Runs `steps` steps of `input`, applying `change` (if any) before step `at`.
fn run(
    config: &WashoutConfig,
    steps: usize,
    input: impl Fn(f64) -> CueInput,
    change: Option<(usize, &Retune)>,
) -> (Vec<CueOutput>, Washout) {
    let mut washout = Washout::new(config, &reference()).expect("washout");
    let dt = washout.dt_s();
    let outputs = (0..steps)
        .map(|step| {
            if let Some((at, retune)) = change
                && step == at
            {
                assert!(washout.retune(retune));
            }
            washout.step(&input(step as f64 * dt))
        })
        .collect();
    (outputs, washout)
}

/// Bolder gains: twice the scales, the high-pass frequencies moved both ways.
fn bolder(config: &WashoutConfig) -> WashoutGains {
    let mut gains = WashoutGains::of(config);
    gains.translational.scale = gains.translational.scale.map(|k| (2.0 * k).min(2.0));
    gains.translational.natural_frequency_rad_s = [0.5, 2.0, 2.0];
    gains.translational.break_frequency_rad_s = [0.05, 1.0, 0.5];
    gains.rotational.scale = [0.6, 0.6, 0.6];
    gains.rotational.natural_frequency_rad_s = [0.8, 3.0, 1.5];
    gains
}

/// Position and velocity move by no more than their rates allow from one
/// step to the next (`dt` apart), within `slack`.
fn check_derivatives(outputs: &[CueOutput], dt: f64, slack: f64) -> Result<(), String> {
    for (step, pair) in outputs.windows(2).enumerate() {
        let (a, b) = (&pair[0].reference, &pair[1].reference);
        let moved = (b.pose - a.pose).amax();
        let speed = a.twist.amax().max(b.twist.amax());
        if moved > speed * dt * 1.5 + slack {
            return Err(format!("step {step}: pose jumped {moved} at {speed} m/s"));
        }
        let accelerated = (b.twist - a.twist).amax();
        let acceleration = a.twist_rate.amax().max(b.twist_rate.amax());
        if accelerated > acceleration * dt * 1.5 + slack {
            return Err(format!(
                "step {step}: velocity jumped {accelerated} at {acceleration} m/s^2"
            ));
        }
    }
    Ok(())
}

/// The same change at `rate_hz`: the largest step-to-step change of pose,
/// velocity and acceleration over the fade and after, with the change and
/// without it.
fn change_at_rate(rate_hz: f64) -> ([f64; 3], [f64; 3]) {
    let config = WashoutConfig {
        rate_hz,
        ..WashoutConfig::default()
    };
    let gains = bolder(&config);
    let retune = Retune::new(&config, &gains).expect("valid gains");
    let steps_per_s = rate_hz.round() as usize;
    let (at, steps) = (3 * steps_per_s, 6 * steps_per_s);
    let (old, _) = run(&config, steps, gentle, None);
    let (changed, washout) = run(&config, steps, gentle, Some((at, &retune)));
    assert_eq!(washout.gains(), gains);
    assert_eq!(washout.retune_progress(), None, "the fade is over");
    check_derivatives(&changed, 1.0 / rate_hz, 1e-6).expect("continuous");
    // The step after the change is the same as without it: the new filters
    // take over the old ones' motion and the fade starts at 0.
    let first = (changed[at].reference.twist_rate - old[at].reference.twist_rate).amax();
    assert!(first < 1e-12, "acceleration moved {first} at the change");
    // And the change took effect: a second after the fade, the runs differ.
    let later = at + 2 * steps_per_s;
    let apart = (changed[later].reference.pose - old[later].reference.pose).amax();
    assert!(apart > 1e-3, "the new gains changed nothing ({apart})");
    let window = at - 2..steps;
    (
        largest_steps(&changed[window.clone()]),
        largest_steps(&old[window]),
    )
}

/// A change cross-fades with no jump: at four times the rate, the largest
/// step-to-step change of the acceleration is about a quarter (a jump would
/// stay the same size), and at 100 Hz it stays far inside the bound any input
/// meets (4 per step, the washout's own property test).
#[test]
fn a_gain_change_mid_run_keeps_position_velocity_and_acceleration_continuous() {
    let (with_100, without_100) = change_at_rate(100.0);
    let (with_400, without_400) = change_at_rate(400.0);
    println!(
        "largest step of pose, velocity, acceleration at 100 Hz: {with_100:?} with the change, \
         {without_100:?} without; at 400 Hz: {with_400:?} and {without_400:?}"
    );
    for (quantity, (at_100, at_400)) in ["pose", "velocity", "acceleration"]
        .iter()
        .zip(with_100.iter().zip(&with_400))
    {
        assert!(
            *at_400 < 0.35 * at_100,
            "{quantity}: step {at_400} at 400 Hz against {at_100} at 100 Hz"
        );
    }
    assert!(with_100[2] < 0.1, "acceleration step {}", with_100[2]);
}

#[test]
fn a_change_during_a_fade_waits_for_it_and_the_newest_wins() {
    let config = WashoutConfig::default();
    let first = Retune::new(&config, &bolder(&config)).expect("valid");
    let mut softer = WashoutGains::of(&config);
    softer.translational.scale = [0.3, 0.5, 0.05];
    let second = Retune::new(&config, &softer).expect("valid");
    let mut washout = Washout::new(&config, &reference()).expect("washout");
    let mut outputs = Vec::new();
    for step in 0..600 {
        match step {
            100 => assert!(washout.retune(&first)),
            150 => assert!(washout.retune(&second)),
            _ => {}
        }
        outputs.push(washout.step(&gentle(step as f64 * washout.dt_s())));
    }
    assert_eq!(washout.gains(), softer);
    assert_eq!(washout.retune_progress(), None);
    let [_, _, twist_rate] = largest_steps(&outputs);
    println!("largest acceleration step {twist_rate}");
    assert!(twist_rate < 0.1, "acceleration step {twist_rate}");
}

#[test]
fn gains_out_of_range_are_refused_naming_the_key_and_the_value() {
    let config = WashoutConfig::default();
    let mut gains = WashoutGains::of(&config);
    gains.translational.scale[1] = 7.5;
    let error = Retune::new(&config, &gains)
        .expect_err("out of range")
        .to_string();
    assert!(error.contains("washout.translational.scale[1]"), "{error}");
    assert!(error.contains("7.5"), "{error}");
    let mut gains = WashoutGains::of(&config);
    gains.rotational.natural_frequency_rad_s[2] = f64::NAN;
    let error = Retune::new(&config, &gains).expect_err("NaN").to_string();
    assert!(
        error.contains("washout.rotational.natural_frequency_rad_s[2]"),
        "{error}"
    );
}

fn any_gains() -> impl Strategy<Value = WashoutGains> {
    let axes = |min: f64, max: f64| prop::array::uniform3(min..max);
    (
        axes(0.0, 2.0),
        axes(0.05, 10.0),
        axes(0.01, 5.0),
        axes(0.0, 2.0),
        axes(0.05, 10.0),
    )
        .prop_map(
            |(scale, natural, r#break, rotation_scale, rotation_natural)| {
                let mut gains = WashoutGains::of(&WashoutConfig::default());
                gains.translational.scale = scale;
                gains.translational.natural_frequency_rad_s = natural;
                gains.translational.break_frequency_rad_s = r#break;
                gains.rotational.scale = rotation_scale;
                gains.rotational.natural_frequency_rad_s = rotation_natural;
                gains
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Whatever valid gains a tuner picks, and whenever, in hard manoeuvring:
    /// the reference stays inside the stroke less its margin and under the leg
    /// speed limit, and moves continuously.
    #[test]
    fn any_valid_change_keeps_the_reference_continuous_and_inside_the_stroke(
        gains in any_gains(),
        at in 50usize..400,
        phase in 0.0f64..10.0,
    ) {
        let model = reference();
        let config = WashoutConfig::default();
        let retune = Retune::new(&config, &gains).expect("valid gains");
        let input = |t: f64| climbing_turn(t + phase);
        let steps = at + 150;
        let (changed, washout) = run(&config, steps, input, Some((at, &retune)));
        let [min_m, max_m] = model.stroke_m();
        let margin = config.workspace.stroke_margin_m;
        for output in &changed {
            let kinematics = model.legs(&output.reference.pose);
            let legs = kinematics.lengths_m;
            prop_assert!(legs.iter().all(|l| *l >= min_m + margin - 1e-9 && *l <= max_m - margin + 1e-9), "legs {legs:?}");
            let leg_speed = kinematics.leg_velocities(&output.reference.twist).amax();
            prop_assert!(leg_speed <= config.workspace.leg_speed_limit_mps + 1e-9, "leg speed {leg_speed}");
        }
        check_derivatives(&changed, washout.dt_s(), 1e-6).map_err(TestCaseError::fail)?;
        // The bound of the washout's own property test: the smoothing and the
        // limiters keep the acceleration's step under 4 per 10 ms step.
        let [_, _, jerked] = largest_steps(&changed);
        prop_assert!(jerked < 4.0, "acceleration jumped {jerked} in one step");
    }
}
