//! The Monte Carlo of `simulate`: many group sessions of the study's game (one round, the toys at random),
//! with simulated children, on every core. It runs the same learner, the same problem rule and the same
//! children's answer as a recorded session, drawing from the same streams: group 0 of a seed plays exactly the
//! trials that `headless --seed` records (a test pins this). It skips only what costs time and changes nothing:
//! the speech, the motions and the recording.

mod rows;

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use crate::config::Config;
use crate::game::children::answer as children_answer;
use crate::game::{Outcome, ProblemTracker};
use crate::learner::Learner;
use crate::rng::{Stream, choose_distinct_into, stream};
use crate::stats::Summary;

/// Groups per unit of work. Results are merged in chunk order, so they do not depend on the thread count.
pub const CHUNK_GROUPS: u64 = 2048;

/// One trial as the kernel plays it (for checks against recorded sessions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimTrial {
    pub location: usize,
    pub guess: usize,
    pub true_toy: usize,
    pub green: bool,
    pub entropy_bits: f64,
}

/// Reused buffers of one worker.
pub struct Worker {
    learner: Learner,
    placement: Vec<usize>,
    /// The table of row states, where it applies (no discount, no deduction, at most 8 toys).
    rows: Option<rows::Rows>,
}

impl Worker {
    pub fn new(config: &Config) -> Self {
        let mut w = Self::with_the_learner_only(config);
        if !config.protocol.deduction {
            w.rows = rows::Rows::new(config.learner, config.toys.len());
        }
        w
    }

    /// A worker that plays every trial through the learner itself (what the table of row states must
    /// equal; for the tests and the benchmark).
    pub fn with_the_learner_only(config: &Config) -> Self {
        Self {
            learner: Learner::new(config.learner, config.locations, config.toys.len()),
            placement: Vec::with_capacity(config.toys.len()),
            rows: None,
        }
    }

    /// Row states the worker's table holds (0 without one).
    pub fn row_states(&self) -> usize {
        self.rows.as_ref().map_or(0, rows::Rows::len)
    }

    /// Plays group `group` of `seed` into `summary`; `trace` receives every trial when given.
    #[inline]
    pub fn group(
        &mut self,
        config: &Config,
        seed: u64,
        group: u64,
        summary: &mut Summary,
        trace: Option<&mut Vec<SimTrial>>,
    ) {
        let mut placement_rng = stream(seed, group, Stream::Placement);
        let choice_rng = stream(seed, group, Stream::Choice);
        let children_rng = stream(seed, group, Stream::Children);
        let n_locations = config.locations;
        choose_distinct_into(
            &mut placement_rng,
            config.toys.len(),
            n_locations,
            &mut self.placement,
        );
        if self.rows.as_ref().is_some_and(|r| !r.pays()) {
            // a learner that keeps meeting new row states: the table costs more than it saves
            self.rows = None;
        }
        let mut draws = Draws {
            choice: choice_rng,
            children: children_rng,
        };
        match self.rows.as_mut() {
            Some(rows) => play_rows(rows, &self.placement, config, &mut draws, summary, trace),
            None => play_learner(
                &mut self.learner,
                &self.placement,
                config,
                &mut draws,
                summary,
                trace,
            ),
        }
    }
}

/// The random streams a group's trials draw from.
struct Draws {
    choice: crate::rng::SessionRng,
    children: crate::rng::SessionRng,
}

/// A group played through the table of row states: a trial is a draw, a few comparisons and a lookup.
fn play_rows(
    rows: &mut rows::Rows,
    placement: &[usize],
    config: &Config,
    draws: &mut Draws,
    summary: &mut Summary,
    mut trace: Option<&mut Vec<SimTrial>>,
) {
    let (fp, fneg) = (
        config.children.false_positive,
        config.children.false_negative,
    );
    let protocol = &config.protocol;
    for (location, &truth) in placement.iter().enumerate().take(config.locations) {
        summary.begin_problem();
        let mut tracker = ProblemTracker::new();
        let mut id = rows::Rows::START;
        loop {
            let u = crate::rng::uniform_f64(&mut draws.choice);
            let action = rows.choose(id, u);
            let entropy_bits = rows.entropy_bits(id);
            let feedback = children_answer(action == truth, fp, fneg, &mut draws.children);
            let outcome = tracker.record(
                action,
                feedback,
                protocol.confirmation_trial,
                protocol.max_trials_per_problem,
            );
            id = rows.next(id, action, feedback == crate::game::Feedback::Green);
            summary.trial(action, Some(truth), feedback, entropy_bits);
            if let Some(t) = trace.as_deref_mut() {
                t.push(SimTrial {
                    location,
                    guess: action,
                    true_toy: truth,
                    green: feedback == crate::game::Feedback::Green,
                    entropy_bits,
                });
            }
            if outcome != Outcome::Continue {
                let entropies = rows.final_entropies(id);
                summary.end_problem_with(
                    outcome == Outcome::Solved,
                    &rows.state(id).row.q,
                    entropies,
                );
                break;
            }
        }
    }
}

/// A group played through the learner itself (a learner whose row states the table cannot hold).
fn play_learner(
    learner: &mut Learner,
    placement: &[usize],
    config: &Config,
    draws: &mut Draws,
    summary: &mut Summary,
    mut trace: Option<&mut Vec<SimTrial>>,
) {
    let n_locations = config.locations;
    learner.reset();
    let protocol = &config.protocol;
    let (fp, fneg) = (
        config.children.false_positive,
        config.children.false_negative,
    );
    let all = learner.all_actions();
    let mut confirmed: Vec<Option<usize>> = if protocol.deduction {
        vec![None; n_locations]
    } else {
        Vec::new()
    };
    for location in 0..n_locations {
        let truth = placement[location];
        let excluded = if protocol.deduction {
            confirmed
                .iter()
                .enumerate()
                .filter(|(l, _)| *l != location)
                .filter_map(|(_, t)| *t)
                .fold(0u64, |m, t| m | (1 << t))
        } else {
            0
        };
        let allowed = all & !excluded;
        summary.begin_problem();
        let mut tracker = ProblemTracker::new();
        loop {
            let c = learner.choose(location, allowed, &mut draws.choice);
            let feedback = children_answer(c.action == truth, fp, fneg, &mut draws.children);
            let outcome = tracker.record(
                c.action,
                feedback,
                protocol.confirmation_trial,
                protocol.max_trials_per_problem,
            );
            let next = match outcome {
                Outcome::Continue => Some(location),
                _ if location + 1 < n_locations => Some(location + 1),
                _ => None,
            };
            learner.update(location, c.action, feedback.reward(), next);
            summary.trial(c.action, Some(truth), feedback, c.entropy_bits);
            if let Some(t) = trace.as_deref_mut() {
                t.push(SimTrial {
                    location,
                    guess: c.action,
                    true_toy: truth,
                    green: feedback == crate::game::Feedback::Green,
                    entropy_bits: c.entropy_bits,
                });
            }
            if outcome != Outcome::Continue {
                let solved = outcome == Outcome::Solved;
                summary.end_problem(solved, learner.q_row(location), config.learner.beta);
                if solved && protocol.deduction {
                    confirmed[location] = Some(c.action);
                }
                break;
            }
        }
    }
}

/// Simulates `groups` groups on `threads` threads; `progress` counts finished groups as it goes.
pub fn simulate(
    config: &Config,
    groups: u64,
    seed: u64,
    threads: usize,
    progress: &AtomicU64,
) -> Summary {
    let chunks = groups.div_ceil(CHUNK_GROUPS) as usize;
    let next = AtomicUsize::new(0);
    let threads = threads.clamp(1, chunks.max(1));
    let mut results: Vec<(usize, Summary)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut worker = Worker::new(config);
                    let mut done = Vec::new();
                    loop {
                        let chunk = next.fetch_add(1, Ordering::Relaxed);
                        if chunk >= chunks {
                            break;
                        }
                        let start = chunk as u64 * CHUNK_GROUPS;
                        let end = (start + CHUNK_GROUPS).min(groups);
                        let mut summary = Summary::new();
                        for g in start..end {
                            worker.group(config, seed, g, &mut summary, None);
                        }
                        progress.fetch_add(end - start, Ordering::Relaxed);
                        done.push((chunk, summary));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    results.sort_by_key(|(chunk, _)| *chunk);
    let mut total = Summary::new();
    for (_, s) in &results {
        total.merge(s);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of row states plays exactly what the learner plays: every trial (toy, press, entropy to the
    /// bit) and every statistic, for the study's parameters and for others (noisy children, a fast and a
    /// slow learner, another initial Q, no confirmation trial, a short problem limit, and a learner that
    /// explores so widely that the worker gives its table up halfway).
    #[test]
    fn the_table_of_row_states_plays_exactly_what_the_learner_plays() {
        let mut configs = vec![Config::default()];
        let mut noisy = Config::default();
        noisy.children.false_positive = 0.3;
        noisy.children.false_negative = 0.2;
        configs.push(noisy);
        for preset in [crate::config::Preset::Fast, crate::config::Preset::Slow] {
            configs.push(Config {
                learner: preset.params(),
                ..Config::default()
            });
        }
        let mut odd = Config::default();
        odd.learner.q_init = 0.3;
        odd.learner.beta = 2.5;
        odd.learner.alpha = 0.37;
        odd.protocol.confirmation_trial = false;
        odd.protocol.max_trials_per_problem = 5;
        configs.push(odd);
        let mut wide = Config::default();
        wide.learner.alpha = 0.2;
        wide.learner.beta = 2.0;
        configs.push(wide);
        for (k, cfg) in configs.iter().enumerate() {
            let mut fast = Worker::new(cfg);
            let mut exact = Worker::with_the_learner_only(cfg);
            let (mut a, mut b) = (Summary::with_samples(), Summary::with_samples());
            for g in 0..3000 {
                let (mut ta, mut tb) = (Vec::new(), Vec::new());
                fast.group(cfg, 21, g, &mut a, Some(&mut ta));
                exact.group(cfg, 21, g, &mut b, Some(&mut tb));
                assert_eq!(ta.len(), tb.len());
                for (x, y) in ta.iter().zip(&tb) {
                    assert_eq!(
                        (
                            x.location,
                            x.guess,
                            x.true_toy,
                            x.green,
                            x.entropy_bits.to_bits()
                        ),
                        (
                            y.location,
                            y.guess,
                            y.true_toy,
                            y.green,
                            y.entropy_bits.to_bits()
                        )
                    );
                }
            }
            if k == 0 {
                // the study's learner stays with its table: a few thousand states serve 3000 groups
                assert!(
                    (100..20_000).contains(&fast.row_states()),
                    "{}",
                    fast.row_states()
                );
            }
            if k == configs.len() - 1 {
                // a learner that explores widely keeps meeting new states: the worker gives the table up
                assert_eq!(fast.row_states(), 0);
            }
            assert_eq!(a.report(), b.report());
            assert_eq!(a.per_problem, b.per_problem);
        }
        // a discount or deduction: the learner itself
        let mut ded = Config::default();
        ded.protocol.deduction = true;
        assert_eq!(Worker::new(&ded).row_states(), 0);
        let mut gamma = Config::default();
        gamma.learner.gamma = 0.5;
        assert_eq!(Worker::new(&gamma).row_states(), 0);
    }

    /// A table of row states that fills up hands over to the learner: the group that fills it plays on
    /// through the spare state, the groups after it through the learner itself, and every trial and
    /// statistic is the learner's. (The table's real limit is filled in `rows`' own test; a small one here
    /// makes the study's learner, which keeps its table, fill it within a few hundred groups.)
    #[test]
    fn a_full_table_of_row_states_hands_over_to_the_learner_with_the_same_results() {
        let cfg = Config::default();
        let limit = 500;
        let mut fast = Worker::new(&cfg);
        fast.rows = rows::Rows::with_max_states(cfg.learner, cfg.toys.len(), limit);
        let mut exact = Worker::with_the_learner_only(&cfg);
        let (mut a, mut b) = (Summary::with_samples(), Summary::with_samples());
        let (mut filled_in, mut handed_over_in) = (None, None);
        for g in 0..3000 {
            let (mut ta, mut tb) = (Vec::new(), Vec::new());
            fast.group(&cfg, 8, g, &mut a, Some(&mut ta));
            exact.group(&cfg, 8, g, &mut b, Some(&mut tb));
            assert_eq!(ta, tb, "group {g}");
            match &fast.rows {
                Some(r) if filled_in.is_none() && r.len() == limit => {
                    assert!(r.met_a_spare(), "group {g} met no state beyond the limit");
                    filled_in = Some(g);
                }
                Some(r) => assert!(r.len() < limit || filled_in.is_some()),
                None if handed_over_in.is_none() => handed_over_in = Some(g),
                None => {}
            }
        }
        let filled_in = filled_in.expect("the table filled up");
        assert!(filled_in > 10, "filled in group {filled_in}");
        assert_eq!(handed_over_in, Some(filled_in + 1));
        assert_eq!(fast.row_states(), 0);
        assert_eq!(a.report(), b.report());
        assert_eq!(a.per_problem, b.per_problem);
        assert_eq!(a.report().problems, 9000);
    }

    #[test]
    fn thread_count_does_not_change_the_result() {
        let cfg = Config::default();
        let p = AtomicU64::new(0);
        let a = simulate(&cfg, 5000, 11, 1, &p).report();
        let b = simulate(&cfg, 5000, 11, 2, &p).report();
        let c = simulate(&cfg, 5000, 11, 7, &p).report();
        assert_eq!(a, b);
        assert_eq!(a, c);
        assert_eq!(p.load(Ordering::Relaxed), 15000);
        assert_eq!(a.problems, 15000);
    }

    #[test]
    fn study_parameters_learn_in_about_five_trials_with_one_lucky_guess_in_six() {
        let cfg = Config::default();
        let r = simulate(&cfg, 20000, 1, 2, &AtomicU64::new(0)).report();
        let mean = r.trials_per_problem.mean.unwrap();
        assert!((4.3..5.1).contains(&mean), "mean {mean}");
        assert!(r.trials_per_problem.min >= 2);
        assert!(r.trials_per_problem.max <= 30);
        let lucky = r.lucky_first_guesses as f64 / r.problems as f64;
        assert!((lucky - 1.0 / 6.0).abs() < 0.01, "lucky {lucky}");
        assert!((r.initial_entropy.unwrap() - 6f64.log2()).abs() < 1e-9);
        // rare perseverations and win-shifts, as in the paper (2 + 2 in 314 trials)
        assert!((r.perseverative_errors as f64 / r.trials as f64) < 0.02);
        assert!((r.win_shifts as f64 / r.trials as f64) < 0.02);
    }

    #[test]
    fn deduction_shortens_later_problems() {
        let plain = Config::default();
        let mut ded = Config::default();
        ded.protocol.deduction = true;
        assert!(ded.validate().is_ok());
        let a = simulate(&plain, 20000, 4, 2, &AtomicU64::new(0)).report();
        let b = simulate(&ded, 20000, 4, 2, &AtomicU64::new(0)).report();
        assert!(
            b.trials_per_problem.mean.unwrap() < a.trials_per_problem.mean.unwrap() - 0.2,
            "{:?} vs {:?}",
            b.trials_per_problem,
            a.trials_per_problem
        );
    }

    #[test]
    fn presets_order_the_learning_speed() {
        let mean = |p: crate::config::Preset| {
            let cfg = Config {
                learner: p.params(),
                ..Config::default()
            };
            simulate(&cfg, 20000, 2, 2, &AtomicU64::new(0))
                .report()
                .trials_per_problem
                .mean
                .unwrap()
        };
        use crate::config::Preset::*;
        let (fast, study, slow) = (mean(Fast), mean(Study), mean(Slow));
        assert!(
            fast <= study + 0.05 && study < slow,
            "{fast} {study} {slow}"
        );
    }
}
