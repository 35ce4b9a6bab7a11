//! Every number of the project's own files (the default configuration, the shipped bodies), replaced in turn
//! by each of the numbers that once slipped through validation and panicked a session (1e-320, 1e308, 2^64,
//! -0.0, NaN, inf), is given to the binary by the cheapest command that reads the file: it exits with status
//! 2, names the file and the field (and says where), and never panics; -0.0 is taken exactly where 0 is. The
//! script and the questionnaire hold no number, so each of their strings is replaced by those numbers
//! instead: refused with status 2, naming the file and the line and column. A session then plays with every
//! 0 of the files written -0, to the end.

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use kaspar_teach::config::Config;
use kaspar_teach::robot::body::BodyConfig;

/// The numbers each value is replaced by.
const EXTREMES: [&str; 6] = [
    "1e-320",
    "1e308",
    "18446744073709551616",
    "-0.0",
    "NaN",
    "inf",
];

#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    Config,
    Body,
    Script,
    Questionnaire,
}

/// A token of a RON text: where it is, and what it is.
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Number,
    Str,
    Ident,
    Punct(u8),
}

/// The tokens of a RON text (comments skipped), with their byte ranges.
fn tokens(text: &str) -> Vec<(Tok, std::ops::Range<usize>)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let start = i;
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let tok = if c == b'"' {
            i += 1;
            while b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            Tok::Str
        } else if c.is_ascii_digit() || c == b'-' || c == b'+' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b"._+-".contains(&b[i])) {
                i += 1;
            }
            Tok::Number
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            Tok::Ident
        } else {
            i += 1;
            Tok::Punct(c)
        };
        out.push((tok, start..i));
    }
    out
}

/// The name of the field the token at `k` is the value (or a tuple's element) of: the identifier or the
/// map key before the nearest colon, outside the elements before it.
fn field_of(text: &str, toks: &[(Tok, std::ops::Range<usize>)], k: usize) -> String {
    let mut depth = 0i32;
    for j in (0..k).rev() {
        match toks[j].0 {
            Tok::Punct(b')' | b']' | b'}') => depth += 1,
            Tok::Punct(b'(' | b'[' | b'{') => depth -= 1,
            Tok::Punct(b':') if depth <= 0 && j > 0 => {
                return text[toks[j - 1].1.clone()].trim_matches('"').to_string();
            }
            _ => {}
        }
    }
    panic!("no field before {}", &text[toks[k].1.clone()])
}

/// One mutated copy: the file's text with one value replaced, and what it is about.
struct Case {
    kind: Kind,
    file: &'static str,
    text: String,
    field: String,
    value: &'static str,
    /// The binary must take it (a -0.0 where 0 is valid).
    taken: bool,
}

/// Whether the library takes `text` as a file of `kind` (the oracle for -0.0: taken exactly where 0.0 is).
fn library_takes(kind: Kind, text: &str) -> bool {
    match kind {
        Kind::Config => Config::from_ron(text).is_ok(),
        Kind::Body => BodyConfig::from_ron(text)
            .and_then(|b| b.check_against(&Config::default()))
            .is_ok(),
        Kind::Script | Kind::Questionnaire => false,
    }
}

/// Every value of the kind `what` in `text` replaced: the first of each field name (`speed_limit_deg_s`,
/// `hold_s`, a pose's `TORSO`) by each extreme number, and each later one by the next extreme in turn, so
/// that every value meets one of them and every field all of them, in a few hundred runs of the binary.
fn cases(kind: Kind, file: &'static str, text: &str, what: &Tok) -> Vec<Case> {
    let toks = tokens(text);
    let mut out = Vec::new();
    let mut seen = std::collections::HashMap::<String, usize>::new();
    for (k, (tok, range)) in toks.iter().enumerate() {
        if tok != what {
            continue;
        }
        let field = field_of(text, &toks, k);
        let with = |v: &str| format!("{}{v}{}", &text[..range.start], &text[range.end..]);
        let n = seen.entry(field.clone()).or_default();
        let values = if *n == 0 {
            &EXTREMES[..]
        } else {
            std::slice::from_ref(&EXTREMES[*n % EXTREMES.len()])
        };
        *n += 1;
        for &value in values {
            let taken = value == "-0.0" && library_takes(kind, &with("0.0"));
            out.push(Case {
                kind,
                file,
                text: with(value),
                field: field.clone(),
                value,
                taken,
            });
        }
    }
    out
}

fn has_line_col(err: &str) -> bool {
    let b = err.as_bytes();
    (1..b.len().saturating_sub(1))
        .any(|i| b[i] == b':' && b[i - 1].is_ascii_digit() && b[i + 1].is_ascii_digit())
}

/// Runs one case through the binary in `dir`; returns what is wrong, if anything.
fn run(case: &Case, dir: &Path) -> Option<String> {
    let path = dir.join(case.file);
    std::fs::write(&path, &case.text).unwrap();
    let f = path.to_str().unwrap();
    let args: Vec<&str> = match case.kind {
        Kind::Config => vec!["--config", f, "phrases"],
        // `--children none` without a broker is refused after the body is read and checked, before any
        // session: the cheapest command that reads a body
        Kind::Body => vec!["headless", "--fast", "--body", f, "--children", "none"],
        Kind::Script => vec!["headless", "--fast", "--script", f, "--children", "none"],
        Kind::Questionnaire => vec!["report", ".", "--questionnaire", f],
    };
    let out = common::bin().args(&args).current_dir(dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let what = format!(
        "{} {} = {} ({}): status {:?}: {err}",
        case.file,
        case.field,
        case.value,
        if case.taken { "taken" } else { "refused" },
        out.status.code()
    );
    if err.contains("panicked") {
        return Some(what);
    }
    let accepted = match case.kind {
        Kind::Config => out.status.success(),
        Kind::Body | Kind::Script => {
            out.status.code() == Some(2) && err.contains("--children none waits for presses")
        }
        Kind::Questionnaire => out.status.code() != Some(2),
    };
    let named = err.contains(case.file) && has_line_col(&err);
    // a string replaced by a number is a syntax error: ron says where, the field is the script's or the
    // questionnaire's own string
    let field_named = matches!(case.kind, Kind::Script | Kind::Questionnaire)
        || err.contains(case.field.as_str());
    let ok = if case.taken {
        accepted
    } else {
        !accepted && out.status.code() == Some(2) && named && field_named
    };
    (!ok).then_some(what)
}

/// Runs the cases on every core, each worker in its own folder; returns the failures.
fn run_all(cases: &[Case]) -> Vec<String> {
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism().map_or(2, std::num::NonZero::get);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let dir = tempfile::tempdir().unwrap();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = cases.get(i) else { break };
                    if let Some(f) = run(case, dir.path()) {
                        failures.lock().unwrap().push(f);
                    }
                }
                // nothing but the mutated files was written
                let left: Vec<_> = std::fs::read_dir(dir.path())
                    .unwrap()
                    .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .filter(|n| !cases.iter().any(|c| c.file == n))
                    .collect();
                assert!(left.is_empty(), "{left:?} created");
            });
        }
    });
    failures.into_inner().unwrap()
}

fn report(failures: &[String], total: usize) {
    assert!(
        failures.is_empty(),
        "{} of {total} cases failed:\n{}",
        failures.len(),
        failures[..failures.len().min(20)].join("\n")
    );
}

/// The shipped files: the default configuration and both bodies.
fn numbers() -> Vec<Case> {
    let mut all = cases(
        Kind::Config,
        "config.ron",
        kaspar_teach::config::DEFAULT_CONFIG_RON,
        &Tok::Number,
    );
    for (file, text) in [
        ("kaspar-1c.ron", kaspar_teach::robot::body::KASPAR_1C_RON),
        ("kaspar-3.ron", kaspar_teach::robot::body::KASPAR_3_RON),
    ] {
        all.extend(cases(Kind::Body, file, text, &Tok::Number));
    }
    all
}

#[test]
fn every_number_of_the_shipped_files_is_bounded_when_the_binary_reads_it() {
    let all = numbers();
    // 18 numbers of 15 fields in the configuration, 163 of 24 in Kaspar 1C, 188 of 29 in Kaspar 3
    let count = |file: &str| all.iter().filter(|c| c.file == file).count();
    assert_eq!(
        (
            count("config.ron"),
            count("kaspar-1c.ron"),
            count("kaspar-3.ron")
        ),
        (15 * 6 + 3, 24 * 6 + 139, 29 * 6 + 159)
    );
    // -0 is taken where 0 is: in most angles and every zero hold, never in a count, an id or a speed
    assert!(all.iter().any(|c| c.taken));
    assert!(
        all.iter()
            .filter(|c| c.taken)
            .all(|c| !["id", "baud", "locations", "speed_limit_deg_s"].contains(&c.field.as_str()))
    );
    report(&run_all(&all), all.len());
}

#[test]
fn numbers_where_the_script_and_the_questionnaire_have_strings_are_refused() {
    let table1 = std::fs::read_to_string(common::data("table1.ron")).unwrap();
    let questionnaire = ron::ser::to_string_pretty(
        &kaspar_teach::questionnaire::Questionnaire::default(),
        ron::ser::PrettyConfig::default(),
    )
    .unwrap();
    let mut all = cases(Kind::Script, "table1.ron", &table1, &Tok::Str);
    all.extend(cases(
        Kind::Questionnaire,
        "questionnaire.ron",
        &questionnaire,
        &Tok::Str,
    ));
    // 10 strings of 2 fields in the script, 25 of 4 in the questionnaire
    assert_eq!(all.len(), 2 * 6 + 8 + 4 * 6 + 21);
    // neither holds a number of its own
    assert!(!tokens(&table1).iter().any(|t| t.0 == Tok::Number));
    assert!(!tokens(&questionnaire).iter().any(|t| t.0 == Tok::Number));
    report(&run_all(&all), all.len());
}

/// With every 0 of the shipped files written -0 (which each takes as 0), whole sessions play to their end.
#[test]
fn sessions_play_with_every_zero_written_minus_zero() {
    let minus_zero = |text: &str| {
        let toks = tokens(text);
        let mut out = text.to_string();
        for (_, r) in toks
            .iter()
            .rev()
            .filter(|(t, r)| *t == Tok::Number && &text[r.clone()] == "0.0")
        {
            out.replace_range(r.clone(), "-0.0");
        }
        out
    };
    let dir = tempfile::tempdir().unwrap();
    let config = minus_zero(kaspar_teach::config::DEFAULT_CONFIG_RON);
    assert_eq!(Config::from_ron(&config).unwrap(), Config::default());
    std::fs::write(dir.path().join("config.ron"), &config).unwrap();
    for (file, text) in [
        ("kaspar-1c.ron", kaspar_teach::robot::body::KASPAR_1C_RON),
        ("kaspar-3.ron", kaspar_teach::robot::body::KASPAR_3_RON),
    ] {
        let body = minus_zero(text);
        assert!(body.matches("-0.0").count() > 40, "{file}");
        BodyConfig::from_ron(&body).unwrap();
        std::fs::write(dir.path().join(file), &body).unwrap();
        let out = common::run(
            &[
                "headless",
                "--fast",
                "--seed",
                "4",
                "--config",
                "config.ron",
                "--body",
                file,
            ],
            dir.path(),
        );
        assert!(common::stdout(&out).contains("sessions/"), "{file}");
    }
}
