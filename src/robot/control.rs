//! Servos brought under control where they stand: every servo of a bus read back before the bus takes a goal
//! after it (re)connected or the stop freed it, joints freed for a child's hand and taken back gently.

use super::*;

/// Holds servos where they stand, then switches their torque on: the gentle way back to power.
fn energise(b: &mut dyn ServoBus, holds: &[RawGoal], ids: &[u8]) -> Result<(), BusError> {
    if !holds.is_empty() {
        b.write_goals(holds)?;
    }
    if !ids.is_empty() {
        b.set_torque(ids, true)?;
    }
    Ok(())
}

impl Robot {
    /// For joints whose positions are known: the goals that hold each where it is (an RC servo's pulse
    /// already holds it) and the ids whose torque goes on.
    fn holding(&self, known: &[usize]) -> (Vec<RawGoal>, Vec<u8>) {
        let holds = known
            .iter()
            .filter(|&&j| self.body.joints[j].model != body::ServoModel::Rc)
            .map(|&j| self.hold_goal(j))
            .collect();
        let ids = known.iter().map(|&j| self.body.joints[j].id).collect();
        (holds, ids)
    }

    /// Reads joint `j`'s present position back; true when it says where the joint is (it is then the known
    /// position). A lost bus is an error; a servo that does not answer is not known.
    pub(super) fn read_back(&mut self, j: usize) -> Result<bool, PartError> {
        let joint = self.body.joints[j].clone();
        let i = self.body.bus_of(&joint);
        match self.on_bus(i, false, |b| b.read_position(joint.id)) {
            Ok(raw) if position_readable(joint.model, raw) => {
                let deg = joint
                    .model
                    .raw_to_degrees(raw)
                    .clamp(joint.min_deg, joint.max_deg);
                self.known_at(j, deg);
                Ok(true)
            }
            Ok(_) => {
                self.known[j] = false;
                Ok(false)
            }
            // the bus itself is gone: that is the caller's failure; one servo that does not answer is not
            Err(e) if self.is_bus_lost(i) => Err(e),
            Err(_) => {
                self.known[j] = false;
                Ok(false)
            }
        }
    }

    fn is_bus_lost(&self, i: usize) -> bool {
        lock(&self.slots[i]).conn.is_none()
    }

    /// A goal that holds joint `j` where it is known to be, at the gentle share of its speed limit.
    pub(super) fn hold_goal(&self, j: usize) -> RawGoal {
        let joint = &self.body.joints[j];
        let deg = self.goal_deg[j];
        let speed = joint.speed_limit_deg_s * RESUME_SPEED_SCALE;
        let raw_speed = match joint.model {
            body::ServoModel::Drs0101 => {
                let step = 1.0 / joint.model.steps_per_degree();
                herkulex::plan_move(deg, (deg, deg), deg, speed, step).units
            }
            model => model.speed_to_raw(speed),
        };
        RawGoal {
            id: joint.id,
            position: joint.model.degrees_to_raw(deg),
            speed: raw_speed,
        }
    }

    /// Brings bus `i`'s servos under control where they stand, before any goal or torque-on reaches the bus
    /// after it (re)connected or the stop freed it: reads every servo's present position back (a servo that
    /// does not answer is not known, and is not driven until it is read), takes those as the known positions,
    /// holds each known servo there and switches its torque on. Joints free for a child's hand stay free.
    /// Refused while the robot is stopped. What follows (HerkuleX play times, the stalled motion, the rest
    /// pose) is planned from the positions read.
    pub fn wake(&mut self, i: usize) -> Result<(), PartError> {
        if lock(&self.slots[i]).awake {
            return Ok(());
        }
        if !self.latch.is_open() {
            return Err(PartError::refused(
                self.bus_label(i),
                "the robot is stopped",
            ));
        }
        // where the drive stopped, each joint was where its last move had brought it: an RC servo, which
        // cannot be read, stands there still
        let cut = lock(&self.slots[i]).off_at.take();
        if let Some(cut) = cut {
            for j in self.joints_on(i) {
                let there = self.moves[j].at(cut);
                self.moves[j] = Move::still(there);
                self.goal_deg[j] = there;
            }
        }
        let joints: Vec<usize> = self
            .joints_on(i)
            .into_iter()
            .filter(|&j| !self.held[j])
            .collect();
        // each read under its own short hold of the bus's lock, so that a stop is never kept waiting
        for &j in &joints {
            let readable = self.read_back(j)?;
            let joint = &self.body.joints[j];
            // an RC servo never says where it is while it has no pulses: its first pulse is planned for that
            if !readable && joint.model != body::ServoModel::Rc {
                self.warnings.push(format!(
                    "{} (servo {}): its position could not be read; it is not driven until it is",
                    joint.name, joint.id
                ));
            }
        }
        let known: Vec<usize> = joints.iter().copied().filter(|&j| self.known[j]).collect();
        let (holds, ids) = self.holding(&known);
        let slot = self.slots[i].clone();
        let mut slot = lock(&slot);
        // the latch checked again under the lock: a stop engaged while the servos were read wins
        self.on_slot(i, &mut slot, true, |b| energise(b, &holds, &ids))?;
        slot.awake = true;
        Ok(())
    }

    /// Brings every connected bus under control where its servos stand ([`Robot::wake`]): the start of a
    /// session, before its first motion.
    pub fn wake_all(&mut self) -> Result<(), PartError> {
        for i in 0..self.slots.len() {
            self.wake(i)?;
        }
        Ok(())
    }

    /// Those of `joints` that are on bus `i`.
    fn on_bus_of(&self, joints: &[usize], i: usize) -> Vec<usize> {
        joints
            .iter()
            .copied()
            .filter(|&j| {
                self.body
                    .joints
                    .get(j)
                    .is_some_and(|jc| self.body.bus_of(jc) == i)
            })
            .collect()
    }

    /// Turns torque off for some joints, or takes them back: their positions are read back, each is held
    /// where it is and its torque goes on (a joint that cannot be read stays free). Torque on is motion:
    /// refused while the robot is stopped.
    pub fn set_torque(&mut self, joints: &[usize], on: bool) -> Result<(), PartError> {
        if on {
            return self.take_back(joints);
        }
        for i in 0..self.slots.len() {
            let on_bus = self.on_bus_of(joints, i);
            if on_bus.is_empty() {
                continue;
            }
            let ids: Vec<u8> = on_bus.iter().map(|&j| self.body.joints[j].id).collect();
            self.on_bus(i, false, |b| b.set_torque(&ids, false))?;
            // free joints may be moved: where they are is known again only when read back
            for j in on_bus {
                self.known[j] = false;
            }
        }
        Ok(())
    }

    /// Frees joints for a child's hand (teaching), or takes them back gently: no motion may use a free
    /// joint, and taking it back reads where the hand left it and holds it there.
    pub fn free_for_hand(&mut self, joints: &[usize], free: bool) -> Result<(), PartError> {
        if free {
            // a joint free already stays so: nothing to send (teaching goes on after a stop and a resume)
            let joints: Vec<usize> = joints
                .iter()
                .copied()
                .filter(|&j| !self.held.get(j).copied().unwrap_or(true))
                .collect();
            self.set_torque(&joints, false)?;
            for &j in &joints {
                if let Some(h) = self.held.get_mut(j) {
                    *h = true;
                }
            }
            return Ok(());
        }
        self.take_back(joints)?;
        for &j in joints {
            if let Some(h) = self.held.get_mut(j) {
                *h = false;
            }
        }
        Ok(())
    }

    /// Torque back on for joints: each is read back, held where it is, and switched on.
    fn take_back(&mut self, joints: &[usize]) -> Result<(), PartError> {
        if !self.latch.is_open() {
            return Err(PartError::refused(Part::Robot, "the robot is stopped"));
        }
        for i in 0..self.slots.len() {
            let on_bus = self.on_bus_of(joints, i);
            if on_bus.is_empty() {
                continue;
            }
            let mut known = Vec::new();
            for j in on_bus {
                if self.read_back(j)? {
                    known.push(j);
                } else {
                    let joint = &self.body.joints[j];
                    self.warnings.push(format!(
                        "{} (servo {}): its position could not be read; its torque stays off",
                        joint.name, joint.id
                    ));
                }
            }
            let (holds, ids) = self.holding(&known);
            self.on_bus(i, true, |b| energise(b, &holds, &ids))?;
        }
        Ok(())
    }
}
