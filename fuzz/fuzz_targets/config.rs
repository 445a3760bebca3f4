//! Config TOML: parsing and validating the platform, controller and washout
//! tables never panics, whatever the text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Ok(platform) = platform::PlatformConfig::from_toml(text) else {
        return;
    };
    let Ok(model) = platform.validate() else {
        return;
    };
    if let Some(table) = &platform.washout
        && let Ok(washout) = table.clone().try_into::<cueing::WashoutConfig>()
        && washout.validate().is_ok()
    {
        let _ = cueing::Washout::new(&washout, &model);
    }
});
