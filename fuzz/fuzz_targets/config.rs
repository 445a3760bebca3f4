//! Config TOML: reading and validating every table of a config file, and
//! building the washout on what passes, never panics, whatever the text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Ok(loaded) = pipeline::config::load_text(text, "the fuzzer's input") else {
        return;
    };
    let _ = cueing::Washout::new(&loaded.washout, &loaded.model);
});
