//! FlightGear FGNetFDM v24: never panics; whatever it accepts is finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(motion) = ipc::wire::parse_flightgear(bytes, 0) {
        assert_eq!(bytes.len(), 408);
        motioncue_fuzz::assert_finite(&motion);
    }
});
