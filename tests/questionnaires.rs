//! The questionnaires of section 6.3 through `report`: a session recorded by the real binary, the answers of
//! three children beside it (`X.answers.ron`, worked out by hand), and the numbers in summary.json and
//! summary.txt. The answers file is never taken for a session. And the README's replay of the paper's study
//! (tools/paper-comparison.sh) on the binary.

mod common;

use kaspar_teach::questionnaire::{Answer, Phase};
use kaspar_teach::timeline::answers::Answers;

fn answer(child: &str, item: &str, phase: Phase, value: Option<u8>) -> Answer {
    Answer::new(child, item, phase, value)
}

#[test]
fn report_gives_the_questionnaires_numbers_worked_out_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let sessions = dir.path().join("sessions");
    std::fs::create_dir(&sessions).unwrap();
    let session = sessions.join("S1.ron");
    common::run(
        &[
            "headless",
            "--fast",
            "--seed",
            "5",
            "--condition",
            "TD",
            "--out",
            session.to_str().unwrap(),
        ],
        dir.path(),
    );
    let path = Answers::path_for(&session);
    let mut answers = Answers::default();
    for a in [
        answer("C1", "fun", Phase::Post, Some(5)),
        answer("C2", "fun", Phase::Post, Some(4)),
        answer("C3", "fun", Phase::Post, None),
        answer("C1", "friend_or_toy", Phase::Pre, Some(1)),
        answer("C1", "friend_or_toy", Phase::Post, Some(0)),
        answer("C2", "friend_or_toy", Phase::Pre, Some(0)),
        answer("C2", "friend_or_toy", Phase::Post, Some(0)),
        answer("C3", "friend_or_toy", Phase::Pre, Some(1)),
        answer("C3", "friend_or_toy", Phase::Post, Some(0)),
        // a corrected tap: the later answer counts
        answer("C1", "recognise", Phase::Pre, Some(2)),
        answer("C1", "recognise", Phase::Pre, Some(1)),
        answer("C1", "recognise", Phase::Post, Some(3)),
        answer("C2", "recognise", Phase::Pre, Some(2)),
        answer("C2", "recognise", Phase::Post, Some(2)),
        answer("C3", "recognise", Phase::Pre, Some(4)),
        answer("C3", "recognise", Phase::Post, Some(5)),
    ] {
        answers.add(&path, a).unwrap();
    }
    let out = dir.path().join("report");
    common::run(
        &[
            "report",
            sessions.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["sessions"], 1, "the answers file is no session");
    let items = json["questionnaires"]["all"].as_array().unwrap();
    let item = |key: &str| items.iter().find(|i| i["item"] == key).unwrap();
    let fun = &item("fun")["phases"][0];
    assert_eq!(
        (fun["n"].as_u64(), fun["missing"].as_u64()),
        (Some(2), Some(1))
    );
    assert_eq!(fun["mean"], 4.5);
    assert_eq!(fun["counts"], serde_json::json!([0, 0, 0, 1, 1]));
    let m = &item("friend_or_toy")["mcnemar"];
    assert_eq!((m["b"].as_u64(), m["c"].as_u64()), (Some(0), Some(2)));
    assert!((m["p"].as_f64().unwrap() - 0.5).abs() < 1e-9, "{m}");
    let w = &item("recognise")["signed_rank"];
    assert_eq!(w["w_plus"], 3.0);
    assert_eq!(w["zeros"], 1);
    assert!((w["p_exact"].as_f64().unwrap() - 0.5).abs() < 1e-9, "{w}");
    assert_eq!(
        json["questionnaires"]["by_condition"]["TD"],
        json["questionnaires"]["all"]
    );
    let text = std::fs::read_to_string(out.join("summary.txt")).unwrap();
    assert!(
        text.contains("McNemar: b = 0, c = 2, exact p = 0.5000"),
        "{text}"
    );
    // the figure: fun after playing is one bar of three thirds (4, 5 and no answer in grey) of the 280 px of
    // a whole bar; the only grey segment in the figure
    let svg = std::fs::read_to_string(out.join("questionnaire.svg")).unwrap();
    let rects: Vec<&str> = svg.lines().filter(|l| l.starts_with("<rect x=")).collect();
    let grey: Vec<&&str> = rects.iter().filter(|l| l.contains("#c8c8c8")).collect();
    assert_eq!(grey.len(), 1, "{svg}");
    let x = grey[0].split('"').nth(1).unwrap();
    let fun_bar: Vec<&&str> = rects
        .iter()
        .filter(|l| l.split('"').nth(1) == Some(x))
        .collect();
    assert_eq!(fun_bar.len(), 3);
    assert!(fun_bar.iter().all(|l| l.contains(r#"height="93.3""#)));
    assert!(fun_bar[0].contains("#bede78") && fun_bar[1].contains("#7dcd7d"));
    assert!(svg.contains(">McNemar p = 0.500<") && svg.contains(">friend_or_toy<"));
    // friend or toy before: C1 and C3 toy, C2 friend; after: all three friend
    assert!(svg.contains(r#"height="186.7""#) && svg.contains(r#"height="280.0""#));
}

#[test]
fn a_questionnaire_file_is_checked_before_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.ron");
    std::fs::write(
        &q,
        "(items: [(key: \"\", text: \"?\", kind: Choice(options: [\"a\", \"b\"]), asked: Both)])",
    )
    .unwrap();
    let done = common::bin()
        .args(["report", "tests/data", "--questionnaire"])
        .arg(&q)
        .arg("-o")
        .arg(dir.path().join("out"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("has no key") && stderr.contains("q.ron"),
        "{stderr}"
    );
    assert!(!dir.path().join("out").exists());
}

/// The guide's questionnaire file (Statistics) is the default one, and reads as a file would.
#[test]
fn the_guides_questionnaire_is_the_papers_default() {
    let readme = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/guide/src/statistics.md"
    ))
    .unwrap();
    let start = readme.find("```ron\n(items: [").expect("the example") + "```ron\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("q.ron");
    std::fs::write(&path, &readme[start..end]).unwrap();
    let q = kaspar_teach::questionnaire::Questionnaire::load(&path).unwrap();
    assert_eq!(q, kaspar_teach::questionnaire::Questionnaire::default());
}

/// The guide's replay of the paper's study: one replication of 16 TD and 9 ASD sessions through the binary
/// and `report`, one line with K and the analysis of variance of Fig. 5.
#[test]
fn the_paper_comparison_tool_replays_the_studys_25_sessions() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new("bash")
        .arg(root.join("tools/paper-comparison.sh"))
        .args(["1", env!("CARGO_BIN_EXE_kaspar-teach")])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split('\t').collect()).collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert_eq!(lines[0][1], "K");
    let k: u32 = lines[1][1].parse().unwrap();
    assert!((4..=6).contains(&k), "{text}");
    let p_trial: f64 = lines[1][3].parse().unwrap();
    assert!(p_trial < 1e-10, "{text}");
    let p_group: f64 = lines[1][4].parse().unwrap();
    assert!((0.0..=1.0).contains(&p_group));
}
