//! The supervision of a session's guesses: the mode, the guess held for the researcher's go and the token of
//! its countdown, the guess on its way, and a toy the researcher chose for the next guess.

use std::time::Duration;

use super::NextGuess;
use crate::game::Decision;
use crate::timeline::Supervision;

/// Owns the guess between the learner's choice and Kaspar's saying it.
#[derive(Debug, Default)]
pub(super) struct Supervisor {
    mode: Supervision,
    /// A proposed guess waiting for the researcher's go.
    held: Option<NextGuess>,
    /// The token of the held guess's countdown: a go with an older token no longer counts.
    go_token: u64,
    /// The guess Kaspar is making.
    next: Option<NextGuess>,
    /// The toy the next guess will be forced to.
    pending_override: Option<usize>,
}

/// A guess held for the researcher: the countdown to send `Go { token }` after (none: wait for the go).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Held {
    pub countdown: Option<Duration>,
    pub token: u64,
}

impl Supervisor {
    pub fn mode(&self) -> Supervision {
        self.mode
    }

    pub fn set_mode(&mut self, mode: Supervision) {
        self.mode = mode;
    }

    /// The guess Kaspar is about to make or is making.
    pub fn next_guess(&self) -> Option<&NextGuess> {
        self.held.as_ref().or(self.next.as_ref())
    }

    pub fn is_holding(&self) -> bool {
        self.held.is_some()
    }

    pub fn pending_override(&self) -> Option<usize> {
        self.pending_override
    }

    /// The toy chosen for the guess being decided now, if any (used once).
    pub fn take_override(&mut self) -> Option<usize> {
        self.pending_override.take()
    }

    /// The researcher chose `toy`: a held guess changes in place (it still waits for the go) and gets the
    /// sentence `sentence(entropy)`; otherwise the next guess will be that toy.
    pub fn override_toy(
        &mut self,
        toy: usize,
        sentence: impl FnOnce(f64) -> Vec<crate::config::Utterance>,
    ) {
        match self.held.as_mut() {
            Some(held) => {
                held.decision.toy = toy;
                held.decision.overridden = toy != held.decision.proposed;
                held.decision.p_guess = held.p.get(toy).copied().unwrap_or(0.0);
                held.sentence = sentence(held.decision.entropy_bits);
            }
            None => self.pending_override = Some(toy),
        }
    }

    /// A decided guess: it goes at once without supervision (returns `None`), or is held for the go.
    pub fn propose(&mut self, mut next: NextGuess) -> Option<Held> {
        next.awaiting_go = self.mode != Supervision::Off;
        if !next.awaiting_go {
            self.next = Some(next);
            return None;
        }
        self.go_token += 1;
        self.held = Some(next);
        Some(Held {
            countdown: match self.mode {
                Supervision::Countdown { seconds } => Some(crate::bounds::seconds(seconds)),
                _ => None,
            },
            token: self.go_token,
        })
    }

    /// A go (the researcher's, `token: None`, or a countdown's): the held guess goes and its decision is
    /// returned, unless nothing is held or the countdown is no longer the current one.
    pub fn go(&mut self, token: Option<u64>) -> Option<Decision> {
        if token.is_some_and(|t| t != self.go_token) {
            return None;
        }
        let held = self.held.take()?;
        let decision = held.decision;
        self.next = Some(NextGuess {
            awaiting_go: false,
            ..held
        });
        Some(decision)
    }

    /// Stops a held guess's countdown: it waits for a go. False when nothing is held.
    pub fn veto(&mut self) -> bool {
        if self.held.is_none() {
            return false;
        }
        self.go_token += 1;
        true
    }

    /// Drops a held guess (a stop, an undo): no countdown's go counts any more.
    pub fn drop_held(&mut self) {
        self.held = None;
        self.go_token += 1;
    }

    /// The guess on its way after an undo brought back a decided trial.
    pub fn set_next(&mut self, next: NextGuess) {
        self.next = Some(next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guess(toy: usize) -> NextGuess {
        NextGuess {
            location: 0,
            decision: Decision {
                toy,
                proposed: toy,
                overridden: false,
                entropy_bits: 1.0,
                p_guess: 0.5,
            },
            p: vec![0.5, 0.25, 0.25],
            sentence: Vec::new(),
            awaiting_go: false,
        }
    }

    #[test]
    fn without_supervision_a_guess_goes_at_once() {
        let mut s = Supervisor::default();
        assert_eq!(s.propose(guess(1)), None);
        assert_eq!(s.next_guess().map(|g| g.decision.toy), Some(1));
        assert!(!s.is_holding());
    }

    #[test]
    fn a_countdowns_go_counts_only_for_the_guess_it_was_started_for() {
        let mut s = Supervisor::default();
        s.set_mode(Supervision::Countdown { seconds: 2.0 });
        let first = s.propose(guess(0)).map(|h| h.token);
        assert_eq!(
            s.propose(guess(0)).map(|h| h.countdown),
            Some(Some(Duration::from_secs(2)))
        );
        assert_eq!(s.go(first), None, "an older countdown's go");
        assert!(s.veto());
        assert!(s.is_holding());
        assert_eq!(s.go(None).map(|d| d.toy), Some(0), "the researcher's go");
        assert!(!s.is_holding());
        assert_eq!(s.next_guess().map(|g| g.awaiting_go), Some(false));
    }

    #[test]
    fn an_override_changes_a_held_guess_in_place_and_otherwise_the_next() {
        let mut s = Supervisor::default();
        s.override_toy(2, |_| Vec::new());
        assert_eq!(s.take_override(), Some(2));
        assert_eq!(s.take_override(), None);
        s.set_mode(Supervision::WaitForGo);
        s.propose(guess(0));
        s.override_toy(1, |_| Vec::new());
        let held = s
            .next_guess()
            .map(|g| (g.decision.toy, g.decision.overridden, g.decision.p_guess));
        assert_eq!(held, Some((1, true, 0.25)));
        assert_eq!(s.pending_override(), None);
        s.drop_held();
        assert!(!s.is_holding());
        assert_eq!(s.go(None), None);
    }
}
