//! How a command is applied: the stop before everything, what a stopped session still takes, then each
//! command of the window, the box, a driver or a script; and the undo of the last press.

use super::*;

impl Session {
    /// Applies one command.
    pub fn command(&mut self, now: Duration, command: Command) -> Result<Vec<Notice>, RecordError> {
        let mut notices = Vec::new();
        // a remote peer never restarts after a stop: only the console does
        let command = match command {
            Command::Remote { source, command } => {
                if *command == Command::Game(Input::Resume)
                    && (!self.latch.is_open() || self.game.is_stopped())
                {
                    self.sync_stop(now, &mut notices)?;
                    self.refuse(
                        now,
                        format!("resume from {source}"),
                        "after a stop only the console restarts Kaspar",
                    )?;
                    return Ok(notices);
                }
                *command
            }
            c => c,
        };
        // the game's own stop input is the robot's stop: never a stopped game with a moving robot
        let command = match command {
            Command::Game(Input::Stop) => Command::Stop,
            c => c,
        };
        if command == Command::Stop {
            self.record(now, EventKind::Operator(OperatorAction::Stop))?;
            if self.latch.is_open() {
                // a stop of this session's own; one engaged already (the window's stop path, a fault, an
                // earlier stop) sent the stop behaviour when it was engaged
                self.latch
                    .engage(StopCause::Operator("the session's Stop command".into()));
                if let Err(e) = self.body.stop() {
                    self.body_failed(now, &e, &mut notices)?;
                }
            }
        }
        self.sync_stop(now, &mut notices)?;
        // stopped, released, or resumed with Kaspar still on its way back to rest: the trial is not yet taken up
        let command = if self.latch.is_open() && !self.game.is_stopped() {
            command
        } else {
            match self.while_stopped(now, command, &mut notices)? {
                Some(c) => c,
                None => return Ok(notices),
            }
        };
        match command {
            Command::Game(Input::Feedback {
                value: Feedback::Green,
                source,
            }) if self.game.teaching_location().is_some() => {
                self.teach_pointing(now, source, &mut notices)?;
            }
            Command::Game(input) => {
                match &input {
                    Input::Feedback { value, source } if self.game.is_awaiting_feedback() => {
                        self.press_started = self.stopwatch.as_ref().map(|w| w());
                        self.reaction_latency = None;
                        self.undo = Some(UndoPoint {
                            game: self.game.clone(),
                            learner: self.learner.clone(),
                            problem: self.game.problem(),
                            trial: self.game.current_trial(),
                            last_update: self.last_update,
                        });
                        self.record(
                            now,
                            EventKind::Feedback {
                                value: *value,
                                source: *source,
                                accepted: true,
                                reason: String::new(),
                            },
                        )?;
                    }
                    Input::Pause => self.record(now, EventKind::Operator(OperatorAction::Pause))?,
                    Input::Resume => {
                        self.record(now, EventKind::Operator(OperatorAction::Resume))?
                    }
                    Input::ToysSwapped => {
                        self.record(now, EventKind::Operator(OperatorAction::ToysSwapped))?
                    }
                    Input::End { .. } => {
                        self.record(now, EventKind::Operator(OperatorAction::End))?
                    }
                    Input::ActionDone { id } => self.record(now, EventKind::ActDone { id: *id })?,
                    _ => {}
                }
                self.feed(now, input, &mut notices)?;
            }
            Command::Override(toy) => {
                if toy < self.config.toys.len() {
                    let name = self.toy(toy);
                    self.record(
                        now,
                        EventKind::Operator(OperatorAction::Override { toy: name.clone() }),
                    )?;
                    match self.held.as_mut() {
                        // a held guess changes in place; it still waits for the go
                        Some(held) => {
                            held.decision.toy = toy;
                            held.decision.overridden = toy != held.decision.proposed;
                            held.decision.p_guess = held.p.get(toy).copied().unwrap_or(0.0);
                            held.sentence = self
                                .config
                                .speech
                                .guess_sentence(held.decision.entropy_bits, &name);
                        }
                        None => self.pending_override = Some(toy),
                    }
                }
            }
            Command::Say(sentence) => {
                let result = self.voice.say(now, &sentence);
                self.record(now, EventKind::Act(Act::Say { id: 0, sentence }))?;
                self.spoken(now, 0, result, &mut notices)?;
            }
            Command::Sound(key) => {
                let result = self.voice.play(now, &key);
                self.record(now, EventKind::Act(Act::Sound { id: 0, key }))?;
                self.spoken(now, 0, result, &mut notices)?;
            }
            Command::SetVolume(v) => {
                let v = if v.is_finite() {
                    v.clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.voice.set_volume(v);
                let percent = (v * 100.0).round() as u32;
                self.record(now, EventKind::Operator(OperatorAction::Volume { percent }))?;
            }
            Command::Mouth { token, open } => {
                if token == self.mouth_token
                    && !self.body_lost
                    && let Err(e) = self.body.mouth(open)
                {
                    self.mouth_token += 1; // one message, not one per frame
                    self.warn(now, &e)?;
                }
            }
            Command::Undo => self.undo(now, &mut notices)?,
            Command::PressIgnored {
                value,
                source,
                reason,
            } => self.record_ignored(now, value, source, reason)?,
            Command::PartWarning { part, message } => {
                self.record(now, EventKind::Warning { part, message })?
            }
            Command::PartStatus {
                part,
                connected,
                detail,
            } => self.record(
                now,
                EventKind::PartStatus {
                    part,
                    connected,
                    detail,
                },
            )?,
            Command::Go { token } => {
                if self.held.is_some() && token.is_none_or(|t| t == self.go_token) {
                    if token.is_none() {
                        self.record(now, EventKind::Operator(OperatorAction::Go))?;
                    }
                    if let Some(held) = self.held.take() {
                        self.next = Some(NextGuess {
                            awaiting_go: false,
                            ..held.clone()
                        });
                        self.feed(now, Input::Decided(held.decision), &mut notices)?;
                    }
                }
            }
            Command::Veto => {
                if self.held.is_some() {
                    self.go_token += 1; // the running countdown's go no longer counts
                    self.record(now, EventKind::Operator(OperatorAction::Veto))?;
                }
            }
            Command::SetSupervision(s) => {
                self.supervision = s;
                self.record(now, EventKind::Operator(OperatorAction::Supervision(s)))?;
                if s == Supervision::Off && self.held.is_some() {
                    return self.command(now, Command::Go { token: None });
                }
            }
            Command::SetPlacement(toys) => {
                let names = toys.iter().map(|&t| self.toy(t)).collect();
                self.placement = Some(toys);
                self.record(
                    now,
                    EventKind::Placement {
                        round: self.game.round() + 1,
                        toys: names,
                    },
                )?;
            }
            Command::Note(text) => self.record(now, EventKind::Note { text })?,
            Command::Bookmark(label) => self.record(now, EventKind::Bookmark { label })?,
            // acted on above (sync_stop)
            Command::Stop => {}
            Command::ReleaseStop => {
                if self.latch.release() {
                    self.record(now, EventKind::Operator(OperatorAction::ReleaseStop))?;
                } else {
                    self.refuse(now, "release".into(), "the robot is not stopped")?;
                }
            }
            Command::TakeUp { epoch } => {
                if epoch == self.motion_epoch && self.game.is_stopped() {
                    self.feed(now, Input::Resume, &mut notices)?;
                }
            }
            Command::CheckParts => {
                if !self.body_lost {
                    if let Err(e) = self.body.check() {
                        self.body_failed(now, &e, &mut notices)?;
                    }
                    self.body_warnings(now)?;
                    // a stop engaged by the check (a servo's alarm) is acted on at once
                    self.sync_stop(now, &mut notices)?;
                }
            }
            Command::RetryParts => self.retry_parts(now, &mut notices)?,
            #[cfg(debug_assertions)]
            Command::InjectFault(InjectedFault::Block(d)) => std::thread::sleep(d),
            #[cfg(debug_assertions)]
            Command::InjectFault(InjectedFault::Panic) => {
                panic!("injected fault: the session panics")
            }
            Command::Pose(name) => self.pose(now, name, &mut notices)?,
            Command::GestureStep { epoch, pose } => {
                if epoch == self.motion_epoch {
                    self.pose(now, pose, &mut notices)?;
                } else {
                    self.refuse(
                        now,
                        format!("pose {pose} (a gesture's later step)"),
                        "cancelled by the stop",
                    )?;
                }
            }
            Command::Gesture(name) => self.gesture(now, name, &mut notices)?,
            // unwrapped above
            Command::Remote { .. } => {}
        }
        Ok(notices)
    }

    pub(super) fn undo(
        &mut self,
        now: Duration,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let Some(point) = self.undo.take() else {
            return Ok(());
        };
        self.record(now, EventKind::Operator(OperatorAction::Undo))?;
        self.game.restore_from(point.game);
        self.learner = point.learner;
        self.last_update = point.last_update;
        self.held = None;
        self.go_token += 1;
        self.record(
            now,
            EventKind::Undone {
                problem: point.problem,
                trial: point.trial,
            },
        )?;
        self.record(
            now,
            EventKind::Deviation {
                what: format!(
                    "the press of trial {} of problem {} was undone; Kaspar waits for a new press",
                    point.trial, point.problem
                ),
            },
        )?;
        if let Some(d) = self.game.pending_decision() {
            let location = self.game.location();
            self.next = Some(NextGuess {
                location,
                decision: d,
                p: self.learner.policy(location, 0),
                sentence: self
                    .config
                    .speech
                    .guess_sentence(d.entropy_bits, &self.toy(d.toy)),
                awaiting_go: false,
            });
            notices.push(Notice::AwaitingFeedback {
                location,
                guess: d.toy,
            });
        }
        Ok(())
    }

    /// A press that is recorded but never applied, with the reason.
    pub(super) fn record_ignored(
        &mut self,
        now: Duration,
        value: Feedback,
        source: crate::game::FeedbackSource,
        reason: String,
    ) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Feedback {
                value,
                source,
                accepted: false,
                reason,
            },
        )
    }
}
