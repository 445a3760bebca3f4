//! Every input format: a good datagram parses to the right SI motion, and a corpus
//! of bad ones (truncated, wrong version, NaN, oversized, garbage) is dropped with
//! the right reason. Arbitrary bytes never panic.

use ipc::AircraftMotion;
use ipc::wire::{
    DropCounters, DropReason, FLIGHTGEAR_SIZE, JsbsimCsv, encode_native, parse_flightgear,
    parse_native, parse_xplane,
};
use proptest::prelude::*;

const G: f64 = 9.80665;

fn xplane(groups: &[(i32, [f32; 8])]) -> Vec<u8> {
    let mut bytes = b"DATA*".to_vec();
    for (group, values) in groups {
        bytes.extend_from_slice(&group.to_le_bytes());
        for value in values {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    bytes
}

fn level_xplane() -> Vec<u8> {
    xplane(&[
        (4, [0.2, 0.0, 1.0, 0.1, -0.05, 0.0, 0.0, 0.0]),
        (16, [0.02, 0.01, -0.03, 0.0, 0.0, 0.0, 0.0, 0.0]),
        (17, [2.0, -5.0, 90.0, 88.0, 0.0, 0.0, 0.0, 0.0]),
        (3, [120.0; 8]),
    ])
}

#[test]
fn xplane_data_converts_g_and_degrees() {
    let motion = parse_xplane(&level_xplane(), 5).expect("parses");
    let [fx, fy, fz] = motion.specific_force_body_mps2;
    assert!((fx - 0.1 * G).abs() < 1e-5 && (fy + 0.05 * G).abs() < 1e-5 && (fz + G).abs() < 1e-5);
    // Group 16 is Q, P, R; the message is p, q, r.
    let [p, q, r] = motion.angular_velocity_body_rad_s;
    assert!((p - 0.01).abs() < 1e-7 && (q - 0.02).abs() < 1e-7 && (r + 0.03).abs() < 1e-7);
    let [roll, pitch, yaw] = motion.attitude_rad;
    assert!((roll + 5f64.to_radians()).abs() < 1e-6 && (pitch - 2f64.to_radians()).abs() < 1e-6);
    assert!((yaw - 90f64.to_radians()).abs() < 1e-6);
    assert_eq!(motion.time_ns, 5);
}

#[test]
fn bad_xplane_datagrams_are_dropped_with_a_reason() {
    let good = level_xplane();
    let mut nan = good.clone();
    nan[5 + 4 + 8..5 + 4 + 12].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut huge = good.clone();
    huge[5 + 4 + 8..5 + 4 + 12].copy_from_slice(&1.0e6f32.to_le_bytes());
    let cases: Vec<(Vec<u8>, DropReason)> = vec![
        (good[..40].to_vec(), DropReason::Truncated),
        (b"DAT".to_vec(), DropReason::Truncated),
        (
            [b"XXXX*".as_slice(), &good[5..]].concat(),
            DropReason::BadHeader,
        ),
        (
            xplane(&[(4, [0.0; 8]), (16, [0.0; 8])]),
            DropReason::MissingData,
        ),
        (nan, DropReason::NonFinite),
        (huge, DropReason::OutOfRange),
        (vec![b'D'; 10_000], DropReason::Oversized),
    ];
    let mut counters = DropCounters::default();
    for (bytes, reason) in cases {
        let result = parse_xplane(&bytes, 0);
        counters.count(&result);
        assert_eq!(result.expect_err("dropped").reason, reason);
    }
    counters.count(&parse_xplane(&good, 0));
    assert_eq!(counters.accepted, 1);
    assert_eq!(counters.dropped_total(), 7);
    assert_eq!(counters.dropped_for(DropReason::Truncated), 2);
}

/// A FGNetFDM v24 datagram with the given attitude (rad), Euler rates (rad/s) and
/// pilot accelerations (ft/s^2).
fn flightgear(attitude: [f32; 3], euler_rates: [f32; 3], accel_ft_s2: [f32; 3]) -> Vec<u8> {
    let mut bytes = vec![0u8; FLIGHTGEAR_SIZE];
    bytes[0..4].copy_from_slice(&24u32.to_be_bytes());
    let mut put = |index: usize, value: f32| {
        let offset = 32 + 4 * index;
        bytes[offset..offset + 4].copy_from_slice(&value.to_be_bytes());
    };
    for axis in 0..3 {
        put(1 + axis, attitude[axis]);
        put(6 + axis, euler_rates[axis]);
        put(17 + axis, accel_ft_s2[axis]);
    }
    bytes
}

#[test]
fn flightgear_fdm_converts_feet_and_euler_rates() {
    let bytes = flightgear([0.0, 0.1, 1.0], [0.02, 0.0, 0.05], [1.0, 0.0, -32.174]);
    assert_eq!(
        &bytes[100..104],
        &1.0f32.to_be_bytes(),
        "A_X_pilot sits at byte 100"
    );
    let motion = parse_flightgear(&bytes, 7).expect("parses");
    let [fx, _, fz] = motion.specific_force_body_mps2;
    assert!((fx - 0.3048).abs() < 1e-6 && (fz + 9.8066).abs() < 1e-3);
    // p = phidot - psidot sin(theta), r = psidot cos(theta) at zero roll.
    let [p, q, r] = motion.angular_velocity_body_rad_s;
    assert!((p - (0.02 - 0.05 * 0.1f64.sin())).abs() < 1e-6);
    assert!(q.abs() < 1e-9);
    assert!((r - 0.05 * 0.1f64.cos()).abs() < 1e-6);
}

#[test]
fn bad_flightgear_datagrams_are_dropped_with_a_reason() {
    let good = flightgear([0.0; 3], [0.0; 3], [0.0, 0.0, -32.174]);
    let mut wrong_version = good.clone();
    wrong_version[0..4].copy_from_slice(&23u32.to_be_bytes());
    let mut nan = good.clone();
    nan[100..104].copy_from_slice(&f32::NAN.to_be_bytes());
    let cases = [
        (good[..200].to_vec(), DropReason::Truncated),
        (wrong_version.clone(), DropReason::WrongVersion),
        (wrong_version[..100].to_vec(), DropReason::WrongVersion),
        (nan, DropReason::NonFinite),
        ([good.as_slice(), &[0u8; 8]].concat(), DropReason::Oversized),
    ];
    for (bytes, reason) in cases {
        assert_eq!(
            parse_flightgear(&bytes, 0).expect_err("dropped").reason,
            reason
        );
    }
}

#[test]
fn jsbsim_csv_learns_its_labels_then_reads_lines() {
    let mut parser = JsbsimCsv::new();
    assert_eq!(
        parser.parse(b"0.1,1,2,3").unwrap_err().reason,
        DropReason::BadHeader
    );
    let header = b"<LABELS>,Time,velocities/p-rad_sec,velocities/q-rad_sec,velocities/r-rad_sec,accelerations/a-pilot-x-ft_sec2,accelerations/a-pilot-y-ft_sec2,accelerations/a-pilot-z-ft_sec2";
    assert_eq!(parser.parse(header), Ok(None));
    let motion = parser
        .parse(b"1.5, 0.01, 0.02, 0.03, 3.2808399, 0, -32.174\n")
        .expect("parses")
        .expect("a sample");
    assert_eq!(motion.time_ns, 1_500_000_000);
    assert!((motion.specific_force_body_mps2[0] - 1.0).abs() < 1e-6);
    assert_eq!(motion.angular_velocity_body_rad_s, [0.01, 0.02, 0.03]);
    assert_eq!(
        parser.parse(b"1.6,0.01").unwrap_err().reason,
        DropReason::Truncated
    );
    assert_eq!(
        parser.parse(b"1.6,x,0,0,0,0,0").unwrap_err().reason,
        DropReason::Malformed
    );
    assert_eq!(
        parser.parse(b"1.6,nan,0,0,0,0,-32").unwrap_err().reason,
        DropReason::NonFinite
    );
    assert_eq!(
        parser.parse(&[0xff, 0xfe]).unwrap_err().reason,
        DropReason::Malformed
    );

    // What JSBSim 1.3.3's SOCKET output really sends: an empty first label and
    // spaces for the underscores of the property names.
    let mut real = JsbsimCsv::new();
    let labels = b"<LABELS> ,Time,a-pilot-x-ft sec2,a-pilot-y-ft sec2,a-pilot-z-ft sec2,p-rad sec,q-rad sec,r-rad sec\n";
    assert_eq!(real.parse(labels), Ok(None));
    let motion = real
        .parse(b"  0.01666667,   -0.377584,    2.222404,   -32.91055, 0.004165313, 0.001600845,-4.234253e-10\n")
        .expect("parses")
        .expect("a sample");
    assert!((motion.specific_force_body_mps2[2] - -32.91055 * 0.3048).abs() < 1e-9);
    assert_eq!(motion.angular_velocity_body_rad_s[0], 0.004165313);

    let mut other = JsbsimCsv::new();
    assert_eq!(
        other
            .parse(b"<LABELS>,Time,velocities/p-rad_sec")
            .unwrap_err()
            .reason,
        DropReason::MissingData
    );
}

#[test]
fn native_datagrams_round_trip_and_bad_ones_drop() {
    let motion = AircraftMotion {
        sequence: 9,
        time_ns: 123,
        specific_force_body_mps2: [0.5, -0.2, -9.8],
        angular_velocity_body_rad_s: [0.01, 0.0, -0.02],
        angular_acceleration_body_rad_s2: [0.0; 3],
        attitude_rad: [0.0, 0.05, 1.0],
        origin_ns: 0,
    };
    let bytes = encode_native(&motion).expect("encodes");
    assert_eq!(parse_native(&bytes), Ok(motion));
    assert_eq!(
        parse_native(&bytes[..50]).unwrap_err().reason,
        DropReason::Truncated
    );
    assert_eq!(
        parse_native(&[bytes.as_slice(), &[0]].concat())
            .unwrap_err()
            .reason,
        DropReason::Oversized
    );
    let mut nan = motion;
    nan.angular_velocity_body_rad_s[1] = f64::NAN;
    let bytes = encode_native(&nan).expect("encodes");
    assert_eq!(
        parse_native(&bytes).unwrap_err().reason,
        DropReason::NonFinite
    );
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..1200)) {
        let _ = parse_xplane(&bytes, 0);
        let _ = parse_flightgear(&bytes, 0);
        let _ = parse_native(&bytes);
        let mut parser = JsbsimCsv::new();
        let _ = parser.parse(&bytes);
        let _ = parser.parse(b"<LABELS>,Time,a-pilot-x-ft_sec2,a-pilot-y-ft_sec2,a-pilot-z-ft_sec2,p-rad_sec,q-rad_sec,r-rad_sec");
        let _ = parser.parse(&bytes);
    }

    /// Accepted motion is always finite and in range, whatever the floats say.
    #[test]
    fn accepted_xplane_motion_is_finite(values in prop::array::uniform24(any::<f32>())) {
        let group = |offset: usize| -> [f32; 8] { std::array::from_fn(|i| values[offset + i]) };
        let bytes = xplane(&[(4, group(0)), (16, group(8)), (17, group(16))]);
        if let Ok(motion) = parse_xplane(&bytes, 0) {
            prop_assert!(motion.specific_force_body_mps2.iter().all(|v| v.is_finite() && v.abs() <= 20.0 * G));
        }
    }
}
