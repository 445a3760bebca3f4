//! Run logs: reading any bytes frame by frame ends in frames or an error, never
//! a panic or an allocation beyond the format's block limit.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(mut reader) = ipc::recording::RecordingReader::open(bytes) {
        while let Ok(Some(_)) = reader.next_frame() {}
    }
});
