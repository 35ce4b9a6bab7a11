//! A study seen from the outside, through the binary: `study init` allocating the roster (balanced,
//! alternate, random, reproducibly from the seed), its refusals, `headless --study` running the next group
//! with its arm's settings and recording them, the deviations from the arm, `study exclude`, `study status`
//! (including a session killed mid-way) and `study export` against `stats`, and a hostile study.ron.
// a study's scenarios run from `study init` to the report in one test each, the steps in the order a
// researcher takes them: longer than a function of the library may be, on purpose
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::*;
use kaspar_teach::study::Study;
use kaspar_teach::timeline::{Act, EventKind, Recording, read_timeline};

const SPOKEN: &str = "spoken:say_uncertainty=true";
const SILENT: &str = "silent:say_uncertainty=false";

/// Every file under `dir` with its bytes, to compare before and after.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let name = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                out.insert(format!("{name}/"), Vec::new());
                stack.push(p);
            } else {
                out.insert(name, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Runs the binary in `dir` and checks it refused with status 2, naming `says`, and changed nothing there.
fn refused_unchanged(dir: &Path, args: &[&str], says: &str) {
    let before = snapshot(dir);
    let out = bin().args(args).current_dir(dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(says), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert_eq!(snapshot(dir), before, "{args:?} changed the folder");
}

/// `study init DIR --conditions TD=16,ASD=9` with the two arms and `extra`.
fn init(dir: &Path, study: &str, extra: &[&str]) {
    let mut args = vec![
        "study",
        "init",
        study,
        "--conditions",
        "TD=16,ASD=9",
        "--arm",
        SPOKEN,
        "--arm",
        SILENT,
    ];
    args.extend_from_slice(extra);
    run(&args, dir);
}

/// The plan in `dir/study/study.ron`, read as the program reads it.
fn plan(dir: &Path, study: &str) -> Study {
    let text = std::fs::read_to_string(dir.join(study).join("study.ron")).unwrap();
    ron::from_str(&text).unwrap()
}

fn study_bytes(dir: &Path, study: &str) -> Vec<u8> {
    std::fs::read(dir.join(study).join("study.ron")).unwrap()
}

/// The number of groups of each arm within `condition`.
fn sizes(plan: &Study, condition: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for g in plan.groups.iter().filter(|g| g.condition == condition) {
        *out.entry(g.arm.clone()).or_insert(0) += 1;
    }
    out
}

fn status(dir: &Path, study: &str) -> serde_json::Value {
    json(&run(&["study", "status", study, "--json"], dir))
}

/// The JSON status of group `id`.
fn group<'a>(status: &'a serde_json::Value, id: &str) -> &'a serde_json::Value {
    status["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["id"] == id)
        .unwrap_or_else(|| panic!("no group {id} in {status}"))
}

/// Runs `headless --study study --fast` with `extra` and returns the recording's path (as printed).
fn headless(dir: &Path, study: &str, extra: &[&str]) -> PathBuf {
    let mut args = vec!["headless", "--study", study, "--fast"];
    args.extend_from_slice(extra);
    let out = run(&args, dir);
    let path = dir.join(stdout(&out).trim());
    assert!(path.is_file(), "{}", path.display());
    path
}

/// The recordings (`.ron`, not side files) in `dir/study/sessions`, sorted.
fn recordings(dir: &Path, study: &str) -> Vec<PathBuf> {
    let sessions = dir.join(study).join("sessions");
    if !sessions.is_dir() {
        return Vec::new();
    }
    let mut out: Vec<PathBuf> = std::fs::read_dir(sessions)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    out.sort();
    out
}

/// The uncertainty sentences of the recording's configuration (keys and texts), and what the recording
/// says of them: each trial's phrase, and each uncertainty utterance Kaspar said.
fn uncertainty(rec: &Recording) -> (Vec<String>, Vec<String>) {
    let levels = &rec.header.config.speech.levels;
    assert!(!levels.is_empty());
    let mut phrases = Vec::new();
    let mut said = Vec::new();
    for e in &rec.events {
        match &e.kind {
            EventKind::Trial(t) => phrases.push(t.phrase.clone()),
            EventKind::Act(Act::Say { sentence, .. }) => {
                for u in sentence {
                    if levels.iter().any(|l| l.key == u.key || l.text == u.text) {
                        said.push(u.text.clone());
                    }
                }
            }
            _ => {}
        }
    }
    (phrases, said)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Kills and reaps a child on every way out of a test, so no session is left running.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `headless --study s --speed 20` (paced, so it can be stopped mid-way) in `dir`.
fn paced(dir: &Path) -> Reaped {
    let child = bin()
        .args(["headless", "--study", "s", "--speed", "20", "--seed", "9"])
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    Reaped(child)
}

/// Waits until a recording of `dir/s/sessions` holds a trial, and returns it.
fn first_trial(dir: &Path, child: &mut Reaped) -> PathBuf {
    let deadline = Instant::now() + Duration::from_mins(1);
    loop {
        let trial = recordings(dir, "s").into_iter().find(|p| {
            std::fs::read_to_string(p).is_ok_and(|t| t.lines().any(|l| l.contains("kind:Trial(")))
        });
        if let Some(p) = trial {
            return p;
        }
        assert!(
            child.0.try_wait().unwrap().is_none(),
            "the session ended before its first trial"
        );
        assert!(Instant::now() < deadline, "no trial recorded in a minute");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Balanced allocation of TD=16, ASD=9 to two arms: 8 and 8 within TD, 5 and 4 within ASD, each block of
/// two (the default block: the number of arms) within a condition holding both arms; `status --json` counts
/// the same; the same seed gives the same study.ron byte for byte in another folder, another seed another
/// roster; a block of four holds each arm twice.
#[test]
fn balanced_allocation_is_stratified_in_blocks_and_reproducible_from_its_seed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = run(
        &[
            "study",
            "init",
            "one",
            "--conditions",
            "TD=16,ASD=9",
            "--arm",
            SPOKEN,
            "--arm",
            SILENT,
            "--seed",
            "7",
            "--name",
            "uncertainty-2027",
        ],
        d,
    );
    assert!(stdout(&out).contains("25 groups"), "{}", stdout(&out));
    let p = plan(d, "one");
    assert_eq!(p.name, "uncertainty-2027");
    assert_eq!(p.seed, 7);
    assert_eq!(
        p.allocation,
        kaspar_teach::study::Allocation::Balanced { block: 2 }
    );
    assert_eq!(p.arm_names(), ["spoken", "silent"]);
    assert_eq!(p.arms[0].settings.say_uncertainty, Some(true));
    assert_eq!(p.arms[1].settings.say_uncertainty, Some(false));
    assert!(p.excluded.is_empty());
    let ids: Vec<String> = p.groups.iter().map(|g| g.id.clone()).collect();
    let expected: Vec<String> = (1..=25).map(|i| format!("G{i:02}")).collect();
    assert_eq!(ids, expected);
    assert!(p.groups[..16].iter().all(|g| g.condition == "TD"));
    assert!(p.groups[16..].iter().all(|g| g.condition == "ASD"));
    let td = sizes(&p, "TD");
    assert_eq!(td.get("spoken"), Some(&8), "{td:?}");
    assert_eq!(td.get("silent"), Some(&8), "{td:?}");
    let asd = sizes(&p, "ASD");
    let mut asd_sizes: Vec<usize> = asd.values().copied().collect();
    asd_sizes.sort_unstable();
    assert_eq!(asd_sizes, [4, 5], "{asd:?}");
    assert_eq!(asd.len(), 2, "{asd:?}");
    // permuted blocks of two within each condition: every whole block holds both arms
    for block in p.groups[..16].chunks(2).chain(p.groups[16..24].chunks(2)) {
        assert_ne!(block[0].arm, block[1].arm, "{block:?}");
    }

    // the status counts what the plan holds, every group still to run
    let s = status(d, "one");
    assert_eq!(s["name"], "uncertainty-2027");
    assert_eq!(s["next"], "G01");
    assert_eq!(s["warnings"].as_array().unwrap().len(), 0, "{s}");
    for (condition, by_arm) in [("TD", &td), ("ASD", &asd)] {
        for (arm, n) in by_arm {
            let c = &s["counts"][arm][condition];
            assert_eq!(c["groups"], *n, "{arm} {condition}: {c}");
            assert_eq!(c["to_run"], *n, "{arm} {condition}: {c}");
            assert_eq!(c["done"], 0);
            assert_eq!(c["incomplete"], 0);
            assert_eq!(c["excluded"], 0);
        }
    }
    for g in s["groups"].as_array().unwrap() {
        assert_eq!(g["state"], "to run", "{g}");
        assert_eq!(g["sessions"].as_array().unwrap().len(), 0);
        let planned = p.group(g["id"].as_str().unwrap()).unwrap();
        assert_eq!(g["arm"], planned.arm.as_str());
        assert_eq!(g["condition"], planned.condition.as_str());
    }

    // the same seed in another folder: the same file, byte for byte
    init(d, "two", &["--seed", "7", "--name", "uncertainty-2027"]);
    assert_eq!(study_bytes(d, "one"), study_bytes(d, "two"));
    // another seed: another roster, still balanced
    init(d, "three", &["--seed", "8", "--name", "uncertainty-2027"]);
    assert_ne!(study_bytes(d, "one"), study_bytes(d, "three"));
    let other = plan(d, "three");
    assert_eq!(other.seed, 8);
    assert_ne!(other.groups, p.groups);
    assert_eq!(
        sizes(&other, "TD").values().copied().collect::<Vec<_>>(),
        [8, 8]
    );

    // a block of four: each whole block of a condition holds each arm twice
    init(d, "four", &["--seed", "7", "--block", "4"]);
    let four = plan(d, "four");
    assert_eq!(
        four.allocation,
        kaspar_teach::study::Allocation::Balanced { block: 4 }
    );
    for block in four.groups[..16]
        .chunks(4)
        .chain(four.groups[16..24].chunks(4))
    {
        let spoken = block.iter().filter(|g| g.arm == "spoken").count();
        assert_eq!(spoken, 2, "{block:?}");
    }
    let mut asd4: Vec<usize> = sizes(&four, "ASD").values().copied().collect();
    asd4.sort_unstable();
    assert_eq!(asd4, [4, 5]);
}

/// Alternate allocation gives the arms in turn within each condition, in the order they are given (TD 8/8,
/// ASD starting again with the first arm: 5/4); random allocation assigns every group to a known arm and is
/// reproducible from its seed.
#[test]
fn alternate_takes_the_arms_in_turn_and_random_is_reproducible_from_its_seed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "alt", &["--allocation", "alternate", "--seed", "3"]);
    let alt = plan(d, "alt");
    assert_eq!(alt.allocation, kaspar_teach::study::Allocation::Alternate);
    for (i, g) in alt.groups[..16].iter().enumerate() {
        assert_eq!(g.arm, ["spoken", "silent"][i % 2], "{g:?}");
    }
    for (i, g) in alt.groups[16..].iter().enumerate() {
        assert_eq!(g.arm, ["spoken", "silent"][i % 2], "{g:?}");
    }
    assert_eq!(
        sizes(&alt, "TD").values().copied().collect::<Vec<_>>(),
        [8, 8]
    );
    let asd = sizes(&alt, "ASD");
    assert_eq!(asd.get("spoken"), Some(&5));
    assert_eq!(asd.get("silent"), Some(&4));

    init(
        d,
        "rand1",
        &["--allocation", "random", "--seed", "11", "--name", "r"],
    );
    init(
        d,
        "rand2",
        &["--allocation", "random", "--seed", "11", "--name", "r"],
    );
    assert_eq!(study_bytes(d, "rand1"), study_bytes(d, "rand2"));
    let r = plan(d, "rand1");
    assert_eq!(r.allocation, kaspar_teach::study::Allocation::Random);
    assert_eq!(r.groups.len(), 25);
    assert!(
        r.groups
            .iter()
            .all(|g| g.arm == "spoken" || g.arm == "silent"),
        "{:?}",
        r.groups
    );
    assert_eq!(r.groups.iter().filter(|g| g.condition == "TD").count(), 16);
    assert_eq!(r.groups.iter().filter(|g| g.condition == "ASD").count(), 9);
    init(
        d,
        "rand3",
        &["--allocation", "random", "--seed", "12", "--name", "r"],
    );
    assert_ne!(plan(d, "rand3").groups, r.groups);
    // the status counts every group under its arm
    let s = status(d, "rand1");
    let counted: u64 = ["spoken", "silent"]
        .iter()
        .flat_map(|a| ["TD", "ASD"].map(|c| s["counts"][a][c]["groups"].as_u64().unwrap_or(0)))
        .sum();
    assert_eq!(counted, 25, "{s}");
}

/// `study init` refuses with status 2 and writes nothing: over an existing study.ron without --force (the
/// file unchanged byte for byte), with a misspelt setting (named), with fewer groups than arms, into a
/// folder that is a file, with a block that does not fit the arms, with an arm named twice, with a setting
/// given twice in one arm; `--force`
/// replaces a plan with no recordings, but not once the study's sessions hold one.
#[test]
fn init_refuses_without_writing_and_force_replaces_only_a_plan_never_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1"]);
    let before = study_bytes(d, "s");
    let two = |name: &'static str, conditions: &'static str| {
        vec![
            "study",
            "init",
            name,
            "--conditions",
            conditions,
            "--arm",
            SPOKEN,
            "--arm",
            SILENT,
        ]
    };
    refused_unchanged(d, &two("s", "TD=4"), "exists: add --force");
    assert_eq!(study_bytes(d, "s"), before);
    refused_unchanged(
        d,
        &[
            "study",
            "init",
            "new",
            "--conditions",
            "TD=4",
            "--arm",
            "spoken:say_uncertanty=true",
            "--arm",
            SILENT,
        ],
        "say_uncertanty",
    );
    assert!(!d.join("new").exists());
    // a setting given twice in one arm: refused, not collapsed to the last one
    refused_unchanged(
        d,
        &[
            "study",
            "init",
            "new",
            "--conditions",
            "TD=4",
            "--arm",
            "spoken:say_uncertainty=true,alpha=0.5,say_uncertainty=false",
            "--arm",
            SILENT,
        ],
        "say_uncertainty is given twice",
    );
    assert!(!d.join("new").exists());
    refused_unchanged(
        d,
        &[
            "study",
            "init",
            "new",
            "--conditions",
            "TD=4",
            "--arm",
            "spoken:alpha=3",
            "--arm",
            SILENT,
        ],
        "alpha",
    );
    refused_unchanged(
        d,
        &two("new", "TD=1"),
        "1 group cannot be allocated to 2 arms",
    );
    refused_unchanged(
        d,
        &two("new", "TD=0,ASD=1"),
        "at least as many groups as arms",
    );
    assert!(!d.join("new").exists());
    let mut block = two("new", "TD=4");
    block.extend(["--block", "3"]);
    refused_unchanged(d, &block, "block of 3");
    refused_unchanged(
        d,
        &[
            "study",
            "init",
            "new",
            "--conditions",
            "TD=4",
            "--arm",
            SPOKEN,
            "--arm",
            "spoken:say_uncertainty=false",
        ],
        "named twice",
    );
    refused_unchanged(d, &two("new", "TD=4,TD=2"), "given twice");
    assert!(!d.join("new").exists());
    std::fs::write(d.join("plain"), "a file of the researcher's").unwrap();
    refused_unchanged(d, &two("plain", "TD=4"), "plain is a file");

    // --force replaces a plan nobody has run
    run(
        &[
            "study",
            "init",
            "s",
            "--conditions",
            "TD=4",
            "--arm",
            SPOKEN,
            "--arm",
            SILENT,
            "--seed",
            "2",
            "--force",
        ],
        d,
    );
    let replaced = plan(d, "s");
    assert_eq!(replaced.seed, 2);
    assert_eq!(replaced.groups.len(), 4);
    // once a group has been run, not even --force replaces it
    headless(d, "s", &["--seed", "1"]);
    let mut force = two("s", "TD=8");
    force.push("--force");
    refused_unchanged(d, &force, "holds 1 files");
    assert_eq!(plan(d, "s"), replaced);
}

/// Four headless runs play the roster's first four groups in order: the status shows them done and the
/// fifth next; each recording's header names the study, the group's arm and its settings, with no
/// deviation, and the group's id and condition; the arm that does not say its uncertainty says no
/// uncertainty sentence (every trial's phrase empty), the other says one before every guess.
#[test]
fn headless_runs_the_next_groups_with_their_arms_settings_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--name", "uncertainty-2027"]);
    let p = plan(d, "s");
    let mut paths = Vec::new();
    for seed in 1..=4 {
        let path = headless(d, "s", &["--seed", &seed.to_string()]);
        assert!(
            path.starts_with(d.join("s").join("sessions")),
            "{}",
            path.display()
        );
        paths.push(path);
    }
    let s = status(d, "s");
    assert_eq!(s["next"], p.groups[4].id.as_str(), "{s}");
    for (i, g) in p.groups.iter().enumerate() {
        let gs = group(&s, &g.id);
        let sessions = gs["sessions"].as_array().unwrap();
        if i < 4 {
            assert_eq!(gs["state"], "done", "{gs}");
            assert_eq!(sessions.len(), 1, "{gs}");
            assert_eq!(sessions[0]["ended"], "normal");
            assert!(sessions[0]["excluded"].is_null());
            assert!(
                paths[i].ends_with(format!("{}.ron", sessions[0]["id"].as_str().unwrap())),
                "{gs}"
            );
        } else {
            assert_eq!(gs["state"], "to run", "{gs}");
            assert!(sessions.is_empty());
        }
    }
    let done: u64 = ["spoken", "silent"]
        .iter()
        .map(|a| s["counts"][a]["TD"]["done"].as_u64().unwrap())
        .sum();
    assert_eq!(done, 4, "{s}");

    let mut arms_seen = Vec::new();
    for (path, g) in paths.iter().zip(&p.groups) {
        let rec = read_timeline(path).unwrap();
        assert!(rec.is_complete(), "{}", path.display());
        assert_eq!(rec.header.meta.group_id, g.id);
        assert_eq!(rec.header.meta.condition, g.condition);
        let info = rec
            .header
            .study
            .as_ref()
            .expect("the header names the study");
        assert_eq!(info.name, "uncertainty-2027");
        assert_eq!(info.arm, g.arm);
        assert_eq!(info.settings, p.arm(&g.arm).unwrap().settings);
        assert!(info.deviations.is_empty(), "{:?}", info.deviations);
        let spoken = g.arm == "spoken";
        assert_eq!(rec.header.config.speech.express_uncertainty, spoken);
        let (phrases, said) = uncertainty(&rec);
        assert!(!phrases.is_empty(), "{}: no trial", path.display());
        let levels: Vec<&str> = rec
            .header
            .config
            .speech
            .levels
            .iter()
            .map(|l| l.text.as_str())
            .collect();
        if spoken {
            assert!(
                phrases.iter().all(|ph| levels.contains(&ph.as_str())),
                "{phrases:?}"
            );
            assert_eq!(said.len(), phrases.len(), "{said:?} {phrases:?}");
            assert_eq!(said, phrases);
        } else {
            assert!(phrases.iter().all(String::is_empty), "{phrases:?}");
            assert!(said.is_empty(), "{said:?}");
        }
        arms_seen.push(g.arm.clone());
    }
    // both arms were played (balanced blocks of two: the first two groups differ)
    assert!(arms_seen.iter().any(|a| a == "spoken"), "{arms_seen:?}");
    assert!(arms_seen.iter().any(|a| a == "silent"), "{arms_seen:?}");
    // the recordings' own texts are the configuration's
    let texts: Vec<String> = kaspar_teach::config::Config::default()
        .speech
        .levels
        .iter()
        .map(|l| l.text.clone())
        .collect();
    assert_eq!(
        texts,
        [
            "I have no idea.",
            "I am not entirely sure.",
            "I think I know the answer."
        ]
    );
}

/// A learner flag given with --study is used and recorded as a deviation from the arm (its setting, the
/// arm's value, the value used): `--alpha 0.3` over an arm leaving alpha at the configuration's 0.6, and
/// over an arm fixing 0.5; a flag equal to the arm's value is no deviation; --group-id or --condition
/// other than the roster's are refused.
#[test]
fn a_learner_flag_with_study_is_recorded_as_a_deviation_from_the_arm() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &[
            "study",
            "init",
            "s",
            "--conditions",
            "TD=4",
            "--arm",
            "plain:say_uncertainty=true",
            "--arm",
            "slow:say_uncertainty=true,alpha=0.5",
            "--allocation",
            "alternate",
            "--seed",
            "1",
        ],
        d,
    );
    let dev = |path: &Path| {
        let rec = read_timeline(path).unwrap();
        let info = rec.header.study.clone().unwrap();
        (rec.header.config.learner.alpha, info)
    };
    // G01, arm plain: alpha from the configuration
    let (alpha, info) = dev(&headless(d, "s", &["--seed", "1", "--alpha", "0.3"]));
    assert_eq!(info.arm, "plain");
    assert_eq!(alpha, 0.3);
    assert_eq!(info.deviations.len(), 1, "{:?}", info.deviations);
    assert_eq!(info.deviations[0].setting, "alpha");
    assert_eq!(info.deviations[0].arm, "0.6");
    assert_eq!(info.deviations[0].used, "0.3");
    // G02, arm slow: alpha fixed by the arm
    let (alpha, info) = dev(&headless(d, "s", &["--seed", "2", "--alpha", "0.3"]));
    assert_eq!(info.arm, "slow");
    assert_eq!(info.settings.alpha, Some(0.5));
    assert_eq!(alpha, 0.3);
    assert_eq!(info.deviations.len(), 1, "{:?}", info.deviations);
    assert_eq!(
        (
            info.deviations[0].setting.as_str(),
            info.deviations[0].arm.as_str(),
            info.deviations[0].used.as_str()
        ),
        ("alpha", "0.5", "0.3")
    );
    // G03, arm plain: the arm's own value given again is no deviation
    let (alpha, info) = dev(&headless(d, "s", &["--seed", "3", "--alpha", "0.6"]));
    assert_eq!(alpha, 0.6);
    assert!(info.deviations.is_empty(), "{:?}", info.deviations);
    // the roster's id and condition are the study's
    refused_unchanged(
        d,
        &["headless", "--study", "s", "--fast", "--group-id", "G01"],
        "--group-id",
    );
    refused_unchanged(
        d,
        &["headless", "--study", "s", "--fast", "--condition", "ASD"],
        "--condition",
    );
    refused_unchanged(
        d,
        &["headless", "--study", "s", "--fast", "--out", "x.ron"],
        "--out",
    );
    // every group run but the fourth; once it is run, no group is left
    headless(d, "s", &["--seed", "4"]);
    refused_unchanged(d, &["headless", "--study", "s", "--fast"], "still to run");
}

/// An arm that supervises every guess has no researcher to press Go in a headless run: refused, nothing
/// recorded.
#[test]
fn a_supervised_arm_is_refused_by_a_headless_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &[
            "study",
            "init",
            "s",
            "--conditions",
            "TD=2",
            "--arm",
            "held:supervision=wait",
            "--arm",
            "free:supervision=off",
            "--allocation",
            "alternate",
        ],
        d,
    );
    refused_unchanged(d, &["headless", "--study", "s", "--fast"], "supervises");
    assert!(recordings(d, "s").is_empty());
    // the other arm runs
    let path = headless(d, "s", &["--group", "G02", "--seed", "1"]);
    assert_eq!(read_timeline(&path).unwrap().header.meta.group_id, "G02");
}

/// The refusals say why in words a researcher can act on: a reason with a TAB says so, one with a terminal's
/// ESC names the character; a condition of 5000 characters is quoted in part and the limit named (by
/// `study init` and `headless --condition` alike), a TAB in one refused the same way.
#[test]
fn refusals_name_the_character_and_the_limit_they_refuse() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    let first = headless(d, "s", &["--seed", "1"]);
    let id = read_timeline(&first).unwrap().header.session_id;
    for (why, says) in [
        (
            "fire\talarm",
            "the reason holds a TAB: write it with spaces",
        ),
        ("fire\u{1b}[31malarm", "control character (U+001B, ESC"),
        ("fire\nalarm", "the reason is one line"),
    ] {
        refused_unchanged(d, &["study", "exclude", "s", &id, "--why", why], says);
    }
    let long = "x".repeat(5000);
    for condition in [long.as_str(), "T\tD"] {
        let conditions = format!("{condition}=4");
        let arms = ["--arm", SPOKEN, "--arm", SILENT];
        let mut args = vec!["study", "init", "new", "--conditions", &conditions];
        args.extend(arms);
        for args in [args, vec!["headless", "--fast", "--condition", condition]] {
            let out = bin().args(&args).current_dir(d).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{err}");
            assert!(err.contains("of 1 to 20 letters, digits"), "{err}");
            assert!(err.len() < 400, "{} bytes of message", err.len());
            if condition.len() > 40 {
                assert!(err.contains("(5000 bytes in all)"), "{err}");
            }
        }
    }
    assert!(!d.join("new").exists() && !d.join("sessions").exists());
}

/// While a session records, `study status` shows it running and says it is being recorded, not that it
/// "did not end normally".
#[test]
fn a_session_still_recording_is_said_to_be_running_not_broken() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1"]);
    let mut child = paced(d);
    first_trial(d, &mut child);
    let out = run(&["study", "status", "s"], d);
    // the status's warnings are part of its text
    let said = format!("{}{}", stdout(&out), String::from_utf8_lossy(&out.stderr));
    assert!(!said.contains("did not end normally"), "{said}");
    assert!(said.contains("is being recorded now"), "{said}");
    assert!(said.contains("(running now)"), "{said}");
    assert!(
        child.0.try_wait().unwrap().is_none(),
        "the paced session ended"
    );
}

/// `study exclude` writes the exclusion with its reason into study.ron; the status shows the session
/// excluded, and its group excluded when that was its only session (the counts too, and it is not next);
/// excluding the same session again, or a session the study does not hold, is refused with status 2 and
/// study.ron unchanged.
#[test]
fn exclude_records_the_session_and_its_reason_and_refuses_twice_or_unknown() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    let first = headless(d, "s", &["--seed", "1"]);
    headless(d, "s", &["--seed", "2"]);
    let id = read_timeline(&first).unwrap().header.session_id;
    let out = run(
        &["study", "exclude", "s", &id, "--why", "  fire alarm  "],
        d,
    );
    assert!(stdout(&out).contains(&id), "{}", stdout(&out));
    let p = plan(d, "s");
    assert_eq!(p.excluded.len(), 1);
    assert_eq!(p.excluded[0].session, id);
    assert_eq!(p.excluded[0].why, "fire alarm");
    // the rest of the plan as it was
    assert_eq!(p.groups.len(), 25);
    assert_eq!(p.seed, 5);

    let s = status(d, "s");
    let g = group(&s, "G01");
    assert_eq!(g["state"], "excluded", "{g}");
    assert_eq!(g["sessions"][0]["id"], id.as_str());
    assert_eq!(g["sessions"][0]["excluded"], "fire alarm");
    assert_eq!(group(&s, "G02")["state"], "done");
    assert_eq!(s["next"], "G03", "{s}");
    let arm = p.groups[0].arm.as_str();
    assert_eq!(s["counts"][arm]["TD"]["excluded"], 1, "{s}");
    let text = stdout(&run(&["study", "status", "s"], d));
    assert!(text.contains("excluded: fire alarm"), "{text}");

    let before = study_bytes(d, "s");
    refused_unchanged(
        d,
        &["study", "exclude", "s", &id, "--why", "again"],
        "already excluded (fire alarm)",
    );
    refused_unchanged(
        d,
        &[
            "study",
            "exclude",
            "s",
            "20270101T000000Z-s99",
            "--why",
            "x",
        ],
        "no session",
    );
    refused_unchanged(
        d,
        &["study", "exclude", "s", "", "--why", "x"],
        "no session",
    );
    let other = read_timeline(&recordings(d, "s")[1])
        .unwrap()
        .header
        .session_id;
    refused_unchanged(
        d,
        &["study", "exclude", "s", &other, "--why", "   "],
        "reason",
    );
    assert_eq!(study_bytes(d, "s"), before);
}

/// `study export`: one row per group in the roster's order; a group with a session has the numbers `stats
/// --json` gives for that session's file; groups to run, and a group whose only session is excluded, have
/// empty numbers; the table is refused onto study.ron, onto a recording (even with --force) and onto an
/// existing file without --force, each with status 2.
#[test]
fn export_gives_one_row_per_group_with_the_numbers_stats_gives() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    let p = plan(d, "s");
    let mut paths = Vec::new();
    for seed in 1..=3 {
        paths.push(headless(d, "s", &["--seed", &seed.to_string()]));
    }
    // the third group's only session is left out
    let third = read_timeline(&paths[2]).unwrap().header.session_id;
    run(
        &["study", "exclude", "s", &third, "--why", "a child left"],
        d,
    );
    run(&["study", "export", "s", "-o", "groups.csv"], d);
    let text = std::fs::read_to_string(d.join("groups.csv")).unwrap();
    let (header, rows) = csv_rows(&text);
    assert_eq!(
        &header[..kaspar_teach::study::export::COLUMNS.len()],
        kaspar_teach::study::export::COLUMNS
    );
    assert!(
        header[kaspar_teach::study::export::COLUMNS.len()..]
            .iter()
            .all(|h| h.ends_with("_before") || h.ends_with("_after")),
        "{header:?}"
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), 25);
    let ids: Vec<&str> = rows.iter().map(|r| r[col("id")].as_str()).collect();
    let roster: Vec<&str> = p.groups.iter().map(|g| g.id.as_str()).collect();
    assert_eq!(ids, roster);
    for (row, g) in rows.iter().zip(&p.groups) {
        assert_eq!(row[col("condition")], g.condition);
        assert_eq!(row[col("arm")], g.arm);
    }
    let numbers = [
        "problems",
        "trials_per_problem",
        "final_entropy",
        "final_q_entropy",
        "lucky_first_guesses",
        "perseverative_errors",
        "win_shifts",
    ];
    for (i, path) in paths.iter().take(2).enumerate() {
        let row = &rows[i];
        assert_eq!(row[col("state")], "done");
        assert_eq!(row[col("sessions")], "1");
        assert_eq!(row[col("last_ended")], "normal");
        let stats = json(&run(&["stats", path.to_str().unwrap(), "--json"], d));
        for key in [
            "problems",
            "lucky_first_guesses",
            "perseverative_errors",
            "win_shifts",
        ] {
            let want = stats[key]
                .as_u64()
                .unwrap_or_else(|| panic!("{key}: {stats}"));
            assert_eq!(row[col(key)], want.to_string(), "{key} of {}", row[0]);
        }
        for key in ["trials_per_problem", "final_entropy", "final_q_entropy"] {
            let want = stats[key]["mean"]
                .as_f64()
                .unwrap_or_else(|| panic!("{key}: {stats}"));
            let got: f64 = row[col(key)]
                .parse()
                .unwrap_or_else(|_| panic!("{key}: {row:?}"));
            assert!(close(got, want), "{key} of {}: {got} != {want}", row[0]);
        }
    }
    let excluded = &rows[2];
    assert_eq!(excluded[col("state")], "excluded");
    assert_eq!(excluded[col("sessions")], "0");
    for (row, state) in [
        (excluded, "excluded"),
        (&rows[3], "to run"),
        (&rows[24], "to run"),
    ] {
        assert_eq!(row[col("state")], state);
        for key in numbers {
            assert_eq!(row[col(key)], "", "{key} of {} ({state}): {row:?}", row[0]);
        }
    }

    // the table is never written over the plan, a recording, or an existing file unasked
    refused_unchanged(
        d,
        &["study", "export", "s", "-o", "s/study.ron", "--force"],
        "study.ron is one of the inputs",
    );
    let rec = paths[0]
        .strip_prefix(d)
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    refused_unchanged(
        d,
        &["study", "export", "s", "-o", &rec, "--force"],
        "holds its recordings and their side files only",
    );
    // nor any other file there, which every later status would have to skip
    refused_unchanged(
        d,
        &["study", "export", "s", "-o", "s/sessions/table.csv"],
        "holds its recordings and their side files only",
    );
    refused_unchanged(
        d,
        &["study", "export", "s", "-o", "groups.csv"],
        "groups.csv exists: add --force",
    );
    // with --force an existing table is replaced; without -o the table goes to standard output
    std::fs::write(d.join("groups.csv"), "old").unwrap();
    run(&["study", "export", "s", "-o", "groups.csv", "--force"], d);
    assert_eq!(std::fs::read_to_string(d.join("groups.csv")).unwrap(), text);
    assert_eq!(stdout(&run(&["study", "export", "s"], d)), text);
}

/// A session killed with SIGKILL mid-way leaves its group `incomplete`, its session ended "no end
/// recorded"; the next run without --group plays the first group still to run, not the incomplete one;
/// `--group` runs the incomplete group again, after which it is done with both sessions; a done group, or
/// one the study does not have, given with --group is refused.
#[test]
fn a_killed_session_leaves_its_group_incomplete_and_group_runs_it_again() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    let mut child = paced(d);
    let killed = first_trial(d, &mut child);
    signal(&child.0, Signal::SIGKILL).unwrap();
    let exit = child.0.wait().unwrap();
    assert!(!exit.success(), "{exit:?}");
    let rec = read_timeline(&killed).unwrap();
    assert!(!rec.is_complete(), "the killed session recorded an end");
    assert_eq!(rec.header.meta.group_id, "G01");
    let killed_id = rec.header.session_id.clone();

    let s = status(d, "s");
    let g = group(&s, "G01");
    assert_eq!(g["state"], "incomplete", "{g}");
    assert_eq!(g["sessions"].as_array().unwrap().len(), 1);
    assert_eq!(g["sessions"][0]["id"], killed_id.as_str());
    assert_eq!(g["sessions"][0]["ended"], "no end recorded");
    assert_eq!(s["next"], "G02", "{s}");
    let arm = plan(d, "s").groups[0].arm.clone();
    assert_eq!(s["counts"][arm.as_str()]["TD"]["incomplete"], 1, "{s}");

    // without --group: the first group to run
    let next = headless(d, "s", &["--seed", "10"]);
    assert_eq!(read_timeline(&next).unwrap().header.meta.group_id, "G02");
    assert_eq!(group(&status(d, "s"), "G01")["state"], "incomplete");
    // with --group: the incomplete one again
    let again = headless(d, "s", &["--group", "G01", "--seed", "11"]);
    let again = read_timeline(&again).unwrap();
    assert_eq!(again.header.meta.group_id, "G01");
    assert_eq!(again.header.study.as_ref().unwrap().arm, arm);
    let s = status(d, "s");
    let g = group(&s, "G01");
    assert_eq!(g["state"], "done", "{g}");
    let ended: BTreeMap<String, String> = g["sessions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| {
            (
                x["id"].as_str().unwrap().to_string(),
                x["ended"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(ended.len(), 2, "{g}");
    assert_eq!(ended[&killed_id], "no end recorded");
    assert_eq!(ended[&again.header.session_id], "normal");
    assert_eq!(s["next"], "G03", "{s}");
    assert_eq!(s["counts"][arm.as_str()]["TD"]["incomplete"], 0, "{s}");

    // a done group, or one not in the roster, is refused
    refused_unchanged(
        d,
        &["headless", "--study", "s", "--fast", "--group", "G01"],
        "group G01 is done",
    );
    refused_unchanged(
        d,
        &["headless", "--study", "s", "--fast", "--group", "G99"],
        "no group \"G99\"",
    );
    assert_eq!(recordings(d, "s").len(), 3);
}

/// A hostile study.ron (cut short, a group allocated to an arm the study does not have, a group listed
/// twice, a group named like a child, a path for a group id, an arm setting out of range, an unknown
/// field, not a study at all, a folder): `study status` refuses with status 2 naming study.ron, and
/// `headless --study` refuses with status 2 and records nothing.
#[test]
fn a_hostile_study_file_is_refused_by_status_and_headless_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "good", &["--seed", "1", "--name", "hostile"]);
    let good = std::fs::read_to_string(d.join("good/study.ron")).unwrap();
    let once = |from: &str, to: &str| {
        assert!(good.contains(from), "{from}");
        good.replacen(from, to, 1)
    };
    let cases: Vec<(&str, String, &str)> = vec![
        ("truncated", good[..good.len() / 2].to_string(), "study.ron"),
        ("empty", String::new(), "study.ron"),
        (
            "unknown-arm",
            once("arm: \"silent\"", "arm: \"loud\""),
            "\"loud\"",
        ),
        (
            "duplicate",
            once("id: \"G02\"", "id: \"G01\""),
            "listed twice",
        ),
        ("name", once("id: \"G03\"", "id: \"Anna\""), "pseudonymous"),
        (
            "path",
            once("id: \"G03\"", "id: \"../G03\""),
            "pseudonymous",
        ),
        (
            "alpha",
            once("say_uncertainty: Some(true)", "alpha: Some(3.0)"),
            "alpha",
        ),
        (
            "unknown-field",
            once("seed: 1,", "seed: 1, colour: \"red\","),
            "colour",
        ),
        (
            "not-a-study",
            "(toys: [\"monkey\"])".to_string(),
            "study.ron",
        ),
    ];
    for (name, text, says) in &cases {
        let study = d.join(name);
        std::fs::create_dir(&study).unwrap();
        std::fs::write(study.join("study.ron"), text).unwrap();
        let before = snapshot(d);
        for args in [
            vec!["study", "status", name, "--json"],
            vec!["study", "status", name],
            vec!["study", "export", name],
            vec!["headless", "--study", name, "--fast", "--seed", "1"],
            vec!["headless", "--study", name, "--fast", "--group", "G01"],
        ] {
            let out = bin().args(&args).current_dir(d).output().unwrap();
            let raw = String::from_utf8_lossy(&out.stderr).into_owned();
            // with --json the message is the "error" of one JSON object
            let err = if args.contains(&"--json") {
                let v: serde_json::Value = serde_json::from_str(raw.trim())
                    .unwrap_or_else(|e| panic!("{name} {args:?}: not JSON ({e}): {raw}"));
                assert_eq!(v["exit_code"], 2, "{name} {args:?}: {raw}");
                v["error"].as_str().unwrap_or_default().to_string()
            } else {
                raw
            };
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(err.contains("study.ron"), "{name} {args:?}: {err}");
            assert!(err.contains(says), "{name} {args:?}: {err}");
            assert!(!err.contains("panicked"), "{name} {args:?}: {err}");
            assert!(out.stdout.is_empty(), "{name} {args:?}");
            assert!(recordings(d, name).is_empty(), "{name} {args:?}");
        }
        assert_eq!(snapshot(d), before, "{name}: the folder changed");
    }
    // study.ron a folder, and a study folder that is a file
    std::fs::create_dir_all(d.join("folder/study.ron")).unwrap();
    std::fs::write(d.join("afile"), "x").unwrap();
    for name in ["folder", "afile", "missing"] {
        let before = snapshot(d);
        for args in [
            vec!["study", "status", name],
            vec!["headless", "--study", name, "--fast"],
        ] {
            let out = bin().args(&args).current_dir(d).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(err.contains(name), "{name} {args:?}: {err}");
            assert!(!err.contains("panicked"), "{name} {args:?}: {err}");
        }
        assert_eq!(snapshot(d), before, "{name}: the folder changed");
    }
    // the good study still runs
    headless(d, "good", &["--seed", "1"]);
}

/// A session ended by SIGTERM records its end (`terminated`) and leaves its group incomplete.
#[test]
fn a_terminated_session_leaves_its_group_incomplete_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    let mut child = paced(d);
    first_trial(d, &mut child);
    signal(&child.0, Signal::SIGTERM).unwrap();
    child.0.wait().unwrap();
    let s = status(d, "s");
    let g = group(&s, "G01");
    assert_eq!(g["state"], "incomplete", "{g}");
    assert_eq!(g["sessions"][0]["ended"], "terminated", "{g}");
    assert_eq!(s["next"], "G02");
}

/// A recording played under one arm is not silently counted under another: when study.ron is edited after
/// a group was run so that the group's arm is no longer the one its recording names, the status says so.
#[test]
fn a_recording_under_another_arm_than_the_plans_is_warned_of() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--allocation", "alternate"]);
    let path = headless(d, "s", &["--seed", "1"]);
    let id = read_timeline(&path).unwrap().header.session_id;
    let file = d.join("s/study.ron");
    let text = std::fs::read_to_string(&file).unwrap();
    let edited = text.replacen(
        "(id: \"G01\", condition: \"TD\", arm: \"spoken\"",
        "(id: \"G01\", condition: \"TD\", arm: \"silent\"",
        1,
    );
    assert_ne!(edited, text);
    std::fs::write(&file, edited).unwrap();
    let s = status(d, "s");
    let warnings: Vec<&str> = s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(serde_json::Value::as_str)
        .collect();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains(&id) && w.contains("spoken")),
        "{s}"
    );
}

/// A configuration file given with --study never changes a setting silently: the run is refused, or what
/// it changed from the arm is recorded as a deviation, as a learner flag is.
#[test]
fn a_config_file_with_study_is_refused_or_recorded_as_a_deviation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5"]);
    std::fs::write(
        d.join("mine.ron"),
        "(learner: (alpha: 0.3, beta: 8.0, gamma: 0.0, q_init: 0.0))",
    )
    .unwrap();
    let out = bin()
        .args([
            "--config", "mine.ron", "headless", "--study", "s", "--fast", "--seed", "1",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    if out.status.code() == Some(2) {
        assert!(recordings(d, "s").is_empty());
        return;
    }
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = read_timeline(&d.join(stdout(&out).trim())).unwrap();
    assert_eq!(rec.header.config.learner.alpha, 0.3);
    let info = rec.header.study.unwrap();
    assert!(
        info.deviations
            .iter()
            .any(|x| x.setting == "alpha" && x.arm == "0.6" && x.used == "0.3"),
        "{:?}",
        info.deviations
    );
}

/// A group is known by a pseudonym: a name given as --group-id is refused before anything is recorded.
#[test]
fn a_name_as_the_group_id_of_a_headless_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["Anna", "Anna Smith", "G-ASD-1"] {
        refused_unchanged(
            dir.path(),
            &["headless", "--fast", "--group-id", name],
            "never a name",
        );
    }
    assert!(!dir.path().join("sessions").exists());
}

/// `report` on a study folder: an excluded session is counted nowhere and summary.txt names it with its
/// reason; summary.json has each arm and each arm within each condition with the numbers `stats` gives for
/// that arm's sessions, the two arms compared, and Fig. 5 has a line per arm.
#[test]
fn report_on_a_study_leaves_the_excluded_out_says_so_and_compares_the_arms() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--allocation", "alternate"]);
    let paths: Vec<PathBuf> = (1..=5)
        .map(|seed| headless(d, "s", &["--seed", &seed.to_string()]))
        .collect();
    let excluded = read_timeline(&paths[0]).unwrap();
    run(
        &[
            "study",
            "exclude",
            "s",
            excluded.session_id(),
            "--why",
            "fire alarm",
        ],
        d,
    );
    let out = run(&["report", "s"], d);
    let written = stdout(&out);
    assert!(written.contains("s/report/summary.json"), "{written}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s/report/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sessions"], 4);
    assert_eq!(summary["study"], "s");
    assert_eq!(
        summary["excluded_sessions"][0]["session"],
        excluded.session_id()
    );
    assert_eq!(summary["excluded_sessions"][0]["why"], "fire alarm");
    let text = std::fs::read_to_string(d.join("s/report/summary.txt")).unwrap();
    assert!(
        text.contains(&format!("  - {}: fire alarm", excluded.session_id())),
        "{text}"
    );
    assert!(
        text.contains("not counted in any number of this report"),
        "{text}"
    );
    assert!(
        !d.join(format!("s/report/elan/{}.txt", excluded.session_id()))
            .exists()
    );
    // each arm's numbers are those stats gives for the arm's sessions that count
    for arm in ["spoken", "silent"] {
        let files: Vec<String> = paths[1..]
            .iter()
            .filter(|p| read_timeline(p).unwrap().header.study.unwrap().arm == arm)
            .map(|p| p.strip_prefix(d).unwrap().display().to_string())
            .collect();
        assert!(!files.is_empty());
        let mut args = vec!["stats", "--json"];
        args.extend(files.iter().map(String::as_str));
        let stats = json(&run(&args, d));
        let by = &summary["by_arm"][arm];
        for key in ["problems", "trials", "lucky_first_guesses", "win_shifts"] {
            assert_eq!(by[key], stats[key], "{arm} {key}");
        }
        assert!(close(
            by["trials_per_problem"]["mean"].as_f64().unwrap(),
            stats["trials_per_problem"]["mean"].as_f64().unwrap()
        ));
        let conditions = summary["by_arm_and_condition"][arm].as_object().unwrap();
        let problems: u64 = conditions
            .values()
            .map(|c| c["problems"].as_u64().unwrap())
            .sum();
        assert_eq!(Some(problems), by["problems"].as_u64());
    }
    assert_eq!(summary["arms_comparison"]["arms"][0], "spoken");
    // the p value is scipy's for the two arms' trials per problem, worked out from the report's own
    // trials.csv: the same rows, the two-sided exact or normal test as the report names it
    let p = summary["arms_comparison"]["wilcoxon_mann_whitney"]["trials_per_problem"]["p"]
        .as_f64()
        .unwrap();
    let arms: BTreeMap<String, String> = paths[1..]
        .iter()
        .map(|p| {
            let rec = read_timeline(p).unwrap();
            (rec.session_id().to_string(), rec.header.study.unwrap().arm)
        })
        .collect();
    let expected = scipy_mann_whitney_p(&d.join("s/report/trials.csv"), &arms);
    assert!((p - expected).abs() < 1e-9, "p {p}, scipy {expected}");
    assert!(
        text.contains("Wilcoxon-Mann-Whitney, arm spoken against arm silent"),
        "{text}"
    );
    let fig = std::fs::read_to_string(d.join("s/report/fig5-entropy-by-trial-by-arm.svg")).unwrap();
    assert!(fig.contains("data-group=\"spoken\"") && fig.contains("data-group=\"silent\""));
    // the report is never written over without --force
    let again = bin().args(["report", "s"]).current_dir(d).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
}

/// scipy's two-sided Wilcoxon-Mann-Whitney p (normal approximation with the tie correction, no continuity
/// correction, as the guide says the report's is) of the trials per problem of arm "spoken" against arm
/// "silent", each problem's trials counted from a report's trials.csv and its session's arm from `arms`.
fn scipy_mann_whitney_p(csv: &Path, arms: &BTreeMap<String, String>) -> f64 {
    let (header, rows) = csv_rows(&std::fs::read_to_string(csv).unwrap());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (session, round, problem) = (col("session"), col("round"), col("problem"));
    let mut trials: BTreeMap<(String, String, String), u32> = BTreeMap::new();
    for r in &rows {
        *trials
            .entry((r[session].clone(), r[round].clone(), r[problem].clone()))
            .or_default() += 1;
    }
    let sample = |arm: &str| -> Vec<u32> {
        trials
            .iter()
            .filter(|((s, _, _), _)| arms.get(s).unwrap_or_else(|| panic!("no arm for {s}")) == arm)
            .map(|(_, n)| *n)
            .collect()
    };
    let (x, y) = (sample("spoken"), sample("silent"));
    assert!(!x.is_empty() && !y.is_empty(), "{x:?} {y:?}");
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-sdk/bin/python");
    let out = std::process::Command::new(&python)
        .args([
            "-c",
            "import json, sys\nfrom scipy.stats import mannwhitneyu\n\
             r = mannwhitneyu(json.loads(sys.argv[1]), json.loads(sys.argv[2]), use_continuity=False, \
             alternative='two-sided', method='asymptotic')\nprint(repr(float(r.pvalue)))",
        ])
        .arg(format!("{x:?}"))
        .arg(format!("{y:?}"))
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}: run tools/setup-debian.sh", python.display()));
    assert!(
        out.status.success(),
        "scipy: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout(&out).trim().parse().unwrap()
}

/// The questionnaire ticks come from the answers beside the group's recording: before is complete when every
/// child who answered then has an entry for every item asked before; after is not while a child's answers
/// are missing, and is once they are there. The table gives each item's mean over the group's children.
#[test]
fn the_questionnaires_complete_follow_the_answers_beside_the_recording() {
    use kaspar_teach::questionnaire::{Answer, Phase};
    use kaspar_teach::timeline::answers::Answers;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--allocation", "alternate"]);
    let path = headless(d, "s", &["--seed", "1"]);
    let g = |s: &serde_json::Value| {
        let g = group(s, "G01");
        (
            g["questionnaire_before"].as_bool().unwrap(),
            g["questionnaire_after"].as_bool().unwrap(),
        )
    };
    assert_eq!(g(&status(d, "s")), (false, false));
    let side = Answers::path_for(&path);
    let mut answers = Answers::default();
    for (child, value) in [("C1", 2), ("C2", 4)] {
        for item in ["recognise", "copy_sounds", "friend_or_toy"] {
            let v = if item == "friend_or_toy" { 1 } else { value };
            answers
                .add(&side, Answer::new(child, item, Phase::Pre, Some(v)))
                .unwrap();
        }
    }
    for item in ["recognise", "copy_sounds", "fun", "friend_or_toy"] {
        answers
            .add(&side, Answer::new("C1", item, Phase::Post, Some(1)))
            .unwrap();
    }
    answers
        .add(&side, Answer::new("C2", "recognise", Phase::Post, Some(5)))
        .unwrap();
    assert_eq!(g(&status(d, "s")), (true, false));
    // a child who did not answer is an entry too ("no answer"), not a missing one
    for item in ["copy_sounds", "fun", "friend_or_toy"] {
        answers
            .add(&side, Answer::new("C2", item, Phase::Post, None))
            .unwrap();
    }
    assert_eq!(g(&status(d, "s")), (true, true));
    let table = stdout(&run(&["study", "export", "s"], d));
    let (header, rows) = csv_rows(&table);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let first = &rows[0];
    assert_eq!(first[col("id")], "G01");
    assert_eq!(first[col("children")], "2");
    assert_eq!(first[col("recognise_before")], "3");
    assert_eq!(first[col("recognise_after")], "3");
    // C2's fun is "no answer": the mean is C1's alone
    assert_eq!(first[col("fun_after")], "1");
    assert!(!header.iter().any(|h| h == "fun_before"));
}

/// A session being recorded shows as `running` (not as killed), and a second run of the same group is
/// refused while it runs; once it is killed the group is `incomplete` and can be run again.
#[test]
fn a_running_session_shows_as_running_and_its_group_is_not_run_twice_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--allocation", "alternate"]);
    let mut child = paced(d);
    let path = first_trial(d, &mut child);
    let s = status(d, "s");
    let g = group(&s, "G01");
    assert_eq!(g["state"], "running", "{s}");
    assert_eq!(g["sessions"][0]["running"], true);
    assert_eq!(s["next"], "G02");
    assert_eq!(s["counts"]["spoken"]["TD"]["running"], 1);
    let text = stdout(&run(&["study", "status", "s"], d));
    assert!(text.contains("(running now)"), "{text}");
    let twice = bin()
        .args(["headless", "--study", "s", "--group", "G01", "--fast"])
        .current_dir(d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&twice.stderr);
    assert_eq!(twice.status.code(), Some(2), "{err}");
    assert!(err.contains("being run by another session"), "{err}");
    assert_eq!(recordings(d, "s"), vec![path.clone()]);
    drop(child);
    let s = status(d, "s");
    assert_eq!(group(&s, "G01")["state"], "incomplete", "{s}");
    headless(d, "s", &["--group", "G01", "--seed", "2"]);
    assert_eq!(group(&status(d, "s"), "G01")["state"], "done");
}

/// `init --force` never makes a new plan over sessions it cannot read: a damaged recording, or a side file
/// alone, is a session already run as far as a new allocation is concerned.
#[test]
fn init_force_is_refused_over_any_file_in_the_sessions_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1"]);
    std::fs::create_dir_all(d.join("s/sessions")).unwrap();
    std::fs::write(d.join("s/sessions/x.ron"), "(formt: damaged").unwrap();
    let mut args = vec![
        "study",
        "init",
        "s",
        "--conditions",
        "TD=4",
        "--arm",
        SPOKEN,
        "--arm",
        SILENT,
        "--seed",
        "99",
        "--force",
    ];
    refused_unchanged(d, &args, "holds 1 files");
    std::fs::remove_file(d.join("s/sessions/x.ron")).unwrap();
    std::fs::write(d.join("s/sessions/x.answers.ron"), "").unwrap();
    refused_unchanged(
        d,
        &args,
        "a new plan would allocate groups already run again",
    );
    std::fs::remove_file(d.join("s/sessions/x.answers.ron")).unwrap();
    args.retain(|a| *a != "99");
    args.retain(|a| *a != "--seed");
    run(&args, d);
    // a condition without groups is refused rather than dropped
    refused_unchanged(
        d,
        &[
            "study",
            "init",
            "t",
            "--conditions",
            "TD=2,ASD=0",
            "--arm",
            SPOKEN,
        ],
        "has no groups",
    );
}

/// The files study.ron names (an arm's configuration, the questionnaire) are inputs: no export is written
/// over them, not even with --force.
#[test]
fn export_never_writes_over_a_file_the_study_names() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &[
            "study",
            "init",
            "q",
            "--conditions",
            "TD=2",
            "--arm",
            "a:say_uncertainty=true",
            "--arm",
            "b:alpha=0.2",
            "--seed",
            "1",
        ],
        d,
    );
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/config.ron"),
        d.join("q/armcfg.ron"),
    )
    .unwrap();
    let file = d.join("q/study.ron");
    let text = std::fs::read_to_string(&file).unwrap().replace(
        "(say_uncertainty: Some(true))",
        "(config: Some(\"armcfg.ron\"))",
    );
    std::fs::write(&file, text).unwrap();
    run(&["study", "status", "q"], d);
    refused_unchanged(
        d,
        &["study", "export", "q", "-o", "q/armcfg.ron", "--force"],
        "is one of the inputs",
    );
}

/// A session recorded outside the study (a free session with a roster's group id, copied into its folder)
/// is not counted as the group's, and the status and the report say so; a copy of a recording cut short
/// never hides the whole one.
#[test]
fn a_session_recorded_outside_the_study_is_not_counted_and_a_cut_copy_never_hides_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1", "--allocation", "alternate"]);
    let free = run(
        &[
            "headless",
            "--fast",
            "--group-id",
            "G03",
            "--condition",
            "TD",
        ],
        d,
    );
    let free = d.join(stdout(&free).trim());
    std::fs::create_dir_all(d.join("s/sessions")).unwrap();
    std::fs::copy(&free, d.join("s/sessions/free.ron")).unwrap();
    let s = status(d, "s");
    assert_eq!(group(&s, "G03")["state"], "to run", "{s}");
    assert!(
        s["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("recorded outside the study")),
        "{s}"
    );
    let whole = headless(d, "s", &["--seed", "2"]);
    let text = std::fs::read_to_string(&whole).unwrap();
    // a copy cut short, first by its name
    std::fs::write(d.join("s/sessions/0000.ron"), &text[..3000]).unwrap();
    let s = status(d, "s");
    assert_eq!(group(&s, "G01")["state"], "done", "{s}");
    let out = run(&["report", "s"], d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("recorded outside the study"), "{err}");
    assert!(err.contains("the more complete"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s/report/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sessions"], 1);
    let stats = json(&run(&["stats", "--json", whole.to_str().unwrap()], d));
    assert_eq!(summary["problems"], stats["problems"]);
}

/// Four runs started at once never record one group twice: each group has at most one session, and a run
/// that lost the race for its group says so (exit 2) rather than record it again.
#[test]
fn runs_started_at_once_never_record_one_group_twice() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1"]);
    let children: Vec<Reaped> = (0..4)
        .map(|i| {
            Reaped(
                bin()
                    .args(["headless", "--study", "s", "--fast", "--seed"])
                    .arg((i + 1).to_string())
                    .current_dir(d)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap(),
            )
        })
        .collect();
    let mut codes = Vec::new();
    for mut c in children {
        let status = c.0.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(c.0.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(
            status.success() || (status.code() == Some(2) && err.contains("another session")),
            "{status:?}: {err}"
        );
        codes.push(status.code());
    }
    let s = status(d, "s");
    let mut runs = 0;
    for g in s["groups"].as_array().unwrap() {
        let n = g["sessions"].as_array().unwrap().len();
        assert!(n <= 1, "{} has {n} sessions: {s}", g["id"]);
        runs += n;
    }
    assert_eq!(
        runs,
        codes.iter().filter(|c| **c == Some(0)).count(),
        "{codes:?}"
    );
    assert!(runs >= 1);
}

/// The refusal the race above may or may not meet, made certain: while a paced session records G01, a run
/// asked for G01 is refused with status 2 naming the running session and records nothing, and a run asked
/// for the next group takes G02, not G01.
#[test]
fn a_run_for_a_group_another_session_records_is_refused_and_the_next_run_takes_the_next_group() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "1"]);
    let mut child = paced(d);
    let running = first_trial(d, &mut child);
    let running_id = read_timeline(&running).unwrap().session_id().to_string();
    assert_eq!(read_timeline(&running).unwrap().header.meta.group_id, "G01");
    let out = bin()
        .args(["headless", "--study", "s", "--group", "G01", "--fast"])
        .current_dir(d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("group G01 is being run by another session now") && err.contains(&running_id),
        "{err}"
    );
    assert_eq!(recordings(d, "s"), vec![running.clone()]);
    let next = headless(d, "s", &["--seed", "2"]);
    assert_eq!(read_timeline(&next).unwrap().header.meta.group_id, "G02");
    assert!(
        child.0.try_wait().unwrap().is_none(),
        "the paced session ended"
    );
}

/// Answers beside a study's recording that the questionnaire does not take (a value out of its scale, a
/// name for a child) are not counted, and the status says so.
#[test]
fn answers_the_questionnaire_does_not_take_are_not_counted() {
    use kaspar_teach::questionnaire::{Answer, Phase};
    use kaspar_teach::timeline::answers::Answers;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    init(d, "s", &["--seed", "5", "--allocation", "alternate"]);
    let path = headless(d, "s", &["--seed", "1"]);
    let side = Answers::path_for(&path);
    let mut answers = Answers::default();
    answers
        .add(&side, Answer::new("C1", "recognise", Phase::Pre, Some(9)))
        .unwrap();
    answers
        .add(&side, Answer::new("Anna", "recognise", Phase::Pre, Some(4)))
        .unwrap();
    let s = status(d, "s");
    assert_eq!(group(&s, "G01")["questionnaire_before"], false);
    let warnings = s["warnings"].to_string();
    assert!(warnings.contains("not one the questionnaire takes"), "{s}");
    let (header, rows) = csv_rows(&stdout(&run(&["study", "export", "s"], d)));
    let col = header.iter().position(|h| h == "recognise_before").unwrap();
    assert_eq!(rows[0][col], "");
    assert_eq!(
        rows[0][header.iter().position(|h| h == "children").unwrap()],
        "0"
    );
}
