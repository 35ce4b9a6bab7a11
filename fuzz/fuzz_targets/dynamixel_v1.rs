#![no_main]
//! Fuzz target: dynamixel v1 (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = kaspar_teach::robot::dynamixel::decode_v1(data);
});
