//! FlightGear, JSBSim CSV and native: a good datagram parses to the right SI
//! motion, and a corpus of bad ones (truncated, wrong version, NaN, oversized,
//! garbage) is dropped with the right reason. Arbitrary bytes never panic in any
//! parser (X-Plane's own tests are in `xplane.rs`).

use ipc::AircraftMotion;
use ipc::wire::{
    DataLayout, DropReason, FLIGHTGEAR_SIZE, JsbsimCsv, RrefSubscription, encode_native,
    parse_flightgear, parse_native, parse_xplane,
};
use proptest::prelude::*;

const G: f64 = 9.80665;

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
        attitude_rad: [0.0, 0.05, 1.0],
        source_state: 1,
        ..AircraftMotion::default()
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

/// A native datagram laid out as docs/sources.md documents it (what the Python
/// example sends with `struct.pack("<QQ12dQ", ...)` and, optionally, `"<II"`):
/// sequence, time_ns, specific force, angular velocity, angular acceleration,
/// attitude, origin_ns, then source_state and reserved.
fn documented_native(values: [f64; 12], state: Option<u32>) -> Vec<u8> {
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&4u64.to_le_bytes());
    bytes.extend_from_slice(&250_000_000u64.to_le_bytes());
    for value in values {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    bytes.extend_from_slice(&0u64.to_le_bytes());
    if let Some(state) = state {
        bytes.extend_from_slice(&state.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
    }
    bytes
}

#[test]
fn native_datagrams_in_the_documented_layout_parse() {
    let values = [
        1.5, -0.3, -9.7, 0.02, -0.01, 0.005, 0.0, 0.0, 0.0, 0.01, 0.1, 3.0,
    ];
    let legacy = parse_native(&documented_native(values, None)).expect("120 bytes");
    assert_eq!(legacy.sequence, 4);
    assert_eq!(legacy.time_ns, 250_000_000);
    assert_eq!(legacy.specific_force_body_mps2, [1.5, -0.3, -9.7]);
    assert_eq!(legacy.angular_velocity_body_rad_s, [0.02, -0.01, 0.005]);
    assert_eq!(legacy.attitude_rad, [0.01, 0.1, 3.0]);
    assert!(!legacy.paused());
    let paused = parse_native(&documented_native(values, Some(1))).expect("128 bytes");
    assert!(paused.paused());
    assert_eq!(
        paused.specific_force_body_mps2,
        legacy.specific_force_body_mps2
    );
    let error = parse_native(&documented_native(values, Some(7))).expect_err("unknown state");
    assert_eq!(error.reason, DropReason::Malformed);
    assert!(error.detail.contains("source_state 7"), "{}", error.detail);
    let odd = &documented_native(values, Some(0))[..124];
    assert_eq!(parse_native(odd).unwrap_err().reason, DropReason::Truncated);
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..1200)) {
        let _ = parse_xplane(&bytes, DataLayout::QprRadians, 0);
        let _ = parse_xplane(&bytes, DataLayout::PqrDegrees, 0);
        let _ = RrefSubscription::new(0).parse(&bytes, 0);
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
        let mut bytes = b"DATA*".to_vec();
        for (row, chunk) in [4i32, 16, 17].iter().zip(values.chunks(8)) {
            bytes.extend_from_slice(&row.to_le_bytes());
            for value in chunk {
                bytes.extend_from_slice(&value.to_le_bytes());
            }
        }
        for layout in [DataLayout::QprRadians, DataLayout::PqrDegrees] {
            if let Ok(motion) = parse_xplane(&bytes, layout, 0) {
                prop_assert!(motion.specific_force_body_mps2.iter().all(|v| v.is_finite() && v.abs() <= 20.0 * G));
                prop_assert!(motion.angular_velocity_body_rad_s.iter().all(|v| v.is_finite() && v.abs() <= 20.0));
            }
        }
    }
}

#[test]
fn sockets_to_a_local_peer_bind_loopback_and_to_a_remote_one_every_interface() {
    use ipc::wire::local_address_for;
    let bind = |peer: &str| local_address_for(peer.parse().expect("address")).to_string();
    assert_eq!(bind("127.0.0.1:49000"), "127.0.0.1:0");
    assert_eq!(bind("[::1]:991"), "[::1]:0");
    // A Moog base or X-Plane on the network: the route picks the interface.
    assert_eq!(bind("192.168.1.20:991"), "0.0.0.0:0");
    assert_eq!(bind("[fd00::20]:49000"), "[::]:0");
}
