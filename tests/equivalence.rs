//! The fast Monte Carlo and a recorded session are the same game: group 0 of a seed in `simulate` plays
//! exactly the trials that `headless --seed` records through the real session code.

use kaspar_teach::config::Config;
use kaspar_teach::montecarlo::{SimTrial, Worker};
use kaspar_teach::run::headless::{self, HeadlessOptions};
use kaspar_teach::stats::Summary;
use kaspar_teach::timeline::read_timeline;

fn recorded(config: &Config, seed: u64, dir: &std::path::Path) -> (Vec<SimTrial>, Summary) {
    let out = dir.join(format!("s{seed}.ron"));
    headless::run(&HeadlessOptions {
        config: config.clone(),
        seed,
        script: None,
        out: Some(out.clone()),
        sessions_dir: "sessions".into(),
        study: None,
        media: None,
        fast: true,
        speed: 1.0,
        meta: Default::default(),
        narrate: false,
        robot: Default::default(),
        audio: Default::default(),
        children: Default::default(),
        iristk: None,
        debounce: Default::default(),
        inject_panic_after_trials: None,
    })
    .unwrap();
    let rec = read_timeline(&out).unwrap();
    assert!(rec.is_complete());
    let idx = |n: &str| config.toy_index(n).unwrap();
    let trials = rec
        .trials()
        .map(|t| SimTrial {
            location: t.location as usize - 1,
            guess: idx(&t.guess),
            true_toy: idx(t.true_toy.as_deref().unwrap()),
            green: t.feedback.sign() == 1,
            entropy_bits: t.entropy_bits,
        })
        .collect();
    let mut summary = Summary::new();
    summary.add_recording(&rec);
    (trials, summary)
}

fn simulated(config: &Config, seed: u64) -> (Vec<SimTrial>, Summary) {
    let mut worker = Worker::new(config);
    let mut trace = Vec::new();
    let mut summary = Summary::new();
    worker.group(config, seed, 0, &mut summary, Some(&mut trace));
    (trace, summary)
}

#[test]
fn headless_and_simulate_play_the_same_trials() {
    let dir = tempfile::tempdir().unwrap();
    let mut variants = vec![Config::default()];
    let mut noisy = Config::default();
    noisy.children.false_positive = 0.3;
    noisy.children.false_negative = 0.2;
    variants.push(noisy);
    let mut ded = Config::default();
    ded.protocol.deduction = true;
    ded.learner.gamma = 0.4;
    variants.push(ded);
    for (v, config) in variants.iter().enumerate() {
        for seed in 0..15 {
            let (rec, rec_summary) = recorded(config, seed, &dir.path().join(v.to_string()));
            let (sim, sim_summary) = simulated(config, seed);
            assert_eq!(rec.len(), sim.len(), "variant {v} seed {seed}");
            for (a, b) in rec.iter().zip(&sim) {
                assert_eq!(
                    (a.location, a.guess, a.true_toy, a.green),
                    (b.location, b.guess, b.true_toy, b.green),
                    "variant {v} seed {seed}"
                );
                assert!((a.entropy_bits - b.entropy_bits).abs() < 1e-12);
            }
            assert_eq!(
                rec_summary.report(),
                sim_summary.report(),
                "variant {v} seed {seed}"
            );
        }
    }
}
