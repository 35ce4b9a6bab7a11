#![no_main]
//! Fuzz target: hid report (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if data.len() < 3 {
        return;
    }
    let (a, rest) = data.split_at(data.len() / 3);
    let (b, c) = rest.split_at(rest.len() / 2);
    for m in [
        kaspar_teach::buttons::learn_mapping(Some(a), b, c),
        kaspar_teach::buttons::learn_mapping(None, b, c),
        kaspar_teach::buttons::learn_stop_switch(a, b),
    ]
    .into_iter()
    .flatten()
    {
        let _ = kaspar_teach::buttons::parse_report(&m, c);
    }
});
