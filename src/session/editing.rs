//! The Body panel's requests: a joint moved through the one gate, the joints read back, a limb freed for the
//! researcher's hand and taken back gently, a pose captured, and the poses and gestures made in the panel put
//! into the body the session plays. What moves or changes the body is recorded; the readback is not.

use super::*;
use crate::timeline::BodyEdit;

impl Session {
    pub(super) fn body_request(
        &mut self,
        now: Duration,
        request: BodyRequest,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        if self.ports.body.editor().is_none() {
            return self.refuse(
                now,
                "the Body panel".into(),
                "the session drives no servos (no robot)",
            );
        }
        match request {
            BodyRequest::MoveJoint { joint, deg } => {
                self.record(
                    now,
                    EventKind::Act(Act::Joint {
                        joint: joint.clone(),
                        deg,
                    }),
                )?;
                let result = self.editor_do(|e| e.move_joint(&joint, deg).map(|_| ()));
                self.body_result(now, format!("joint {joint}"), result, notices)
            }
            BodyRequest::ReadJoints => {
                // off this thread where the body can: a press never waits behind the readback
                if let Err(e) = self.editor_do(|e| e.request_readback()) {
                    // a bus lost is the body's failure; a joint that did not answer is only not shown
                    if !e.is_refused() {
                        self.body_failed(now, &e, notices)?;
                    }
                }
                Ok(())
            }
            BodyRequest::Free { joints, free } => {
                self.record(
                    now,
                    EventKind::Act(Act::Limp {
                        joints: joints.clone(),
                        free,
                    }),
                )?;
                let result = self.editor_do(|e| e.free_joints(&joints, free));
                let what = if free { "torque off" } else { "torque on" };
                self.body_result(now, what.into(), result, notices)
            }
            BodyRequest::Capture { pose } => self.capture(now, pose, notices),
            BodyRequest::Install { poses, gestures } => {
                let result = self.editor_do(|e| e.install(&poses, &gestures));
                if let Err(e) = result {
                    return self.refuse(
                        now,
                        "the Body panel's poses and gestures".into(),
                        &e.message,
                    );
                }
                self.record(
                    now,
                    EventKind::Body(BodyEdit::Installed {
                        poses: poses.into_keys().collect(),
                        gestures: gestures.into_keys().collect(),
                    }),
                )
            }
            BodyRequest::Previewed { gesture } => {
                self.record(now, EventKind::Body(BodyEdit::Previewed { gesture }))
            }
            BodyRequest::Saved {
                file,
                poses,
                gestures,
            } => self.record(
                now,
                EventKind::Body(BodyEdit::Saved {
                    file,
                    poses,
                    gestures,
                }),
            ),
        }
    }

    /// Reads every readable joint into a pose of that name, puts it into the body and records it.
    fn capture(
        &mut self,
        now: Duration,
        pose: String,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        let read = self.editor_do(|e| e.capture(&pose));
        match read {
            Ok(joints) => self.record(now, EventKind::Body(BodyEdit::Captured { pose, joints })),
            Err(e) => self.body_result(now, format!("capture {pose}"), Err(e), notices),
        }
    }

    /// Runs `f` on the body's editor (there is one: checked by the caller).
    fn editor_do<T>(
        &mut self,
        f: impl FnOnce(&mut dyn parts::BodyEditor) -> Result<T, PartError>,
    ) -> Result<T, PartError> {
        match self.ports.body.editor() {
            Some(e) => f(e),
            None => Err(PartError::refused(Part::Robot, "no servos")),
        }
    }

    /// What a motion of the panel came to: refused (recorded), failed (the body lost), and its warnings.
    fn body_result(
        &mut self,
        now: Duration,
        what: String,
        result: Result<(), PartError>,
        notices: &mut Vec<Notice>,
    ) -> Result<(), RecordError> {
        match result {
            Ok(()) => {}
            Err(e) if e.is_refused() => self.refuse(now, what, &e.message)?,
            Err(e) => self.body_failed(now, &e, notices)?,
        }
        self.body_warnings(now)
    }

    /// The body's joints, poses and gestures as the panel shows them, and the positions last read back.
    pub fn body_editing(&self) -> Option<(Arc<crate::body::BodyConfig>, Vec<Option<f64>>)> {
        self.ports.body.editing_view()
    }
}
