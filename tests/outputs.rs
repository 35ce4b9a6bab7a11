//! The output guard seen from the outside: every way a clumsy or hostile command line could write over a
//! recording, an input or a researcher's own file, through the binary. Each is refused with status 2 and a
//! message naming the file, and the disk is byte for byte as it was.

mod common;

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

/// Every file under `dir` with its bytes (links as their targets), to compare before and after.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let name = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.file_type().is_symlink() {
                let target = std::fs::read_link(&p).unwrap();
                out.insert(name, target.to_string_lossy().into_owned().into_bytes());
            } else if meta.is_dir() {
                stack.push(p);
            } else {
                out.insert(name, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Runs the binary in `dir` and checks it refused with status 2, naming `says`, and changed nothing there.
fn refused(dir: &Path, args: &[&str], says: &str) {
    let before = snapshot(dir);
    let out = common::bin().args(args).current_dir(dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(says), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert_eq!(snapshot(dir), before, "{args:?} changed the folder");
}

/// A folder with a recorded session, its notes, a config and a body file of the researcher's.
fn study() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::run(
        &["headless", "--fast", "--seed", "2", "--out", "s/one.ron"],
        d,
    );
    std::fs::write(d.join("s/one.notes.ron"), "").unwrap();
    std::fs::write(d.join("config.ron"), "()").unwrap();
    std::fs::write(
        d.join("body.ron"),
        kaspar_teach::robot::BodyConfig::kaspar_1c()
            .unwrap()
            .to_ron()
            .unwrap(),
    )
    .unwrap();
    std::fs::write(d.join("s/trials.csv"), "the researcher's own").unwrap();
    std::fs::write(d.join("mine.wav"), "a recording of the room").unwrap();
    std::os::unix::fs::symlink(d.join("s/one.ron"), d.join("link.wav")).unwrap();
    dir
}

/// `headless --wav` onto the session's own --out, its --config, its --body, its --script, an existing file
/// and another recording through a link: refused before the session, nothing written.
#[test]
fn headless_wav_never_writes_over_an_input_an_existing_file_or_through_a_link() {
    let dir = study();
    let d = dir.path();
    let head = ["headless", "--fast", "--seed", "3"];
    let with = |extra: &[&'static str]| {
        let mut v: Vec<&str> = head.to_vec();
        v.extend_from_slice(extra);
        v
    };
    refused(
        d,
        &with(&["--out", "new.ron", "--wav", "new.ron"]),
        "new.ron is one of the inputs",
    );
    refused(
        d,
        &[
            "--config",
            "config.ron",
            "headless",
            "--fast",
            "--wav",
            "config.ron",
        ],
        "config.ron is one of the inputs",
    );
    refused(
        d,
        &with(&["--body", "body.ron", "--wav", "./body.ron"]),
        "is one of the inputs",
    );
    refused(
        d,
        &with(&["--wav", "mine.wav"]),
        "mine.wav exists: add --force",
    );
    refused(
        d,
        &with(&["--wav", "link.wav", "--force"]),
        "link.wav is a link",
    );
    refused(
        d,
        &with(&["--wav", "s/one.ron", "--force"]),
        "s/one.ron is a recorded session",
    );
    refused(d, &with(&["--wav", "s/one.notes.ron"]), "side file");
    // with --force an existing file of no session is replaced, complete, and 0600
    common::run(
        &with(&["--wav", "mine.wav", "--force", "--out", "two.ron"]),
        d,
    );
    let wav = std::fs::read(d.join("mine.wav")).unwrap();
    assert_eq!(&wav[..4], b"RIFF");
    assert_eq!(&wav[8..12], b"WAVE");
    let mode = std::fs::metadata(d.join("mine.wav"))
        .unwrap()
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o600, "{mode:o}");
}

/// `report -o` into a folder that has a report's file already (a `trials.csv` of the researcher's own in
/// the input folder) is refused without --force; a side file's name is never taken by `export`.
#[test]
fn report_and_export_never_write_over_a_file_or_take_a_side_files_name() {
    let dir = study();
    let d = dir.path();
    refused(
        d,
        &["report", "s", "-o", "s"],
        "trials.csv exists: add --force",
    );
    refused(
        d,
        &[
            "export",
            "s/one.ron",
            "--format",
            "elan",
            "-o",
            "s/two.notes.ron",
        ],
        "side file",
    );
    refused(
        d,
        &[
            "export",
            "s/one.ron",
            "--format",
            "elan",
            "-o",
            "s/one.answers.ron",
        ],
        "side file",
    );
    // with --force the report's own files are replaced; the recording and its notes stay as they were
    let recording = std::fs::read(d.join("s/one.ron")).unwrap();
    common::run(&["report", "s", "-o", "s", "--force"], d);
    assert_eq!(std::fs::read(d.join("s/one.ron")).unwrap(), recording);
    assert!(d.join("s/one.notes.ron").exists());
}

/// `sweep` and `power` refuse an output they cannot write before they run (not after seconds of work).
#[test]
fn sweep_and_power_refuse_an_unwritable_output_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for args in [
        vec![
            "sweep", "--groups", "200000", "--alpha", "0.2,0.6", "-o", "/proc/x",
        ],
        vec![
            "power",
            "--groups-range",
            "4:8",
            "--a",
            "beta=8",
            "--b",
            "beta=3",
            "--studies",
            "2000",
            "-o",
            "/proc/x",
        ],
    ] {
        let started = std::time::Instant::now();
        refused(d, &args, "/proc/x");
        // the run itself takes seconds; the refusal comes before it
        assert!(
            started.elapsed() < std::time::Duration::from_secs(5),
            "{args:?} took {:?}",
            started.elapsed()
        );
    }
}

/// Outputs are created 0600 (folders 0700) whatever the umask.
#[test]
fn outputs_are_readable_by_their_owner_only_whatever_the_umask() {
    let dir = study();
    let d = dir.path();
    let under_umask_000 = |args: &[&str]| {
        let out = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask 000 && exec \"$0\" {}",
                args.iter()
                    .map(|a| format!("'{a}'"))
                    .collect::<Vec<_>>()
                    .join(" ")
            ))
            .arg(env!("CARGO_BIN_EXE_kaspar-teach"))
            .current_dir(d)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    under_umask_000(&["report", "s", "-o", "r"]);
    under_umask_000(&[
        "export",
        "s/one.ron",
        "--format",
        "trials-csv",
        "-o",
        "t.csv",
    ]);
    under_umask_000(&[
        "headless", "--fast", "--seed", "4", "--out", "u.ron", "--wav", "u.wav",
    ]);
    for f in [
        "r/summary.json",
        "r/trials.csv",
        "r/elan/one.txt",
        "t.csv",
        "u.wav",
        "u.ron",
    ] {
        let mode = std::fs::metadata(d.join(f)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{f}: {mode:o}");
    }
    for f in ["r", "r/elan"] {
        let mode = std::fs::metadata(d.join(f)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700, "{f}: {mode:o}");
    }
}

/// Values that used to make results wrong without a word, given as flags, are refused with status 2 and the
/// range: a duplicate key in a condition, an infinite learning rate, a negative count, a device given for a
/// recording, and a phrase too long for the recording's header.
#[test]
fn flag_values_that_mean_nothing_are_refused_with_status_2_and_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    refused(
        d,
        &[
            "power",
            "--groups-range",
            "2:4",
            "--a",
            "beta=8,beta=3",
            "--b",
            "beta=3",
        ],
        "beta is given twice",
    );
    refused(
        d,
        &["simulate", "--groups", "10", "--alpha", "inf"],
        "alpha",
    );
    refused(
        d,
        &["simulate", "--groups", "-1"],
        "-1 is not in 1..=100000000",
    );
    refused(
        d,
        &["headless", "--fast", "--debounce-ms", "-5"],
        "-5 is not in 0..=1000",
    );
    refused(d, &["review", "/dev/zero"], "not a regular file");
    let phrase = format!("(speech: (greeting: \"{}\"))", "a".repeat(1_300_000));
    std::fs::write(d.join("long.ron"), phrase).unwrap();
    refused(
        d,
        &["--config", "long.ron", "headless", "--fast"],
        "speech.greeting is 1300000 bytes: a phrase is at most 1024 bytes",
    );
}

/// `simulate`, `sweep` and `power` play one round; a configuration with swap rounds (which `headless` plays)
/// is refused, so that the Monte Carlo and a session never disagree for a seed.
#[test]
fn the_monte_carlo_refuses_a_configuration_it_would_play_otherwise_than_headless() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("swap.ron"), "(protocol: (swap_rounds: 1))").unwrap();
    for args in [
        vec!["--config", "swap.ron", "simulate", "--groups", "10"],
        vec![
            "--config", "swap.ron", "sweep", "--groups", "10", "--alpha", "0.5",
        ],
        vec![
            "--config",
            "swap.ron",
            "power",
            "--groups-range",
            "2:3",
            "--a",
            "beta=8",
            "--b",
            "beta=3",
        ],
    ] {
        refused(d, &args, "swap_rounds is 1");
    }
}

/// Nothing the analysis cannot use is dropped without a word: an answer out of its item's range, a line of
/// answers that is not UTF-8, a notes line that cannot be read and a trial naming a toy the header does not
/// have each give a warning on stderr and in summary.json's `warnings`, and the rest is read.
#[test]
fn what_the_analysis_cannot_use_is_warned_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::run(
        &["headless", "--fast", "--seed", "5", "--out", "s/a.ron"],
        d,
    );
    let text = std::fs::read_to_string(d.join("s/a.ron")).unwrap();
    let at = text.find("kind:Trial(").unwrap();
    let guess = text[at..].find("guess:\"").unwrap() + at + "guess:\"".len();
    let end = text[guess..].find('"').unwrap() + guess;
    let mut broken = text.clone();
    broken.replace_range(guess..end, "unicorn");
    std::fs::write(d.join("s/a.ron"), broken).unwrap();
    let mut answers = b"(child:\"C1\",item:\"fun\",phase:Post,value:Some(99))\n".to_vec();
    answers.extend_from_slice(b"(child:\"C2\",item:\"\xff\xfe\",phase:Post,value:Some(3))\n");
    answers.extend_from_slice(b"(child:\"C3\",item:\"fun\",phase:Post,value:Some(4))\n");
    std::fs::write(d.join("s/a.answers.ron"), answers).unwrap();
    std::fs::write(d.join("s/a.notes.ron"), "this is not a note\n").unwrap();
    let out = common::run(&["stats", "s", "--json"], d);
    let err = String::from_utf8_lossy(&out.stderr);
    let json = common::json(&out);
    for says in [
        "names the toy \"unicorn\", which its header does not have",
        "answered 99 to \"fun\", which it cannot take: counted as missing",
        "line 2: not UTF-8",
        "a.notes.ron line 1",
    ] {
        assert!(err.contains(says), "no {says:?} in {err}");
    }
    assert!(
        json["warnings"].as_u64().unwrap() >= 4,
        "{}",
        json["warnings"]
    );
    assert!(json["warning_lines"].as_array().unwrap().len() >= 4);
}

/// The recording itself goes through the guard: `--out` onto a side file's name, an existing file (a
/// config, another recording) or a link is refused with status 2, and names that would make a recording's
/// lines longer than its reader takes (a toy of 400 000 letters) are refused when the file is read.
#[test]
fn the_recording_is_never_written_over_anything_nor_made_unreadable() {
    let dir = study();
    let d = dir.path();
    refused(
        d,
        &[
            "headless",
            "--robot",
            "none",
            "--fast",
            "--out",
            "A.notes.ron",
        ],
        "side file",
    );
    refused(
        d,
        &[
            "headless",
            "--robot",
            "none",
            "--fast",
            "--out",
            "config.ron",
        ],
        "config.ron exists",
    );
    refused(
        d,
        &["headless", "--robot", "none", "--fast", "--out", "link.wav"],
        "link.wav is a link",
    );
    let toys = format!(
        "(toys: [\"{}\", \"tiger\", \"cat\", \"elephant\", \"pig\", \"dog\"])",
        "m".repeat(400_000)
    );
    std::fs::write(d.join("long-toy.ron"), toys).unwrap();
    refused(
        d,
        &[
            "--config",
            "long-toy.ron",
            "headless",
            "--robot",
            "none",
            "--fast",
        ],
        "toy names must be words of 1 to 64 bytes",
    );
}

/// Two sessions of the same name in different folders each get their own ELAN files in one report (the
/// second used to be refused as an existing file, and no report was written).
#[test]
fn a_report_of_two_sessions_named_alike_in_two_folders_names_their_elan_files_apart() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (folder, seed) in [("a", "1"), ("b", "2")] {
        std::fs::create_dir(d.join(folder)).unwrap();
        let out = common::run(
            &[
                "headless",
                "--fast",
                "--seed",
                seed,
                "--out",
                &format!("{folder}/x.ron"),
            ],
            d,
        );
        assert!(out.status.success());
    }
    // one of them aligned by hand to a camcorder's file that has since gone
    std::fs::write(
        d.join("a/x.media.ron"),
        r#"(file: "gone.mkv", offset_s: 2.5, confidence: 1.0, method: "manual")"#,
    )
    .unwrap();
    let out = common::run(&["report", "a", "b", "--output", "rep"], d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["a-x.txt", "b-x.txt", "a-x.eaf", "b-x.eaf"] {
        assert!(d.join("rep/elan").join(f).is_file(), "{f}");
    }
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("elan/a-x.eaf") && err.contains("gone.mkv: linked, but it is not there"),
        "{err}"
    );
}
