#![no_main]
//! Fuzz target: body (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = kaspar_teach::robot::body::BodyConfig::from_ron(&String::from_utf8_lossy(data));
});
