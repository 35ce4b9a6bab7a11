#![no_main]
//! Fuzz target: timeline (see tests/parsers.rs for the same parser on stable).

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("kaspar-teach-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("t.ron");
    if std::fs::write(&path, data).is_ok()
        && let Ok(rec) = kaspar_teach::timeline::read_timeline(&path)
    {
        let _ = kaspar_teach::review::analysis::Analysis::new(vec![rec]);
    }
});
