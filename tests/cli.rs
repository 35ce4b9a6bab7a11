//! The command line as scripts and researchers call it: `simulate`, `headless`, `stats`, `export`.

mod common;

use common::*;
use std::path::Path;
use std::time::{Duration, Instant};

#[test]
fn table_1_replayed_through_a_script() {
    let dir = tempfile::tempdir().unwrap();
    let script = data("table1.ron");
    let out = run(
        &[
            "headless",
            "--script",
            script.to_str().unwrap(),
            "--fast",
            "--seed",
            "1",
            "--out",
            "t1.ron",
        ],
        dir.path(),
    );
    assert_eq!(stdout(&out).trim(), "t1.ron");
    let csv = stdout(&run(
        &["export", "t1.ron", "--format", "trials-csv"],
        dir.path(),
    ));
    let (header, rows) = csv_rows(&csv);
    assert_eq!(
        header,
        [
            "session",
            "round",
            "problem",
            "location",
            "trial",
            "true_toy",
            "guess",
            "overridden",
            "feedback",
            "entropy_bits",
            "p_guess",
            "phrase",
            "q_monkey",
            "q_tiger",
            "q_cat",
            "q_elephant",
            "q_pig",
            "q_dog"
        ]
    );
    assert_eq!(rows.len(), 7, "{csv}");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let guesses: Vec<&str> = rows.iter().map(|r| r[col("guess")].as_str()).collect();
    assert_eq!(
        guesses,
        ["pig", "tiger", "tiger", "elephant", "dog", "cat", "cat"]
    );
    let feedback: Vec<&str> = rows.iter().map(|r| r[col("feedback")].as_str()).collect();
    assert_eq!(feedback, ["-1", "1", "-1", "-1", "-1", "1", "1"]);
    let trial: Vec<&str> = rows.iter().map(|r| r[col("trial")].as_str()).collect();
    assert_eq!(trial, ["1", "2", "3", "4", "5", "6", "7"]);
    assert!(rows.iter().all(|r| r[col("true_toy")] == "cat"));
    assert_eq!(rows[2][col("phrase")], "I think I know the answer.");
    assert_eq!(rows[3][col("phrase")], "I have no idea.");
    assert_eq!(rows[5][col("phrase")], "I am not entirely sure.");
    assert_eq!(rows[0][col("entropy_bits")], "2.584963");
    // Eq. 1 with alpha 0.6 from zero: red gives -0.6; the false green then red leaves tiger at -0.36
    assert_eq!(rows[0][col("q_pig")], "-0.600000");
    assert_eq!(rows[2][col("q_tiger")], "-0.360000");
    assert_eq!(rows[6][col("q_cat")], "0.840000");

    // the problem is solved at trial 7
    let stats = json(&run(&["stats", "t1.ron", "--json"], dir.path()));
    assert_eq!(stats["problems"], 1);
    assert_eq!(stats["solved"], 1);
    assert_eq!(stats["trials"], 7);
    assert_eq!(stats["trials_per_problem"]["max"], 7);
    assert_eq!(stats["incorrect_feedback"]["false_positives"], 1);
    // the cat was first named at trial 6: the entropy spoken there, not at the false green of trial 2
    let at_six: f64 = rows[5][col("entropy_bits")].parse().unwrap();
    let first = stats["entropy_at_first_correct"]["mean"].as_f64().unwrap();
    assert!((first - at_six).abs() < 1e-6, "{first} against {at_six}");
    let last: f64 = rows[6][col("entropy_bits")].parse().unwrap();
    assert!((stats["final_entropy"]["mean"].as_f64().unwrap() - last).abs() < 1e-6);
    let timeline = std::fs::read_to_string(dir.path().join("t1.ron")).unwrap();
    assert!(timeline.contains(
        "ProblemEnded((round:1,problem:1,location:1,trials:7,solved:true,toy:Some(\"cat\")))"
    ));
}

#[test]
fn simulate_gives_every_key_and_the_readmes_simulated_figures() {
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let v = json(&run(
        &["simulate", "--groups", "20000", "--seed", "1", "--json"],
        dir.path(),
    ));
    let took = started.elapsed();
    for key in [
        "problems",
        "trials",
        "trials_per_problem",
        "perseverative_errors",
        "win_shifts",
        "lucky_first_guesses",
        "final_entropy",
        "final_entropy_after_update",
        "entropy_at_first_correct",
        "final_q_entropy",
        "initial_entropy",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}: {v}");
    }
    // the three readings of the final entropy (the README: 0.03, 0.16 and 1.69 bits)
    let mean_of = |key: &str| v[key]["mean"].as_f64().unwrap();
    assert!((0.02..0.05).contains(&mean_of("final_entropy_after_update")));
    assert!((0.14..0.19).contains(&mean_of("final_entropy")));
    assert!((1.6..1.8).contains(&mean_of("entropy_at_first_correct")));
    for key in ["mean", "sd", "min", "max"] {
        assert!(
            v["trials_per_problem"][key].is_number(),
            "trials_per_problem.{key}"
        );
    }
    for key in ["mean", "sd"] {
        assert!(v["final_entropy"][key].is_number());
        assert!(v["final_q_entropy"][key].is_number());
    }
    let problems = v["problems"].as_f64().unwrap();
    assert_eq!(problems, 60000.0);
    let mean = v["trials_per_problem"]["mean"].as_f64().unwrap();
    assert!(
        (4.55..4.9).contains(&mean),
        "mean trials per problem {mean}"
    );
    assert!(v["trials_per_problem"]["min"].as_u64().unwrap() >= 2);
    assert!(v["trials_per_problem"]["max"].as_u64().unwrap() <= 30);
    let lucky = v["lucky_first_guesses"].as_f64().unwrap() / problems;
    assert!(
        (lucky - 1.0 / 6.0).abs() < 0.01,
        "lucky first guesses per problem {lucky}"
    );
    let h0 = v["initial_entropy"].as_f64().unwrap();
    assert!((h0 - 2.585).abs() < 1e-3);
    // the same seed gives the same numbers
    let again = json(&run(
        &["simulate", "--groups", "20000", "--seed", "1", "--json"],
        dir.path(),
    ));
    assert_eq!(v["trials"], again["trials"]);
    assert_eq!(v["final_q_entropy"], again["final_q_entropy"]);
    // "a few seconds", even for an unoptimised test build
    assert!(took < Duration::from_mins(1), "{took:?}");
}

#[test]
fn simulate_takes_the_learner_and_children_options() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(&run(
        &[
            "simulate",
            "--groups",
            "2000",
            "--seed",
            "2",
            "--alpha",
            "0.3",
            "--beta",
            "4",
            "--gamma",
            "0.5",
            "--false-positive",
            "0",
            "--false-negative",
            "0",
            "--json",
        ],
        dir.path(),
    ));
    assert_eq!(v["alpha"], 0.3);
    assert_eq!(v["beta"], 4.0);
    assert_eq!(v["gamma"], 0.5);
    assert_eq!(v["incorrect_feedback"]["false_positives"], 0);
    assert_eq!(v["incorrect_feedback"]["false_negatives"], 0);
    let bad = bin()
        .args(["simulate", "--groups", "10", "--alpha", "2"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("alpha"));
}

#[test]
fn headless_session_is_read_by_stats_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let path = stdout(&run(&["headless", "--seed", "3", "--fast"], dir.path()));
    let path = path.trim();
    assert!(path.starts_with("sessions/"), "{path}");
    assert!(dir.path().join(path).exists());
    let stats = json(&run(&["stats", path, "--json"], dir.path()));
    assert_eq!(stats["problems"], 3);
    assert_eq!(stats["solved"], 3);
    assert_eq!(stats["sessions"], 1);
    assert_eq!(stats["incomplete_sessions"], 0);
    let trials = stats["trials"].as_u64().unwrap();
    let csv = stdout(&run(
        &["export", path, "--format", "trials-csv", "-o", "out.csv"],
        dir.path(),
    ));
    assert!(csv.is_empty());
    let (_, rows) = csv_rows(&std::fs::read_to_string(dir.path().join("out.csv")).unwrap());
    assert_eq!(rows.len() as u64, trials);
    // a folder reads as all its sessions
    let stats = json(&run(&["stats", "sessions", "--json"], dir.path()));
    assert_eq!(stats["sessions"], 1);

    // the same seed gives the same session, event for event (but for the measured reaction latency)
    run(
        &["headless", "--seed", "3", "--fast", "--out", "again.ron"],
        dir.path(),
    );
    let events = |p: &str| -> Vec<String> {
        std::fs::read_to_string(dir.path().join(p))
            .unwrap()
            .lines()
            .skip(1)
            .map(without_latency)
            .collect()
    };
    assert_eq!(events(path), events("again.ron"));
}

#[test]
fn a_killed_session_keeps_every_trial_before_the_kill() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.ron");
    // a paced run, sped up 25 times: about 2 s for a whole session
    let mut child = bin()
        .args(["headless", "--seed", "7", "--speed", "25", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let count_trials = || {
        std::fs::read_to_string(&out).map_or(0, |t| {
            t.lines().filter(|l| l.contains("kind:Trial(")).count()
        })
    };
    let deadline = Instant::now() + Duration::from_mins(1);
    while count_trials() < 4 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let written = count_trials(); // a trial may have landed between the count and the kill
    assert!(written >= 4, "the run did not get going");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.contains("kind:Ended("), "killed before the end");

    let stats = run(&["stats", out.to_str().unwrap(), "--json"], dir.path());
    let v = json(&stats);
    assert_eq!(v["trials"].as_u64().unwrap() as usize, written);
    assert_eq!(v["incomplete_sessions"], 1);
    assert!(String::from_utf8_lossy(&stats.stderr).contains("did not end normally"));

    // a torn last line, as a kill in the middle of a write leaves it, is dropped with a warning
    let cut = text.trim_end().len() - 5;
    std::fs::write(&out, &text[..cut]).unwrap();
    let torn = run(&["stats", out.to_str().unwrap(), "--json"], dir.path());
    assert!(String::from_utf8_lossy(&torn.stderr).contains("incomplete"));
    let v = json(&torn);
    assert!(v["trials"].as_u64().unwrap() as usize >= written - 1);
}

#[test]
fn a_script_with_an_unknown_toy_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.ron"),
        "Script(toys: [\"cat\", \"pig\", \"dog\"], trials: [(guess: Some(\"unicorn\"), feedback: Red)])",
    )
    .unwrap();
    let out = bin()
        .args(["headless", "--script", "bad.ron", "--fast"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unicorn"));
}

/// A timeline line with its measured reaction latency blanked out.
fn without_latency(line: &str) -> String {
    let key = "reaction_latency_us:Some(";
    match line.find(key) {
        Some(i) => {
            let rest = &line[i + key.len()..];
            let end = rest.find(')').unwrap_or(rest.len());
            format!("{}{}_{}", &line[..i], key, &rest[end..])
        }
        None => line.to_string(),
    }
}

#[test]
fn stats_compare_two_conditions() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, condition) in [(1, "TD"), (2, "TD"), (3, "ASD"), (4, "ASD"), (5, "TD")] {
        run(
            &[
                "headless",
                "--fast",
                "--robot",
                "none",
                "--seed",
                &seed.to_string(),
                "--condition",
                condition,
                "--out",
                &format!("s{seed}.ron"),
            ],
            dir.path(),
        );
    }
    let files: Vec<String> = (1..=5).map(|s| format!("s{s}.ron")).collect();
    let mut args = vec!["stats", "--json"];
    args.extend(files.iter().map(std::string::String::as_str));
    let v = json(&run(&args, dir.path()));
    assert_eq!(v["by_condition"]["TD"]["problems"], 9);
    assert_eq!(v["by_condition"]["ASD"]["problems"], 6);
    let c = &v["comparison"];
    assert_eq!(c["groups"], serde_json::json!(["ASD", "TD"]));
    assert_eq!(
        c["wilcoxon_mann_whitney"]
            .as_object()
            .unwrap()
            .keys()
            .collect::<Vec<_>>(),
        ["final_entropy", "final_q_entropy", "trials_per_problem"]
    );
}

/// `stats --json` compares the two conditions of the fixture folder (tests/data/report-sessions, two TD and
/// two ASD sessions of three problems each) with the rank-sum test, worked out by hand from the recordings'
/// trials. The first group (ASD, in name order) is x; with 6 problems in each group the mean of U is 18 and
/// the variance 6 x 6 / 12 x (13 - T / (12 x 11)) = 3 x (13 - T / 132), T the sum of t^3 - t over the ties.
///
/// - Trials per problem, TD 2 5 2 3 2 2 and ASD 4 4 3 2 4 5: the five 2s share ranks 1-5 (3), the two 3s
///   6-7 (6.5), the three 4s 8-10 (9), the two 5s 11-12 (11.5); R(ASD) = 9 + 9 + 6.5 + 3 + 9 + 11.5 = 48, U =
///   48 - 21 = 27, T = 120 + 6 + 24 + 6 = 156, variance 35.4545, z = 9 / 5.95437 = 1.51149, p = 0.13066.
/// - Final entropy (spoken at each problem's last trial): TD 0.3319 four times (a first green, then its
///   confirmation), 0.0405, 0.2684; ASD 0.2040 twice, 1.1357, 0.3319, 0.2676, 0.1387. Sorted: 0.0405 TD (1),
///   0.1387 ASD (2), the two 0.2040 ASD (3, 4: the same Q values at other places of the row, summed in
///   another order, differ in their last bits, so they are not a tie, and both are ASD's), 0.2676 ASD (5),
///   0.2684 TD (6), the five 0.3319 (7-11, 9 each; four TD, one ASD), 1.1357 ASD (12). R(ASD) = 2 + 3 + 4 + 5
///   + 9 + 12 = 35, U = 14, T = 120, variance 36.2727, z = -4 / 6.02268 = -0.66416, p = 0.50659.
/// - Final Q entropy (the contrast of the final Q row: shifted by its minimum, normalised, in bits): a row
///   with one value above the rest gives 0 (four TD problems and one ASD); the others are, in TD, 1.8507
///   (0.936 and two -0.6) and 2.2044 (0.84 and one -0.6), in ASD 0.9799 (0.6 and 0.84), 1.4486 (0.84 and
///   three -0.6), 1.8716 twice (0.84 and two -0.6, an exact tie here) and 2.2516 (0.84 and -0.84). Sorted:
///   the five 0s (1-5, 3 each), 0.9799 A (6), 1.4486 A (7), 1.8507 T (8), 1.8716 A A (9-10, 9.5 each),
///   2.2044 T (11), 2.2516 A (12). R(ASD) = 3 + 6 + 7 + 9.5 + 9.5 + 12 = 47, U = 26, T = 120 + 6 = 126,
///   variance 36.1364, z = 8 / 6.01135 = 1.33082, p = 0.18325.
#[test]
fn stats_compares_two_conditions_as_worked_out_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let folder = common::data("report-sessions");
    let v = json(&run(
        &["stats", folder.to_str().unwrap(), "--json"],
        dir.path(),
    ));
    let c = &v["comparison"];
    assert_eq!(c["groups"], serde_json::json!(["ASD", "TD"]));
    for (key, u, z, p) in [
        ("trials_per_problem", 27.0, 1.511_494, 0.130_663),
        ("final_entropy", 14.0, -0.664_156, 0.506_591),
        ("final_q_entropy", 26.0, 1.330_815, 0.183_250),
    ] {
        let t = &c["wilcoxon_mann_whitney"][key];
        assert_eq!(t["u"].as_f64(), Some(u), "{key}: {t}");
        assert!((t["z"].as_f64().unwrap() - z).abs() < 1e-6, "{key}: {t}");
        assert!((t["p"].as_f64().unwrap() - p).abs() < 1e-6, "{key}: {t}");
    }
}

/// The new safety flags refuse what they cannot do, with the flag's own name, and never write onto an input.
#[test]
fn stop_switch_and_servo_log_refuse_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["gui", "--stop-switch", "zz"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--stop-switch takes VID:PID"), "{err}");
    let out = common::bin()
        .args(["gui", "--stop-switch", "0c45:7403"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("Learn as stop"), "{err}");
    let body = dir.path().join("body.ron");
    let original = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron"),
    )
    .unwrap();
    std::fs::write(&body, &original).unwrap();
    let out = common::bin()
        .args([
            "sim-robot",
            "--body",
            "body.ron",
            "--link",
            "k",
            "--log",
            "body.ron",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is one of the inputs"));
    assert_eq!(std::fs::read_to_string(&body).unwrap(), original);
}

/// Outputs never clobber: `export -o` onto the session it reads (the ELAN text used to replace the
/// recording), onto an existing file without --force, and `save-poses -o` onto the body file are refused,
/// and every input stays as it was.
#[test]
fn outputs_never_overwrite_their_inputs_or_an_existing_file_unasked() {
    let dir = tempfile::tempdir().unwrap();
    common::run(
        &["headless", "--fast", "--seed", "2", "--out", "s.ron"],
        dir.path(),
    );
    let session = std::fs::read(dir.path().join("s.ron")).unwrap();
    let refused = |args: &[&str], says: &str| {
        common::refused(args, dir.path(), says);
    };
    refused(
        &["export", "s.ron", "--format", "elan", "-o", "s.ron"],
        "s.ron is one of the inputs",
    );
    refused(
        &[
            "export", "s.ron", "--format", "elan", "-o", "./s.ron", "--force",
        ],
        "is one of the inputs",
    );
    refused(
        &[
            "export",
            ".",
            "--format",
            "trials-csv",
            "-o",
            "s.ron",
            "--force",
        ],
        "is one of the inputs",
    );
    assert_eq!(std::fs::read(dir.path().join("s.ron")).unwrap(), session);
    std::fs::write(dir.path().join("old.csv"), "keep me").unwrap();
    refused(
        &["export", "s.ron", "--format", "trials-csv", "-o", "old.csv"],
        "old.csv exists: add --force",
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("old.csv")).unwrap(),
        "keep me"
    );
    common::run(
        &[
            "export",
            "s.ron",
            "--format",
            "trials-csv",
            "-o",
            "old.csv",
            "--force",
        ],
        dir.path(),
    );
    assert!(
        std::fs::read_to_string(dir.path().join("old.csv"))
            .unwrap()
            .starts_with("session,round")
    );
    refused(
        &[
            "export",
            "s.ron",
            "--format",
            "trials-csv",
            "-o",
            "/proc/version",
            "--force",
        ],
        "cannot write /proc/version",
    );
    let body = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron");
    std::fs::copy(&body, dir.path().join("body.ron")).unwrap();
    let before = std::fs::read(dir.path().join("body.ron")).unwrap();
    refused(
        &[
            "save-poses",
            "s.ron",
            "--body",
            "body.ron",
            "-o",
            "body.ron",
            "--force",
        ],
        "body.ron is one of the inputs",
    );
    assert_eq!(std::fs::read(dir.path().join("body.ron")).unwrap(), before);
    // nothing else was left behind
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["body.ron", "old.csv", "s.ron"]);
}

/// Numbers a user types are bounded, and negative ones reach the validation that explains them.
#[test]
fn typed_numbers_are_bounded_and_negative_ones_explained() {
    let dir = tempfile::tempdir().unwrap();
    let says = |args: &[&str], text: &str| {
        common::refused(args, dir.path(), text);
    };
    says(
        &["simulate", "--groups", "10", "--gamma", "-1"],
        "gamma must be in [0, 1), got -1",
    );
    says(
        &["simulate", "--groups", "10", "--false-positive", "-0.5"],
        "must be a probability, got -0.5",
    );
    says(
        &["simulate", "--groups", "1000000000000"],
        "not in 1..=100000000",
    );
    says(
        &["simulate", "--groups", "10", "--threads", "0"],
        "not in 1..=1024",
    );
    says(
        &[
            "headless",
            "--fast",
            "--robot",
            "dynamixel1",
            "--port",
            "x",
            "--baud",
            "0",
        ],
        "not in 1200..=4500000",
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing was created"
    );
}

/// `stats ... | head -1`: a reader that goes away ends the output quietly, not with a panic.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    for args in [
        vec!["stats", "tests/data/report-sessions"],
        vec!["stats", "tests/data/report-sessions", "--json"],
        vec!["simulate", "--groups", "100", "--seed", "1"],
        vec!["phrases"],
    ] {
        let mut child = common::bin()
            .args(&args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(out.status.success(), "{args:?}: {err}");
    }
}

/// Inputs that are not what they claim: a device (`stats /dev/zero` used to grow to gigabytes), a huge
/// one-line file (its error used to echo it whole), and files written by an editor with a byte-order mark
/// (refused as `1:1: Expected opening (`).
#[test]
fn devices_huge_lines_and_byte_order_marks() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["stats", "/dev/zero"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a regular file"), "{err}");
    let huge = dir.path().join("huge.ron");
    std::fs::write(&huge, vec![b'x'; 3 << 20]).unwrap();
    let out = common::bin()
        .args(["stats", "huge.ron"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("longer than"), "{err}");
    assert!(err.len() < 600, "the error quotes {} bytes", err.len());
    // a session and a config saved with a byte-order mark
    common::run(
        &["headless", "--fast", "--seed", "5", "--out", "s.ron"],
        dir.path(),
    );
    let mut text = b"\xef\xbb\xbf".to_vec();
    text.extend(std::fs::read(dir.path().join("s.ron")).unwrap());
    std::fs::write(dir.path().join("bom.ron"), text).unwrap();
    common::run(&["stats", "bom.ron"], dir.path());
    let config = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config.ron"),
    )
    .unwrap();
    std::fs::write(dir.path().join("config.ron"), format!("\u{feff}{config}")).unwrap();
    common::run(&["--config", "config.ron", "phrases"], dir.path());
}

/// A start that cannot work is refused before the recording is created, at once: a body without a pointing
/// pose the game needs (it used to be retried for ever as a lost bus), a port that does not exist (it used to
/// wait for ever, even with --fast), a --wav folder that does not exist (it used to fail after the whole
/// session), a configuration naming a gesture the body lacks.
#[test]
fn a_start_that_cannot_work_is_refused_before_anything_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let body = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-1c.ron"),
    )
    .unwrap();
    let no_point: String = body
        .lines()
        .filter(|l| !l.trim_start().starts_with("\"point_2\""))
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(no_point, body);
    std::fs::write(dir.path().join("nopoint.ron"), no_point).unwrap();
    let refused = |args: &[&str], says: &str| {
        let took = common::refused(args, dir.path(), says);
        assert!(
            took < std::time::Duration::from_secs(20),
            "{args:?} took long"
        );
    };
    refused(
        &["headless", "--fast", "--body", "nopoint.ron"],
        "has no pose point_2",
    );
    refused(
        &[
            "headless",
            "--fast",
            "--robot",
            "dynamixel1",
            "--port",
            "/dev/does-not-exist",
        ],
        "/dev/does-not-exist",
    );
    refused(
        &["headless", "--fast", "--wav", "/no/such/dir/x.wav"],
        "/no/such/dir",
    );
    // a real bus without a port, named as the flag was typed
    refused(
        &["headless", "--fast", "--robot", "dynamixel1"],
        "--robot dynamixel1 needs --port",
    );
    assert!(
        !dir.path().join("sessions").exists(),
        "a failed start left a recording"
    );
}

/// Folder analyses: a file there that is no session (empty, a config, a link to itself) is skipped with a
/// warning naming it, and a session reached twice (named twice, or as a file and in its folder) counts once.
#[test]
fn folders_skip_what_is_no_session_and_count_each_session_once() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s");
    std::fs::create_dir(&s).unwrap();
    common::run(
        &["headless", "--fast", "--seed", "3", "--out", "s/a.ron"],
        dir.path(),
    );
    common::run(
        &["headless", "--fast", "--seed", "4", "--out", "s/b.ron"],
        dir.path(),
    );
    std::fs::write(s.join("empty.ron"), "").unwrap();
    std::fs::copy(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config.ron"),
        s.join("config.ron"),
    )
    .unwrap();
    std::os::unix::fs::symlink("loop.ron", s.join("loop.ron")).unwrap();
    let sessions = |args: &[&str]| -> (u64, String) {
        let out = common::run(args, dir.path());
        let json = common::json(&out);
        (
            json["sessions"]
                .as_u64()
                .unwrap_or_else(|| panic!("{json}")),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (n, err) = sessions(&["stats", "s", "--json"]);
    assert_eq!(n, 2, "{err}");
    for name in ["empty.ron", "config.ron", "loop.ron"] {
        assert!(err.contains(&format!("{name}: skipped")), "{name}: {err}");
    }
    let (n, err) = sessions(&["stats", "s/a.ron", "s/a.ron", "s", "--json"]);
    assert_eq!(n, 2, "{err}");
    assert!(err.contains("the same session reached twice"), "{err}");
    // a file named by the user that cannot be read is still an error
    let out = common::bin()
        .args(["stats", "s/empty.ron"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
}

/// `report` makes everything before it writes anything: sessions with different toys are refused with no
/// half-written report left behind.
#[test]
fn a_report_that_cannot_be_made_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let config = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config.ron"),
    )
    .unwrap();
    let other = config.replace("\"dog\"", "\"duck\"");
    assert_ne!(other, config);
    std::fs::write(dir.path().join("ducks.ron"), other).unwrap();
    std::fs::create_dir(dir.path().join("s")).unwrap();
    common::run(
        &["headless", "--fast", "--seed", "1", "--out", "s/a.ron"],
        dir.path(),
    );
    common::run(
        &[
            "--config",
            "ducks.ron",
            "headless",
            "--fast",
            "--seed",
            "2",
            "--out",
            "s/b.ron",
        ],
        dir.path(),
    );
    let out = common::bin()
        .args(["report", "s"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("other toys"));
    assert!(
        !dir.path().join("s/report").exists(),
        "a half-written report was left"
    );
}

/// The message each bad input must get: tests/data/bad-messages.tsv, file and text, one row per file.
fn bad_messages() -> std::collections::BTreeMap<String, String> {
    let table = std::fs::read_to_string(common::data("bad-messages.tsv")).unwrap();
    let mut out = std::collections::BTreeMap::new();
    for line in table
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let (file, says) = line
            .split_once('\t')
            .unwrap_or_else(|| panic!("bad-messages.tsv: no TAB in {line:?}"));
        assert!(
            !says.trim().is_empty(),
            "bad-messages.tsv: {file} has no message"
        );
        let before = out.insert(file.to_owned(), says.to_owned());
        assert!(before.is_none(), "bad-messages.tsv: {file} twice");
    }
    out
}

/// The corpus of bad inputs under tests/data/bad: each one, given to the command that reads it, exits with
/// status 2 and the message its row of tests/data/bad-messages.tsv gives, naming the file (and the line and
/// column where the file has them), never panics, and leaves every file as it was and none created.
#[test]
fn every_bad_input_is_refused_with_status_2_naming_the_file() {
    let bad = common::data("bad");
    let mut names: Vec<String> = std::fs::read_dir(&bad)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 33, "{names:?}");
    let expected = bad_messages();
    for row in expected.keys() {
        assert!(
            names.iter().any(|n| n == row),
            "bad-messages.tsv names {row}, which tests/data/bad does not have"
        );
    }
    for name in names {
        let file = bad.join(&name);
        let before = std::fs::read(&file).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let f = file.to_str().unwrap();
        let args: Vec<&str> = match name.split('-').next().unwrap() {
            "config" => vec!["--config", f, "phrases"],
            "body" => vec!["headless", "--fast", "--body", f],
            "script" => vec!["headless", "--fast", "--script", f],
            "timeline" => vec!["stats", f],
            "keymap" => vec!["gui", "--keymap", f],
            // the questionnaire is read before the folder, which is empty
            "questionnaire" => vec!["report", ".", "--questionnaire", f],
            other => panic!("{name}: no command reads a {other}"),
        };
        let out = common::bin()
            .args(&args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            err.contains(&name),
            "{name}: the message does not name the file: {err}"
        );
        assert!(err.len() < 2000, "{name}: {} bytes of message", err.len());
        // a syntax error, and a value out of its range, says where: line:column
        if [
            "not-ron",
            "truncated",
            "garbage",
            "unknown-field",
            "number-for",
            "speed-",
            "hold-",
            "alpha-",
            "speech-lead",
            "-id-",
            "channel-",
            "twice",
        ]
        .iter()
        .any(|k| name.contains(k))
        {
            let b = err.as_bytes();
            let at = (1..b.len().saturating_sub(1))
                .any(|i| b[i] == b':' && b[i - 1].is_ascii_digit() && b[i + 1].is_ascii_digit());
            assert!(at, "{name}: no line:column in {err}");
        }
        // the message it must get, from the table
        let says = expected.get(name.as_str()).map_or("", String::as_str);
        assert!(!says.is_empty(), "{name}: no row in bad-messages.tsv");
        assert!(err.contains(says), "{name}: {err}");
        assert_eq!(std::fs::read(&file).unwrap(), before, "{name} was changed");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{name}: a file was created"
        );
    }
}

/// A script with more trials than the game plays says so when the run ends (they used to be dropped without
/// a word).
#[test]
fn a_script_longer_than_the_game_says_what_was_not_played() {
    let dir = tempfile::tempdir().unwrap();
    let trials = vec!["(guess: None, feedback: Truth)"; 200].join(", ");
    std::fs::write(
        dir.path().join("long.ron"),
        format!("Script(toys: [\"cat\", \"monkey\", \"dog\"], trials: [{trials}])"),
    )
    .unwrap();
    let out = common::run(
        &[
            "headless", "--fast", "--script", "long.ron", "--out", "s.ron",
        ],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("of the script's 200 trials were not played"),
        "{err}"
    );
}

/// `--version` says the version and the commit the binary was built from.
#[test]
fn version_says_the_version_and_the_commit_it_was_built_from() {
    let out = common::bin().arg("--version").output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(said.contains(env!("CARGO_PKG_VERSION")), "{said}");
    let head = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    match head {
        Some(c) => assert!(said.contains(&format!("commit {c}")), "{said} for {c}"),
        None => assert!(said.contains("unknown commit"), "{said}"),
    }
}

/// The program at `dir/usr/bin/kaspar-teach`, as the package installs it: a hard link to the one cargo built
/// (a copy where the link cannot be made), which is then not in a source tree.
fn installed_copy(dir: &Path) -> std::path::PathBuf {
    let bin = dir.join("usr/bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(dir.join("usr/share/kaspar-teach/robots")).unwrap();
    let exe = bin.join("kaspar-teach");
    if std::fs::hard_link(env!("CARGO_BIN_EXE_kaspar-teach"), &exe).is_err() {
        std::fs::copy(env!("CARGO_BIN_EXE_kaspar-teach"), &exe).unwrap();
    }
    exe
}

#[test]
fn an_installed_program_records_into_the_users_data_folder_and_says_so_in_its_help() {
    let dir = tempfile::tempdir().unwrap();
    let exe = installed_copy(dir.path());
    let (home, cwd) = (dir.path().join("home"), dir.path().join("cwd"));
    std::fs::create_dir_all(&cwd).unwrap();
    let data = home.join("data");
    let run = |args: &[&str]| {
        std::process::Command::new(&exe)
            .args(args)
            .current_dir(&cwd)
            .env("HOME", &home)
            .env("XDG_DATA_HOME", &data)
            .env("XDG_CONFIG_HOME", home.join("config"))
            .output()
            .unwrap()
    };
    let out = run(&["headless", "--fast", "--seed", "4"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recording = std::path::PathBuf::from(common::stdout(&out).trim());
    assert_eq!(
        recording.parent(),
        Some(data.join("kaspar-teach/sessions").as_path())
    );
    assert!(recording.is_file());
    assert!(
        !cwd.join("sessions").exists(),
        "nothing recorded into the current folder"
    );
    let help = common::stdout(&run(&["headless", "--help"]));
    assert!(
        help.contains(&format!(
            "[default: {}]",
            data.join("kaspar-teach/sessions").display()
        )),
        "{help}"
    );
    let help = common::stdout(&run(&["gui", "--help"]));
    assert!(
        help.contains(&format!(
            "[default: {}]",
            home.join("config/kaspar-teach/boxes.ron").display()
        )),
        "{help}"
    );
    // `--sessions` puts it elsewhere, `sessions/` of an older version among them
    let out = run(&[
        "headless",
        "--fast",
        "--seed",
        "4",
        "--sessions",
        "sessions",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read_dir(cwd.join("sessions")).unwrap().count(), 1);
}

#[test]
fn a_program_run_from_its_source_tree_records_into_sessions_in_the_current_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["headless", "--fast", "--seed", "4"])
        .current_dir(dir.path())
        .env("XDG_DATA_HOME", dir.path().join("data"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recording = dir.path().join(common::stdout(&out).trim());
    assert_eq!(
        recording.parent(),
        Some(dir.path().join("sessions").as_path())
    );
    assert!(!dir.path().join("data").exists());
}

#[test]
fn sessions_onto_a_file_is_refused_before_the_session_and_the_file_is_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notes.txt"), "kept").unwrap();
    refused(
        &["headless", "--fast", "--sessions", "notes.txt"],
        dir.path(),
        "--sessions notes.txt: not a folder",
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("notes.txt")).unwrap(),
        "kept"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn sessions_onto_a_link_to_nothing_is_refused_and_the_link_kept() {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(dir.path().join("gone"), dir.path().join("recs")).unwrap();
    refused(
        &["headless", "--fast", "--sessions", "recs"],
        dir.path(),
        "--sessions recs: a link to nothing",
    );
    assert!(
        std::fs::symlink_metadata(dir.path().join("recs"))
            .unwrap()
            .is_symlink()
    );
    assert!(!dir.path().join("gone").exists());
}

/// A recording's events without its header and the measured latencies, which differ from run to run.
fn events_of(recording: &Path) -> String {
    let text = std::fs::read_to_string(recording).unwrap();
    let events = text.split_once('\n').map_or("", |(_, rest)| rest);
    let mut out = String::new();
    let mut parts = events.split("reaction_latency_us:Some(");
    out.push_str(parts.next().unwrap_or(""));
    for part in parts {
        out.push_str(part.split_once(')').map_or("", |(_, rest)| rest));
    }
    out
}

#[test]
fn a_shipped_body_is_found_by_its_name_and_a_missing_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let session = |body: &[&str]| {
        let mut args = vec!["headless", "--fast", "--seed", "3"];
        args.extend_from_slice(body);
        dir.path().join(stdout(&run(&args, dir.path())).trim())
    };
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/kaspar-3.ron");
    let by_name = events_of(&session(&["--body", "kaspar-3"]));
    let by_path = events_of(&session(&["--body", shipped.to_str().unwrap()]));
    let default = events_of(&session(&[]));
    assert_eq!(by_name, by_path, "the name drives the shipped Kaspar 3");
    assert_ne!(
        by_name, default,
        "Kaspar 3 moves at its own pace, not the 1C's"
    );
    // a file of that name in the current folder is the one taken
    std::fs::write(dir.path().join("kaspar-3"), "not a body").unwrap();
    refused(
        &["headless", "--fast", "--body", "kaspar-3"],
        dir.path(),
        "kaspar-3",
    );
    refused(
        &["headless", "--fast", "--body", "nosuch"],
        dir.path(),
        "nosuch",
    );
}

/// A headless session recorded in `dir` as `s.ron`, and its trial count as `stats --json` reads it.
fn recorded_session(dir: &std::path::Path) -> (String, u64) {
    let out = common::run(
        &["headless", "--fast", "--seed", "4", "--out", "s.ron"],
        dir,
    );
    assert!(out.status.success(), "{out:?}");
    let text = std::fs::read_to_string(dir.join("s.ron")).unwrap();
    let stats = common::json(&common::run(&["stats", "--json", "s.ron"], dir));
    let trials = stats["trials"].as_u64().unwrap();
    assert!(trials > 3, "{stats}");
    assert_eq!(stats["warnings"], 0, "{stats}");
    (text, trials)
}

/// A copy whose every line is written twice counts each trial once (it used to count 26 for 13) and says,
/// in `stats --json`'s warnings and on stderr, that lines repeated.
#[test]
fn a_recording_with_every_line_written_twice_counts_each_trial_once_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (text, trials) = recorded_session(dir.path());
    let doubled: String = text.lines().flat_map(|l| [l, "\n", l, "\n"]).collect();
    std::fs::write(dir.path().join("d.ron"), doubled).unwrap();
    let out = common::run(&["stats", "--json", "d.ron"], dir.path());
    assert!(out.status.success(), "{out:?}");
    let stats = common::json(&out);
    assert_eq!(stats["trials"].as_u64(), Some(trials), "{stats}");
    let lines = stats["warning_lines"].as_array().unwrap();
    assert_eq!(stats["warnings"].as_u64(), Some(lines.len() as u64));
    assert!(
        lines
            .iter()
            .any(|w| w.as_str().unwrap().contains("repeated the line before")),
        "{stats}"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("repeated the line before"));
}

/// 100 000 unreadable lines amid a recording: the trials are all read, the warnings list the first 20 and
/// count the rest (not a hundred thousand lines of stderr), and the report's summary.json and summary.txt
/// count them too (they used to say `warnings: 0`).
#[test]
fn a_recording_with_garbage_lines_gives_capped_warnings_that_the_report_counts() {
    let dir = tempfile::tempdir().unwrap();
    let (text, trials) = recorded_session(dir.path());
    let (header, events) = text.split_once('\n').unwrap();
    let mut damaged = format!("{header}\n");
    for i in 0..100_000 {
        damaged.push_str(&format!("garbage line {i}\n"));
    }
    damaged.push_str(events);
    std::fs::write(dir.path().join("g.ron"), damaged).unwrap();
    let out = common::run(&["stats", "--json", "g.ron"], dir.path());
    assert!(out.status.success(), "{out:?}");
    let stats = common::json(&out);
    assert_eq!(stats["trials"].as_u64(), Some(trials), "{stats}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.lines().count() <= 25,
        "{} lines of stderr",
        err.lines().count()
    );
    assert!(
        err.contains("99980 more unreadable lines skipped (the first 20 are listed)"),
        "{err}"
    );
    assert_eq!(stats["warnings"].as_u64(), Some(21), "{stats}");

    let out = common::run(&["report", "g.ron", "-o", "rep"], dir.path());
    assert!(out.status.success(), "{out:?}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("rep/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["warnings"].as_u64(), Some(21), "{summary}");
    assert!(
        summary["warning_lines"][20]
            .as_str()
            .unwrap()
            .contains("99980 more unreadable lines"),
        "{summary}"
    );
    let txt = std::fs::read_to_string(dir.path().join("rep/summary.txt")).unwrap();
    assert!(
        txt.lines()
            .any(|l| l.starts_with("warnings") && l.contains("21")),
        "{txt}"
    );
}

/// A header with `toys: []`: `export --format trials-csv` (to a file and to stdout) and `report` refuse it
/// with status 2 naming the file, and write nothing (export used to fail on an internal CSV error after a
/// cut-off row).
#[test]
fn a_recording_whose_header_names_no_toys_is_refused_by_export_and_report_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = common::data("bad/timeline-no-toys.ron");
    std::fs::copy(&bad, dir.path().join("t.ron")).unwrap();
    for args in [
        vec!["export", "--format", "trials-csv", "-o", "x.csv", "t.ron"],
        vec!["export", "--format", "trials-csv", "t.ron"],
        vec!["export", "--format", "eaf", "-o", "x.eaf", "t.ron"],
        vec!["report", "t.ron", "-o", "rep"],
        vec!["report", "."],
    ] {
        let out = common::bin()
            .args(&args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("t.ron") && err.contains("names no toys"),
            "{args:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "{args:?} wrote to stdout");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("t.ron")], "{args:?}");
    }
}

/// The binary run under a file-size limit of `blocks` of the shell's blocks (`ulimit -f`), in `dir`.
fn under_file_size_limit(
    blocks: u32,
    args: &[&str],
    dir: &std::path::Path,
) -> std::process::Output {
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -f {blocks} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// Every command that writes to standard output, given a full one (`> /dev/full`), says that standard
/// output could not be written and why, and exits 1 (a failure while running, not a wrong input).
#[test]
fn every_command_writing_to_a_full_standard_output_says_so_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    recorded_session(dir.path());
    for args in [
        vec!["stats", "s.ron"],
        vec!["stats", "--json", "s.ron"],
        vec!["export", "--format", "trials-csv", "s.ron"],
        vec!["export", "--format", "elan", "s.ron"],
        vec!["export", "--format", "eaf", "s.ron"],
        vec!["simulate", "--groups", "10", "--seed", "1"],
        vec!["phrases"],
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = common::bin()
            .args(&args)
            .current_dir(dir.path())
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("writing to standard output: the disk is full (No space left on device"),
            "{args:?}: {err}"
        );
        assert_eq!(
            err.matches("No space left").count(),
            1,
            "{args:?}: the cause said more than once: {err}"
        );
    }
}

/// A recording that reaches the process's file-size limit (`ulimit -f`) ends with a message that says so
/// and exit 1, as a full disk does, instead of dying silently of SIGXFSZ (exit 153); what it holds up to the
/// limit is read back, the cut last line dropped with a warning.
#[test]
fn a_file_size_limit_ends_the_recording_with_a_message_not_a_silent_signal() {
    let dir = tempfile::tempdir().unwrap();
    let out = under_file_size_limit(
        16,
        &["headless", "--fast", "--seed", "2", "--out", "x.ron"],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "recording to x.ron: recording the session failed: the file reached the largest size"
        ) && err.contains("`ulimit -f`"),
        "{err}"
    );
    // the limit's blocks are the shell's (512 bytes in dash, 1024 in bash): the file stops at one of them
    let len = std::fs::metadata(dir.path().join("x.ron")).unwrap().len();
    assert!(len == 8 * 1024 || len == 16 * 1024, "{len} bytes");
    let stats = common::run(&["stats", "--json", "x.ron"], dir.path());
    let v = common::json(&stats);
    assert!(v["trials"].as_u64().unwrap() > 0, "{v}");
    assert!(
        String::from_utf8_lossy(&stats.stderr).contains("the last line is incomplete"),
        "{stats:?}"
    );
}

/// A report that cannot be written leaves nothing behind: refused (a file of it there, no --force: exit 2),
/// failed while writing (a file-size limit: exit 1), or given a file where its folder should be (exit 2);
/// export and headless refuse the last the same way. The report's folders are never left empty.
#[test]
fn a_report_that_cannot_be_written_leaves_no_folder_behind_with_the_exit_code_of_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    recorded_session(d);
    std::fs::create_dir(d.join("old")).unwrap();
    std::fs::write(d.join("old/summary.json"), "{}").unwrap();
    let out = common::bin()
        .args(["report", "s.ron", "-o", "old"])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("add --force"));
    assert!(
        !d.join("old/elan").exists(),
        "a refused report left old/elan"
    );

    let out = under_file_size_limit(1, &["report", "s.ron", "-o", "rep"], d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot write rep/") && err.contains("file-size limit"),
        "{err}"
    );
    assert!(!d.join("rep").exists(), "a failed report left its folders");

    let out = under_file_size_limit(
        1,
        &["export", "--format", "trials-csv", "-o", "t.csv", "s.ron"],
        d,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("writing t.csv: the file reached the largest size"),
        "{err}"
    );
    assert!(!d.join("t.csv").exists());

    std::fs::write(d.join("notes.txt"), "not a folder").unwrap();
    for args in [
        vec!["report", "s.ron", "-o", "notes.txt/rep"],
        vec![
            "export",
            "--format",
            "eaf",
            "-o",
            "notes.txt/s.eaf",
            "s.ron",
        ],
        vec!["headless", "--fast", "--out", "notes.txt/x.ron"],
        vec!["headless", "--fast", "--out", "notes.txt/a/x.ron"],
    ] {
        let out = common::bin().args(&args).current_dir(d).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("notes.txt is not a folder"), "{args:?}: {err}");
    }
    assert_eq!(
        std::fs::read_to_string(d.join("notes.txt")).unwrap(),
        "not a folder"
    );
}

/// A folder whose only file is not a timeline: stats, export and report all refuse it with exit 2 and say
/// why the file was skipped (report used to exit 1).
#[test]
fn a_folder_with_nothing_readable_is_refused_alike_by_stats_export_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("f")).unwrap();
    std::fs::write(d.join("f/only.ron"), "not a timeline").unwrap();
    for args in [
        vec!["stats", "f"],
        vec!["stats", "--json", "f"],
        vec!["export", "--format", "trials-csv", "f"],
        vec!["report", "f"],
    ] {
        let out = common::bin().args(&args).current_dir(d).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("no timeline found in f") && err.contains("only.ron: skipped"),
            "{args:?}: {err}"
        );
    }
    assert!(!d.join("f/report").exists());
}

/// The log's lines to a standard error that is not a terminal (a file, a pipe) are plain text, without the
/// terminal's colour codes.
#[test]
fn the_log_to_a_file_or_pipe_has_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["headless", "--fast", "--seed", "1", "--out", "s.ron"])
        .env("RUST_LOG", "info")
        .current_dir(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("INFO"), "no log line to check: {err}");
    assert!(!err.contains('\u{1b}'), "{err:?}");
}

/// The exit statuses are one rule in every command (the guide's table): 2 for a wrong flag, a wrong file and
/// a refused output (a failure while running, 1, is tested with a full standard output, above and below).
#[test]
fn every_command_exits_2_for_a_wrong_flag_a_wrong_file_and_a_refused_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    recorded_session(d);
    std::fs::write(d.join("not.ron"), "not a timeline").unwrap();
    std::fs::write(d.join("taken.csv"), "kept").unwrap();
    let code = |args: &[&str]| {
        let out = common::bin().args(args).current_dir(d).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // a wrong flag, in every command
    for command in [
        "gui",
        "simulate",
        "headless",
        "sim-robot",
        "save-poses",
        "stats",
        "phrases",
        "report",
        "review",
        "export",
        "media",
        "study",
        "sweep",
        "power",
    ] {
        let (status, err) = code(&[command, "--no-such-flag"]);
        assert_eq!(status, Some(2), "{command}: {err}");
    }
    // a wrong file, and an output refused
    for args in [
        vec!["stats", "not.ron"],
        vec!["report", "not.ron"],
        vec!["export", "--format", "elan", "not.ron"],
        vec!["review", "not.ron"],
        vec!["media", "align", "not.ron", "s.ron"],
        vec!["save-poses", "not.ron", "--body", "kaspar-3", "-o", "b.ron"],
        vec!["--config", "not.ron", "headless", "--fast"],
        vec!["study", "status", "not.ron"],
        vec![
            "export",
            "--format",
            "trials-csv",
            "-o",
            "taken.csv",
            "s.ron",
        ],
        vec!["headless", "--fast", "--out", "s.ron"],
        vec!["simulate", "--groups", "0"],
    ] {
        let (status, err) = code(&args);
        assert_eq!(status, Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("kaspar-teach: ") || err.starts_with("error: "),
            "{args:?}: {err}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(d.join("taken.csv")).unwrap(),
        "kept"
    );
}

/// A command given `--json` says its error as one JSON object on standard error's last line, with the status
/// and its meaning, whether the flags, a file or the machine failed.
#[test]
fn a_command_given_json_says_its_error_as_json_with_the_status_and_its_meaning() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    recorded_session(d);
    std::fs::write(d.join("not.ron"), "not a timeline").unwrap();
    let code = |args: &[&str]| {
        let out = common::bin().args(args).current_dir(d).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    for (args, status) in [
        (vec!["stats", "--json", "not.ron"], 2),
        (vec!["stats", "--json", "--no-such-flag"], 2),
        (vec!["simulate", "--json", "--groups", "0"], 2),
        (vec!["study", "status", "--json", "nowhere"], 2),
        (vec!["power", "--json", "--groups-range", "9:2"], 2),
        (vec!["media", "align", "--json", "not.ron", "s.ron"], 2),
    ] {
        let (got, err) = code(&args);
        assert_eq!(got, Some(status), "{args:?}: {err}");
        let last = err.lines().last().unwrap_or_default();
        let v: serde_json::Value = serde_json::from_str(last)
            .unwrap_or_else(|e| panic!("{args:?}: the last line is not JSON ({e}): {err}"));
        assert_eq!(v["exit_code"], status, "{args:?}: {v}");
        assert!(v["error"].as_str().is_some_and(|e| !e.is_empty()), "{v}");
        assert!(
            v["meaning"]
                .as_str()
                .unwrap()
                .contains("what was given is wrong"),
            "{v}"
        );
    }
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = common::bin()
        .args(["stats", "--json", "s.ron"])
        .current_dir(d)
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stderr).lines().last().unwrap()).unwrap();
    assert_eq!(v["exit_code"], 1);
    assert!(
        v["meaning"]
            .as_str()
            .unwrap()
            .contains("failed while running"),
        "{v}"
    );
}
