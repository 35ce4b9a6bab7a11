#![no_main]
//! Fuzz target: maestro (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = kaspar_teach::robot::maestro::decode(data);
});
