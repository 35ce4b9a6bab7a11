//! `simulate --json` and `sweep.csv` against goldens made by the plain learner alone. The Monte Carlo plays
//! through its table of row states (`montecarlo::rows`) and remembers final rows' entropies
//! (`stats::row_cache`); the goldens are played here with neither: the learner of `src/learner`, the game's
//! problem rule, the children's answer and the seeded streams, one trial after another. The command's output
//! must be the golden to the byte, for the same seed and parameters.
//!
//! The goldens are kept under tests/data/golden/ so that a change of any number shows in review; after a
//! change meant to alter the numbers, `KASPAR_TEACH_WRITE_GOLDEN=1 cargo test --test golden` writes them
//! anew from the learner (never from the commands).

mod common;

use std::path::PathBuf;

use kaspar_teach::config::Config;
use kaspar_teach::game::{Outcome, ProblemTracker, children};
use kaspar_teach::learner::{Learner, q_contrast_entropy_bits, softmax_entropy_bits};
use kaspar_teach::montecarlo::{CHUNK_GROUPS, Worker};
use kaspar_teach::planning::Param;
use kaspar_teach::planning::sweep::{self, Axis, Cell};
use kaspar_teach::rng::{Stream, choose_distinct, stream};
use kaspar_teach::stats::Summary;

/// Group `group` of `seed` played through the learner alone into `summary`.
fn play_group(
    config: &Config,
    seed: u64,
    group: u64,
    learner: &mut Learner,
    summary: &mut Summary,
) {
    let mut placement_rng = stream(seed, group, Stream::Placement);
    let mut choice_rng = stream(seed, group, Stream::Choice);
    let mut children_rng = stream(seed, group, Stream::Children);
    let placement = choose_distinct(&mut placement_rng, config.toys.len(), config.locations);
    let (fp, fneg) = (
        config.children.false_positive,
        config.children.false_negative,
    );
    let protocol = &config.protocol;
    let beta = config.learner.beta;
    learner.reset();
    let all = learner.all_actions();
    for (location, &truth) in placement.iter().enumerate() {
        summary.begin_problem();
        let mut tracker = ProblemTracker::new();
        loop {
            let c = learner.choose(location, all, &mut choice_rng);
            let feedback = children::answer(c.action == truth, fp, fneg, &mut children_rng);
            let outcome = tracker.record(
                c.action,
                feedback,
                protocol.confirmation_trial,
                protocol.max_trials_per_problem,
            );
            let next = match outcome {
                Outcome::Continue => Some(location),
                _ if location + 1 < placement.len() => Some(location + 1),
                _ => None,
            };
            learner.update(location, c.action, feedback.reward(), next);
            summary.trial(c.action, Some(truth), feedback, c.entropy_bits);
            if outcome != Outcome::Continue {
                let q = learner.q_row(location);
                let entropies = (q_contrast_entropy_bits(q), softmax_entropy_bits(q, beta));
                summary.end_problem_with(outcome == Outcome::Solved, q, entropies);
                break;
            }
        }
    }
}

/// `groups` groups of `seed` through the learner alone, summed chunk by chunk and the chunks merged in order,
/// as the Monte Carlo adds its sums (a float sum depends on its order).
fn learner_alone(config: &Config, groups: u64, seed: u64) -> Summary {
    let mut learner = Learner::new(config.learner, config.locations, config.toys.len());
    let mut total = Summary::new();
    let mut start = 0;
    while start < groups {
        let end = (start + CHUNK_GROUPS).min(groups);
        let mut chunk = Summary::new();
        for g in start..end {
            play_group(config, seed, g, &mut learner, &mut chunk);
        }
        total.merge(&chunk);
        start = end;
    }
    total
}

/// Whether the Monte Carlo's worker still plays through its table of row states after these groups (so that
/// a comparison with the learner alone compares the table, not the learner with itself).
fn keeps_its_table(config: &Config, groups: u64, seed: u64) -> bool {
    let mut worker = Worker::new(config);
    let mut summary = Summary::new();
    for g in 0..groups {
        worker.group(config, seed, g, &mut summary, None);
    }
    worker.row_states() > 0
}

fn golden_path(name: &str) -> PathBuf {
    common::data("golden").join(name)
}

/// The kept golden `name`, which must be `made` (or is written from it when asked to).
fn golden(name: &str, made: &str) -> String {
    let path = golden_path(name);
    if std::env::var_os("KASPAR_TEACH_WRITE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, made).unwrap();
    }
    let kept = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        kept, made,
        "{name} is not what the learner alone makes (after a change meant to alter the numbers: \
         KASPAR_TEACH_WRITE_GOLDEN=1 cargo test --test golden)"
    );
    kept
}

/// The value of `key` in a one-line JSON object set to `value` (the object's numbers of time).
fn with_value(json: &str, key: &str, value: &str) -> String {
    let field = format!("\"{key}\":");
    let at = json
        .find(&field)
        .unwrap_or_else(|| panic!("no {key} in {json}"))
        + field.len();
    let end = json[at..].find([',', '}']).map_or(json.len(), |e| at + e);
    format!("{}{value}{}", &json[..at], &json[end..])
}

const SIMULATE: [&str; 14] = [
    "simulate",
    "--groups",
    "5000",
    "--seed",
    "7",
    "--alpha",
    "0.7",
    "--beta",
    "9",
    "--false-positive",
    "0.02",
    "--false-negative",
    "0.01",
    "--threads",
];

/// `simulate --json` is the golden to the byte, but for the two numbers of time (`elapsed_s` and
/// `trials_per_second`, 0 in the golden): 5000 groups (three chunks, the last one short) with the learner's
/// and the children's parameters given as flags, on 1 and on 3 threads.
#[test]
fn simulate_json_is_the_learners_golden_to_the_byte() {
    let mut config = Config::default();
    config.learner.alpha = 0.7;
    config.learner.beta = 9.0;
    config.children.false_positive = 0.02;
    config.children.false_negative = 0.01;
    assert!(
        keeps_its_table(&config, 5000, 7),
        "these parameters would compare the learner with itself"
    );
    let report = learner_alone(&config, 5000, 7).report();
    let mut value = serde_json::to_value(&report).unwrap();
    let obj = value.as_object_mut().unwrap();
    for (key, v) in [
        ("groups", serde_json::json!(5000)),
        ("seed", serde_json::json!(7)),
        ("alpha", serde_json::json!(0.7)),
        ("beta", serde_json::json!(9.0)),
        ("gamma", serde_json::json!(0.0)),
        ("false_positive", serde_json::json!(0.02)),
        ("false_negative", serde_json::json!(0.01)),
        ("threads", serde_json::json!(1)),
        ("elapsed_s", serde_json::json!(0.0)),
        ("trials_per_second", serde_json::json!(0.0)),
    ] {
        obj.insert(key.into(), v);
    }
    let kept = golden("simulate.json", &format!("{value}\n"));
    let dir = tempfile::tempdir().unwrap();
    for threads in ["1", "3"] {
        let mut args = SIMULATE.to_vec();
        args.extend([threads, "--json"]);
        let printed = common::stdout(&common::run(&args, dir.path()));
        let printed = with_value(&printed, "elapsed_s", "0.0");
        let printed = with_value(&printed, "trials_per_second", "0.0");
        let printed = with_value(&printed, "threads", "1");
        assert_eq!(printed, kept, "on {threads} threads");
    }
}

/// `sweep.csv` is the golden to the byte: four cells of 3000 groups over alpha and beta, with the children's
/// false-negative rate given as a third swept parameter. The study's learner (alpha 0.6, beta 8) keeps the
/// Monte Carlo's table of row states to the end; the three others give it up after a few hundred to a
/// thousand groups and play the rest through the learner, so the table, its hand-over and the learner are
/// all compared.
#[test]
fn sweep_csv_is_the_learners_golden_to_the_byte() {
    let axes = [
        Axis {
            param: Param::Alpha,
            values: vec![0.2, 0.6],
        },
        Axis {
            param: Param::Beta,
            values: vec![2.0, 8.0],
        },
        Axis {
            param: Param::FalseNegative,
            values: vec![0.005],
        },
    ];
    let cells: Vec<Cell> = sweep::cells(&axes)
        .unwrap()
        .into_iter()
        .map(|values| {
            let config = kaspar_teach::planning::configured(&Config::default(), &values).unwrap();
            let study = values[0].1 == 0.6 && values[1].1 == 8.0;
            assert_eq!(keeps_its_table(&config, 3000, 7), study, "{values:?}");
            Cell {
                report: learner_alone(&config, 3000, 7).report(),
                values,
            }
        })
        .collect();
    let kept = golden("sweep.csv", &sweep::csv(&axes, &cells));
    let dir = tempfile::tempdir().unwrap();
    common::run(
        &[
            "sweep",
            "--groups",
            "3000",
            "--seed",
            "7",
            "--alpha",
            "0.2,0.6",
            "--beta",
            "2:8:6",
            "--false-negative",
            "0.005",
            "-o",
            "out",
        ],
        dir.path(),
    );
    let written = std::fs::read_to_string(dir.path().join("out/sweep.csv")).unwrap();
    assert_eq!(written, kept);
}
