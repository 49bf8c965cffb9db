#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = bracing::fuzz::scenario_toml(data);
});
