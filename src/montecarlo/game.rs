//! A group's game through the table of row states, one trial at a time: a trial is two draws, a few
//! comparisons and a lookup, its statistics plain counters added at the problem's end (but for the entropy by
//! trial, added as it comes). Two groups can be played at once, a trial of each in turn, so that the
//! processor waits for one group's state while it works on the other's: the second group's statistics are
//! kept aside and added after the first's, so that every sum is added in the order of one group after the
//! other, and the results are the same to the bit.

use rand::Rng as _;

use super::rows::Rows;
use super::{Draws, SimTrial};
use crate::config::Config;
use crate::stats::{CountedProblem, Summary};

/// What a trial needs of the configuration.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rules {
    false_positive: f64,
    false_negative: f64,
    confirmation: bool,
    max_trials: u32,
}

impl Rules {
    pub fn of(config: &Config) -> Self {
        Self {
            false_positive: config.children.false_positive,
            false_negative: config.children.false_negative,
            confirmation: config.protocol.confirmation_trial,
            max_trials: config.protocol.max_trials_per_problem,
        }
    }
}

/// Where a counted problem's statistics go: the summary, or a record of them added to it later.
pub(super) trait Sink {
    fn entropy_before_trial(&mut self, index: usize, entropy_bits: f64);
    fn end(&mut self, p: &CountedProblem, solved: bool, q: Option<&[f64]>, entropies: (f64, f64));
    fn keeps_samples(&self) -> bool;
}

impl Sink for Summary {
    #[inline]
    fn entropy_before_trial(&mut self, index: usize, entropy_bits: f64) {
        Summary::entropy_before_trial(self, index, entropy_bits);
    }

    fn end(&mut self, p: &CountedProblem, solved: bool, q: Option<&[f64]>, entropies: (f64, f64)) {
        self.end_counted(p, solved, q, entropies);
    }

    fn keeps_samples(&self) -> bool {
        Summary::keeps_samples(self)
    }
}

/// A problem's end, as kept aside.
type Ended = (CountedProblem, bool, Option<Vec<f64>>, (f64, f64));

/// The second group's statistics, kept in their order to be added after the first group's.
#[derive(Debug, Default)]
pub(super) struct Deferred {
    samples: bool,
    entropies: Vec<f64>,
    ends: Vec<Ended>,
}

impl Sink for Deferred {
    #[inline]
    fn entropy_before_trial(&mut self, _index: usize, entropy_bits: f64) {
        self.entropies.push(entropy_bits);
    }

    fn end(&mut self, p: &CountedProblem, solved: bool, q: Option<&[f64]>, entropies: (f64, f64)) {
        self.ends
            .push((*p, solved, q.map(<[f64]>::to_vec), entropies));
    }

    fn keeps_samples(&self) -> bool {
        self.samples
    }
}

impl Deferred {
    /// Adds what was kept to `summary`, problem by problem as it was played, and empties it.
    pub fn add_to(&mut self, summary: &mut Summary) {
        let mut entropies = self.entropies.drain(..);
        for (p, solved, q, ends) in self.ends.drain(..) {
            for (index, h) in (0..p.trials as usize).zip(entropies.by_ref()) {
                summary.entropy_before_trial(index, h);
            }
            summary.end_counted(&p, solved, q.as_deref(), ends);
        }
    }

    pub fn for_summary(summary: &Summary) -> Self {
        Self {
            samples: summary.keeps_samples(),
            ..Self::default()
        }
    }
}

/// One group's game in progress.
pub(super) struct Game<'a> {
    /// The toy at each location, in the order they are played.
    truths: &'a [usize],
    draws: Draws,
    location: usize,
    id: u16,
    p: CountedProblem,
    /// The previous trial's toy and press (a toy no guess names before the first).
    prev: (usize, bool),
}

impl<'a> Game<'a> {
    pub fn new(truths: &'a [usize], draws: Draws) -> Self {
        Self {
            truths,
            draws,
            location: 0,
            id: Rows::START,
            p: CountedProblem {
                truth: truths.first().copied().unwrap_or_default(),
                ..CountedProblem::default()
            },
            prev: (usize::MAX, false),
        }
    }

    pub fn done(&self) -> bool {
        self.location >= self.truths.len()
    }

    /// Plays one trial; at a problem's end, gives it to `sink` and sets up the next location's.
    /// `TRACE` keeps the trial in `trace` (the tests').
    #[inline]
    pub fn trial<const TRACE: bool>(
        &mut self,
        rows: &mut Rows,
        rules: &Rules,
        sink: &mut impl Sink,
        trace: &mut Vec<SimTrial>,
    ) {
        let truth = self.p.truth;
        let (prev_action, prev_green) = self.prev;
        // the 53 bits of `rng::uniform_f64`'s draw
        let (action, entropy_bits) = rows.choose(self.id, self.draws.choice.next_u64() >> 11);
        let right = action == truth;
        // the children's answer (`game::children::answer`): a slip after a right guess, a mistake after a
        // wrong one
        let u = crate::rng::uniform_f64(&mut self.draws.children);
        let green = if right {
            u >= rules.false_negative
        } else {
            u < rules.false_positive
        };
        let p = &mut self.p;
        let index = p.trials as usize;
        p.trials += 1;
        if index == 0 {
            p.first_entropy = entropy_bits;
            p.lucky_first = right;
        }
        let same = prev_action == action;
        p.perseverative_errors += u32::from(same && !prev_green);
        p.win_shifts += u32::from(!same && prev_green);
        p.false_positives += u32::from(green && !right);
        p.false_negatives += u32::from(!green && right);
        sink.entropy_before_trial(index, entropy_bits);
        p.last_entropy = entropy_bits;
        if right && p.first_correct_entropy.is_none() {
            p.first_correct_entropy = Some(entropy_bits);
        }
        // the problem's rule (`game::ProblemTracker`): two greens in a row for the same toy
        let solved = green && (!rules.confirmation || (same && prev_green));
        self.id = rows.next(self.id, action, green);
        if TRACE {
            trace.push(SimTrial {
                location: self.location,
                guess: action,
                true_toy: truth,
                green,
                entropy_bits,
            });
        }
        self.prev = (action, green);
        if solved || p.trials >= rules.max_trials {
            self.end(rows, solved, sink);
        }
    }

    #[cold]
    fn end(&mut self, rows: &Rows, solved: bool, sink: &mut impl Sink) {
        // the final row's Q values only where each problem's values are kept
        let q = sink
            .keeps_samples()
            .then(|| rows.state(self.id).row.q.as_slice());
        sink.end(&self.p, solved, q, rows.final_entropies(self.id));
        self.location += 1;
        self.id = Rows::START;
        self.prev = (usize::MAX, false);
        self.p = CountedProblem {
            truth: self.truths.get(self.location).copied().unwrap_or_default(),
            ..CountedProblem::default()
        };
    }
}

/// One group through the table.
pub(super) fn play<const TRACE: bool>(
    rows: &mut Rows,
    game: &mut Game<'_>,
    rules: &Rules,
    summary: &mut Summary,
    trace: &mut Vec<SimTrial>,
) {
    while !game.done() {
        game.trial::<TRACE>(rows, rules, summary, trace);
    }
}

/// Two groups through the table, a trial of each in turn: `second`'s statistics are added after `first`'s.
pub(super) fn play_two(
    rows: &mut Rows,
    first: &mut Game<'_>,
    second: &mut Game<'_>,
    rules: &Rules,
    summary: &mut Summary,
    deferred: &mut Deferred,
) {
    let mut none = Vec::new();
    while !first.done() && !second.done() {
        first.trial::<false>(rows, rules, summary, &mut none);
        second.trial::<false>(rows, rules, deferred, &mut none);
    }
    while !first.done() {
        first.trial::<false>(rows, rules, summary, &mut none);
    }
    while !second.done() {
        second.trial::<false>(rows, rules, deferred, &mut none);
    }
    deferred.add_to(summary);
}
