//! Kaspar's body for a session: the session's `Body` port on a [`Robot`] (pointing poses, gestures, the mouth,
//! the pointing arm taught by hand, the stop).

use super::*;

/// Kaspar's body for a session: pointing poses, reaction gestures, the stop.
pub struct RobotBody {
    /// The Body panel's readback on a thread of its own (ended before the robot's own drop stops it).
    readback: readback::Readback,
    robot: Robot,
    /// The body as the Body panel shows it, renewed when poses or gestures are put into it.
    shared: Arc<BodyConfig>,
}

impl RobotBody {
    pub fn new(robot: Robot) -> Self {
        let shared = Arc::new(robot.body.clone());
        Self {
            readback: readback::Readback::new(readback::PositionReader::new(
                &robot.body,
                robot.slots.clone(),
            )),
            robot,
            shared,
        }
    }

    pub fn robot(&mut self) -> &mut Robot {
        &mut self.robot
    }

    fn mouth_joint(&self) -> Option<usize> {
        let body = &self.robot.body;
        body.mouth.as_deref().and_then(|m| body.joint_index(m))
    }
}

impl Body for RobotBody {
    fn point(&mut self, location: usize) -> Result<Duration, PartError> {
        self.robot.pose(&BodyConfig::point_pose_name(location))
    }

    fn gesture(&mut self, name: &str) -> Result<Vec<(Duration, body::GestureStep)>, PartError> {
        let Some(steps) = self.robot.body.gestures.get(name).cloned() else {
            return Err(PartError::no_such_motion(
                Part::Robot,
                format!(
                    "the body has no gesture {:?}",
                    crate::files::excerpt(name, 60)
                ),
            ));
        };
        let Some(first) = steps.first() else {
            return Ok(Vec::new());
        };
        // a gesture whose any step would move a joint free for a child's hand is refused whole, before its
        // first step moves anything
        let held = self.robot.held_joints();
        let uses: Vec<String> = steps
            .iter()
            .filter_map(|s| self.robot.pose_joints(&s.pose))
            .flatten()
            .filter(|j| held.contains(j))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        if !uses.is_empty() {
            return Err(PartError::held_by_hand(
                Part::Robot,
                format!(
                    "gesture {name} moves {}, free for a child's hand (teaching a pointing pose)",
                    uses.join(", ")
                ),
            ));
        }
        // the keyframes' timing as the Body panel's editor shows it: each after the previous one's move (no
        // joint faster than its limit) and hold, from where the joints are believed to be now
        let plan = body::keyframes::plan(
            &self.robot.body,
            &self.robot.body.poses,
            &steps,
            &self.robot.goal_deg,
        );
        let moving = self.pose_in(&first.pose, first.move_s)?;
        // (validated finite at load; a value that is not still cannot panic here)
        let hold = crate::bounds::seconds;
        let mut at = moving.saturating_add(hold(first.hold_s));
        let mut later = Vec::new();
        for (k, s) in steps.iter().enumerate().skip(1) {
            let planned = plan
                .keyframes
                .get(k)
                .map_or(Duration::ZERO, |t| hold(t.start_s));
            at = at.max(planned);
            later.push((at, s.clone()));
            at = at.saturating_add(hold(s.hold_s));
        }
        Ok(later)
    }

    fn pose(&mut self, name: &str) -> Result<Duration, PartError> {
        self.robot.pose(name)
    }

    fn pose_in(&mut self, name: &str, move_s: Option<f64>) -> Result<Duration, PartError> {
        let (took, slowed) = self.robot.pose_in(name, move_s)?;
        for s in slowed {
            self.robot.warnings.push(format!(
                "pose {name}: {} would need {:.0} deg/s to arrive in {:.2} s; moved at its limit, {:.0} deg/s",
                s.joint,
                s.wanted_deg_s,
                move_s.unwrap_or_default(),
                s.limit_deg_s
            ));
        }
        Ok(took)
    }

    fn editor(&mut self) -> Option<&mut dyn crate::session::parts::BodyEditor> {
        Some(self)
    }

    fn editing_view(&self) -> Option<(Arc<BodyConfig>, Vec<Option<f64>>)> {
        Some((self.shared.clone(), self.readback.present()))
    }

    fn stop(&mut self) -> Result<(), PartError> {
        self.robot.stop()
    }

    fn resume_to_rest(&mut self) -> Result<Duration, PartError> {
        self.robot.resume_to_rest()
    }

    fn check(&mut self) -> Result<(), PartError> {
        self.robot.check()
    }

    fn reconnect(&mut self) -> Result<bool, PartError> {
        self.robot.reconnect();
        Ok(self.robot.is_connected())
    }

    fn take_warnings(&mut self) -> Vec<String> {
        self.robot.take_warnings()
    }

    fn release_pointing_arm(&mut self, release: bool) -> Result<(), PartError> {
        let joints: Vec<usize> = self
            .robot
            .body
            .pointing_arm
            .iter()
            .filter_map(|n| self.robot.body.joint_index(n))
            .collect();
        self.robot.free_for_hand(&joints, release)
    }

    fn wake(&mut self) -> Result<(), PartError> {
        self.robot.wake_all()
    }

    fn held_by_hand(&self) -> Vec<String> {
        self.robot.held_joints()
    }

    fn read_pointing_arm(&mut self) -> Result<Vec<(String, f64)>, PartError> {
        let names = self.robot.body.pointing_arm.clone();
        let joints: Vec<usize> = names
            .iter()
            .filter_map(|n| self.robot.body.joint_index(n))
            .collect();
        let degrees = self.robot.read_degrees(&joints)?;
        Ok(names.into_iter().zip(degrees).collect())
    }

    fn has_mouth(&self) -> bool {
        self.mouth_joint().is_some()
    }

    fn mouth(&mut self, open: f32) -> Result<(), PartError> {
        let Some(j) = self.mouth_joint() else {
            return Ok(());
        };
        let joint = &self.robot.body.joints[j];
        let open = if open.is_finite() {
            open.clamp(0.0, 1.0)
        } else {
            0.0
        };
        // from the rest (closed) towards the far end of the joint's range
        let far =
            if (joint.max_deg - joint.rest_deg).abs() >= (joint.min_deg - joint.rest_deg).abs() {
                joint.max_deg
            } else {
                joint.min_deg
            };
        let target = joint.rest_deg + f64::from(open) * (far - joint.rest_deg);
        self.robot.command(&[(j, target)], 1.0).map(|_| ())
    }

    fn store_pointing_pose(&mut self, location: usize, pose: &[(String, f64)]) {
        let name = BodyConfig::point_pose_name(location);
        let mut full = self
            .robot
            .body
            .poses
            .get(&name)
            .cloned()
            .unwrap_or_default();
        for (j, deg) in pose {
            full.insert(j.clone(), *deg);
        }
        self.robot.set_pose(&name, full);
    }

    fn any_bus_lost(&self) -> bool {
        self.robot.any_bus_lost()
    }

    fn describe(&self) -> String {
        let status: Vec<String> = self
            .robot
            .status()
            .iter()
            .map(|s| match &s.lost {
                None => format!("{} on {}: connected", s.name, s.port),
                Some(why) => format!("{} on {}: LOST ({why})", s.name, s.port),
            })
            .collect();
        match self.robot.health_summary() {
            Some(h) => format!("{}: {}; {h}", self.robot.body.name, status.join("; ")),
            None => format!("{}: {}", self.robot.body.name, status.join("; ")),
        }
    }
}

impl crate::session::parts::BodyEditor for RobotBody {
    fn config(&self) -> &BodyConfig {
        &self.robot.body
    }

    fn move_joint(&mut self, joint: &str, deg: f64) -> Result<Duration, PartError> {
        let Some(j) = self.robot.body.joint_index(joint) else {
            return Err(PartError::no_such_motion(
                Part::Robot,
                format!(
                    "the body has no joint {:?}",
                    crate::files::excerpt(joint, 60)
                ),
            ));
        };
        self.robot.command(&[(j, deg)], RESUME_SPEED_SCALE)
    }

    fn read_joints(&mut self) -> Result<Vec<Option<f64>>, PartError> {
        let n = self.robot.body.joints.len();
        let mut out = Vec::with_capacity(n);
        for j in 0..n {
            if self.robot.body.joints[j].model == body::ServoModel::Rc {
                out.push(None);
            } else {
                match self.robot.read_degrees(&[j]) {
                    Ok(d) => out.push(d.first().copied()),
                    // a lost bus is the body's failure; a servo that did not answer is only not shown
                    Err(e) if self.robot.any_bus_lost() => return Err(e),
                    Err(_) => out.push(None),
                }
            }
        }
        self.readback.set_present(&out);
        Ok(out)
    }

    fn request_readback(&mut self) -> Result<(), PartError> {
        self.readback
            .want()
            .map_err(|why| PartError::refused(Part::Robot, why))
    }

    fn free_joints(&mut self, joints: &[String], free: bool) -> Result<(), PartError> {
        let idx: Vec<usize> = joints
            .iter()
            .filter_map(|n| self.robot.body.joint_index(n))
            .collect();
        self.robot.free_for_hand(&idx, free)
    }

    fn install(
        &mut self,
        poses: &std::collections::BTreeMap<String, Pose>,
        gestures: &std::collections::BTreeMap<String, Vec<body::GestureStep>>,
    ) -> Result<(), PartError> {
        // checked whole, as a body file is at load: a pose past a limit or an unknown joint is refused here
        let mut changed = self.robot.body.clone();
        for (name, pose) in poses {
            changed.poses.insert(name.clone(), pose.clone());
        }
        for (name, steps) in gestures {
            changed.gestures.insert(name.clone(), steps.clone());
        }
        changed
            .validate()
            .map_err(|e| PartError::no_such_motion(Part::Robot, e.to_string()))?;
        self.shared = Arc::new(changed.clone());
        self.robot.body = changed;
        Ok(())
    }
}
