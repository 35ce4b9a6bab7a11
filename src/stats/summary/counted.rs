//! A problem counted by its kernel (the Monte Carlo's hot loop): plain counters added at the problem's end,
//! the entropy by trial as it comes, into the same sums in the same order as [`Summary::trial`].

use super::{ProblemInProgress, Running, Summary};

/// A problem played by a kernel that counts for itself (the Monte Carlo's): its trials' counts, added to a
/// [`Summary`] at the problem's end by [`Summary::end_counted`], exactly as [`Summary::trial`] trial by trial
/// would have added them.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountedProblem {
    pub trials: u32,
    pub perseverative_errors: u32,
    pub win_shifts: u32,
    pub false_positives: u32,
    pub false_negatives: u32,
    /// The entropy before the first trial, and whether that trial named the toy there.
    pub first_entropy: f64,
    pub lucky_first: bool,
    pub last_entropy: f64,
    /// The entropy before the first trial that named the toy there.
    pub first_correct_entropy: Option<f64>,
    /// The toy there.
    pub truth: usize,
}

impl Summary {
    /// The entropy before trial `index + 1` of a problem counted by its kernel ([`CountedProblem`]): the one
    /// statistic added trial by trial, into the same sums in the same order as [`Summary::trial`] adds it.
    #[inline]
    pub fn entropy_before_trial(&mut self, index: usize, entropy_bits: f64) {
        if self.entropy_by_trial.len() <= index {
            self.entropy_by_trial.resize(index + 1, Running::default());
        }
        self.entropy_by_trial[index].add(entropy_bits);
    }

    /// Whether each problem's values are kept ([`Summary::with_samples`]): only then does
    /// [`Summary::end_counted`] read the final row's Q values.
    pub fn keeps_samples(&self) -> bool {
        self.per_problem.is_some()
    }

    /// Ends a problem its kernel counted (its entropies by trial already given to
    /// [`Summary::entropy_before_trial`]), with its final row's Q values (needed only where
    /// [`Summary::keeps_samples`]) and (contrast, policy) entropies.
    pub fn end_counted(
        &mut self,
        p: &CountedProblem,
        solved: bool,
        final_q: Option<&[f64]>,
        entropies: (f64, f64),
    ) {
        if p.trials == 0 {
            return;
        }
        self.trials += u64::from(p.trials);
        self.perseverative_errors += u64::from(p.perseverative_errors);
        self.win_shifts += u64::from(p.win_shifts);
        self.false_positives += u64::from(p.false_positives);
        self.false_negatives += u64::from(p.false_negatives);
        self.initial_entropy.add(p.first_entropy);
        self.lucky_first_guesses += u64::from(p.lucky_first);
        self.open = ProblemInProgress {
            trials: p.trials,
            prev: None,
            last_entropy: p.last_entropy,
            first_correct_entropy: p.first_correct_entropy,
            truth: Some(p.truth),
        };
        self.end_problem_with(solved, final_q.unwrap_or_default(), entropies);
    }
}
