//! Native bincode AircraftMotion: never panics; accepted samples re-encode to the
//! same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(motion) = ipc::wire::parse_native(bytes) {
        motioncue_fuzz::assert_finite(&motion);
        let encoded = ipc::wire::encode_native(&motion).expect("accepted motion encodes");
        assert_eq!(encoded.as_slice(), bytes);
    }
});
