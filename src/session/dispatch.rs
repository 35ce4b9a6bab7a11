//! How a command is applied: the stop before everything, what a stopped session still takes, then each
//! command of the window, the box, a driver or a script, handed to the part it concerns; and the undo of the
//! last press.

use super::*;

impl Session {
    /// Applies one command.
    pub fn command(&mut self, now: Duration, command: Command) -> Result<Vec<Notice>, RecordError> {
        let mut notices = Vec::new();
        // the recording has its `Ended`: nothing more is taken, so that the window never shows a press or a
        // note the file does not hold (the robot stays in its stop behaviour; the stop path works without us)
        if self.ending.finished {
            return Ok(notices);
        }
        // a remote peer never restarts after a stop: only the console does
        let command = match command {
            Command::Remote { source, command } => {
                if *command == Command::Game(Input::Resume)
                    && (!self.guard.latch().is_open() || self.game.is_stopped())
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
            // the game's own stop input is the robot's stop: never a stopped game with a moving robot
            Command::Game(Input::Stop) => Command::Stop,
            c => c,
        };
        if command == Command::Stop {
            self.stop(now, &mut notices)?;
        }
        self.sync_stop(now, &mut notices)?;
        // stopped, released, or resumed with Kaspar still on its way back to rest: the trial is not yet taken up
        let command = if self.guard.latch().is_open() && !self.game.is_stopped() {
            command
        } else {
            match self.while_stopped(now, command, &mut notices)? {
                Some(c) => c,
                None => return Ok(notices),
            }
        };
        self.apply(now, command, &mut notices)?;
        Ok(notices)
    }

    /// The session's own Stop: recorded, and the latch engaged unless a stop already was (the window's stop
    /// path, a fault, an earlier stop: each sent the stop behaviour when it engaged the latch).
    fn stop(&mut self, now: Duration, notices: &mut Vec<Notice>) -> Result<(), RecordError> {
        self.record(now, EventKind::Operator(OperatorAction::Stop))?;
        if self.guard.latch().is_open() {
            self.guard
                .latch()
                .engage(StopCause::Operator("the session's Stop command".into()));
            if let Err(e) = self.ports.body.stop() {
                self.body_failed(now, &e, notices)?;
            }
        }
        Ok(())
    }

    /// A command while the robot may move, handed to what it concerns.
    fn apply(
        &mut self,
        now: Duration,
        command: Command,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match command {
            Command::Game(input) => self.game_input(now, input, notices),
            Command::Override(toy) => self.override_toy(now, toy),
            Command::Go { token } => self.go(now, token, notices),
            Command::Veto => {
                if self.supervisor.veto() {
                    self.record(now, EventKind::Operator(OperatorAction::Veto))?;
                }
                Ok(())
            }
            Command::SetSupervision(s) => {
                self.supervisor.set_mode(s);
                self.record(now, EventKind::Operator(OperatorAction::Supervision(s)))?;
                if s == Supervision::Off && self.supervisor.is_holding() {
                    self.go(now, None, notices)?;
                }
                Ok(())
            }
            Command::Undo => self.undo(now, notices),
            Command::Say(_) | Command::Sound(_) | Command::SetVolume(_) | Command::Mouth { .. } => {
                self.voice_command(now, command, notices)
            }
            Command::Pose(_)
            | Command::Gesture(_)
            | Command::GestureStep { .. }
            | Command::TakeUp { .. }
            | Command::CheckParts
            | Command::RetryParts => self.body_command(now, command, notices),
            Command::Body(request) => self.body_request(now, request, notices),
            // acted on before (the stop, and a remote command unwrapped)
            Command::Stop | Command::Remote { .. } => Ok(()),
            // carried out by the runner before the session sees a command
            #[cfg(debug_assertions)]
            Command::InjectFault(_) => Ok(()),
            other => self.record_command(now, other),
        }
    }

    /// The commands that only add to the recording (and the release of the stop).
    fn record_command(&mut self, now: Duration, command: Command) -> Result<(), RecordError> {
        let kind = match command {
            Command::PressIgnored {
                value,
                source,
                reason,
            } => return self.record_ignored(now, value, source, reason),
            Command::ReleaseStop => {
                if !self.guard.latch().release() {
                    return self.refuse(now, "release".into(), "the robot is not stopped");
                }
                EventKind::Operator(OperatorAction::ReleaseStop)
            }
            Command::SetPlacement(toys) => {
                let names = toys.iter().map(|&t| self.toy(t)).collect();
                self.placement = Some(toys);
                EventKind::Placement {
                    round: self.game.round() + 1,
                    toys: names,
                }
            }
            Command::PartWarning { part, message } => EventKind::Warning {
                part: part.to_string(),
                message,
            },
            Command::PartStatus {
                part,
                connected,
                detail,
            } => EventKind::PartStatus {
                part: part.to_string(),
                connected,
                detail,
            },
            Command::Note(text) => EventKind::Note { text },
            Command::Bookmark(label) => EventKind::Bookmark { label },
            _ => return Ok(()),
        };
        self.record(now, kind)
    }

    /// An input for the game: a press is kept for undo and recorded before the game sees it; the operator's
    /// inputs are recorded as theirs.
    fn game_input(
        &mut self,
        now: Duration,
        input: Input,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let operator = |a| Some(EventKind::Operator(a));
        let kind = match &input {
            Input::Feedback {
                value: Feedback::Green,
                source,
            } if self.game.teaching_location().is_some() => {
                return self.teach_pointing(now, *source, notices);
            }
            Input::Feedback { value, source } if self.game.is_awaiting_feedback() => {
                self.latency.pressed();
                self.undo.save(&self.game, &self.learner);
                Some(EventKind::Feedback {
                    value: *value,
                    source: *source,
                    accepted: true,
                    reason: String::new(),
                })
            }
            Input::Pause => operator(OperatorAction::Pause),
            Input::Resume => operator(OperatorAction::Resume),
            Input::ToysSwapped => operator(OperatorAction::ToysSwapped),
            Input::End { .. } => operator(OperatorAction::End),
            Input::ActionDone { id } => Some(EventKind::ActDone { id: *id }),
            _ => None,
        };
        if let Some(kind) = kind {
            self.record(now, kind)?;
        }
        self.feed(now, input, notices)
    }

    /// The researcher chose the toy of the next (or the held) guess.
    fn override_toy(&mut self, now: Duration, toy: usize) -> Result<(), RecordError> {
        if toy >= self.config.toys.len() {
            return Ok(());
        }
        let name = self.toy(toy);
        self.record(
            now,
            EventKind::Operator(OperatorAction::Override { toy: name.clone() }),
        )?;
        let speech = &self.config.speech;
        self.supervisor
            .override_toy(toy, |entropy| speech.guess_sentence(entropy, &name));
        Ok(())
    }

    /// The held guess goes (the researcher's go, `token: None`, or its countdown's).
    fn go(
        &mut self,
        now: Duration,
        token: Option<u64>,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if !self.supervisor.is_holding() {
            return Ok(());
        }
        let Some(decision) = self.supervisor.go(token) else {
            return Ok(());
        };
        if token.is_none() {
            self.record(now, EventKind::Operator(OperatorAction::Go))?;
        }
        self.feed(now, Input::Decided(decision), notices)
    }

    /// Said, played or heard by hand.
    fn voice_command(
        &mut self,
        now: Duration,
        command: Command,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match command {
            Command::Say(sentence) => {
                let result = self.ports.voice.say(now, &sentence);
                self.record(now, EventKind::Act(Act::Say { id: 0, sentence }))?;
                self.spoken(now, 0, result, notices)?;
            }
            Command::Sound(key) => {
                let result = self.ports.voice.play(now, &key);
                self.record(now, EventKind::Act(Act::Sound { id: 0, key }))?;
                self.spoken(now, 0, result, notices)?;
            }
            Command::SetVolume(v) => {
                let v = if v.is_finite() {
                    v.clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.ports.voice.set_volume(v);
                let percent = (v * 100.0).round() as u32;
                self.record(now, EventKind::Operator(OperatorAction::Volume { percent }))?;
            }
            Command::Mouth { token, open } => {
                if self.lips.is_current(token)
                    && !self.guard.is_lost()
                    && let Err(e) = self.ports.body.mouth(open)
                {
                    self.lips.cut(); // one message, not one per frame
                    self.warn(now, &e)?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Moved by hand, a gesture's later step, the take-up after a resume, and the body's health.
    fn body_command(
        &mut self,
        now: Duration,
        command: Command,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match command {
            Command::Pose(name) => self.pose(now, &name, None, notices),
            Command::Gesture(name) => self.gesture(now, &name, notices),
            Command::GestureStep {
                epoch,
                pose,
                move_s,
            } if self.guard.is_current(epoch) => self.pose(now, &pose, move_s, notices),
            Command::GestureStep { pose, .. } => self.refuse(
                now,
                format!("pose {pose} (a gesture's later step)"),
                "cancelled by the stop",
            ),
            Command::TakeUp { epoch } if self.guard.is_current(epoch) && self.game.is_stopped() => {
                self.feed(now, Input::Resume, notices)
            }
            Command::CheckParts if !self.guard.is_lost() => {
                if let Err(e) = self.ports.body.check() {
                    self.body_failed(now, &e, notices)?;
                }
                self.body_warnings(now)?;
                // a stop engaged by the check (a servo's alarm) is acted on at once
                self.sync_stop(now, notices)
            }
            Command::RetryParts => self.retry_parts(now, notices),
            _ => Ok(()),
        }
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
        self.supervisor.drop_held();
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
            self.supervisor.set_next(NextGuess {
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
