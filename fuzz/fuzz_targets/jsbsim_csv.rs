//! JSBSim socket CSV: a stream of datagrams split at 0xff bytes through one
//! parser, so label lines and data lines mix. Never panics; accepted samples are finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let mut parser = ipc::wire::JsbsimCsv::new();
    for datagram in bytes.split(|byte| *byte == 0xff) {
        if let Ok(Some(motion)) = parser.parse(datagram) {
            motioncue_fuzz::assert_finite(&motion);
        }
    }
});
