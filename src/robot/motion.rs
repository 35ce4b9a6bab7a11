//! The one place where motion reaches a bus: targets clamped to each joint's range, speeds to its limit, goals
//! planned by each protocol's timing rule from the positions known, and believed only once written.

use super::*;

/// A goal planned for one joint: its raw goal, where it ends (degrees) and how long it takes.
struct Planned {
    joint: usize,
    goal: RawGoal,
    deg: f64,
    seconds: f64,
}

impl Robot {
    /// Plans joint `j`'s goal towards `target` (degrees, finite) at `speed` deg/s by the timing rule of its
    /// protocol, clamped to its range (with a warning).
    fn plan(&mut self, j: usize, target: f64, scale: f64) -> Planned {
        let joint = self.body.joints[j].clone();
        let mut deg = target.clamp(joint.min_deg, joint.max_deg);
        if deg != target {
            self.warnings.push(format!(
                "{}: target {target:.1} deg is outside [{:.1}, {:.1}], clamped to {deg:.1}",
                joint.name, joint.min_deg, joint.max_deg
            ));
        }
        let speed = joint.speed_limit_deg_s * scale;
        let model = joint.model;
        let from = self.goal_deg[j];
        let mut seconds = (deg - from).abs() / speed;
        let raw_speed = if model == body::ServoModel::Drs0101 {
            let span = span_now(&mut self.span_deg, &self.settles, &self.goal_deg, j);
            let step = 1.0 / model.steps_per_degree();
            let p = herkulex::plan_move(from, span, deg, speed, step);
            if p.reach_deg != deg {
                self.warnings.push(format!(
                    "{}: a move from {from:.1} to {deg:.1} deg is too long for one HerkuleX command at \
                     {speed:.0} deg/s; it stops at {:.1}",
                    joint.name, p.reach_deg
                ));
            }
            deg = p.reach_deg;
            seconds = p.seconds;
            p.units
        } else {
            model.speed_to_raw(speed)
        };
        Planned {
            joint: j,
            goal: RawGoal {
                id: joint.id,
                position: model.degrees_to_raw(deg),
                speed: raw_speed,
            },
            deg,
            seconds,
        }
    }

    /// Moves joints (by index) towards targets in degrees, at `speed_scale` (0 to 1) of their speed limits.
    /// The one place where motion reaches a bus: every target is clamped to its joint's range (and a warning
    /// kept), every speed to its limit, and nothing passes while the robot is stopped or reaches a joint free
    /// for a child's hand (the whole motion is refused). Bus by bus: the bus is woken where its servos stand
    /// ([`Robot::wake`]), its goals are planned from the positions known, written, and only then believed, so
    /// a bus that fails leaves no stale belief. Returns how long the slowest joint takes.
    pub fn command(
        &mut self,
        targets: &[(usize, f64)],
        speed_scale: f64,
    ) -> Result<Duration, PartError> {
        let scale = if speed_scale.is_finite() {
            speed_scale.clamp(0.01, 1.0)
        } else {
            1.0
        };
        let scaled: Vec<(usize, f64, f64)> = targets.iter().map(|&(j, t)| (j, t, scale)).collect();
        self.command_scaled(&scaled)
    }

    /// Moves joints towards targets so that each arrives in `seconds` (a keyframe's time to reach its pose),
    /// through the same gate as [`Robot::command`]: a joint that would need more than its speed limit moves
    /// at its limit and arrives later. Returns how long the motion takes and the joints that were slowed down.
    pub fn command_timed(
        &mut self,
        targets: &[(usize, f64)],
        seconds: f64,
    ) -> Result<(Duration, Vec<Slowed>), PartError> {
        let mut slowed = Vec::new();
        let mut scaled = Vec::with_capacity(targets.len());
        for &(j, target) in targets {
            let Some(joint) = self.body.joints.get(j).cloned() else {
                continue;
            };
            let to = if target.is_finite() {
                target.clamp(joint.min_deg, joint.max_deg)
            } else {
                target
            };
            // from the farthest point the joint may be at (a move still under way was planned slower)
            let (lo, hi) = span_now(&mut self.span_deg, &self.settles, &self.goal_deg, j);
            let distance = (to - lo).abs().max((to - hi).abs());
            let wanted = if seconds > 0.0 && seconds.is_finite() {
                distance / seconds
            } else {
                f64::INFINITY
            };
            let limit = joint.speed_limit_deg_s;
            let scale = if distance == 0.0 || !wanted.is_finite() {
                1.0
            } else {
                (wanted / limit).clamp(MIN_TIMED_SCALE, 1.0)
            };
            if wanted > limit && distance > 0.0 {
                slowed.push(Slowed {
                    joint: joint.name.clone(),
                    wanted_deg_s: wanted,
                    limit_deg_s: limit,
                });
            }
            scaled.push((j, target, scale));
        }
        let took = self.command_scaled(&scaled)?;
        Ok((took, slowed))
    }

    /// [`Robot::command`] with each target's own share of its speed limit (0 to 1).
    fn command_scaled(&mut self, targets: &[(usize, f64, f64)]) -> Result<Duration, PartError> {
        let held: Vec<&str> = targets
            .iter()
            .filter(|(j, _, _)| self.held.get(*j).copied().unwrap_or(false))
            .map(|(j, _, _)| self.body.joints[*j].name.as_str())
            .collect();
        if !held.is_empty() {
            return Err(PartError::held_by_hand(
                Part::Robot,
                format!(
                    "{} {} free for a child's hand (teaching a pointing pose)",
                    held.join(", "),
                    if held.len() == 1 { "is" } else { "are" }
                ),
            ));
        }
        let mut per_bus: Vec<Vec<(usize, f64, f64)>> = vec![Vec::new(); self.slots.len()];
        for &(j, target, scale) in targets {
            let Some(joint) = self.body.joints.get(j) else {
                continue;
            };
            if !target.is_finite() {
                self.warnings.push(format!(
                    "{}: target {target} is not a number, ignored",
                    joint.name
                ));
                continue;
            }
            let scale = if scale.is_finite() {
                scale.clamp(MIN_TIMED_SCALE, 1.0)
            } else {
                1.0
            };
            per_bus[self.body.bus_of(joint)].push((j, target, scale));
        }
        let mut longest = 0.0f64;
        for (i, wanted) in per_bus.into_iter().enumerate() {
            if wanted.is_empty() {
                continue;
            }
            self.wake(i)?;
            let mut goals = Vec::with_capacity(wanted.len() + 1);
            let mut planned = Vec::with_capacity(wanted.len());
            for (j, target, scale) in wanted {
                if !self.known[j] && !self.read_back(j)? {
                    if self.body.joints[j].model != body::ServoModel::Rc {
                        continue; // not driven until it is read (said when it was found so)
                    }
                    // an RC servo cannot be read: its first pulse goes where it was last sent
                    let first = maestro::first_pulse_deg(self.goal_deg[j]);
                    self.known_at(j, first);
                    let mut hold = self.hold_goal(j);
                    hold.speed = self.body.joints[j]
                        .model
                        .speed_to_raw(self.body.joints[j].speed_limit_deg_s * scale);
                    goals.push(hold);
                }
                let p = self.plan(j, target, scale);
                goals.push(p.goal);
                planned.push((p, scale));
            }
            if goals.is_empty() {
                continue;
            }
            self.on_bus(i, true, |b| b.write_goals(&goals))?;
            let now = std::time::Instant::now();
            for (p, scale) in planned {
                let j = p.joint;
                longest = longest.max(p.seconds);
                let (lo, hi) = span_now(&mut self.span_deg, &self.settles, &self.goal_deg, j);
                // the slowest the motion can take: from the farthest point, at the joint's own limit
                let seconds = (p.deg - lo).abs().max((p.deg - hi).abs())
                    / self.body.joints[j].speed_limit_deg_s;
                self.span_deg[j] = (lo.min(p.deg), hi.max(p.deg));
                let until = now
                    .checked_add(crate::bounds::seconds(seconds / scale))
                    .unwrap_or(now);
                self.settles[j] = self.settles[j].max(until);
                // an RC servo's pulse moves from where it is at its speed; others are read back anyway
                let from = self.moves[j].at(now);
                self.moves[j] = Move {
                    from_deg: from,
                    to_deg: p.deg,
                    start: now,
                    seconds: (p.deg - from).abs() / (self.body.joints[j].speed_limit_deg_s * scale),
                };
                self.goal_deg[j] = p.deg;
                self.known[j] = true;
            }
        }
        Ok(crate::bounds::seconds(longest))
    }
}

/// The smallest share of a speed limit a timed move is given (a few degrees over many seconds).
const MIN_TIMED_SCALE: f64 = 0.002;
