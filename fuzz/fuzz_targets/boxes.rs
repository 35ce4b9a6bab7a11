#![no_main]
//! Fuzz target: boxes (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = ron::from_str::<kaspar_teach::buttons::BoxRegistry>(&String::from_utf8_lossy(data));
});
