//! Limits in leg space: the closed-form stop against a brute-force one, and the
//! limiter against the model's own inverse kinematics on references that would
//! drive the legs far past their stroke.

use cueing::WorkspaceConfig;
use cueing::leg_limits::{
    ActuatorBounds, ActuatorSpaceLimiter, ActuatorState, BRAKING_REACH_LIMIT, stopping_travel,
};
use cueing::workspace::{Motion1, SoftLimit};
use platform::{PlatformConfig, PlatformModel, Pose, TaskTrajectory, Twist};
use proptest::prelude::*;

fn reference() -> PlatformModel {
    PlatformConfig::reference_hexapod()
        .validate()
        .expect("reference hexapod")
}

/// The stop simulated in fine steps: each step the largest deceleration
/// change the jerk allows towards the fastest stop that does not overshoot
/// zero speed, found by trying the three jerks; the travel until the speed is 0.
fn simulated_stop(v0: f64, a0: f64, a_max: f64, j: f64) -> f64 {
    let dt = 1e-5;
    let (mut x, mut v, mut a) = (0.0f64, v0, a0);
    let mut furthest = 0.0f64;
    for _ in 0..2_000_000 {
        if v <= 0.0 && a <= 0.0 {
            break;
        }
        // Releasing the deceleration now would just bring the speed to zero:
        // speed left after release is v - a^2 / 2j (a < 0).
        let release_now = a < 0.0 && v - a * a / (2.0 * j) <= 0.0;
        let jerk = if release_now {
            j
        } else if a > -a_max {
            -j
        } else {
            0.0
        };
        a = (a + jerk * dt).max(-a_max);
        v += a * dt;
        x += v * dt;
        furthest = furthest.max(x);
    }
    furthest
}

#[test]
fn the_closed_form_stop_matches_a_simulated_one() {
    let (a_max, j) = (6.0, 60.0);
    for v in [0.0, 0.05, 0.3, 0.8, 1.5] {
        for a in [-6.0, -3.0, -0.5, 0.0, 0.5, 3.0, 6.0] {
            let exact = stopping_travel(v, a, a_max, j);
            let simulated = simulated_stop(v, a, a_max, j);
            assert!(
                (exact - simulated).abs() < 2e-4,
                "v {v} a {a}: closed form {exact}, simulated {simulated}"
            );
        }
    }
    // Moving back but accelerating forwards: it comes forward before it stops.
    let simulated = simulated_stop(-0.1, 5.0, a_max, j);
    assert!(simulated > 0.0);
    assert!((stopping_travel(-0.1, 5.0, a_max, j) - simulated).abs() < 2e-4);
}

#[test]
fn constant_jerk_is_integrated_exactly() {
    let state = ActuatorState {
        position: 2.0,
        speed: 0.3,
        acceleration: -1.0,
    };
    let (jerk, dt) = (7.0, 0.01);
    let mut fine = state;
    for _ in 0..1000 {
        fine = fine.advanced(jerk, dt / 1000.0);
    }
    let coarse = state.advanced(jerk, dt);
    assert!((fine.position - coarse.position).abs() < 1e-12);
    assert!((fine.speed - coarse.speed).abs() < 1e-12);
}

/// A pose at rest.
fn at_rest(pose: [f64; 6]) -> TaskTrajectory {
    TaskTrajectory {
        pose: Pose::from(pose),
        twist: Twist::zeros(),
        twist_rate: Twist::zeros(),
    }
}

/// The reference that follows `pose_at`, with the twist of its pose rate and
/// that twist's rate, by central differences (exact to about 1e-8).
fn reference_along(pose_at: impl Fn(f64) -> [f64; 6], t: f64) -> TaskTrajectory {
    let h = 1e-5;
    let twist_at = |t: f64| {
        let (after, before) = (pose_at(t + h), pose_at(t - h));
        let rate = nalgebra::Vector6::from_fn(|axis, _| (after[axis] - before[axis]) / (2.0 * h));
        platform::twist_from_pose_rate(&Pose::from(pose_at(t)), &rate)
    };
    TaskTrajectory {
        pose: Pose::from(pose_at(t)),
        twist: twist_at(t),
        twist_rate: (twist_at(t + h) - twist_at(t - h)) / (2.0 * h),
    }
}

/// Each axis swept sinusoidally, as far as `amplitude` asks, ramped in over the
/// first second by the septic smoothstep (flat to the third derivative at both
/// ends), so it starts at rest at neutral.
fn sweep(t: f64, amplitude: [f64; 6], frequency: [f64; 6]) -> TaskTrajectory {
    let pose_at = |t: f64| -> [f64; 6] {
        let u = t.clamp(0.0, 1.0);
        let ramp = u.powi(4) * (35.0 - 84.0 * u + 70.0 * u * u - 20.0 * u.powi(3));
        std::array::from_fn(|axis| ramp * amplitude[axis] * (frequency[axis] * t).sin())
    };
    reference_along(pose_at, t)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Whatever the reference asks, the legs (by the model's own inverse
    /// kinematics of the output pose) stay inside the stroke less the margin,
    /// under the speed limit, and their speed and acceleration change by at most
    /// what the acceleration and jerk limits allow.
    #[test]
    fn legs_stay_inside_and_brake_smoothly(
        amplitude in prop::array::uniform6(0.0..1.5f64),
        frequency in prop::array::uniform6(0.3..6.0f64),
    ) {
        let model = reference();
        let config = WorkspaceConfig::default();
        let dt = 0.01;
        let mut limiter = ActuatorSpaceLimiter::new(&model, &config, dt).expect("limiter");
        let ActuatorBounds { position: [shortest, longest], speed: speed_mps, acceleration: acceleration_mps2, jerk: jerk_mps3 } =
            limiter.bounds()[0];
        // Rotations up to 0.4 rad and translations up to 1.5 m.
        let amplitude = std::array::from_fn(|axis| {
            if axis < 3 { amplitude[axis] } else { amplitude[axis] * 0.27 }
        });
        let legs_of = |trajectory: &TaskTrajectory| {
            let kinematics = model.legs(&trajectory.pose);
            let speeds = kinematics.leg_velocities(&trajectory.twist);
            let accelerations = kinematics.jacobian * trajectory.twist_rate
                + kinematics.jacobian_dot_twist(&trajectory.twist);
            (kinematics.lengths_m, speeds, accelerations)
        };
        let mut previous = None;
        for step in 0..600 {
            let t = f64::from(step) * dt;
            let wanted = sweep(t, amplitude, frequency);
            let output = limiter.apply(&wanted);
            let (lengths, speeds, accelerations) = legs_of(&output);
            let (_, _, wanted_accelerations) = legs_of(&wanted);
            for leg in 0..6 {
                prop_assert!(lengths[leg] >= shortest - 1e-9 && lengths[leg] <= longest + 1e-9,
                    "t {t}: leg {} at {}", leg + 1, lengths[leg]);
                prop_assert!(speeds[leg].abs() <= speed_mps + 1e-6, "leg speed {}", speeds[leg]);
            }
            if let Some((before_lengths, before_speeds, before_accelerations, before_wanted)) = previous {
                let before_lengths: platform::LegVector = before_lengths;
                let before_speeds: platform::LegVector = before_speeds;
                let before_accelerations: platform::LegVector = before_accelerations;
                let before_wanted: platform::LegVector = before_wanted;
                for leg in 0..6 {
                    let moved = (lengths[leg] - before_lengths[leg]).abs();
                    prop_assert!(moved <= speed_mps * dt + acceleration_mps2 * dt * dt,
                        "t {t}: leg {} moved {moved}", leg + 1);
                    let sped = (speeds[leg] - before_speeds[leg]).abs();
                    prop_assert!(sped <= acceleration_mps2 * dt + jerk_mps3 * dt * dt,
                        "t {t}: leg {} speed changed {sped}", leg + 1);
                    // While braking the jerk limit holds; while following, the
                    // reference's own change; joining it again adds at most 2e-3.
                    let jerked = (accelerations[leg] - before_accelerations[leg]).abs();
                    let reference_jerked = (wanted_accelerations[leg] - before_wanted[leg]).abs();
                    prop_assert!(jerked <= (jerk_mps3 * dt).max(reference_jerked) * 1.001 + 3e-3,
                        "t {t}: leg {} acceleration changed {jerked}", leg + 1);
                }
            }
            previous = Some((lengths, speeds, accelerations, wanted_accelerations));
        }
    }
}

#[test]
fn far_from_the_limits_the_output_is_the_reference() {
    let model = reference();
    let mut limiter =
        ActuatorSpaceLimiter::new(&model, &WorkspaceConfig::default(), 0.01).expect("limiter");
    for step in 0..500 {
        let t = f64::from(step) * 0.01;
        let wanted = sweep(
            t,
            [0.02, 0.02, 0.01, 0.01, 0.01, 0.01],
            [1.0, 1.3, 0.7, 2.0, 1.1, 0.5],
        );
        assert_eq!(limiter.apply(&wanted), wanted, "t {t}");
    }
    assert_eq!(limiter.governed_steps(), 0);
}

#[test]
fn a_reference_far_out_is_met_before_the_stroke_and_left_smoothly() {
    let model = reference();
    let config = WorkspaceConfig::default();
    let mut limiter = ActuatorSpaceLimiter::new(&model, &config, 0.01).expect("limiter");
    let longest = limiter.bounds()[0].position[1];
    // 0.8 m up (z is down), which lengthens every leg past the stroke, for 4 s,
    // then neutral again for 8 s.
    let mut longest_seen = 0.0f64;
    let mut output = limiter.apply(&at_rest([0.0; 6]));
    for step in 0..1200 {
        let t = f64::from(step) * 0.01;
        let z = if t < 4.0 { -0.8 * t.min(1.0) } else { 0.0 };
        output = limiter.apply(&at_rest([0.0, 0.0, z, 0.0, 0.0, 0.0]));
        let lengths = model.legs(&output.pose).lengths_m;
        longest_seen = longest_seen.max(lengths.max());
        assert!(lengths.max() <= longest + 1e-9, "t {t}: {lengths:?}");
    }
    assert!(limiter.governed_steps() > 0);
    assert!(
        longest - longest_seen < 0.01,
        "the legs went to within 10 mm of the limit: {longest_seen} of {longest}"
    );
    assert!(output.pose.amax() < 1e-5, "home: {:?}", output.pose);
    assert!(limiter.following());
}

const CRANK_ARM_HOBBY: &str = include_str!("../../configs/crank-arm-hobby.toml");

fn crank_arm_rig() -> PlatformModel {
    PlatformConfig::from_toml(CRANK_ARM_HOBBY)
        .expect("crank-arm config")
        .validate()
        .expect("crank-arm rig")
}

/// Arm angles, their rates and their accelerations (rad, rad/s, rad/s^2).
type ArmMotion = (
    platform::LegVector,
    platform::LegVector,
    platform::LegVector,
);

/// Arm angles (rad) by the model's own inverse kinematics, checked (every rod
/// closes, every arm within its limits, or `None`) or, without `checked`, only
/// where the rods close; their rates `J t`, and their accelerations by a
/// central difference of `J t` along the trajectory.
fn arm_motion_of(
    model: &PlatformModel,
    trajectory: &TaskTrajectory,
    checked: bool,
) -> Option<ArmMotion> {
    let kinematics = |pose: &Pose| {
        if checked {
            model
                .arm_angles(pose)
                .ok()
                .map(|arms| (arms.angles_rad, arms.jacobian))
        } else {
            model
                .actuator_kinematics(pose)
                .ok()
                .map(|arms| (arms.positions, arms.jacobian))
        }
    };
    let (angles, jacobian) = kinematics(&trajectory.pose)?;
    let rates = jacobian * trajectory.twist;
    let h = 1e-6;
    let rate_at = |s: f64| {
        let pose = platform::advance_pose(&trajectory.pose, &trajectory.twist, s);
        let twist = trajectory.twist + trajectory.twist_rate * s;
        kinematics(&pose).map(|(_, jacobian)| jacobian * twist)
    };
    let accelerations = match (rate_at(h), rate_at(-h)) {
        (Some(after), Some(before)) => (after - before) / (2.0 * h),
        // At the very limit one side may step out: a one-sided difference.
        (Some(after), None) => (after - rates) / h,
        (None, Some(before)) => (rates - before) / h,
        (None, None) => return None,
    };
    Some((angles, rates, accelerations))
}

/// [`sweep`] with each axis passed through the washout's soft limit at
/// `limits`, as the washout bends it before the actuators' limits.
fn soft_limited_sweep(
    t: f64,
    amplitude: [f64; 6],
    frequency: [f64; 6],
    limits: [f64; 6],
) -> TaskTrajectory {
    let soft = limits.map(|limit| SoftLimit::new(limit, 0.5));
    let pose_at = |t: f64| -> [f64; 6] {
        let u = t.clamp(0.0, 1.0);
        let ramp = u.powi(4) * (35.0 - 84.0 * u + 70.0 * u * u - 20.0 * u.powi(3));
        std::array::from_fn(|axis| {
            let value = ramp * amplitude[axis] * (frequency[axis] * t).sin();
            soft[axis]
                .apply(&Motion1 {
                    value,
                    ..Motion1::default()
                })
                .value
        })
    };
    reference_along(pose_at, t)
}

/// Soft axis limits for the crank rig's test: about twice the largest box
/// `platform fit` finds, so the arm limits bind on combinations of axes.
const CRANK_AXIS_LIMITS: [f64; 6] = [0.05, 0.05, 0.05, 0.12, 0.12, 0.15];

/// On the crank rig, with the references of [`soft_limited_sweep`] at
/// `axis_limits`: every output pose has its arm angles, by the model's own
/// checked inverse kinematics, inside the limits less the margin, arm rates
/// under the limit, and arm speed and acceleration changing by at most what the
/// acceleration and jerk limits allow; forward kinematics never fails. The
/// largest share of its reach any rod used.
fn check_crank_arms(
    amplitude: [f64; 6],
    frequency: [f64; 6],
    axis_limits: [f64; 6],
) -> Result<f64, TestCaseError> {
    let model = crank_arm_rig();
    let config = WorkspaceConfig::default();
    let dt = 0.01;
    let mut limiter = ActuatorSpaceLimiter::new(&model, &config, dt).expect("limiter");
    let margin = config.arm_angle_margin_rad;
    let (speed, acceleration, jerk) = (
        config.arm_speed_limit_rad_s,
        config.arm_acceleration_limit_rad_s2,
        config.arm_jerk_limit_rad_s3,
    );
    let limits = model
        .crank_arms()
        .expect("crank arms")
        .arms()
        .map(|arm| arm.limits_rad());
    let mut previous: Option<ArmMotion> = None;
    let mut previous_wanted: Option<platform::LegVector> = None;
    let mut most_reach = 0.0f64;
    for step in 0..600 {
        let t = f64::from(step) * dt;
        let wanted = soft_limited_sweep(t, amplitude, frequency, axis_limits);
        let output = limiter.apply(&wanted);
        let (angles, rates, accelerations) =
            arm_motion_of(&model, &output, true).ok_or_else(|| {
                TestCaseError::fail(format!("t {t}: output pose {:?} out of reach", output.pose))
            })?;
        most_reach = most_reach.max(
            model
                .arm_angles(&output.pose)
                .map_or(1.0, |arms| arms.reach_used.max()),
        );
        // The reference's own arm accelerations, where its rods close.
        let wanted_accelerations = arm_motion_of(&model, &wanted, false).map(|(_, _, a)| a);
        for arm in 0..6 {
            let [low, high] = limits[arm];
            let spare = (angles[arm] - low).min(high - angles[arm]);
            prop_assert!(
                spare >= margin - 1e-9,
                "t {t}: arm {} at {} rad, {spare} rad from a limit",
                arm + 1,
                angles[arm]
            );
            prop_assert!(
                rates[arm].abs() <= speed + 1e-6,
                "t {t}: arm {} rate {}",
                arm + 1,
                rates[arm]
            );
        }
        if let Some((before_angles, before_rates, before_accelerations)) = previous {
            for arm in 0..6 {
                let moved = (angles[arm] - before_angles[arm]).abs();
                prop_assert!(
                    moved <= speed * dt + acceleration * dt * dt,
                    "t {t}: arm {} moved {moved}",
                    arm + 1
                );
                let sped = (rates[arm] - before_rates[arm]).abs();
                prop_assert!(
                    sped <= acceleration * dt + jerk * dt * dt + 1e-6,
                    "t {t}: arm {} rate changed {sped}",
                    arm + 1
                );
                let reference_jerked = match (wanted_accelerations, previous_wanted) {
                    (Some(now), Some(before)) => (now[arm] - before[arm]).abs(),
                    _ => 0.0,
                };
                // 2% for the finite differences near the rods' reach,
                // where the Jacobian grows.
                let jerked = (accelerations[arm] - before_accelerations[arm]).abs();
                prop_assert!(
                    jerked <= (jerk * dt).max(reference_jerked) * 1.02 + 0.05,
                    "t {t}: arm {} acceleration changed {jerked} (reference {reference_jerked})",
                    arm + 1
                );
            }
        }
        previous = Some((angles, rates, accelerations));
        previous_wanted = wanted_accelerations;
    }
    prop_assert_eq!(limiter.kinematics_failures(), 0);
    Ok(most_reach)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// References bent by the washout's axis limits, up to twice them: past
    /// the arm limits on combinations of axes.
    #[test]
    fn crank_arms_stay_inside_and_brake_smoothly(
        amplitude in prop::array::uniform6(0.0..2.0f64),
        frequency in prop::array::uniform6(0.3..6.0f64),
    ) {
        let amplitude = std::array::from_fn(|axis| amplitude[axis] * CRANK_AXIS_LIMITS[axis]);
        check_crank_arms(amplitude, frequency, CRANK_AXIS_LIMITS)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Axis limits three times the rig's, references up to twice those: the
    /// rods far past their reach on most steps, so the arms brake off
    /// references they cannot follow. They brake together, keeping every rod
    /// short of standing in line with its arm.
    #[test]
    fn crank_arms_braking_far_out_keep_the_rods_within_reach(
        amplitude in prop::array::uniform6(0.0..2.0f64),
        frequency in prop::array::uniform6(0.3..6.0f64),
    ) {
        let axis_limits = CRANK_AXIS_LIMITS.map(|limit| 3.0 * limit);
        let amplitude = std::array::from_fn(|axis| amplitude[axis] * axis_limits[axis]);
        let most_reach = check_crank_arms(amplitude, frequency, axis_limits)?;
        prop_assert!(most_reach < 1.0, "a rod used {most_reach} of its reach");
    }
}

/// Drives the crank rig 4 s towards `z` (m, down) at rest, then 8 s at
/// neutral; the least spare arm angle (rad) and the largest share of its reach
/// any rod used, by the model's own inverse kinematics of every output.
fn crank_arm_excursion(
    limiter: &mut ActuatorSpaceLimiter,
    model: &PlatformModel,
    z: f64,
) -> (f64, f64) {
    let limits = model
        .crank_arms()
        .expect("crank arms")
        .arms()
        .map(|arm| arm.limits_rad());
    let mut least_spare = f64::INFINITY;
    let mut most_reach = 0.0f64;
    let mut output = limiter.apply(&at_rest([0.0; 6]));
    for step in 0..1200 {
        let t = f64::from(step) * 0.01;
        let z = if t < 4.0 { z * t.min(1.0) } else { 0.0 };
        output = limiter.apply(&at_rest([0.0, 0.0, z, 0.0, 0.0, 0.0]));
        let arms = model
            .arm_angles(&output.pose)
            .unwrap_or_else(|error| panic!("t {t}: {error}"));
        for (angle, [low, high]) in arms.angles_rad.iter().zip(limits) {
            least_spare = least_spare.min((angle - low).min(high - angle));
        }
        most_reach = most_reach.max(arms.reach_used.max());
    }
    assert!(output.pose.amax() < 1e-5, "home: {:?}", output.pose);
    assert!(limiter.following());
    (least_spare, most_reach)
}

#[test]
fn a_crank_arm_reference_out_of_reach_is_met_before_the_limits_and_left_smoothly() {
    let model = crank_arm_rig();
    let config = WorkspaceConfig::default();
    let margin = config.arm_angle_margin_rad;
    // 0.15 m down: the arms would pass their lower limits.
    let mut limiter = ActuatorSpaceLimiter::new(&model, &config, 0.01).expect("limiter");
    let (least_spare, _) = crank_arm_excursion(&mut limiter, &model, 0.15);
    assert!(limiter.governed_steps() > 0);
    assert!(least_spare >= margin - 1e-9, "{least_spare}");
    assert!(
        least_spare - margin < 0.01,
        "the arms came to within 0.01 rad of the margin: {least_spare}"
    );
    // 0.2 m up: no rod reaches; the reference is drawn back to the reach limit.
    let mut limiter = ActuatorSpaceLimiter::new(&model, &config, 0.01).expect("limiter");
    let (least_spare, most_reach) = crank_arm_excursion(&mut limiter, &model, -0.2);
    assert!(limiter.unreachable_references() > 0);
    assert!(least_spare >= margin - 1e-9, "{least_spare}");
    assert!(
        (most_reach - cueing::leg_limits::ROD_REACH_LIMIT).abs() < 0.01,
        "the rods used {most_reach} of their reach"
    );
}

/// A case the far-out property test found: the reference swept the rods
/// quickly towards their reach while every arm, on its own, was safe to
/// follow it. When it was drawn back the arms' stop passed the rods through
/// standing in line (forward kinematics failed for 27 steps and arm 1 then
/// moved 0.199 rad in one step). The arms now leave such a reference while
/// their stop still keeps the rods within the braking limit, and forward
/// kinematics never fails (`check_crank_arms`).
#[test]
fn crank_arms_leave_a_fast_reference_before_their_stop_would_take_the_rods_past_reach() {
    let shares = [1.9167, 1.0965, 1.9064, 0.4838, 0.4330, 1.3042];
    let frequency = [0.8375, 5.7807, 0.7598, 3.8378, 0.3, 2.1586];
    let axis_limits = CRANK_AXIS_LIMITS.map(|limit| 3.0 * limit);
    let amplitude = std::array::from_fn(|axis| shares[axis] * axis_limits[axis]);
    let most_reach = check_crank_arms(amplitude, frequency, axis_limits).unwrap();
    eprintln!("most reach {most_reach:.4}");
    // The stop is predicted in 0.02 s steps, so a rod may pass the limit
    // between them by a little (0.8516 here).
    assert!(
        most_reach <= BRAKING_REACH_LIMIT + 0.01,
        "a rod used {most_reach} of its reach"
    );
}
