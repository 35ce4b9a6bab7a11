#![no_main]
//! Fuzz target: keymap (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = kaspar_teach::buttons::keymap::KeyMap::parse(&String::from_utf8_lossy(data));
});
