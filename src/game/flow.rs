//! How the game goes on: a sentence and what follows it, rounds and problems begun, a decision asked for, an
//! action done, a press taken, a problem ended, the game finished.

use super::*;

impl Game {
    pub(super) fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    pub(super) fn say(&mut self, key: &str, text: String, then: AfterAct, out: &mut Vec<Effect>) {
        if text.is_empty() {
            self.then(then, out);
            return;
        }
        let id = self.take_id();
        self.state = State::Busy { id, then };
        out.push(Effect::Say {
            id,
            sentence: vec![Utterance::new(key, text)],
        });
    }

    pub(super) fn then(&mut self, then: AfterAct, out: &mut Vec<Effect>) {
        match then {
            AfterAct::BeginRound => self.begin_round(out),
            AfterAct::TeachPointing(location) => {
                self.state = State::TeachingPointing { location };
                out.push(Effect::AwaitPointTeaching { location });
            }
            AfterAct::Decide => self.decide(out),
            AfterAct::PlaySolvedSound(toy) => {
                let id = self.take_id();
                self.state = State::Busy {
                    id,
                    then: AfterAct::Advance,
                };
                out.push(Effect::PlaySound {
                    id,
                    key: format!("sound_{}", self.toys[toy]),
                });
            }
            AfterAct::Advance => self.advance(out),
            AfterAct::AwaitSwap => {
                self.state = State::AwaitingSwap;
                out.push(Effect::AwaitSwap);
            }
            AfterAct::Finished(reason) => {
                self.state = State::Finished;
                out.push(Effect::Finished { reason });
            }
        }
    }

    pub(super) fn begin_round(&mut self, out: &mut Vec<Effect>) {
        self.confirmed.iter_mut().for_each(|c| *c = None);
        self.location = 0;
        out.push(Effect::RoundStarted { round: self.round });
        if self.protocol.teach_pointing && self.round == 0 {
            let text = self.speech.teach_pointing.clone();
            self.say("teach_pointing", text, AfterAct::TeachPointing(0), out);
        } else {
            self.begin_problem_effects(out);
            self.decide(out);
        }
    }

    pub(super) fn begin_problem_effects(&mut self, out: &mut Vec<Effect>) {
        self.problem += 1;
        self.tracker = ProblemTracker::new();
        out.push(Effect::ProblemStarted {
            round: self.round,
            problem: self.problem,
            location: self.location,
        });
    }

    pub(super) fn trial_limit_reached(&self) -> bool {
        self.trial_limit
            .is_some_and(|limit| self.total_trials >= limit)
    }

    pub(super) fn decide(&mut self, out: &mut Vec<Effect>) {
        if self.trial_limit_reached() {
            self.finish("the scripted trials ran out".into(), out);
            return;
        }
        if self.paused {
            self.state = State::Paused;
            return;
        }
        let excluded = if self.protocol.deduction {
            self.confirmed
                .iter()
                .enumerate()
                .filter(|(loc, _)| *loc != self.location)
                .filter_map(|(_, toy)| *toy)
                .fold(0u64, |m, t| m | (1 << t))
        } else {
            0
        };
        self.state = State::Deciding;
        out.push(Effect::Decide {
            location: self.location,
            trial: self.tracker.trials() + 1,
            excluded,
        });
    }

    pub(super) fn action_done(&mut self, done: u64, out: &mut Vec<Effect>) {
        match std::mem::replace(&mut self.state, State::Idle) {
            State::Busy { id, then } if id == done => self.then(then, out),
            State::Pointing { id, decision } if id == done => {
                let sentence = self
                    .speech
                    .guess_sentence(decision.entropy_bits, &self.toys[decision.toy]);
                let (phrase_key, phrase) = if self.speech.express_uncertainty && sentence.len() > 1
                {
                    (sentence[0].key.clone(), sentence[0].text.clone())
                } else {
                    (String::new(), String::new())
                };
                let id = self.take_id();
                self.state = State::Asking {
                    id,
                    decision,
                    phrase_key,
                    phrase,
                };
                out.push(Effect::Say { id, sentence });
            }
            State::Asking {
                id,
                decision,
                phrase_key,
                phrase,
            } if id == done => {
                self.state = State::AwaitingFeedback {
                    decision,
                    phrase_key,
                    phrase,
                };
                out.push(Effect::AwaitFeedback {
                    location: self.location,
                    guess: decision.toy,
                });
            }
            other => self.state = other, // a stale or unknown completion changes nothing
        }
    }

    pub(super) fn next_problem_location(&self) -> Option<usize> {
        if self.location + 1 < self.locations {
            Some(self.location + 1)
        } else if self.round < self.protocol.swap_rounds {
            Some(0)
        } else {
            None
        }
    }

    pub(super) fn feedback(
        &mut self,
        value: Feedback,
        source: FeedbackSource,
        out: &mut Vec<Effect>,
    ) {
        if !self.is_awaiting_feedback() {
            out.push(Effect::FeedbackIgnored {
                value,
                source,
                reason: format!("no guess is waiting for feedback ({})", self.phase()),
            });
            return;
        }
        let State::AwaitingFeedback {
            decision,
            phrase_key,
            phrase,
        } = std::mem::replace(&mut self.state, State::Idle)
        else {
            return;
        };
        out.push(Effect::Beep);
        let gesture = match value {
            Feedback::Green => &self.protocol.green_gesture,
            Feedback::Red => &self.protocol.red_gesture,
        };
        if !gesture.is_empty() {
            out.push(Effect::Gesture {
                name: gesture.clone(),
            });
        }
        let outcome = self.tracker.record(
            decision.toy,
            value,
            self.protocol.confirmation_trial,
            self.protocol.max_trials_per_problem,
        );
        self.total_trials += 1;
        let next_location = match outcome {
            Outcome::Continue => Some(self.location),
            _ => self.next_problem_location(),
        };
        out.push(Effect::Learn(TrialOutcome {
            round: self.round,
            problem: self.problem,
            location: self.location,
            trial: self.tracker.trials(),
            decision,
            feedback: value,
            source,
            phrase_key,
            phrase,
            outcome,
            next_location,
        }));
        match outcome {
            Outcome::Solved => {
                self.confirmed[self.location] = Some(decision.toy);
                out.push(self.problem_ended(true, Some(decision.toy)));
                let text = self.speech.solved.clone();
                self.say("solved", text, AfterAct::PlaySolvedSound(decision.toy), out);
            }
            Outcome::GaveUp => {
                out.push(self.problem_ended(false, None));
                let text = self.speech.give_up.clone();
                self.say("give_up", text, AfterAct::Advance, out);
            }
            Outcome::Continue => {
                let (key, text) = match value {
                    Feedback::Green => ("green_reaction", self.speech.green_reaction.clone()),
                    Feedback::Red => ("red_reaction", self.speech.red_reaction.clone()),
                };
                self.say(key, text, AfterAct::Decide, out);
            }
        }
    }

    pub(super) fn problem_ended(&self, solved: bool, toy: Option<usize>) -> Effect {
        Effect::ProblemEnded {
            round: self.round,
            problem: self.problem,
            location: self.location,
            trials: self.tracker.trials(),
            solved,
            toy,
        }
    }

    pub(super) fn advance(&mut self, out: &mut Vec<Effect>) {
        if self.trial_limit_reached() {
            self.finish("the scripted trials ran out".into(), out);
        } else if self.location + 1 < self.locations {
            self.location += 1;
            self.begin_problem_effects(out);
            self.decide(out);
        } else if self.round < self.protocol.swap_rounds {
            let text = self.speech.swap_request.clone();
            self.say("swap_request", text, AfterAct::AwaitSwap, out);
        } else {
            self.finish("every toy has been named".into(), out);
        }
    }

    pub(super) fn finish(&mut self, reason: String, out: &mut Vec<Effect>) {
        if self.protocol.greet {
            let text = self.speech.farewell.clone();
            self.say("farewell", text, AfterAct::Finished(reason), out);
        } else {
            self.state = State::Finished;
            out.push(Effect::Finished { reason });
        }
    }
}
