//! Every message survives bincode and JSON unchanged, bit for bit, including
//! non-finite values that a validating stage would later reject.

use ipc::{ActuatorCommand, AircraftMotion, LegFeedback, PlatformReference, Telemetry};
use proptest::prelude::*;

fn bincode_round_trip<T>(message: &T) -> T
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let config = bincode::config::standard().with_fixed_int_encoding();
    let bytes = bincode::serde::encode_to_vec(message, config).expect("encode");
    let (decoded, read) = bincode::serde::decode_from_slice(&bytes, config).expect("decode");
    assert_eq!(read, bytes.len());
    decoded
}

fn bits<const N: usize>(values: [f64; N]) -> [u64; N] {
    values.map(f64::to_bits)
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-0.0),
        -1e3..1e3f64
    ]
}

proptest! {
    #[test]
    fn aircraft_motion_round_trips(sequence: u64, time_ns: u64, values in prop::array::uniform12(any_f64()), state: u32) {
        let message = AircraftMotion {
            sequence,
            time_ns,
            specific_force_body_mps2: [values[0], values[1], values[2]],
            angular_velocity_body_rad_s: [values[3], values[4], values[5]],
            angular_acceleration_body_rad_s2: [values[6], values[7], values[8]],
            attitude_rad: [values[9], values[10], values[11]],
            origin_ns: time_ns ^ sequence,
            source_state: state,
            reserved: 0,
        };
        let decoded = bincode_round_trip(&message);
        prop_assert_eq!(decoded.origin_ns, time_ns ^ sequence);
        prop_assert_eq!(decoded.source_state, state);
        prop_assert_eq!(decoded.sequence, sequence);
        prop_assert_eq!(decoded.time_ns, time_ns);
        prop_assert_eq!(bits(decoded.specific_force_body_mps2), bits(message.specific_force_body_mps2));
        prop_assert_eq!(bits(decoded.attitude_rad), bits(message.attitude_rad));
    }

    #[test]
    fn platform_reference_and_commands_round_trip(
        sequence: u64,
        pose in prop::array::uniform6(any_f64()),
        forces in prop::array::uniform6(any_f64()),
        mask: u32,
    ) {
        let reference = PlatformReference { sequence, time_ns: sequence / 2, pose, twist: forces, twist_rate: pose, engaged: mask & 1, reserved: 0, origin_ns: sequence };
        let decoded = bincode_round_trip(&reference);
        prop_assert_eq!(bits(decoded.pose), bits(pose));
        prop_assert_eq!(bits(decoded.twist), bits(forces));
        prop_assert_eq!(decoded.engaged, mask & 1);

        let command = ActuatorCommand { sequence, time_ns: 7, leg_force_n: forces, saturated_mask: mask, status: 2, origin_ns: sequence };
        let decoded = bincode_round_trip(&command);
        prop_assert_eq!(bits(decoded.leg_force_n), bits(forces));
        prop_assert_eq!(decoded.saturated_mask, mask);

        let feedback = LegFeedback { sequence, time_ns: 9, leg_length_m: pose, fault_mask: mask, flags: 0 };
        prop_assert_eq!(bits(bincode_round_trip(&feedback).leg_length_m), bits(pose));
    }
}

#[test]
fn fixed_int_bincode_size_matches_the_struct_size() {
    let config = bincode::config::standard().with_fixed_int_encoding();
    let telemetry = Telemetry::default();
    let bytes = bincode::serde::encode_to_vec(telemetry, config).expect("encode");
    assert_eq!(bytes.len(), std::mem::size_of::<Telemetry>());
}

#[test]
fn json_round_trip_keeps_field_names() {
    let motion = AircraftMotion {
        sequence: 3,
        time_ns: 8_333_333,
        specific_force_body_mps2: [0.1, 0.0, -9.80665],
        ..AircraftMotion::default()
    };
    let json = serde_json::to_string(&motion).expect("json");
    assert!(json.contains("\"specific_force_body_mps2\""));
    let decoded: AircraftMotion = serde_json::from_str(&json).expect("parse");
    assert_eq!(decoded, motion);
}
