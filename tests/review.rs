//! Reviewing recorded sessions: the review window on a fixture session (kittest, widgets by label), the
//! `report` command on a fixture folder whose statistics are known by hand, and the ELAN export.
//!
//! The fixture folder tests/data/report-sessions holds four scripted sessions (tests/data/report-scripts):
//! TD-1 and TD-2 (condition TD) take 2, 5, 2 and 3, 2, 2 trials per problem; ASD-1 and ASD-2 take 4, 4, 3 and
//! 2, 4, 5. By hand: TD 2.667 ± 1.211 (min 2, max 5), ASD 3.667 ± 1.033 (min 2, max 5); one perseverative
//! error (ASD-2: elephant after a red on elephant), one win-shift in each group, four lucky first guesses in
//! TD and one in ASD, one incorrect green in ASD (the tiger at location 3). The rank-sum test of trials per
//! problem: ranks of the 12 problems with ties averaged give R(TD) = 30, U(TD) = 9, U(ASD) = 27; the
//! tie-corrected variance 3 * (13 - 156/132) = 35.45, so z(ASD) = (27 - 18) / 5.954 = 1.5115 and
//! p = 0.1307 (two-sided, normal approximation).

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use kaspar_teach::review::Review;
use kaspar_teach::timeline::notes::SideNotes;
use kaspar_teach::ui::review::{Opened, ReviewApp, open};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/report-sessions")
}

/// A copy of a fixture session in a fresh folder (review notes are written beside it).
fn copy_of(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::copy(fixtures().join(name), &path).unwrap();
    (dir, path)
}

fn harness(app: ReviewApp) -> Harness<'static, ReviewApp> {
    Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(|ui, app: &mut ReviewApp| app.draw(ui), app)
}

fn cursor(h: &mut Harness<'_, ReviewApp>) -> u64 {
    h.state_mut().session().unwrap().cursor_us
}

#[test]
fn stepping_through_the_trials_shows_the_q_table_of_each() {
    let (_dir, path) = copy_of("TD-1.ron");
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    // before the first trial: a flat table
    assert!(h.query_by_label("Q loc 1 cat: +0.00").is_some());
    // TD-1: cat green, cat green, then location 2: dog red, monkey green, tiger red, monkey green twice
    let expected = [
        ("Q loc 1 cat: +0.60", 1),
        ("Q loc 1 cat: +0.84", 2),
        ("Q loc 2 dog: -0.60", 1),
        ("Q loc 2 monkey: +0.60", 2),
        ("Q loc 2 tiger: -0.60", 3),
        ("Q loc 2 monkey: +0.84", 4),
        ("Q loc 2 monkey: +0.94", 5),
    ];
    for (label, trial) in expected {
        h.get_by_label("Next trial").click();
        h.run();
        assert!(
            h.query_by_label(label).is_some(),
            "after trial {trial}: {label} not shown"
        );
        let view = h.state_mut().session().unwrap().view().clone();
        assert_eq!(view.trial, trial);
    }
    // the earlier cells keep their values, and stepping back undoes the last step
    assert!(h.query_by_label("Q loc 1 cat: +0.84").is_some());
    assert!(h.query_by_label("Q loc 2 dog: -0.60").is_some());
    h.get_by_label("Previous trial").click();
    h.run();
    assert!(h.query_by_label("Q loc 2 monkey: +0.84").is_some());
    assert!(h.query_by_label("Q loc 2 monkey: +0.94").is_none());
}

#[test]
fn seeking_to_a_time_by_typing_it_and_by_clicking_the_bar() {
    let (_dir, path) = copy_of("TD-1.ron");
    let review = Review::open(&path).unwrap();
    let first_trial = review.next_trial(0).unwrap();
    let duration = review.duration_us();
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    // a moment just after the first trial (8.4 s into the session)
    let typed = format!("{:.3}", first_trial as f64 / 1e6 + 0.001);
    let field = h.get_by_label("Go to (s)");
    field.focus();
    field.type_text(&typed);
    h.run();
    h.key_press(egui::Key::Enter);
    h.run();
    let at = cursor(&mut h);
    assert!(
        at.abs_diff((typed.parse::<f64>().unwrap() * 1e6) as u64) <= 1,
        "{at} for {typed}"
    );
    assert!(at > first_trial);
    assert!(h.query_by_label("Q loc 1 cat: +0.60").is_some());
    assert!(h.query_by_label("Q loc 1 cat: +0.84").is_none());
    // the middle of the bar is the middle of the session
    h.get_by_role(egui::accesskit::Role::Slider).click();
    h.run();
    let t = cursor(&mut h);
    assert!(
        t.abs_diff(duration / 2) < duration / 50,
        "{t} of {duration}"
    );
    // play at 4x moves the cursor on by itself; pause holds it
    h.get_by_label("Play 4x").click();
    h.step();
    std::thread::sleep(Duration::from_millis(100));
    h.step();
    h.step();
    let played = cursor(&mut h);
    assert!(played > t, "playing did not move the cursor");
    h.get_by_label("Pause").click();
    h.step();
    h.run();
    let held = cursor(&mut h);
    std::thread::sleep(Duration::from_millis(50));
    h.step();
    assert_eq!(cursor(&mut h), held);
}

#[test]
fn review_notes_go_to_a_side_file_and_never_into_the_recording() {
    let (dir, path) = copy_of("TD-2.ron");
    let original = std::fs::read(&path).unwrap();
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    h.get_by_label("Next trial").click();
    h.run();
    let at = cursor(&mut h);
    let field = h.get_by_label("Note at the cursor");
    field.focus();
    field.type_text("child points at the pig");
    h.run();
    h.get_by_label("Add note").click();
    h.run();
    h.get_by_label("Add bookmark").click();
    h.run();
    assert!(
        h.query_by_label_contains("review note: child points at the pig")
            .is_some()
    );
    drop(h);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        original,
        "the recording changed"
    );
    let notes = SideNotes::load(&dir.path().join("TD-2.notes.ron")).unwrap();
    // the note, then the bookmark at the same moment: the field was emptied by the note, so the bookmark
    // has the default label
    assert_eq!(
        notes.notes,
        [
            kaspar_teach::timeline::notes::ReviewNote {
                t_us: at,
                bookmark: false,
                text: "child points at the pig".into()
            },
            kaspar_teach::timeline::notes::ReviewNote {
                t_us: at,
                bookmark: true,
                text: "bookmark".into()
            },
        ]
    );
    assert!(at > 0, "the cursor moved to the first trial");
    assert!(notes.warnings.is_empty(), "{:?}", notes.warnings);
    // reopened, the notes are there; the folder's analysis does not take the side file for a session
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    assert!(
        h.query_by_label_contains("review note: child points at the pig")
            .is_some()
    );
    match open(dir.path()).unwrap() {
        Opened::Folder(f) => assert_eq!(f.analysis.recordings.len(), 1),
        Opened::Session(_) => panic!("a folder opens as a folder"),
    }
}

#[test]
fn a_session_cut_off_by_a_crash_opens_and_says_it_is_incomplete() {
    let (_dir, path) = copy_of("ASD-1.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // the first 100 lines and half of the next, as a killed program leaves them
    let mut cut = lines[..100].join("\n");
    cut.push('\n');
    cut.push_str(&lines[100][..lines[100].len() / 2]);
    std::fs::write(&path, cut).unwrap();
    let mut h = harness(ReviewApp::new(open(&path).unwrap()));
    h.run();
    assert!(
        h.query_by_label_contains("Incomplete: this session has no end")
            .is_some()
    );
    assert!(
        h.query_by_label_contains("the last line is incomplete")
            .is_some()
    );
    // what it holds is there: the trials before the cut
    h.get_by_label("Next trial").click();
    h.run();
    assert!(h.query_by_label("Q loc 1 tiger: -0.60").is_some());
}

#[test]
fn a_folder_opens_with_its_groups_and_a_session_from_it() {
    let mut h = harness(ReviewApp::new(open(&fixtures()).unwrap()));
    h.run();
    assert!(h.query_by_label("4 sessions").is_some());
    assert!(h.query_by_label("2.67 ± 1.21 (min 2, max 5)").is_some());
    assert!(h.query_by_label("3.67 ± 1.03 (min 2, max 5)").is_some());
    assert!(
        h.query_by_label("trials_per_problem: z = 1.511, p = 0.1307")
            .is_some()
    );
    h.get_by_label("TD-1.ron (TD)").click();
    h.run();
    assert!(h.state_mut().session().is_some());
    h.get_by_label("Back to the folder").click();
    h.run();
    assert!(h.query_by_label("4 sessions").is_some());
}

fn run(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 5e-4
}

#[test]
fn report_writes_the_known_statistics_and_the_figures_of_the_fixture_folder() {
    let out = tempfile::tempdir().unwrap();
    let dir = fixtures();
    run(&[
        "report",
        dir.to_str().unwrap(),
        "-o",
        out.path().to_str().unwrap(),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sessions"], 4);
    assert_eq!(summary["problems"], 12);
    assert_eq!(summary["trials"], 38);
    let td = &summary["by_condition"]["TD"];
    let asd = &summary["by_condition"]["ASD"];
    let tpp = |g: &serde_json::Value, k: &str| g["trials_per_problem"][k].as_f64().unwrap();
    assert!(close(tpp(td, "mean"), 16.0 / 6.0) && close(tpp(td, "sd"), 1.2111));
    assert!(close(tpp(asd, "mean"), 22.0 / 6.0) && close(tpp(asd, "sd"), 1.0328));
    assert_eq!((tpp(td, "min"), tpp(td, "max")), (2.0, 5.0));
    assert_eq!((tpp(asd, "min"), tpp(asd, "max")), (2.0, 5.0));
    assert_eq!(
        td["trials_per_problem_histogram"],
        serde_json::json!([0, 0, 4, 1, 0, 1])
    );
    assert_eq!(
        asd["trials_per_problem_histogram"],
        serde_json::json!([0, 0, 1, 1, 3, 1])
    );
    assert_eq!(
        (
            td["perseverative_errors"].as_u64(),
            asd["perseverative_errors"].as_u64()
        ),
        (Some(0), Some(1))
    );
    assert_eq!(
        (td["win_shifts"].as_u64(), asd["win_shifts"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(
        (
            td["lucky_first_guesses"].as_u64(),
            asd["lucky_first_guesses"].as_u64()
        ),
        (Some(4), Some(1))
    );
    assert_eq!(asd["incorrect_feedback"]["false_positives"], 1);
    assert_eq!(td["incorrect_feedback"]["false_positives"], 0);
    let wmw = &summary["comparison"]["wilcoxon_mann_whitney"]["trials_per_problem"];
    assert_eq!(
        summary["comparison"]["groups"],
        serde_json::json!(["ASD", "TD"])
    );
    assert_eq!(wmw["u"], 27.0);
    assert!(close(wmw["z"].as_f64().unwrap(), 1.5115), "{wmw}");
    assert!(close(wmw["p"].as_f64().unwrap(), 0.1307), "{wmw}");
    // Fig. 6 for TD: two problems per correct toy; the cat's row is 0.84 for the cat and -0.3 for the pig
    // (TD-2 said pig first and got red), the monkey's row averages 0.936 and 0.84
    let fig6 = &summary["final_q_by_toy"]["TD"];
    assert_eq!(fig6["problems"], serde_json::json!([2, 0, 2, 0, 0, 2]));
    let cat = fig6["mean"][2].as_array().unwrap();
    let row: Vec<f64> = cat.iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(
        close(row[2], 0.84) && close(row[4], -0.3) && close(row[0], 0.0),
        "{row:?}"
    );
    assert!(close(fig6["mean"][0][0].as_f64().unwrap(), 0.888));
    assert!(fig6["mean"][1][0].is_null(), "no problem had the tiger");
    // the same numbers as `stats --json` (one computation for both)
    let stats: serde_json::Value =
        serde_json::from_slice(&run(&["stats", dir.to_str().unwrap(), "--json"]).stdout).unwrap();
    assert_eq!(stats["by_condition"], summary["by_condition"]);

    // the figures: Fig. 5 a mean line per group over trial numbers 1 to 5, the histogram's bars, Fig. 6's cells
    let fig5 = std::fs::read_to_string(out.path().join("fig5-entropy-by-trial.svg")).unwrap();
    assert!(fig5.starts_with("<svg"));
    for group in ["TD", "ASD"] {
        let line = fig5
            .lines()
            .find(|l| l.contains(&format!(r#"class="mean" data-group="{group}""#)))
            .unwrap_or_else(|| panic!("no {group} line"));
        let path = line
            .split("d=\"M ")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        assert_eq!(path.split(" L ").count(), 5, "{group}: {path}");
    }
    assert_eq!(fig5.matches(r#"class="spread""#).count(), 2);
    let hist = std::fs::read_to_string(out.path().join("trials-per-problem.svg")).unwrap();
    assert!(hist.contains(r#"class="bar" data-group="TD" data-trials="2" data-problems="4""#));
    assert!(hist.contains(r#"class="bar" data-group="ASD" data-trials="4" data-problems="3""#));
    assert_eq!(hist.matches(r#"class="bar""#).count(), 7);
    let q = std::fs::read_to_string(out.path().join("fig6-final-q.svg")).unwrap();
    assert_eq!(q.matches(r#"class="cell""#).count(), 2 * 36);
    assert!(q.contains(">+0.84<") && q.contains(">-0.30<"));

    let summary_txt = std::fs::read_to_string(out.path().join("summary.txt")).unwrap();
    assert!(summary_txt.contains("== TD: 2 sessions"), "{summary_txt}");
    assert!(
        summary_txt.contains("trials_per_problem  z = 1.511, p = 0.1307"),
        "{summary_txt}"
    );
    let csv = std::fs::read_to_string(out.path().join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 38);
    // one ELAN file per session
    for name in ["TD-1", "TD-2", "ASD-1", "ASD-2"] {
        assert!(
            out.path().join(format!("elan/{name}.txt")).is_file(),
            "{name}"
        );
    }
}

#[test]
fn the_elan_export_puts_each_kind_of_event_on_its_tier() {
    let (_dir, path) = copy_of("TD-1.ron");
    let mut review = Review::open(&path).unwrap();
    review
        .add_note(3_000_000, "looks at Kaspar", false)
        .unwrap();
    let out = run(&["export", path.to_str().unwrap(), "--format", "elan"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("tier\tbegin\tend\tannotation"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split('\t').collect()).collect();
    assert!(
        rows.iter().all(|r| r.len() == 4),
        "four columns on every line"
    );
    for r in &rows {
        let (b, e): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
        assert!(e > b, "{r:?}");
    }
    let tier = |name: &str| rows.iter().filter(|r| r[0] == name).collect::<Vec<_>>();
    // 9 trials: 9 guesses and 9 presses, each guess from its decision to its press
    assert_eq!(tier("Guess").len(), 9);
    assert_eq!(tier("Press").len(), 9);
    assert!(
        tier("Guess")[0][3].starts_with("location 1, trial 1: cat"),
        "{:?}",
        tier("Guess")[0]
    );
    assert_eq!(tier("Problem").len(), 3);
    assert!(tier("Problem")[1][3].contains("solved: monkey, 5 trials"));
    assert_eq!(tier("Kaspar points").len(), 9);
    let says = tier("Kaspar says");
    assert!(says.iter().any(|r| r[3] == "Is that the cat?"));
    assert!(
        says.iter()
            .any(|r| r[3] == "Hello, I am Kaspar. Can you teach me the names of the animals?")
    );
    assert_eq!(tier("Review notes").len(), 1);
    assert_eq!(tier("Review notes")[0][1], "3.000");
    // two sessions at once are refused: ELAN lines one up with one video
    let both = Command::new(env!("CARGO_BIN_EXE_kaspar-teach"))
        .args([
            "export",
            path.to_str().unwrap(),
            fixtures().join("TD-2.ron").to_str().unwrap(),
            "--format",
            "elan",
        ])
        .output()
        .unwrap();
    assert!(!both.status.success());
}

/// A folder of twelve sessions, six of each condition, with one session's children's answers: the folder's
/// review shows Fig. 5's analysis of variance (as the analysis computes it) and the questionnaires' numbers.
#[test]
fn a_folder_shows_the_anova_of_fig_5_and_the_questionnaires() {
    use kaspar_teach::questionnaire::{Answer, Phase};
    use kaspar_teach::timeline::answers::Answers;
    let dir = tempfile::tempdir().unwrap();
    for i in 0..12 {
        let condition = if i < 6 { "TD" } else { "ASD" };
        let out = dir.path().join(format!("{condition}-{i}.ron"));
        run(&[
            "headless",
            "--fast",
            "--seed",
            &(40 + i).to_string(),
            "--condition",
            condition,
            "--out",
            out.to_str().unwrap(),
        ]);
    }
    let mut answers = Answers::default();
    let path = Answers::path_for(&dir.path().join("TD-0.ron"));
    for (child, value) in [("C1", Some(5)), ("C2", Some(4)), ("C3", None)] {
        answers
            .add(&path, Answer::new(child, "fun", Phase::Post, value))
            .unwrap();
    }
    let opened = open(dir.path()).unwrap();
    let Opened::Folder(folder) = &opened else {
        panic!("a folder opens as a folder");
    };
    let anova = folder
        .analysis
        .entropy_anova(kaspar_teach::review::analysis::ANOVA_MIN_PROBLEMS)
        .expect("18 problems a group are enough");
    let trial_line = format!(
        "trial number: F({}, {}) = {:.2}, p = {:.3e}",
        anova.trial.df, anova.residual_df, anova.trial.f, anova.trial.p
    );
    let mut h = harness(ReviewApp::new(opened));
    h.run();
    assert!(h.query_by_label("12 sessions").is_some());
    assert!(
        h.query_by_label_contains("Two-way ANOVA (Type II)")
            .is_some()
    );
    assert!(h.query_by_label(&trial_line).is_some(), "{trial_line}");
    assert!(h.query_by_label_contains("group: F(1, ").is_some());
    // two answers and one missing: n 2, mean 4.50, in every table (all sessions and TD)
    assert_eq!(h.query_all_by_label("fun after mean 4.50").count(), 2);
}
