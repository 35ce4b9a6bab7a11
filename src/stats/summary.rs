//! The paper's statistics (section 6), accumulated trial by trial so that the Monte Carlo of a million groups
//! and the reading of recorded sessions share one definition:
//!
//! - trials per problem count every trial, the confirmation included;
//! - a perseverative error names the same toy as the previous trial of the problem after that trial got red;
//! - a win-shift names a different toy after the previous trial of the problem got green;
//! - a lucky first guess is a problem whose first trial named the right toy;
//! - final entropy is the entropy spoken at a problem's last trial; two other readings of the paper's "final
//!   entropy" are kept beside it: the entropy after the last update (the policy of the location's final Q
//!   values, which Kaspar would speak at one more trial) and the entropy before the first correct guess (the
//!   trial that first named the true toy, where the truth is known);
//! - final Q entropy is the contrast of the location's final Q values: shifted by their minimum, normalised to
//!   sum 1, entropy in bits (a flat row gives log2 of the number of toys);
//! - standard deviations are sample standard deviations (n - 1).

use serde::Serialize;

use super::row_cache::RowCache;
use crate::game::Feedback;

/// Running mean and variance from sums shifted by the first sample (exact for a constant series, free of
/// the cancellation of plain sums of squares, and without a division per sample); mergeable.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Running {
    n: u64,
    shift: f64,
    sum: f64,
    sum_sq: f64,
}

impl Running {
    #[inline]
    pub fn add(&mut self, x: f64) {
        if self.n == 0 {
            self.shift = x;
        }
        self.n += 1;
        let d = x - self.shift;
        self.sum += d;
        self.sum_sq += d * d;
    }

    pub fn merge(&mut self, other: &Running) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = *other;
            return;
        }
        // re-express the other's sums around this shift
        let k = other.shift - self.shift;
        let m = other.n as f64;
        self.sum_sq += other.sum_sq + 2.0 * k * other.sum + m * k * k;
        self.sum += other.sum + m * k;
        self.n += other.n;
    }

    pub fn count(&self) -> u64 {
        self.n
    }

    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.shift + self.sum / self.n as f64
        }
    }

    /// Sample standard deviation (n - 1); 0 for one sample.
    pub fn sd(&self) -> f64 {
        match self.n {
            0 => f64::NAN,
            1 => 0.0,
            n => {
                let n = n as f64;
                ((self.sum_sq - self.sum * self.sum / n) / (n - 1.0))
                    .max(0.0)
                    .sqrt()
            }
        }
    }
}

/// One problem in progress.
#[derive(Debug, Clone, Copy, Default)]
struct ProblemInProgress {
    trials: u32,
    prev: Option<(usize, Feedback)>,
    last_entropy: f64,
    /// The entropy before the first trial that named the true toy.
    first_correct_entropy: Option<f64>,
    /// The toy really at the location, when known.
    truth: Option<usize>,
}

/// One ended problem's values, kept for comparing groups.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProblemSample {
    pub trials: u32,
    pub final_entropy: f64,
    pub final_q_entropy: f64,
    /// Whether the highest final Q value is on a toy other than the one there (a wrong name learned), when
    /// the true toy is known.
    pub wrong_toy: Option<bool>,
}

/// Statistics over any number of problems.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub problems: u64,
    pub solved: u64,
    pub unsolved: u64,
    pub trials: u64,
    tpp_sum: u64,
    tpp_sq: u64,
    tpp_min: u32,
    tpp_max: u32,
    /// Problems by their number of trials (index = trials).
    pub tpp_histogram: Vec<u64>,
    pub perseverative_errors: u64,
    pub win_shifts: u64,
    pub lucky_first_guesses: u64,
    /// Presses that contradicted a known true toy.
    pub false_positives: u64,
    pub false_negatives: u64,
    pub final_entropy: Running,
    /// The entropy of the policy of each ended problem's final Q values (after the last update).
    pub entropy_after_last_update: Running,
    /// The entropy before the first trial that named the true toy (problems with a known truth).
    pub entropy_at_first_correct: Running,
    pub final_q_entropy: Running,
    pub initial_entropy: Running,
    /// Entropy before the guess by trial number within the problem (index 0 = trial 1): the paper's Fig. 5.
    pub entropy_by_trial: Vec<Running>,
    /// Each ended problem's values, when kept (for the two-group tests).
    pub per_problem: Option<Vec<ProblemSample>>,
    open: ProblemInProgress,
    rows: RowCache,
}

impl Summary {
    pub fn new() -> Self {
        Self::default()
    }

    /// A summary that also keeps each problem's values, for comparing groups.
    pub fn with_samples() -> Self {
        Self {
            per_problem: Some(Vec::new()),
            ..Self::default()
        }
    }

    /// Starts a problem.
    #[inline]
    pub fn begin_problem(&mut self) {
        self.open = ProblemInProgress::default();
    }

    /// One trial of the open problem: the guess, the toy really there (if known), the press and the entropy
    /// before the guess.
    #[inline]
    pub fn trial(
        &mut self,
        guess: usize,
        true_toy: Option<usize>,
        feedback: Feedback,
        entropy_bits: f64,
    ) {
        let o = &mut self.open;
        o.trials += 1;
        self.trials += 1;
        match o.prev {
            Some((prev, Feedback::Red)) if prev == guess => self.perseverative_errors += 1,
            Some((prev, Feedback::Green)) if prev != guess => self.win_shifts += 1,
            None => {
                self.initial_entropy.add(entropy_bits);
                if true_toy == Some(guess) {
                    self.lucky_first_guesses += 1;
                }
            }
            _ => {}
        }
        if let Some(truth) = true_toy {
            match feedback {
                Feedback::Green if truth != guess => self.false_positives += 1,
                Feedback::Red if truth == guess => self.false_negatives += 1,
                _ => {}
            }
        }
        let index = (o.trials - 1) as usize;
        if self.entropy_by_trial.len() <= index {
            self.entropy_by_trial.resize(index + 1, Running::default());
        }
        self.entropy_by_trial[index].add(entropy_bits);
        o.prev = Some((guess, feedback));
        o.last_entropy = entropy_bits;
        if true_toy.is_some() {
            o.truth = true_toy;
        }
        if o.first_correct_entropy.is_none() && true_toy == Some(guess) {
            o.first_correct_entropy = Some(entropy_bits);
        }
    }

    /// Ends the open problem with the location's final Q values and the learner's inverse temperature.
    #[inline]
    pub fn end_problem(&mut self, solved: bool, final_q: &[f64], beta: f64) {
        if self.open.trials == 0 {
            return;
        }
        let entropies = self.rows.entropies(final_q, beta);
        self.end_problem_with(solved, final_q, entropies);
    }

    /// [`Summary::end_problem`] with the final row's (contrast entropy, policy entropy) already known, as
    /// `learner::q_contrast_entropy_bits` and `learner::softmax_entropy_bits` give them.
    #[inline]
    pub fn end_problem_with(&mut self, solved: bool, final_q: &[f64], entropies: (f64, f64)) {
        let o = self.open;
        if o.trials == 0 {
            return;
        }
        self.problems += 1;
        if solved {
            self.solved += 1;
        } else {
            self.unsolved += 1;
        }
        let n = o.trials;
        self.tpp_sum += n as u64;
        self.tpp_sq += (n as u64) * (n as u64);
        self.tpp_min = if self.problems == 1 {
            n
        } else {
            self.tpp_min.min(n)
        };
        self.tpp_max = self.tpp_max.max(n);
        if self.tpp_histogram.len() <= n as usize {
            self.tpp_histogram.resize(n as usize + 1, 0);
        }
        self.tpp_histogram[n as usize] += 1;
        let (q_entropy, after_update) = entropies;
        self.final_entropy.add(o.last_entropy);
        self.entropy_after_last_update.add(after_update);
        if let Some(h) = o.first_correct_entropy {
            self.entropy_at_first_correct.add(h);
        }
        self.final_q_entropy.add(q_entropy);
        if let Some(samples) = self.per_problem.as_mut() {
            let best = final_q
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(i, _)| i);
            samples.push(ProblemSample {
                trials: n,
                final_entropy: o.last_entropy,
                final_q_entropy: q_entropy,
                wrong_toy: o.truth.map(|t| best != Some(t)),
            });
        }
        self.open = ProblemInProgress::default();
    }

    /// Adds another summary (of other problems). Merging in a fixed order gives identical results.
    pub fn merge(&mut self, other: &Summary) {
        if other.problems > 0 {
            self.tpp_min = if self.problems == 0 {
                other.tpp_min
            } else {
                self.tpp_min.min(other.tpp_min)
            };
        }
        self.problems += other.problems;
        self.solved += other.solved;
        self.unsolved += other.unsolved;
        self.trials += other.trials;
        self.tpp_sum += other.tpp_sum;
        self.tpp_sq += other.tpp_sq;
        self.tpp_max = self.tpp_max.max(other.tpp_max);
        merge_counts(&mut self.tpp_histogram, &other.tpp_histogram);
        self.perseverative_errors += other.perseverative_errors;
        self.win_shifts += other.win_shifts;
        self.lucky_first_guesses += other.lucky_first_guesses;
        self.false_positives += other.false_positives;
        self.false_negatives += other.false_negatives;
        self.final_entropy.merge(&other.final_entropy);
        self.entropy_after_last_update
            .merge(&other.entropy_after_last_update);
        self.entropy_at_first_correct
            .merge(&other.entropy_at_first_correct);
        self.final_q_entropy.merge(&other.final_q_entropy);
        self.initial_entropy.merge(&other.initial_entropy);
        if self.entropy_by_trial.len() < other.entropy_by_trial.len() {
            self.entropy_by_trial
                .resize(other.entropy_by_trial.len(), Running::default());
        }
        for (a, b) in self
            .entropy_by_trial
            .iter_mut()
            .zip(&other.entropy_by_trial)
        {
            a.merge(b);
        }
    }

    /// Mean trials per problem (exact: from integer sums).
    pub fn trials_per_problem_mean(&self) -> f64 {
        if self.problems == 0 {
            return f64::NAN;
        }
        self.tpp_sum as f64 / self.problems as f64
    }

    pub fn trials_per_problem_sd(&self) -> f64 {
        let n = self.problems as f64;
        match self.problems {
            0 => f64::NAN,
            1 => 0.0,
            _ => {
                let mean = self.tpp_sum as f64 / n;
                ((self.tpp_sq as f64 - n * mean * mean) / (n - 1.0))
                    .max(0.0)
                    .sqrt()
            }
        }
    }

    /// The JSON report (the keys are a contract).
    pub fn report(&self) -> StatsReport {
        StatsReport {
            problems: self.problems,
            solved: self.solved,
            unsolved: self.unsolved,
            trials: self.trials,
            trials_per_problem: Spread {
                mean: finite(self.trials_per_problem_mean()),
                sd: finite(self.trials_per_problem_sd()),
                min: self.tpp_min,
                max: self.tpp_max,
            },
            trials_per_problem_histogram: self.tpp_histogram.clone(),
            perseverative_errors: self.perseverative_errors,
            win_shifts: self.win_shifts,
            lucky_first_guesses: self.lucky_first_guesses,
            incorrect_feedback: IncorrectFeedback {
                false_positives: self.false_positives,
                false_negatives: self.false_negatives,
            },
            final_entropy: MeanSd::of(&self.final_entropy),
            final_entropy_after_update: MeanSd::of(&self.entropy_after_last_update),
            entropy_at_first_correct: MeanSd::of(&self.entropy_at_first_correct),
            final_q_entropy: MeanSd::of(&self.final_q_entropy),
            initial_entropy: finite(self.initial_entropy.mean()),
            entropy_by_trial: self
                .entropy_by_trial
                .iter()
                .enumerate()
                .map(|(i, r)| TrialEntropy {
                    trial: i as u32 + 1,
                    n: r.count(),
                    mean: finite(r.mean()),
                    sd: finite(r.sd()),
                })
                .collect(),
        }
    }
}

fn merge_counts(a: &mut Vec<u64>, b: &[u64]) {
    if a.len() < b.len() {
        a.resize(b.len(), 0);
    }
    for (x, y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Spread {
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    pub min: u32,
    pub max: u32,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MeanSd {
    pub mean: Option<f64>,
    pub sd: Option<f64>,
}

impl MeanSd {
    fn of(r: &Running) -> Self {
        Self {
            mean: finite(r.mean()),
            sd: finite(r.sd()),
        }
    }
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct IncorrectFeedback {
    pub false_positives: u64,
    pub false_negatives: u64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrialEntropy {
    pub trial: u32,
    pub n: u64,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
}

/// The statistics as `simulate --json` and `stats --json` print them.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StatsReport {
    pub problems: u64,
    pub solved: u64,
    pub unsolved: u64,
    pub trials: u64,
    pub trials_per_problem: Spread,
    /// Index k: problems that took k trials.
    pub trials_per_problem_histogram: Vec<u64>,
    pub perseverative_errors: u64,
    pub win_shifts: u64,
    pub lucky_first_guesses: u64,
    pub incorrect_feedback: IncorrectFeedback,
    pub final_entropy: MeanSd,
    /// The entropy of the policy of the final Q values (after the problem's last update).
    pub final_entropy_after_update: MeanSd,
    /// The entropy before the first trial that named the true toy (problems whose truth is known).
    pub entropy_at_first_correct: MeanSd,
    pub final_q_entropy: MeanSd,
    /// Mean entropy before the first trial of a problem.
    pub initial_entropy: Option<f64>,
    pub entropy_by_trial: Vec<TrialEntropy>,
}

impl StatsReport {
    /// A plain-text rendering for a terminal.
    pub fn to_text(&self) -> String {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        let mut s = String::new();
        s.push_str(&format!(
            "problems            {} ({} solved, {} unsolved)\n",
            self.problems, self.solved, self.unsolved
        ));
        s.push_str(&format!("trials              {}\n", self.trials));
        let t = &self.trials_per_problem;
        s.push_str(&format!(
            "trials per problem  {} ± {} (min {}, max {})\n",
            f(t.mean),
            f(t.sd),
            t.min,
            t.max
        ));
        s.push_str(&format!(
            "perseverative errors {}\nwin-shifts          {}\nlucky first guesses {}\n",
            self.perseverative_errors, self.win_shifts, self.lucky_first_guesses
        ));
        s.push_str(&format!(
            "incorrect feedback  {} false positives, {} false negatives\n",
            self.incorrect_feedback.false_positives, self.incorrect_feedback.false_negatives
        ));
        s.push_str(&format!(
            "initial entropy     {} bits\nfinal entropy       {} ± {} bits\nfinal Q entropy     {} ± {} bits\n",
            f(self.initial_entropy),
            f(self.final_entropy.mean),
            f(self.final_entropy.sd),
            f(self.final_q_entropy.mean),
            f(self.final_q_entropy.sd)
        ));
        s.push_str(&format!(
            "  other readings of the final entropy: after the last update {} ± {} bits, before the first correct guess {} ± {} bits\n",
            f(self.final_entropy_after_update.mean),
            f(self.final_entropy_after_update.sd),
            f(self.entropy_at_first_correct.mean),
            f(self.entropy_at_first_correct.sd)
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Feedback::*;

    #[test]
    fn running_matches_two_pass() {
        let xs = [1.0, 4.0, 2.5, 7.0, 3.0, 3.0];
        let mut r = Running::default();
        for x in &xs {
            r.add(*x);
        }
        let mean = xs.iter().sum::<f64>() / 6.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0;
        assert!((r.mean() - mean).abs() < 1e-12);
        assert!((r.sd() - var.sqrt()).abs() < 1e-12);
        let (mut a, mut b) = (Running::default(), Running::default());
        xs[..2].iter().for_each(|x| a.add(*x));
        xs[2..].iter().for_each(|x| b.add(*x));
        a.merge(&b);
        assert!((a.mean() - mean).abs() < 1e-12);
        assert!((a.sd() - var.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn table_1_counts() {
        // Table 1: pig, tiger, tiger, elephant, dog, cat, cat; truth cat (toy 2)
        let mut s = Summary::new();
        s.begin_problem();
        let seq = [
            (4, Red),
            (1, Green),
            (1, Red),
            (3, Red),
            (5, Red),
            (2, Green),
            (2, Green),
        ];
        for (i, (g, f)) in seq.iter().enumerate() {
            s.trial(*g, Some(2), *f, 2.0 - i as f64 * 0.1);
        }
        s.end_problem(true, &[0.0, -0.36, 0.84, -0.6, -0.6, -0.6], 8.0);
        assert_eq!(s.problems, 1);
        assert_eq!(s.trials, 7);
        assert_eq!(s.perseverative_errors, 0);
        assert_eq!(s.win_shifts, 0); // tiger after the (false) green was the same toy
        assert_eq!(s.lucky_first_guesses, 0);
        assert_eq!(s.false_positives, 1);
        assert_eq!(s.false_negatives, 0);
        let r = s.report();
        assert_eq!(r.trials_per_problem.min, 7);
        assert!((r.final_entropy.mean.unwrap() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn perseveration_and_win_shift() {
        let mut s = Summary::new();
        s.begin_problem();
        s.trial(0, Some(3), Red, 2.5);
        s.trial(0, Some(3), Red, 2.0); // perseverative
        s.trial(3, Some(3), Green, 1.0);
        s.trial(1, Some(3), Red, 0.4); // win-shift
        s.end_problem(false, &[0.0; 6], 8.0);
        s.begin_problem();
        s.trial(2, Some(2), Green, 2.5); // lucky
        s.trial(2, Some(2), Green, 0.3);
        s.end_problem(true, &[0.0, 0.0, 0.84, 0.0, 0.0, 0.0], 8.0);
        assert_eq!(s.perseverative_errors, 1);
        assert_eq!(s.win_shifts, 1);
        assert_eq!(s.lucky_first_guesses, 1);
        assert_eq!(s.problems, 2);
        assert_eq!(s.trials, 6);
        assert!((s.trials_per_problem_mean() - 3.0).abs() < 1e-12);
        assert!((s.trials_per_problem_sd() - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.tpp_histogram, vec![0, 0, 1, 0, 1]);
        assert_eq!(s.entropy_by_trial.len(), 4);
        assert_eq!(s.entropy_by_trial[0].count(), 2);
        // merging halves equals the whole
        let mut whole = Summary::new();
        whole.merge(&s);
        whole.merge(&Summary::new());
        assert_eq!(whole.report(), s.report());
    }
}
