//! Native bincode AircraftMotion: never panics; accepted samples re-encode to the
//! same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(motion) = ipc::wire::parse_native(bytes) {
        assert!(
            motion
                .specific_force_body_mps2
                .iter()
                .all(|v| v.is_finite())
        );
        let encoded = ipc::wire::encode_native(&motion).expect("accepted motion encodes");
        assert_eq!(encoded.as_slice(), bytes);
    }
});
