//! The session's use of Kaspar's body: poses, pointing, gestures, teaching a pointing pose, and a body that is
//! lost and comes back.

use super::*;

impl Session {
    pub(super) fn pose(
        &mut self,
        now: Duration,
        name: &str,
        move_s: Option<f64>,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let result = self.ports.body.pose_in(name, move_s);
        self.record(
            now,
            EventKind::Act(Act::Pose {
                name: name.to_string(),
            }),
        )?;
        match result {
            Err(e) if e.is_refused() => self.refuse(now, format!("pose {name}"), &e.message)?,
            Err(e) => self.body_failed(now, &e, notices)?,
            Ok(_) => {}
        }
        self.body_warnings(now)
    }

    /// A green press while a pointing pose is being taught stores the arm's present position for the location.
    pub(super) fn teach_pointing(
        &mut self,
        now: Duration,
        source: crate::game::FeedbackSource,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let Some(location) = self.game.teaching_location() else {
            return Ok(());
        };
        self.record(
            now,
            EventKind::Feedback {
                value: Feedback::Green,
                source,
                accepted: true,
                reason: "stores the pointing pose".into(),
            },
        )?;
        match self.ports.body.read_pointing_arm() {
            Ok(joints) => {
                self.ports.body.store_pointing_pose(location, &joints);
                self.record(
                    now,
                    EventKind::PoseTaught {
                        location: location as u32 + 1,
                        joints,
                    },
                )?;
                if location + 1 >= self.config.locations
                    && let Err(e) = self.ports.body.release_pointing_arm(false)
                {
                    self.body_failed(now, &e, notices)?;
                }
                self.feed(now, Input::PointTaught { location }, notices)
            }
            Err(e) => self.body_failed(now, &e, notices),
        }
    }

    pub(super) fn gesture(
        &mut self,
        now: Duration,
        name: &str,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let result = self.ports.body.gesture(name);
        self.latency.reacted();
        self.record(
            now,
            EventKind::Act(Act::Gesture {
                name: name.to_string(),
            }),
        )?;
        match result {
            Err(e) if e.is_refused() => self.refuse(now, format!("gesture {name}"), &e.message)?,
            Ok(steps) => {
                for (delay, step) in steps {
                    notices.push(Notice::After {
                        delay,
                        command: Command::GestureStep {
                            epoch: self.guard.epoch(),
                            pose: step.pose,
                            move_s: step.move_s,
                        },
                    });
                }
            }
            Err(e) => self.body_failed(now, &e, notices)?,
        }
        self.body_warnings(now)
    }

    /// Records the body's warnings (clamped targets and the like).
    pub(super) fn body_warnings(&mut self, now: Duration) -> Result<(), RecordError> {
        for message in self.ports.body.take_warnings() {
            tracing::warn!("robot: {message}");
            self.record(
                now,
                EventKind::Warning {
                    part: Part::Robot.to_string(),
                    message,
                },
            )?;
        }
        Ok(())
    }

    /// The body failed: record it once, tell the driver, and wait for it to come back. A motion the stop
    /// refused is recorded as refused: the body is not lost.
    pub(super) fn body_failed(
        &mut self,
        now: Duration,
        e: &PartError,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if e.is_refused() {
            return self.refuse(now, e.part.to_string(), &e.message);
        }
        tracing::warn!("{e}");
        if self.guard.lose() {
            self.record(
                now,
                EventKind::PartStatus {
                    part: e.part.to_string(),
                    connected: false,
                    detail: e.message.clone(),
                },
            )?;
        }
        notices.push(Notice::PartLost {
            part: e.part.clone(),
            reason: e.message.clone(),
        });
        Ok(())
    }

    pub(super) fn retry_parts(
        &mut self,
        now: Duration,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if !self.guard.is_lost() {
            return Ok(());
        }
        match self.ports.body.reconnect() {
            Ok(true) => {
                self.guard.found();
                self.record(
                    now,
                    EventKind::PartStatus {
                        part: Part::Robot.to_string(),
                        connected: true,
                        detail: self.ports.body.describe(),
                    },
                )?;
                self.body_warnings(now)?;
                if let Some((id, location)) = self.guard.take_stalled() {
                    self.point(now, id, location, notices)?;
                }
            }
            Ok(false) => notices.push(Notice::PartLost {
                part: Part::Robot,
                reason: self.ports.body.describe(),
            }),
            Err(e) => self.body_failed(now, &e, notices)?,
        }
        Ok(())
    }

    /// Points (or, when the body is lost, keeps the motion until it is back).
    pub(super) fn point(
        &mut self,
        now: Duration,
        id: u64,
        location: usize,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        self.record(
            now,
            EventKind::Act(Act::Point {
                id,
                location: location as u32 + 1,
            }),
        )?;
        let result = if self.guard.is_lost() {
            Err(PartError::new(Part::Robot, "lost"))
        } else {
            self.ports.body.point(location)
        };
        self.body_warnings(now)?;
        match result {
            Ok(delay) => notices.push(Notice::After {
                delay,
                command: Command::Game(Input::ActionDone { id }),
            }),
            Err(e) => {
                if !e.is_refused() {
                    self.guard.stall(id, location);
                }
                self.body_failed(now, &e, notices)?;
            }
        }
        Ok(())
    }
}
