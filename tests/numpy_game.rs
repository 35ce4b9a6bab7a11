//! The NumPy version of the Monte Carlo's game (tools/numpy_simulate.py, what the speed of `simulate` is
//! compared with) plays the same game: its statistics agree with `simulate`'s to the sampling error. Each is
//! drawn from its own random numbers, so the check is statistical: every difference within 4.5 standard
//! errors (a false alarm about once in 150 000 checks).

mod common;

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// Debian's Python (python3-numpy) where it is, else the one on the path.
fn python() -> Command {
    let debian = Path::new("/usr/bin/python3");
    Command::new(if debian.exists() {
        debian.as_os_str()
    } else {
        std::ffi::OsStr::new("python3")
    })
}

fn json(out: &std::process::Output, what: &str) -> Value {
    assert!(
        out.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{what}: {e}"))
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut v = v;
    for key in path {
        v = &v[*key];
    }
    v.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number: {v}"))
}

/// Two proportions (`a` of `n`, `b` of `m`) within 4.5 standard errors.
fn same_rate(what: &str, a: f64, n: f64, b: f64, m: f64) {
    let (p, q) = (a / n, b / m);
    let pooled = (a + b) / (n + m);
    if pooled == 0.0 || pooled == 1.0 {
        // never, or always, in both
        assert_eq!(p, q, "{what}");
        return;
    }
    let se = (pooled * (1.0 - pooled) * (1.0 / n + 1.0 / m)).sqrt();
    let z = (p - q) / se;
    assert!(z.abs() < 4.5, "{what}: {p:.5} vs {q:.5} (z = {z:.2})");
}

/// Two means (with their standard deviations and counts) within 4.5 standard errors.
fn same_mean(what: &str, (a, sa, n): (f64, f64, f64), (b, sb, m): (f64, f64, f64)) {
    let se = (sa * sa / n + sb * sb / m).sqrt().max(1e-12);
    let z = (a - b) / se;
    assert!(z.abs() < 4.5, "{what}: {a:.5} vs {b:.5} (z = {z:.2})");
}

#[test]
fn the_numpy_version_plays_the_same_game_as_simulate_to_the_sampling_error() {
    let groups = "100000";
    let rust = json(
        &common::bin()
            .args(["simulate", "--groups", groups, "--seed", "11", "--json"])
            .output()
            .unwrap(),
        "simulate",
    );
    let numpy = json(
        &python()
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/numpy_simulate.py"))
            .args(["--groups", groups, "--seed", "11"])
            .output()
            .expect("python3 with NumPy (python3-numpy)"),
        "tools/numpy_simulate.py",
    );
    let problems = (num(&rust, &["problems"]), num(&numpy, &["problems"]));
    assert_eq!(problems.0, 300_000.0);
    assert_eq!(problems.0, problems.1);
    let trials = (num(&rust, &["trials"]), num(&numpy, &["trials"]));
    let tpp = |v: &Value, p: f64| {
        (
            num(v, &["trials_per_problem", "mean"]),
            num(v, &["trials_per_problem", "sd"]),
            p,
        )
    };
    same_mean(
        "trials per problem",
        tpp(&rust, problems.0),
        tpp(&numpy, problems.1),
    );
    for key in ["perseverative_errors", "win_shifts"] {
        same_rate(
            key,
            num(&rust, &[key]),
            trials.0,
            num(&numpy, &[key]),
            trials.1,
        );
    }
    for key in ["false_positives", "false_negatives"] {
        same_rate(
            key,
            num(&rust, &["incorrect_feedback", key]),
            trials.0,
            num(&numpy, &["incorrect_feedback", key]),
            trials.1,
        );
    }
    for key in ["lucky_first_guesses", "solved"] {
        same_rate(
            key,
            num(&rust, &[key]),
            problems.0,
            num(&numpy, &[key]),
            problems.1,
        );
    }
    let fe = |v: &Value, p: f64| {
        (
            num(v, &["final_entropy", "mean"]),
            num(v, &["final_entropy", "sd"]),
            p,
        )
    };
    same_mean(
        "final entropy",
        fe(&rust, problems.0),
        fe(&numpy, problems.1),
    );
    // the paper's Fig. 5: the entropy before each of the first trials of a problem
    for t in 0..7 {
        let at = |v: &Value| {
            let e = &v["entropy_by_trial"][t];
            (num(e, &["mean"]), num(e, &["sd"]), num(e, &["n"]))
        };
        let (r, p) = (at(&rust), at(&numpy));
        if t == 0 {
            // every first guess is made from the flat row
            assert!((r.0 - p.0).abs() < 1e-9, "{r:?} vs {p:?}");
        } else {
            same_rate(
                &format!("problems reaching trial {}", t + 1),
                r.2,
                problems.0,
                p.2,
                problems.1,
            );
            same_mean(&format!("entropy before trial {}", t + 1), r, p);
        }
    }
}
