//! The one-process pipeline (`fly`, `listen`) under the operator's hold, as
//! the dashboard's park and engage set it: the platform fades to neutral and
//! holds there while the run goes on, then follows the cueing again.

use cueing::{AircraftInput, CueInput};
use ipc::ControllerStatus;
use pipeline::clock::OperatorHold;
use pipeline::lockstep::{Lockstep, Pipeline};

#[test]
fn a_held_run_parks_and_engages_again_when_released() {
    let config = pipeline::config::load(None).expect("the built-in config");
    let mut pipeline =
        Pipeline::new(&config, controller::Scheme::FdoRtsDirectionPreserving).expect("pipeline");
    let hold = OperatorHold::default();
    pipeline.take_hold_from(hold.clone());
    let neutral = config.model.legs(&platform::Pose::zeros()).lengths_m;
    let surge = AircraftInput::Running(CueInput {
        specific_force_mps2: [2.0, 0.0, -9.80665],
        ..CueInput::AT_REST
    });
    let mut statuses: Vec<ControllerStatus> = Vec::new();
    let (mut offset_held, mut offset_after) = (0.0_f64, 0.0_f64);
    let mut last_lengths: Option<[f64; 6]> = None;
    let mut fastest_mps = 0.0_f64;
    for tick in 0..14_000u32 {
        let time_s = f64::from(tick) * 1e-3;
        match time_s {
            t if (4.0..9.0).contains(&t) => hold.hold(),
            _ => hold.release(),
        }
        let tick = pipeline.tick(&surge).expect("a tick");
        let status = ControllerStatus::try_from(tick.command.status).expect("a status");
        if statuses.last() != Some(&status) {
            statuses.push(status);
        }
        let lengths = tick.feedback.leg_length_m;
        let offset = lengths
            .iter()
            .zip(neutral.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if (8.0..9.0).contains(&time_s) {
            offset_held = offset_held.max(offset);
        }
        if time_s >= 13.0 {
            offset_after = offset_after.max(offset);
        }
        if let Some(last) = last_lengths {
            for (now, before) in lengths.iter().zip(last) {
                fastest_mps = fastest_mps.max((now - before).abs() / 1e-3);
            }
        }
        last_lengths = Some(lengths);
    }
    println!(
        "held: {:.3} mm off neutral; after: {:.1} mm; fastest leg {fastest_mps:.3} m/s",
        offset_held * 1e3,
        offset_after * 1e3
    );
    // A one-process run starts engaged.
    assert_eq!(
        statuses,
        [
            ControllerStatus::Active,
            ControllerStatus::FadingToNeutral,
            ControllerStatus::Idle,
            ControllerStatus::Engaging,
            ControllerStatus::Active,
        ]
    );
    assert!(offset_held < 1e-3, "parked while held: {offset_held} m");
    assert!(offset_after > 5e-3, "cued again: {offset_after} m");
    assert!(fastest_mps < 0.3, "no leg thrown: {fastest_mps} m/s");
}
