//! The game's effects carried out: each effect of the game met with the learner, the parts and the timeline.

use super::*;

impl Session {
    /// Runs an input through the game and carries out every effect, answering decisions at once.
    pub(super) fn feed(
        &mut self,
        now: Duration,
        input: Input,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let mut inputs = VecDeque::from([input]);
        while let Some(input) = inputs.pop_front() {
            for effect in self.game.handle(input) {
                if let Some(next) = self.effect(now, effect, notices)? {
                    inputs.push_back(next);
                }
            }
        }
        Ok(())
    }

    pub(super) fn effect(
        &mut self,
        now: Duration,
        effect: Effect,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Input>, RecordError> {
        match effect {
            Effect::Decide {
                location,
                trial,
                excluded,
            } => return self.decide(now, location, trial, excluded, notices),
            Effect::Point { id, location } => self.point(now, id, location, notices)?,
            Effect::Gesture { name } => {
                if !self.guard.is_lost() {
                    self.gesture(now, &name, notices)?;
                }
            }
            Effect::Say { id, sentence } => {
                let result = self.ports.voice.say(now, &sentence);
                self.record(now, EventKind::Act(Act::Say { id, sentence }))?;
                let delay = self.spoken(now, id, result, notices)?;
                notices.push(Notice::After {
                    delay: self.wait_for(delay),
                    command: Command::Game(Input::ActionDone { id }),
                });
            }
            Effect::PlaySound { id, key } => {
                let result = self.ports.voice.play(now, &key);
                self.record(now, EventKind::Act(Act::Sound { id, key }))?;
                let delay = self.spoken(now, id, result, notices)?;
                notices.push(Notice::After {
                    delay: self.wait_for(delay),
                    command: Command::Game(Input::ActionDone { id }),
                });
            }
            Effect::AwaitFeedback { location, guess } => {
                let name = self.toy(guess);
                self.record(
                    now,
                    EventKind::AwaitFeedback {
                        location: location as u32 + 1,
                        guess: name,
                    },
                )?;
                notices.push(Notice::AwaitingFeedback { location, guess });
            }
            Effect::Beep => {
                if let Err(e) = self.ports.voice.beep(now) {
                    self.warn(now, &e)?;
                }
                self.record(now, EventKind::Act(Act::Beep))?;
            }
            Effect::Learn(outcome) => self.learn(now, outcome)?,
            Effect::FeedbackIgnored { .. }
            | Effect::ProblemStarted { .. }
            | Effect::ProblemEnded { .. }
            | Effect::RoundStarted { .. }
            | Effect::Paused
            | Effect::Resumed => self.record_effect(now, effect)?,
            Effect::AwaitSwap => {
                // the old placement no longer holds until the new one is entered
                self.placement = None;
                self.record(now, EventKind::AwaitSwap)?;
                notices.push(Notice::AwaitingSwap);
            }
            Effect::AwaitPointTeaching { location } => {
                // at every location: after a stop and a resume the arm is free again where teaching goes on
                if let Err(e) = self.ports.body.release_pointing_arm(true) {
                    self.body_failed(now, &e, notices)?;
                }
                self.record(
                    now,
                    EventKind::AwaitPointTeaching {
                        location: location as u32 + 1,
                    },
                )?;
                notices.push(Notice::AwaitingPointTeaching { location });
            }
            // recorded by sync_stop, which sent the game its stop
            Effect::Stopped => {}
            Effect::Finished { reason } => self.finish(now, reason, notices)?,
        }
        Ok(None)
    }

    /// The effects that only become events of the timeline.
    fn record_effect(&mut self, now: Duration, effect: Effect) -> Result<(), RecordError> {
        match effect {
            Effect::FeedbackIgnored {
                value,
                source,
                reason,
            } => self.record_ignored(now, value, source, reason),
            Effect::ProblemStarted {
                round,
                problem,
                location,
            } => self.record(
                now,
                EventKind::ProblemStarted {
                    round: round + 1,
                    problem,
                    location: location as u32 + 1,
                },
            ),
            Effect::ProblemEnded {
                round,
                problem,
                location,
                trials,
                solved,
                toy,
            } => {
                let toy = toy.map(|t| self.toy(t));
                self.record(
                    now,
                    EventKind::ProblemEnded(ProblemRecord {
                        round: round + 1,
                        problem,
                        location: location as u32 + 1,
                        trials,
                        solved,
                        toy,
                    }),
                )
            }
            Effect::RoundStarted { round } => {
                self.record(now, EventKind::RoundStarted { round: round + 1 })
            }
            Effect::Paused => self.record(now, EventKind::Paused),
            Effect::Resumed => self.record(now, EventKind::Resumed),
            _ => Ok(()),
        }
    }

    /// The session is over: the robot goes to its stop behaviour and stays there, and the recording ends.
    fn finish(
        &mut self,
        now: Duration,
        reason: String,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        self.ending.finished = true;
        if self.guard.latch().is_open() {
            self.guard
                .latch()
                .engage(StopCause::Exit("the session ended".into()));
            self.guard.all_seen();
            if let Err(e) = self.ports.body.stop() {
                self.warn(now, &e)?;
            }
        }
        let end = self.ending.reason.take().unwrap_or(EndReason::Normal);
        self.record(
            now,
            EventKind::Ended {
                reason: end.as_str().to_string(),
                detail: reason.clone(),
            },
        )?;
        notices.push(Notice::Finished { reason });
        Ok(())
    }
}
