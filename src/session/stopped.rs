//! The session while the robot is stopped: following the latch whoever engaged it, refusing what would move
//! Kaspar, and taking the trial up again after a released stop.

use super::*;

impl Session {
    /// Acts on a stop engaged since the last look, wherever it came from (this session's Stop command, the
    /// window's own stop path, a servo fault): records it, silences the voice, cancels every queued motion
    /// and stops the game. The servos had the stop behaviour from whoever engaged the latch.
    pub(super) fn sync_stop(
        &mut self,
        now: Duration,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if !self.guard.new_stop() {
            return Ok(());
        }
        let cause = self
            .guard
            .latch()
            .cause()
            .map_or_else(|| "stopped".to_string(), |c| c.describe());
        self.record(now, EventKind::Stopped { cause })?;
        self.lips.cut();
        self.latency.cancel();
        // a countdown's go no longer counts
        self.supervisor.drop_held();
        // the servos were sent the stop by whoever engaged the latch (this session, the window's stop path,
        // the health check)
        self.ports.voice.silence(now);
        self.record(now, EventKind::Act(Act::Silence))?;
        if !self.ending.finished {
            self.feed(now, Input::Stop, notices)?;
        }
        Ok(())
    }

    pub(super) fn refuse(
        &mut self,
        now: Duration,
        what: String,
        reason: &str,
    ) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Refused {
                what,
                reason: reason.to_string(),
            },
        )
    }

    /// While the robot is stopped, released but not resumed, or resumed but still going back to rest before
    /// the trial is taken up: what a command may still do. Returns the command when it goes on as usual;
    /// records and drops what would move, speak or count (an undo in the last case would bring back the game
    /// as it was before the stop, without the stop).
    pub(super) fn while_stopped(
        &mut self,
        now: Duration,
        command: Command,
        notices: &mut Vec<Notice>,
    ) -> Result<Option<Command>, RecordError> {
        // after a resume the latch is open, but the game waits for Kaspar to reach rest
        let resuming = self.guard.latch().is_open();
        let why: &str = if resuming { "resuming" } else { "stopped" };
        match command {
            Command::Game(Input::Feedback { value, source }) => {
                self.record_ignored(now, value, source, why.into())?;
            }
            Command::TakeUp { .. } if resuming => return Ok(Some(command)),
            Command::Game(Input::Resume) => {
                self.record(now, EventKind::Operator(OperatorAction::Resume))?;
                if resuming {
                    self.refuse(now, "resume".into(), "already going back to rest")?;
                } else if self.guard.latch().state() == StopState::Stopped {
                    self.refuse(now, "resume".into(), "the stop has not been released")?;
                } else {
                    self.resume_after_stop(now, notices)?;
                }
            }
            // a completion of something the stop cut short
            Command::Game(Input::ActionDone { .. }) | Command::Mouth { .. } => {}
            Command::Game(input @ (Input::Start | Input::ToysSwapped | Input::Decided(_))) => {
                self.refuse(now, format!("{input:?}"), why)?;
            }
            Command::Game(Input::PointTaught { location }) => {
                self.refuse(now, format!("pointing taught at {}", location + 1), why)?;
            }
            Command::Say(sentence) => {
                let text = crate::config::sentence_text(&sentence);
                self.refuse(now, format!("say \"{text}\""), why)?;
            }
            Command::Sound(key) => self.refuse(now, format!("sound {key}"), why)?,
            Command::Pose(name) => self.refuse(now, format!("pose {name}"), why)?,
            Command::Gesture(name) => self.refuse(now, format!("gesture {name}"), why)?,
            Command::GestureStep { pose, .. } => self.refuse(
                now,
                format!("pose {pose} (a gesture's later step)"),
                "cancelled by the stop",
            )?,
            Command::Body(BodyRequest::MoveJoint { joint, deg }) => {
                self.refuse(now, format!("joint {joint} to {deg:.1} deg"), why)?;
            }
            // torque back on is motion; off is what a stop does anyway
            Command::Body(BodyRequest::Free {
                joints,
                free: false,
            }) => self.refuse(now, format!("torque on for {}", joints.join(", ")), why)?,
            Command::Undo => self.refuse(now, "undo".into(), why)?,
            Command::Go { token: None } => self.refuse(now, "go".into(), why)?,
            Command::Go { .. } | Command::TakeUp { .. } => {}
            other => return Ok(Some(other)),
        }
        Ok(None)
    }

    /// The operator's Resume after a released stop: the pose is read back, torque goes on where Kaspar is,
    /// and it returns to rest gently; the trial under way is taken up when that motion ends.
    pub(super) fn resume_after_stop(
        &mut self,
        now: Duration,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match self.ports.body.resume_to_rest() {
            Ok(delay) => {
                // a body without servos has no gate of its own to open
                if !self.guard.latch().is_open() && !self.guard.latch().open() {
                    return self.refuse(now, "resume".into(), "stopped again");
                }
                self.body_warnings(now)?;
                self.record(
                    now,
                    EventKind::Act(Act::Pose {
                        name: "rest".into(),
                    }),
                )?;
                notices.push(Notice::After {
                    delay,
                    command: Command::TakeUp {
                        epoch: self.guard.epoch(),
                    },
                });
                Ok(())
            }
            Err(e) if e.is_refused() => self.refuse(now, "resume".into(), &e.message),
            Err(e) => self.body_failed(now, &e, notices),
        }
    }
}
