#![no_main]
//! Fuzz target: script (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = kaspar_teach::run::driver::Script::from_ron(&String::from_utf8_lossy(data));
});
