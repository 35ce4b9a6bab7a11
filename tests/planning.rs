//! Planning a study through the binary: `sweep` cells against `simulate` runs, common random numbers across
//! cells, the heat maps, `power`'s table and files, and the flags a clumsy hand gets wrong.

// a test here is one scenario told from start to end: its length is the story's, not a function's
#![allow(clippy::too_many_lines, clippy::cognitive_complexity)]

mod common;

use std::path::Path;

fn ok(args: &[&str], dir: &Path) -> String {
    common::stdout(&common::run(args, dir))
}

fn refused(args: &[&str], dir: &Path, says: &str) {
    let out = common::bin().args(args).current_dir(dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(says), "{args:?}: {err}");
}

fn rows(csv: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// A 2 x 2 sweep is four `simulate` runs with those parameters, to the last digit, and every cell draws the
/// same groups (common random numbers).
#[test]
fn a_two_by_two_sweep_is_four_simulate_runs_on_common_random_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let printed = ok(
        &[
            "sweep", "--groups", "3000", "--seed", "5", "--alpha", "0.3,0.6", "--beta", "4:8:4",
            "-o", "out",
        ],
        dir.path(),
    );
    assert!(printed.contains("out/sweep.csv"), "{printed}");
    let csv = std::fs::read_to_string(dir.path().join("out/sweep.csv")).unwrap();
    let (header, cells) = rows(&csv);
    assert_eq!(
        header,
        [
            "alpha",
            "beta",
            "problems",
            "trials_per_problem_mean",
            "trials_per_problem_sd",
            "unsolved_fraction",
            "perseverative_errors_per_100",
            "win_shifts_per_100",
            "final_entropy_mean",
            "final_q_entropy_mean",
            "lucky_first_fraction"
        ]
    );
    assert_eq!(cells.len(), 4);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for cell in &cells {
        let v: serde_json::Value = serde_json::from_str(&ok(
            &[
                "simulate",
                "--groups",
                "3000",
                "--seed",
                "5",
                "--alpha",
                &cell[0].to_string(),
                "--beta",
                &cell[1].to_string(),
                "--json",
            ],
            dir.path(),
        ))
        .unwrap();
        let f = |k: &str| v[k].as_f64().unwrap();
        let problems = f("problems");
        assert_eq!(cell[col("problems")], problems);
        assert_eq!(
            cell[col("trials_per_problem_mean")],
            v["trials_per_problem"]["mean"].as_f64().unwrap()
        );
        assert_eq!(
            cell[col("trials_per_problem_sd")],
            v["trials_per_problem"]["sd"].as_f64().unwrap()
        );
        assert_eq!(cell[col("unsolved_fraction")], f("unsolved") / problems);
        assert_eq!(
            cell[col("perseverative_errors_per_100")],
            100.0 * (f("perseverative_errors") / f("trials"))
        );
        assert_eq!(
            cell[col("win_shifts_per_100")],
            100.0 * (f("win_shifts") / f("trials"))
        );
        assert_eq!(
            cell[col("final_entropy_mean")],
            v["final_entropy"]["mean"].as_f64().unwrap()
        );
        assert_eq!(
            cell[col("final_q_entropy_mean")],
            v["final_q_entropy"]["mean"].as_f64().unwrap()
        );
        assert_eq!(
            cell[col("lucky_first_fraction")],
            f("lucky_first_guesses") / problems
        );
    }
    // the same seed in every cell: a value given twice gives the same row twice (cells of their own seeds
    // would differ by the draw)
    let twice = ok(
        &[
            "sweep", "--groups", "500", "--seed", "5", "--beta", "4,4", "-o", "twice",
        ],
        dir.path(),
    );
    assert!(twice.contains("twice/sweep.csv"));
    let (_, same) = rows(&std::fs::read_to_string(dir.path().join("twice/sweep.csv")).unwrap());
    assert_eq!(same.len(), 2);
    assert_eq!(same[0], same[1]);
    // and the learner's parameters do change what follows the first guess
    let tpp: Vec<f64> = cells
        .iter()
        .map(|c| c[col("trials_per_problem_mean")])
        .collect();
    assert!(tpp[0] > tpp[3], "{tpp:?}");
    // a heat map per measure, each cell's value written in it
    let map = std::fs::read_to_string(dir.path().join("out/heatmap-trials_per_problem_mean.svg"))
        .unwrap();
    for t in &tpp {
        assert!(map.contains(&format!(">{t:.2}</text>")), "{t} in {map}");
    }
    for m in [
        "unsolved_fraction",
        "final_entropy_mean",
        "lucky_first_fraction",
    ] {
        assert!(dir.path().join(format!("out/heatmap-{m}.svg")).exists());
    }
    // a second run does not overwrite the first unasked
    let before = std::fs::read(dir.path().join("out/sweep.csv")).unwrap();
    common::refused(
        &["sweep", "--groups", "10", "--alpha", "0.5", "-o", "out"],
        dir.path(),
        "out/sweep.csv exists: add --force",
    );
    assert_eq!(
        std::fs::read(dir.path().join("out/sweep.csv")).unwrap(),
        before
    );
}

#[test]
fn a_sweep_or_a_study_that_cannot_be_run_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sweeps: [(&[&str], &str); 5] = [
        (&[], "nothing to sweep"),
        (&["--alpha", "0.5:0.1:0.1"], "--alpha"),
        (&["--beta", "two"], "not a number"),
        (&["--alpha", "0.5,3"], "alpha = 3"),
        (
            &["--alpha", "0:1:0.01", "--beta", "0:20:0.1"],
            "at most 10000",
        ),
    ];
    for (args, says) in sweeps {
        let all: Vec<&str> = ["sweep", "--groups", "10"]
            .iter()
            .chain(args)
            .copied()
            .collect();
        refused(&all, d, says);
    }
    std::fs::write(d.join("afile"), "keep").unwrap();
    refused(
        &["sweep", "--groups", "10", "--alpha", "0.5", "-o", "afile"],
        d,
        "afile is not a folder",
    );
    assert_eq!(std::fs::read_to_string(d.join("afile")).unwrap(), "keep");
    assert!(!d.join("sweep").exists(), "nothing written");
    let studies: [(&[&str], &str); 5] = [
        (&["--groups-range", "1:5"], "at least 2 groups"),
        (
            &["--groups-range", "2:5", "--a", "delta=1"],
            "\"delta\" is not a parameter",
        ),
        (&["--groups-range", "2:5", "--a", "beta=-1"], "beta = -1"),
        (&["--groups-range", "2:5", "--level", "2"], "--level 2"),
        (
            &["--groups-range", "2:5", "--measure", "fun"],
            "--measure \"fun\"",
        ),
    ];
    for (args, says) in studies {
        let all: Vec<&str> = std::iter::once("power")
            .chain(args.iter().copied())
            .collect();
        refused(&all, d, says);
    }
}

#[test]
fn power_prints_its_table_as_json_and_writes_its_curve() {
    let dir = tempfile::tempdir().unwrap();
    let study = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "power",
            "--groups-range",
            "2:10:4",
            "--a",
            "false-positive=0",
            "--b",
            "false-positive=0.3",
            "--measure",
            "wrong_toy",
            "--studies",
            "100",
            "--seed",
            "2",
            "--json",
        ];
        args.extend(extra);
        serde_json::from_str(&ok(&args, dir.path())).unwrap()
    };
    let v = study(&["-o", "p"]);
    let rows = v["rows"].as_array().unwrap();
    let groups: Vec<u64> = rows.iter().map(|r| r["groups"].as_u64().unwrap()).collect();
    assert_eq!(groups, [2, 6, 10]);
    let power: Vec<f64> = rows.iter().map(|r| r["power"].as_f64().unwrap()).collect();
    assert!(power[0] < power[2], "{power:?}");
    for r in rows {
        assert_eq!(
            r["power"].as_f64().unwrap(),
            r["significant"].as_f64().unwrap() / 100.0
        );
    }
    assert_eq!(v["measure"], "wrong_toy");
    let smallest = v["smallest_groups_reaching_0_8"].as_u64();
    assert_eq!(
        smallest,
        rows.iter()
            .find(|r| r["power"].as_f64().unwrap() >= 0.8)
            .map(|r| r["groups"].as_u64().unwrap())
    );
    let csv = std::fs::read_to_string(dir.path().join("p/power.csv")).unwrap();
    assert_eq!(csv.lines().next(), Some("groups,studies,significant,power"));
    assert_eq!(csv.lines().count(), 4);
    assert!(
        std::fs::read_to_string(dir.path().join("p/power.svg"))
            .unwrap()
            .contains("<polyline")
    );
    // the same seed, the same table
    let w = study(&[]);
    assert_eq!(w["rows"], v["rows"]);
    // without -o, into ./power
    assert!(dir.path().join("power/power.csv").exists());
}
