//! X-Plane DATA: never panics; whatever it accepts is finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(motion) = ipc::wire::parse_xplane(bytes, 0) {
        motioncue_fuzz::assert_finite(&motion);
    }
});
