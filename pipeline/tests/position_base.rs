//! The simulated position-driven base and the one-process pipeline on it, on
//! the hobby crank-arm rig: commands outside the arm limits are never taken,
//! the arms move no faster than the motors' speed limit, and a lost input
//! fades the rig to neutral without a jump.

use cueing::{AircraftInput, CueInput};
use motion_base::{DriveCommand, DriveState, Driver};
use pipeline::LoadedConfig;
use pipeline::position_lockstep::PositionPipeline;
use pipeline::serve::{DriveLimits, drive_command};
use pipeline::simulated_base::ServoBase;

const CRANK_ARM_HOBBY: &str = include_str!("../../configs/crank-arm-hobby.toml");

fn crank_rig() -> LoadedConfig {
    pipeline::config::load_text(CRANK_ARM_HOBBY, "the hobby rig").expect("the hobby rig loads")
}

/// An engaged base after one step at neutral.
fn engaged(config: &LoadedConfig) -> ServoBase {
    let mut base = ServoBase::new(&config.model).expect("base");
    base.engage();
    let neutral = drive_command(&config.model, [0.0; 6]);
    base.step(0.0, &neutral).expect("step");
    base.step(0.001, &neutral).expect("step");
    assert_eq!(base.state(), DriveState::Engaged);
    base
}

#[test]
fn an_arm_command_outside_its_limits_is_never_taken() {
    let config = crank_rig();
    let mut base = engaged(&config);
    let mut command = drive_command(&config.model, [0.0; 6]);
    // Arm 3 at 75 deg, past its 70 deg limit.
    command.actuator_positions[2] = 75f64.to_radians();
    let feedback = base.step(0.002, &command).expect("a step, not an error");
    // Faulted, and at neutral already, so parked there at once.
    assert_eq!(feedback.state, DriveState::Idle);
    let fault = base.fault().expect("a fault");
    assert!(
        fault.contains("arm 3") && fault.contains("75.0000 deg") && fault.contains("70.0000"),
        "{fault}"
    );
    // It stays at neutral and parks there; a later good command is not taken.
    let good = drive_command(&config.model, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
    for tick in 3..2000 {
        base.step(tick as f64 * 1e-3, &good).expect("step");
        let arm = base.motion().positions[2];
        assert!(arm.abs() < 1e-3, "arm 3 at {arm} rad");
    }
    assert_eq!(base.state(), DriveState::Idle);
    let nan = DriveCommand {
        pose: [0.0; 6],
        actuator_positions: [f64::NAN; 6],
    };
    let mut base = engaged(&config);
    base.step(0.002, &nan).expect("step");
    assert!(base.fault().expect("fault").contains("arm 1"));
}

#[test]
fn the_arms_follow_a_step_no_faster_than_the_motors_speed_limit() {
    let config = crank_rig();
    let limit = config.model.actuator_speed_limit();
    let mut base = engaged(&config);
    // Every arm 0.5 rad up at once (a lift): far enough that the first-order
    // response alone (0.5 / 0.05 = 10 rad/s at first) would move the arms
    // faster than the motors can.
    let neutral = drive_command(&config.model, [0.0; 6]).actuator_positions;
    let command = DriveCommand {
        pose: [0.0; 6],
        actuator_positions: neutral.map(|angle| angle + 0.5),
    };
    let mut fastest: f64 = 0.0;
    for tick in 2..1200 {
        base.step(tick as f64 * 1e-3, &command).expect("step");
        for velocity in base.motion().velocities {
            fastest = fastest.max(velocity.abs());
        }
    }
    assert!(fastest <= limit + 1e-9, "{fastest} rad/s over {limit}");
    assert!(fastest > 0.9 * limit, "the limit bound: {fastest} rad/s");
    // Settled on the command, at the pose whose inverse kinematics gives it.
    let motion = base.motion();
    let back = config
        .model
        .actuator_kinematics(&motion.pose)
        .expect("inverse kinematics")
        .positions;
    for (arm, (position, commanded)) in motion
        .positions
        .iter()
        .zip(&command.actuator_positions)
        .enumerate()
    {
        assert!((position - commanded).abs() < 1e-6, "arm {}", arm + 1);
        assert!((back[arm] - commanded).abs() < 1e-6, "arm {}", arm + 1);
    }
    assert!(motion.pose[2] < -0.04, "lifted: {}", motion.pose);
}

#[test]
fn a_lost_input_fades_the_rig_to_neutral_without_a_jump() {
    let config = crank_rig();
    let mut pipeline = PositionPipeline::new(&config).expect("pipeline");
    let turning = CueInput {
        specific_force_mps2: [2.0, 1.5, -9.81],
        angular_velocity_rad_s: [0.1, 0.05, 0.1],
    };
    let speed = config.model.actuator_speed_limit();
    let mut previous: Option<[f64; 6]> = None;
    let mut offset_when_lost: f64 = 0.0;
    for tick in 0..8000 {
        let input = if tick < 3000 {
            AircraftInput::Running(turning)
        } else {
            AircraftInput::Lost
        };
        let stepped = pipeline.tick(&input).expect("tick").stepped;
        if let Some(record) = stepped {
            let positions: [f64; 6] = std::array::from_fn(|arm| record.positions[arm]);
            if let Some(previous) = previous {
                for arm in 0..6 {
                    // 10 ms at most at the motors' speed: no jump.
                    assert!((positions[arm] - previous[arm]).abs() <= speed * 0.0105);
                }
            }
            previous = Some(positions);
            if tick < 3000 {
                offset_when_lost = offset_when_lost.max(record.trajectory.pose.amax());
            }
        }
        let totals = pipeline.totals();
        assert!(totals.least_spare_commanded > 0.0, "tick {tick}");
        assert!(totals.fastest <= speed + 1e-9, "tick {tick}");
    }
    assert!(offset_when_lost > 1e-3, "the rig moved: {offset_when_lost}");
    assert!(pipeline.totals().least_spare_achieved > 0.0);
    let last = previous.expect("records");
    let neutral = drive_command(&config.model, [0.0; 6]).actuator_positions;
    for arm in 0..6 {
        assert!(
            (last[arm] - neutral[arm]).abs() < 1e-4,
            "arm {} at {} rad",
            arm + 1,
            last[arm]
        );
    }
}

/// The hobby rig with an `[envelope]` and washout limits far beyond what its
/// arms reach: 0.2 m and 0.5 rad.
fn crank_rig_with_a_wide_envelope() -> LoadedConfig {
    let text = CRANK_ARM_HOBBY
        .replace(
            "pose = [0.02, 0.02, 0.015, 0.1, 0.1, 0.1]",
            "pose = [0.2, 0.2, 0.2, 0.5, 0.5, 0.5]",
        )
        .replace(
            "translation_limit_m = [0.02, 0.02, 0.02]",
            "translation_limit_m = [0.2, 0.2, 0.2]",
        )
        .replace(
            "rotation_limit_rad = [0.12, 0.12, 0.15]",
            "rotation_limit_rad = [0.5, 0.5, 0.5]",
        )
        .replace("angle_limit_rad = 0.1", "angle_limit_rad = 0.4");
    assert_ne!(text, CRANK_ARM_HOBBY);
    pipeline::config::load_text(&text, "the hobby rig, wide").expect("a wide envelope loads")
}

#[test]
fn an_envelope_beyond_the_arms_never_faults_the_base_and_never_jumps() {
    let config = crank_rig_with_a_wide_envelope();
    let envelope = config.envelope.pose;
    let corner = platform::Pose::from_fn(|axis, _| envelope[axis]);
    assert!(
        config.model.arm_angles(&corner).is_err(),
        "the envelope's corner is out of the arms' reach"
    );
    let margin = config.washout.workspace.arm_angle_margin_rad;
    let speed = config.model.actuator_speed_limit();
    let mut pipeline = PositionPipeline::new(&config).expect("pipeline");
    let mut previous: Option<([f64; 6], [f64; 6])> = None;
    let mut farthest: f64 = 0.0;
    for tick in 0..12000 {
        let t = tick as f64 * 1e-3;
        // Hard manoeuvres, changing every 1.5 s, then the input is lost.
        let phase = (t / 1.5) as usize;
        let sign = if phase.is_multiple_of(2) { 1.0 } else { -1.0 };
        let input = if t < 9.0 {
            AircraftInput::Running(CueInput {
                specific_force_mps2: [8.0 * sign, -6.0 * sign, -9.81 - 6.0 * sign],
                angular_velocity_rad_s: [0.8 * sign, -0.6 * sign, 0.7],
            })
        } else {
            AircraftInput::Lost
        };
        let stepped = pipeline
            .tick(&input)
            .unwrap_or_else(|error| panic!("t {t}: {error}"))
            .stepped;
        if let Some(record) = stepped {
            farthest = farthest.max(record.commanded_pose.amax());
            let commanded: [f64; 6] = std::array::from_fn(|arm| record.commanded_positions[arm]);
            let achieved: [f64; 6] = std::array::from_fn(|arm| record.positions[arm]);
            if let Some((before_commanded, before_achieved)) = previous {
                for arm in 0..6 {
                    // 10 ms at most at the motors' speed: no jump.
                    let moved = (commanded[arm] - before_commanded[arm]).abs();
                    assert!(
                        moved <= speed * 0.0105,
                        "t {t}: arm {} command moved {moved}",
                        arm + 1
                    );
                    let moved = (achieved[arm] - before_achieved[arm]).abs();
                    assert!(
                        moved <= speed * 0.0105,
                        "t {t}: arm {} moved {moved}",
                        arm + 1
                    );
                }
            }
            previous = Some((commanded, achieved));
        }
        let totals = pipeline.totals();
        assert!(
            totals.least_spare_commanded >= margin - 1e-9,
            "t {t}: an arm commanded {} rad from a limit",
            totals.least_spare_commanded
        );
        assert!(totals.fastest <= speed + 1e-9, "t {t}");
    }
    let totals = pipeline.totals();
    assert!(
        totals.braked_ticks > 0,
        "the arm limits braked the envelope"
    );
    assert!(farthest > 0.05, "the rig went far: {farthest}");
    let last = previous.expect("records");
    let neutral = drive_command(&config.model, [0.0; 6]).actuator_positions;
    for (arm, (angle, home)) in last.1.iter().zip(neutral).enumerate() {
        assert!(
            (angle - home).abs() < 1e-4,
            "arm {} at {angle} rad",
            arm + 1
        );
    }
}

#[test]
fn commands_through_an_envelope_beyond_the_arms_never_fault_the_base_or_jump() {
    let config = crank_rig_with_a_wide_envelope();
    let period = 1e-3;
    let margin = config.washout.workspace.arm_angle_margin_rad;
    let speed = config.model.actuator_speed_limit();
    let limits = config.model.actuator_limits();
    let mut drive_limits = DriveLimits::new(&config, period).expect("limits");
    let mut base = engaged(&config);
    let envelope = config.envelope.pose;
    // Each second, a corner of the envelope (all 64 in turn, every one out of
    // the arms' reach), then neutral again.
    let mut previous: Option<[f64; 6]> = None;
    let mut least_spare = f64::INFINITY;
    let mut pose = [0.0; 6];
    for tick in 2..70_000u32 {
        let t = f64::from(tick) * period;
        let corner = (tick / 1000) as usize;
        let target: [f64; 6] = if corner < 64 {
            std::array::from_fn(|axis| {
                if corner >> axis & 1 == 0 {
                    envelope[axis]
                } else {
                    -envelope[axis]
                }
            })
        } else {
            [0.0; 6]
        };
        pose = drive_limits.step(&target, period);
        let command = drive_command(&config.model, pose);
        base.step(t, &command).expect("step");
        assert_eq!(base.fault(), None, "t {t}");
        for (arm, (angle, [low, high])) in command.actuator_positions.iter().zip(limits).enumerate()
        {
            let spare = (angle - low).min(high - angle);
            assert!(
                spare >= margin - 1e-9,
                "t {t}: arm {} commanded {spare} rad from a limit",
                arm + 1
            );
            least_spare = least_spare.min(spare);
        }
        if let Some(before) = previous {
            for (arm, (now, before)) in command.actuator_positions.iter().zip(before).enumerate() {
                let moved = (now - before).abs();
                assert!(
                    moved <= speed * period * 1.001,
                    "t {t}: arm {} moved {moved}",
                    arm + 1
                );
            }
        }
        previous = Some(command.actuator_positions);
    }
    assert!(drive_limits.governed_steps() > 0);
    assert!(
        least_spare - margin < 0.05,
        "the arms went near their limits: {least_spare}"
    );
    // Home again, at rest.
    assert!(drive_limits.at_rest(&pose), "{pose:?}");
    assert_eq!(base.state(), DriveState::Engaged);
}
