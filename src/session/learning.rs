//! The learner's part of a session: a guess decided (and overridden or held for supervision), and a trial's
//! outcome learned and recorded.

use super::*;

impl Session {
    pub(super) fn decide(
        &mut self,
        now: Duration,
        location: usize,
        trial: u32,
        excluded: u64,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Input>, RecordError> {
        let allowed = self.learner.all_actions() & !excluded;
        let p = self.learner.policy(location, allowed);
        let choice = self.learner.choose(location, allowed, &mut self.choice_rng);
        let (toy, overridden) = match self.supervisor.take_override() {
            Some(t) => (t, t != choice.action),
            None => (choice.action, false),
        };
        let decision = Decision {
            toy,
            proposed: choice.action,
            overridden,
            entropy_bits: choice.entropy_bits,
            p_guess: p.get(toy).copied().unwrap_or(0.0),
        };
        let speech = &self.config.speech;
        let phrase_key = if speech.express_uncertainty {
            speech.levels[speech.level_index(choice.entropy_bits)]
                .key
                .clone()
        } else {
            String::new()
        };
        let record = DecisionRecord {
            round: self.game.round() + 1,
            problem: self.game.problem(),
            location: location as u32 + 1,
            trial,
            q: self.learner.q_row(location).to_vec(),
            p,
            entropy_bits: choice.entropy_bits,
            phrase_key,
            proposed: self.toy(choice.action),
            guess: self.toy(toy),
            overridden,
            excluded: (0..self.config.toys.len())
                .filter(|t| excluded & (1 << t) != 0)
                .map(|t| self.toy(t))
                .collect(),
        };
        let sentence = self
            .config
            .speech
            .guess_sentence(decision.entropy_bits, &record.guess);
        let next = NextGuess {
            location,
            decision,
            p: record.p.clone(),
            sentence,
            awaiting_go: false,
        };
        self.record(now, EventKind::Decision(record))?;
        match self.supervisor.propose(next) {
            None => Ok(Some(Input::Decided(decision))),
            Some(held) => {
                notices.push(Notice::AwaitingGo {
                    countdown: held.countdown,
                    token: held.token,
                });
                Ok(None)
            }
        }
    }

    pub(super) fn learn(&mut self, now: Duration, o: TrialOutcome) -> Result<(), RecordError> {
        let TrialOutcome {
            round,
            problem,
            location,
            trial,
            decision,
            feedback,
            source,
            phrase_key: _,
            phrase,
            outcome,
            next_location,
        } = o;
        self.learner
            .update(location, decision.toy, feedback.reward(), next_location);
        self.undo.updated((location, decision.toy));
        let true_toy = self
            .placement
            .as_ref()
            .and_then(|p| p.get(location))
            .map(|&t| self.toy(t));
        let record = TrialRecord {
            round: round + 1,
            problem,
            location: location as u32 + 1,
            trial,
            true_toy,
            guess: self.toy(decision.toy),
            overridden: decision.overridden,
            feedback,
            source,
            entropy_bits: decision.entropy_bits,
            p_guess: decision.p_guess,
            phrase,
            q_after: self.learner.q_row(location).to_vec(),
            outcome,
            reaction_latency_us: self.latency.take().map(|d| d.as_micros() as u64),
        };
        let flag = record.true_toy.as_ref().and_then(|truth| {
            let right = *truth == record.guess;
            match (right, feedback) {
                (false, Feedback::Green) => Some(format!(
                    "probable incorrect feedback: green for {} at location {}, where the {truth} is",
                    record.guess, record.location
                )),
                (true, Feedback::Red) => Some(format!(
                    "probable incorrect feedback: red for {} at location {}, which is right",
                    record.guess, record.location
                )),
                _ => None,
            }
        });
        self.record(now, EventKind::Trial(record))?;
        if let Some(what) = flag {
            self.record(now, EventKind::Deviation { what })?;
        }
        Ok(())
    }
}
