//! X-Plane DATA and RREF, with datagrams written here from X-Plane's own
//! descriptions (docs/sources.md cites each), not from the parser:
//!
//! - DATA: `"DATA"`, one byte X-Plane versions fill differently, then 36-byte
//!   records `{i32 row, f32[8]}`, little-endian, unused slots -999. Row 4 "Mach,
//!   VVI, g-load" is `[Mach ratio, -999, VVI fpm, -999, Gload norml, Gload axial,
//!   Gload side, -999]`; row 16 "Angular velocities" is `[Q, P, R]` rad/s in
//!   X-Plane 10 and 11 and `[P, Q, R]` deg/s in X-Plane 12; row 17 "Pitch, roll, &
//!   headings" is `[pitch deg, roll deg, hding true, hding mag]`.
//! - X-Plane's g-loads are forces over weight in its aircraft axes (x right, y up,
//!   z aft): normal +1 at rest, axial negative when thrust pushes the aircraft
//!   forward, side positive to the right.
//! - RREF: a request is `"RREF\0"`, i32 frequency, i32 index and a 400-byte
//!   NUL-padded dataref path (413 bytes); a reply is `"RREF"`, one byte, then
//!   `{i32 index, f32 value}` pairs, at most 183 a datagram.

use ipc::wire::{
    DataLayout, DropCounters, DropReason, PauseDetector, RREF_DATAREFS, RrefSubscription,
    parse_xplane, rref_request,
};
use ipc::{AircraftMotion, SourceState};

const G: f64 = 9.80665;
const UNUSED: f32 = -999.0;

/// A DATA datagram with `fifth` as its fifth byte.
fn data_output(fifth: u8, rows: &[(i32, [f32; 8])]) -> Vec<u8> {
    let mut bytes = vec![b'D', b'A', b'T', b'A', fifth];
    for (row, values) in rows {
        bytes.extend_from_slice(&row.to_le_bytes());
        for value in values {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    bytes
}

/// Row 1 "Times": real, totl, missn, timer, -999, zulu, local, hobbs.
fn times(total_s: f32) -> (i32, [f32; 8]) {
    (
        1,
        [
            total_s + 3.0,
            total_s,
            total_s - 1.0,
            0.0,
            UNUSED,
            14.5,
            15.5,
            120.0,
        ],
    )
}

/// Row 3 "Speeds": kias, keas, ktas, ktgs, -999, mph indicated, mph air, mph ground.
fn speeds(kias: f32) -> (i32, [f32; 8]) {
    (
        3,
        [
            kias,
            kias,
            kias * 1.05,
            kias * 1.02,
            UNUSED,
            kias * 1.15,
            kias * 1.2,
            kias * 1.17,
        ],
    )
}

/// Row 4 "Mach, VVI, g-load".
fn loads(mach: f32, vvi_fpm: f32, normal: f32, axial: f32, side: f32) -> (i32, [f32; 8]) {
    (
        4,
        [mach, UNUSED, vvi_fpm, UNUSED, normal, axial, side, UNUSED],
    )
}

/// Row 16 "Angular velocities" as X-Plane 10 and 11 send it: Q, P, R in rad/s.
fn rates_xp11(q: f32, p: f32, r: f32) -> (i32, [f32; 8]) {
    (16, [q, p, r, UNUSED, UNUSED, UNUSED, UNUSED, UNUSED])
}

/// Row 16 as X-Plane 12 sends it: P, Q, R in deg/s.
fn rates_xp12(p_deg: f32, q_deg: f32, r_deg: f32) -> (i32, [f32; 8]) {
    (
        16,
        [p_deg, q_deg, r_deg, UNUSED, UNUSED, UNUSED, UNUSED, UNUSED],
    )
}

/// Row 17 "Pitch, roll, & headings" (deg).
fn attitude(pitch: f32, roll: f32, true_heading: f32) -> (i32, [f32; 8]) {
    (
        17,
        [
            pitch,
            roll,
            true_heading,
            true_heading - 2.5,
            UNUSED,
            UNUSED,
            UNUSED,
            UNUSED,
        ],
    )
}

/// Row 20 "Latitude, longitude, altitude".
fn position() -> (i32, [f32; 8]) {
    (20, [47.46, -122.31, 433.0, 0.0, 1.0, 430.0, 47.0, -123.0])
}

/// Row 21 "Location, velocity, distance traveled".
fn local() -> (i32, [f32; 8]) {
    (21, [-1200.0, 130.0, 560.0, 20.0, 0.1, -15.0, 1234.0, 0.2])
}

fn close(actual: f64, expected: f64, what: &str) {
    assert!(
        (actual - expected).abs() < 1e-5 * expected.abs().max(1.0),
        "{what}: {actual}, expected {expected}"
    );
}

/// A take-off roll in X-Plane 11: thrust forward (axial negative), a little
/// side load to the right, nose coming up.
fn take_off_roll_xp11(fifth: u8) -> Vec<u8> {
    data_output(
        fifth,
        &[
            times(62.0),
            speeds(48.0),
            loads(0.07, 350.0, 1.02, -0.23, 0.015),
            rates_xp11(0.04, -0.01, 0.002),
            attitude(4.5, -1.0, 273.0),
            position(),
            local(),
        ],
    )
}

#[test]
fn a_take_off_roll_in_x_plane_11_reads_as_forward_specific_force() {
    // The old parser read VVI (350 fpm) as the normal load and -999 as the side
    // load, so it dropped every datagram of this shape as out of range.
    let motion =
        parse_xplane(&take_off_roll_xp11(b'*'), DataLayout::QprRadians, 7).expect("parses");
    let [fx, fy, fz] = motion.specific_force_body_mps2;
    close(fx, 0.23 * G, "fx (thrust pushes forward)");
    close(fy, 0.015 * G, "fy (side load to the right)");
    close(fz, -1.02 * G, "fz (normal load up, z down)");
    let [p, q, r] = motion.angular_velocity_body_rad_s;
    close(p, -0.01, "p from slot 1");
    close(q, 0.04, "q from slot 0");
    close(r, 0.002, "r from slot 2");
    let [roll, pitch, yaw] = motion.attitude_rad;
    close(roll, (-1.0f64).to_radians(), "roll");
    close(pitch, 4.5f64.to_radians(), "pitch");
    close(yaw, 273.0f64.to_radians(), "yaw is the true heading");
    assert_eq!(motion.time_ns, 7);
    assert_eq!(motion.source_state, SourceState::Running as u32);
}

#[test]
fn x_plane_12_sends_p_q_r_in_degrees() {
    let bytes = data_output(
        0,
        &[
            attitude(-2.0, 30.0, 10.0),
            loads(0.2, -500.0, 1.15, 0.02, -0.01),
            rates_xp12(5.0, -2.0, 1.5),
        ],
    );
    let motion = parse_xplane(&bytes, DataLayout::PqrDegrees, 0).expect("parses");
    let [p, q, r] = motion.angular_velocity_body_rad_s;
    close(p, 5f64.to_radians(), "p");
    close(q, (-2f64).to_radians(), "q");
    close(r, 1.5f64.to_radians(), "r");
    close(
        motion.specific_force_body_mps2[2],
        -1.15 * G,
        "fz in a turn",
    );
    assert_eq!(DataLayout::of_version(12), Some(DataLayout::PqrDegrees));
    assert_eq!(DataLayout::of_version(11), Some(DataLayout::QprRadians));
    assert_eq!(DataLayout::of_version(10), Some(DataLayout::QprRadians));
    assert_eq!(DataLayout::of_version(9), None);
}

#[test]
fn every_fifth_byte_x_plane_is_seen_to_send_is_accepted() {
    // '@' from X-Plane 10, '*' from 11, NUL as the documentation has it for
    // input, and ','.
    for fifth in [b'@', b'*', 0, b','] {
        parse_xplane(&take_off_roll_xp11(fifth), DataLayout::QprRadians, 0)
            .unwrap_or_else(|error| panic!("fifth byte {fifth:#04x}: {error}"));
    }
}

#[test]
fn a_datagram_without_a_needed_row_is_dropped_and_names_it() {
    let bytes = data_output(
        b'*',
        &[speeds(100.0), loads(0.2, 0.0, 1.0, 0.0, 0.0), position()],
    );
    let error = parse_xplane(&bytes, DataLayout::QprRadians, 0).expect_err("dropped");
    assert_eq!(error.reason, DropReason::MissingData);
    assert!(
        error.detail.contains("16 and 17"),
        "names the missing rows: {}",
        error.detail
    );
}

#[test]
fn bad_data_datagrams_are_dropped_with_a_reason() {
    let good = take_off_roll_xp11(b'*');
    // The normal load: row 4 is the third record, its slot 4 is 4 + 4 * 4 bytes in.
    let normal_at = 5 + 2 * 36 + 4 + 4 * 4;
    let mut nan = good.clone();
    nan[normal_at..normal_at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut huge = good.clone();
    huge[normal_at..normal_at + 4].copy_from_slice(&50.0f32.to_le_bytes());
    let cases: Vec<(Vec<u8>, DropReason)> = vec![
        (good[..40].to_vec(), DropReason::Truncated),
        (b"DAT".to_vec(), DropReason::Truncated),
        (b"DATA*".to_vec(), DropReason::Truncated),
        (
            [b"XXXX*".as_slice(), &good[5..]].concat(),
            DropReason::BadHeader,
        ),
        (nan, DropReason::NonFinite),
        (huge, DropReason::OutOfRange),
        (vec![b'D'; 10_000], DropReason::Oversized),
    ];
    let mut counters = DropCounters::default();
    for (bytes, reason) in cases {
        let result = parse_xplane(&bytes, DataLayout::QprRadians, 0);
        counters.count(&result);
        let error = result.expect_err("dropped");
        assert_eq!(error.reason, reason, "{error}");
    }
    counters.count(&parse_xplane(&good, DataLayout::QprRadians, 0));
    assert_eq!(counters.accepted, 1);
    assert_eq!(counters.dropped_total(), 7);
    assert_eq!(counters.dropped_for(DropReason::Truncated), 3);
}

/// An RREF reply as X-Plane sends it.
fn rref_reply(fifth: u8, pairs: &[(i32, f32)]) -> Vec<u8> {
    let mut bytes = vec![b'R', b'R', b'E', b'F', fifth];
    for (index, value) in pairs {
        bytes.extend_from_slice(&index.to_le_bytes());
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    bytes
}

/// The values of a frame: g_nrml, g_axil, g_side, Prad, Qrad, Rrad, theta, phi,
/// psi, paused.
const CLIMB: [f32; 10] = [1.1, -0.12, 0.01, 0.05, 0.02, -0.01, 8.0, 15.0, 90.0, 0.0];

#[test]
fn an_rref_request_is_the_documented_413_bytes() {
    let request = rref_request(100, 4242, "sim/flightmodel/forces/g_axil").expect("request");
    assert_eq!(request.len(), 413);
    assert_eq!(&request[..5], b"RREF\0");
    assert_eq!(i32::from_le_bytes(request[5..9].try_into().unwrap()), 100);
    assert_eq!(i32::from_le_bytes(request[9..13].try_into().unwrap()), 4242);
    let path = b"sim/flightmodel/forces/g_axil";
    assert_eq!(&request[13..13 + path.len()], path);
    assert!(request[13 + path.len()..].iter().all(|byte| *byte == 0));
    for bad in ["", "sim/\0x", "sim/é"] {
        assert!(rref_request(1, 0, bad).is_err(), "{bad:?}");
    }
    assert!(rref_request(1, 0, &"a".repeat(400)).is_err());
}

#[test]
fn a_subscription_asks_for_each_dataref_and_unsubscribes_with_zero() {
    let subscription = RrefSubscription::new(500);
    let requests = subscription.requests(100);
    assert_eq!(requests.len(), 10);
    let expected = [
        "sim/flightmodel/forces/g_nrml",
        "sim/flightmodel/forces/g_axil",
        "sim/flightmodel/forces/g_side",
        "sim/flightmodel/position/Prad",
        "sim/flightmodel/position/Qrad",
        "sim/flightmodel/position/Rrad",
        "sim/flightmodel/position/theta",
        "sim/flightmodel/position/phi",
        "sim/flightmodel/position/psi",
        "sim/time/paused",
    ];
    assert_eq!(RREF_DATAREFS, expected);
    for (k, (request, path)) in requests.iter().zip(expected).enumerate() {
        assert_eq!(i32::from_le_bytes(request[5..9].try_into().unwrap()), 100);
        assert_eq!(
            i32::from_le_bytes(request[9..13].try_into().unwrap()),
            500 + k as i32
        );
        let end = request[13..].iter().position(|byte| *byte == 0).unwrap();
        assert_eq!(&request[13..13 + end], path.as_bytes());
    }
    for request in subscription.requests(0) {
        assert_eq!(i32::from_le_bytes(request[5..9].try_into().unwrap()), 0);
    }
}

#[test]
fn rref_replies_assemble_into_motion_even_split_over_datagrams() {
    let mut subscription = RrefSubscription::new(500);
    let pairs: Vec<(i32, f32)> = (500..).zip(CLIMB).collect();
    // All values in one datagram, with the header byte X-Plane 11 and 12 send.
    let reply = subscription
        .parse(&rref_reply(b',', &pairs), 3)
        .expect("parses");
    let motion = reply.motion.expect("a whole frame");
    close(motion.specific_force_body_mps2[0], 0.12 * G, "fx");
    close(motion.specific_force_body_mps2[1], 0.01 * G, "fy");
    close(motion.specific_force_body_mps2[2], -1.1 * G, "fz");
    close(motion.angular_velocity_body_rad_s[0], 0.05, "p = Prad");
    close(motion.angular_velocity_body_rad_s[1], 0.02, "q = Qrad");
    close(motion.angular_velocity_body_rad_s[2], -0.01, "r = Rrad");
    close(motion.attitude_rad[0], 15f64.to_radians(), "roll = phi");
    close(motion.attitude_rad[1], 8f64.to_radians(), "pitch = theta");
    close(motion.attitude_rad[2], 90f64.to_radians(), "yaw = psi");
    assert_eq!(motion.time_ns, 3);
    assert!(!motion.paused());

    // Split in two, in another order: the frame completes with the second.
    let (first, second) = pairs.split_at(4);
    let mut reversed = second.to_vec();
    reversed.reverse();
    assert_eq!(
        subscription
            .parse(&rref_reply(b'O', &reversed), 0)
            .expect("parses")
            .motion,
        None
    );
    let motion = subscription
        .parse(&rref_reply(0, first), 0)
        .expect("parses")
        .motion
        .expect("completed");
    close(motion.specific_force_body_mps2[2], -1.1 * G, "fz");
}

#[test]
fn a_paused_x_plane_marks_its_motion_paused() {
    let mut subscription = RrefSubscription::new(0);
    let mut values = CLIMB;
    values[9] = 1.0;
    let pairs: Vec<(i32, f32)> = (0..).zip(values).collect();
    let motion = subscription
        .parse(&rref_reply(b',', &pairs), 0)
        .expect("parses")
        .motion
        .expect("frame");
    assert!(motion.paused());
    assert_eq!(motion.source_state, SourceState::Paused as u32);
}

#[test]
fn rref_values_motioncue_never_asked_for_are_counted_not_applied() {
    let mut subscription = RrefSubscription::new(500);
    // Only stale indices: dropped as unrequested.
    let error = subscription
        .parse(&rref_reply(b',', &[(7, 123.0), (8, -5.0)]), 0)
        .expect_err("dropped");
    assert_eq!(error.reason, DropReason::Unrequested);
    // Mixed in with a whole frame: counted, and the frame is the requested values.
    let mut pairs: Vec<(i32, f32)> = (500..).zip(CLIMB).collect();
    pairs.insert(3, (510, 99.0));
    pairs.push((499, 50.0));
    let reply = subscription
        .parse(&rref_reply(b',', &pairs), 0)
        .expect("parses");
    assert_eq!(reply.unrequested, 2);
    close(
        reply.motion.expect("frame").specific_force_body_mps2[2],
        -1.1 * G,
        "fz",
    );
}

#[test]
fn bad_rref_replies_are_dropped_and_apply_nothing() {
    let mut subscription = RrefSubscription::new(0);
    let mut pairs: Vec<(i32, f32)> = (0..).zip(CLIMB).collect();
    let good = rref_reply(b',', &pairs);
    let cases: Vec<(Vec<u8>, DropReason)> = vec![
        (good[..good.len() - 3].to_vec(), DropReason::Truncated),
        (b"RREF,".to_vec(), DropReason::Truncated),
        (b"RRE".to_vec(), DropReason::Truncated),
        (
            [b"DATA*".as_slice(), &good[5..]].concat(),
            DropReason::BadHeader,
        ),
    ];
    for (bytes, reason) in cases {
        let error = subscription.parse(&bytes, 0).expect_err("dropped");
        assert_eq!(error.reason, reason, "{error}");
    }
    // A NaN anywhere drops the whole datagram: the frame is not completed by it.
    pairs[2].1 = f32::NAN;
    let error = subscription
        .parse(&rref_reply(b',', &pairs), 0)
        .expect_err("dropped");
    assert_eq!(error.reason, DropReason::NonFinite);
    assert!(error.detail.contains("g_side"), "{}", error.detail);
    // A load no aircraft pulls is out of range.
    pairs[2].1 = 0.0;
    pairs[0].1 = 40.0;
    let error = subscription
        .parse(&rref_reply(b',', &pairs), 0)
        .expect_err("dropped");
    assert_eq!(error.reason, DropReason::OutOfRange);
}

fn sample(fx: f64) -> AircraftMotion {
    AircraftMotion {
        specific_force_body_mps2: [fx, 0.0, -G],
        ..AircraftMotion::default()
    }
}

const MS: u64 = 1_000_000;

#[test]
fn a_frozen_stream_is_a_pause_after_the_freeze_time() {
    let mut detector = PauseDetector::new(0.5);
    let mut states = Vec::new();
    // 1 s of running motion, 1 s frozen, then running again, at 50 Hz.
    for k in 0..150u64 {
        let fx = if (50..100).contains(&k) {
            0.98
        } else {
            k as f64 * 0.02
        };
        let mut motion = sample(fx);
        detector.mark(&mut motion, None, k * 20 * MS);
        states.push(motion.paused());
    }
    assert!(states[..50].iter().all(|paused| !paused));
    // Frozen from the sample at k = 49 (0.98): paused once 0.5 s have passed.
    assert!(states[50..74].iter().all(|paused| !paused));
    assert!(states[74..100].iter().all(|paused| *paused));
    assert!(states[100..].iter().all(|paused| !paused));
}

#[test]
fn simulation_time_standing_still_is_a_pause_too() {
    let mut detector = PauseDetector::new(0.2);
    let mut paused = Vec::new();
    for k in 0..40u64 {
        // The values change (noise), but the simulation time stops at k = 10.
        let mut motion = sample(k as f64 * 1e-3);
        let sim_time_ns = k.min(10) * 20 * MS;
        detector.mark(&mut motion, Some(sim_time_ns), k * 20 * MS);
        paused.push(motion.paused());
    }
    assert!(paused[..20].iter().all(|p| !p));
    assert!(paused[20..].iter().all(|p| *p));
}
