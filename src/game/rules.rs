//! The rule that decides when a toy-guessing problem ends. Shared by the game state machine and the `simulate`
//! kernel, so the fast Monte Carlo and a recorded session end problems in exactly the same way.

use serde::{Deserialize, Serialize};

/// The children's answer: green (correct, reward +1) or red (incorrect, reward -1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Feedback {
    Green,
    Red,
}

impl Feedback {
    /// The colour's word, as the report and the annotations say it.
    pub fn word(self) -> &'static str {
        match self {
            Feedback::Green => "green",
            Feedback::Red => "red",
        }
    }

    /// The reward the learner receives.
    pub fn reward(self) -> f64 {
        match self {
            Feedback::Green => 1.0,
            Feedback::Red => -1.0,
        }
    }

    /// +1 or -1, as in the paper's tables and the trials CSV.
    pub fn sign(self) -> i8 {
        match self {
            Feedback::Green => 1,
            Feedback::Red => -1,
        }
    }

    pub fn from_sign(sign: i8) -> Option<Self> {
        match sign {
            1 => Some(Feedback::Green),
            -1 => Some(Feedback::Red),
            _ => None,
        }
    }
}

/// What a trial's feedback means for its problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    /// Keep guessing at this location.
    Continue,
    /// The problem is solved: the toy is learned.
    Solved,
    /// The trial cap was reached unsolved.
    GaveUp,
}

/// Trials of one problem so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProblemTracker {
    trials: u32,
    last: Option<(usize, Feedback)>,
}

impl ProblemTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// Trials recorded in this problem.
    pub fn trials(&self) -> u32 {
        self.trials
    }

    /// The previous trial's guess and feedback.
    pub fn last(&self) -> Option<(usize, Feedback)> {
        self.last
    }

    /// Records a trial. With the confirmation trial, a problem is solved when two consecutive trials named the
    /// same toy and both got green; without it, at the first green.
    #[inline]
    pub fn record(
        &mut self,
        guess: usize,
        feedback: Feedback,
        confirmation: bool,
        max_trials: u32,
    ) -> Outcome {
        let previous = self.last.replace((guess, feedback));
        self.trials += 1;
        let solved = feedback == Feedback::Green
            && (!confirmation || previous == Some((guess, Feedback::Green)));
        if solved {
            Outcome::Solved
        } else if self.trials >= max_trials {
            Outcome::GaveUp
        } else {
            Outcome::Continue
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Feedback::*;

    #[test]
    fn table_1_is_solved_at_trial_7() {
        // pig, tiger, tiger, elephant, dog, cat, cat with -1, 1, -1, -1, -1, 1, 1
        let seq = [
            (4, Red),
            (1, Green),
            (1, Red),
            (3, Red),
            (5, Red),
            (2, Green),
            (2, Green),
        ];
        let mut t = ProblemTracker::new();
        for (i, (g, f)) in seq.iter().enumerate() {
            let o = t.record(*g, *f, true, 30);
            if i < 6 {
                assert_eq!(o, Outcome::Continue, "trial {}", i + 1);
            } else {
                assert_eq!(o, Outcome::Solved);
            }
        }
        assert_eq!(t.trials(), 7);
    }

    #[test]
    fn two_greens_for_different_toys_do_not_solve() {
        let mut t = ProblemTracker::new();
        assert_eq!(t.record(1, Green, true, 30), Outcome::Continue);
        assert_eq!(t.record(2, Green, true, 30), Outcome::Continue);
        assert_eq!(t.record(2, Green, true, 30), Outcome::Solved);
    }

    #[test]
    fn without_confirmation_first_green_solves() {
        let mut t = ProblemTracker::new();
        assert_eq!(t.record(1, Red, false, 30), Outcome::Continue);
        assert_eq!(t.record(2, Green, false, 30), Outcome::Solved);
    }

    #[test]
    fn cap_gives_up() {
        let mut t = ProblemTracker::new();
        for _ in 0..4 {
            assert_eq!(t.record(0, Red, true, 5), Outcome::Continue);
        }
        assert_eq!(t.record(0, Red, true, 5), Outcome::GaveUp);
        // a solving trial at the cap counts as solved
        let mut t = ProblemTracker::new();
        t.record(0, Green, true, 2);
        assert_eq!(t.record(0, Green, true, 2), Outcome::Solved);
    }
}
