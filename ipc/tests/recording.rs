//! The run log: round trip of every message kind, and clear errors for files that
//! are not logs, are too new, or end mid-frame.

use ipc::recording::{Frame, MAGIC, RecordingError, RecordingReader, RecordingWriter};
use ipc::{ActuatorCommand, AircraftMotion, LegFeedback, PlatformReference, Telemetry};

fn frames() -> Vec<(u64, Frame)> {
    vec![
        (
            0,
            Frame::AircraftMotion(AircraftMotion {
                sequence: 1,
                time_ns: 0,
                specific_force_body_mps2: [0.1, f64::NAN, -9.8],
                ..AircraftMotion::default()
            }),
        ),
        (
            10,
            Frame::PlatformReference(PlatformReference {
                sequence: 2,
                pose: [0.01; 6],
                ..Default::default()
            }),
        ),
        (
            11,
            Frame::ActuatorCommand(ActuatorCommand {
                sequence: 3,
                leg_force_n: [100.0; 6],
                saturated_mask: 5,
                ..Default::default()
            }),
        ),
        (
            12,
            Frame::LegFeedback(LegFeedback {
                sequence: 4,
                leg_length_m: [1.87; 6],
                ..Default::default()
            }),
        ),
        (
            13,
            Frame::Telemetry(Telemetry {
                sequence: 5,
                input_rejected: 9,
                ..Default::default()
            }),
        ),
    ]
}

fn recorded() -> Vec<u8> {
    let mut writer = RecordingWriter::new(Vec::new(), "name = \"test rig\"\n").expect("header");
    for (time_ns, frame) in frames() {
        writer.write(time_ns, &frame).expect("frame");
    }
    writer.finish().expect("flush")
}

#[test]
fn every_kind_round_trips_bit_for_bit() {
    let bytes = recorded();
    assert_eq!(&bytes[..8], &MAGIC);
    let mut reader = RecordingReader::open(bytes.as_slice()).expect("opens");
    assert_eq!(reader.config(), "name = \"test rig\"\n");
    assert_eq!(reader.version(), ipc::recording::FORMAT_VERSION);
    let mut read = Vec::new();
    while let Some(frame) = reader.next_frame().expect("frame") {
        read.push(frame);
    }
    assert_eq!(read.len(), 5);
    for ((time, frame), (expected_time, expected)) in read.iter().zip(frames()) {
        assert_eq!(*time, expected_time);
        match (frame, expected) {
            (Frame::AircraftMotion(a), Frame::AircraftMotion(b)) => {
                assert_eq!(
                    a.specific_force_body_mps2.map(f64::to_bits),
                    b.specific_force_body_mps2.map(f64::to_bits)
                );
            }
            (a, b) => assert_eq!(*a, b),
        }
    }
}

#[test]
fn bad_files_are_clear_errors() {
    assert!(matches!(
        RecordingReader::open(&b"not a log at all, no"[..]),
        Err(RecordingError::BadMagic { .. })
    ));
    assert!(matches!(
        RecordingReader::open(&b""[..]),
        Err(RecordingError::BadMagic { .. })
    ));

    let mut newer = recorded();
    newer[10..12].copy_from_slice(&7u16.to_le_bytes());
    assert!(matches!(
        RecordingReader::open(newer.as_slice()),
        Err(RecordingError::TooNew { needed: 7 })
    ));

    let mut older = recorded();
    older[8..12].copy_from_slice(&[1, 0, 1, 0]);
    assert!(matches!(
        RecordingReader::open(older.as_slice()),
        Err(RecordingError::TooOld { version: 1 })
    ));

    let bytes = recorded();
    let cut = &bytes[..bytes.len() - 5];
    let mut reader = RecordingReader::open(cut).expect("header is whole");
    let mut whole = 0;
    let error = loop {
        match reader.next_frame() {
            Ok(Some(_)) => whole += 1,
            Ok(None) => panic!("a cut file must not end cleanly"),
            Err(error) => break error,
        }
    };
    assert_eq!(whole, 4);
    assert!(
        matches!(error, RecordingError::Truncated { frames: 4, .. }),
        "{error}"
    );
    assert!(error.to_string().contains("4 whole frames"));

    // A frame of an unknown kind, with a checksum that matches it.
    let mut unknown = recorded();
    let first_frame = 20 + "name = \"test rig\"\n".len();
    let length = frame_length(&unknown, first_frame);
    unknown[first_frame] = 99;
    let checksum = crc32(&unknown[first_frame..first_frame + 16 + length]);
    unknown[first_frame + 16 + length..first_frame + 20 + length]
        .copy_from_slice(&checksum.to_le_bytes());
    let mut reader = RecordingReader::open(unknown.as_slice()).expect("header");
    let error = reader.next_frame().unwrap_err();
    assert!(
        error.to_string().contains("unknown frame kind 99"),
        "{error}"
    );
}

/// CRC-32 as zlib and PNG define it (IEEE 802.3, reflected, 0xEDB88320), bit
/// by bit: written from the definition, not from the crate the writer uses.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &byte in bytes {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// The payload length of the frame at `offset`.
fn frame_length(bytes: &[u8], offset: usize) -> usize {
    u32::from_le_bytes(bytes[offset + 12..offset + 16].try_into().expect("4 bytes")) as usize
}

#[test]
fn every_frame_carries_the_crc32_of_its_bytes_and_any_flipped_bit_is_found() {
    // The standard check value of CRC-32 (zlib's crc32 of "123456789").
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    let bytes = recorded();
    let first_frame = 20 + "name = \"test rig\"\n".len();
    let length = frame_length(&bytes, first_frame);
    let end = first_frame + 16 + length;
    let stored = u32::from_le_bytes(bytes[end..end + 4].try_into().expect("4 bytes"));
    assert_eq!(stored, crc32(&bytes[first_frame..end]));
    // Flip one bit anywhere in the first frame: reading it fails, never succeeds
    // with other values.
    for index in first_frame..end + 4 {
        for bit in 0..8 {
            let mut flipped = bytes.clone();
            flipped[index] ^= 1 << bit;
            let mut reader = RecordingReader::open(flipped.as_slice()).expect("header");
            let result = reader.next_frame();
            assert!(
                matches!(
                    result,
                    Err(RecordingError::Corrupt { .. } | RecordingError::Truncated { .. })
                ),
                "byte {index} bit {bit}: {result:?}"
            );
        }
    }
}

/// Format 2, as the golden log and every log before pause handling were written:
/// motion frames of 120 bytes, without `source_state`. They read as running.
#[test]
fn format_2_motion_frames_read_as_a_running_source() {
    let mut bytes = b"MCUELOG\0".to_vec();
    bytes.extend_from_slice(&2u16.to_le_bytes());
    bytes.extend_from_slice(&2u16.to_le_bytes());
    bytes.extend_from_slice(&0u32.to_le_bytes());
    bytes.extend_from_slice(&0u32.to_le_bytes());
    // Frame: kind 1, three zero bytes, time, length, then the 120-byte payload.
    bytes.extend_from_slice(&[1, 0, 0, 0]);
    bytes.extend_from_slice(&5_000_000u64.to_le_bytes());
    bytes.extend_from_slice(&120u32.to_le_bytes());
    bytes.extend_from_slice(&11u64.to_le_bytes());
    bytes.extend_from_slice(&4_000_000u64.to_le_bytes());
    for value in [
        0.5, 0.0, -9.8, 0.01, 0.02, 0.03, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0f64,
    ] {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    bytes.extend_from_slice(&77u64.to_le_bytes());
    let mut reader = RecordingReader::open(bytes.as_slice()).expect("format 2 opens");
    assert_eq!(reader.version(), 2);
    let (time_ns, frame) = reader.next_frame().expect("frame").expect("one");
    assert_eq!(time_ns, 5_000_000);
    let Frame::AircraftMotion(motion) = frame else {
        panic!("{frame:?}");
    };
    assert_eq!(motion.sequence, 11);
    assert_eq!(motion.specific_force_body_mps2, [0.5, 0.0, -9.8]);
    assert_eq!(motion.attitude_rad, [0.0, 0.0, 1.0]);
    assert_eq!(motion.origin_ns, 77);
    assert!(!motion.paused());
    assert!(reader.next_frame().expect("end").is_none());
}
