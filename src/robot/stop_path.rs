//! The stop path: what the stop sends (worked out once from the body), and its own handle on every bus, so
//! that the window, a stop switch, a signal or a panic stops the robot whatever the session thread is doing.

use super::*;

/// Why the stop did not reach every bus (the others got it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StopError {
    /// Each bus that did not get the stop: its name, and why.
    pub failures: Vec<(String, StopFailure)>,
}

/// Why one bus did not get the stop.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StopFailure {
    #[error("held by a thread that does not let go")]
    Held,
    #[error(transparent)]
    Bus(#[from] BusError),
}

impl std::fmt::Display for StopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, (bus, why)) in self.failures.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "bus {bus}: {why}")?;
        }
        Ok(())
    }
}

impl std::error::Error for StopError {}

/// What the stop sends, worked out once from the body.
#[derive(Debug)]
pub(super) struct StopPlan {
    mode: StopMode,
    /// Per bus: the ids on it, and their rest goals at their speed limits (for `HoldRest`).
    ids: Vec<Vec<u8>>,
    rest: Vec<Vec<RawGoal>>,
}

impl StopPlan {
    pub(super) fn new(body: &BodyConfig) -> Self {
        let n = body.buses.len();
        let mut ids = vec![Vec::new(); n];
        let mut rest = vec![Vec::new(); n];
        for j in &body.joints {
            let bus = body.bus_of(j);
            ids[bus].push(j.id);
            let speed = if j.model == body::ServoModel::Drs0101 {
                // the protocol's play-time rule for the longest move across the range: wherever the servo
                // stands when the stop comes, it goes to rest no faster than its speed limit
                let step = 1.0 / j.model.steps_per_degree();
                herkulex::plan_move(
                    j.min_deg,
                    (j.min_deg, j.min_deg),
                    j.max_deg,
                    j.speed_limit_deg_s,
                    step,
                )
                .units
            } else {
                j.model.speed_to_raw(j.speed_limit_deg_s)
            };
            rest[bus].push(RawGoal {
                id: j.id,
                position: j
                    .model
                    .degrees_to_raw(j.rest_deg.clamp(j.min_deg, j.max_deg)),
                speed,
            });
        }
        Self {
            mode: body.stop,
            ids,
            rest,
        }
    }
}

/// The stop path: its own handle on every bus and the latch. Cloned into the window, the panic hook and the
/// signal handler, it reaches the servos whatever the session thread is doing (busy, blocked, dead).
#[derive(Clone)]
pub struct StopHandle {
    pub(super) latch: Arc<StopLatch>,
    pub(super) slots: Vec<SharedSlot>,
    pub(super) plan: Arc<StopPlan>,
    pub(super) names: Arc<Vec<String>>,
}

impl StopHandle {
    /// A stop path with no servos behind it (a body that only takes time): it only latches.
    pub fn latch_only(latch: Arc<StopLatch>) -> Self {
        Self {
            latch,
            slots: Vec::new(),
            plan: Arc::new(StopPlan {
                mode: StopMode::TorqueOff,
                ids: Vec::new(),
                rest: Vec::new(),
            }),
            names: Arc::new(Vec::new()),
        }
    }

    pub fn latch(&self) -> &Arc<StopLatch> {
        &self.latch
    }

    /// Engages the latch, then sends the body's stop behaviour to every bus (torque off, or the rest pose
    /// held). Tries every bus even when one fails; returns the failures (a lost bus has nothing to send to).
    pub fn stop(&self, cause: StopCause) -> Result<(), StopError> {
        self.latch.engage(cause);
        self.send_stop()
    }

    /// Sends the stop behaviour without touching the latch (it is already engaged).
    pub(super) fn send_stop(&self) -> Result<(), StopError> {
        let mut failures = Vec::new();
        let name = |i: usize| self.names.get(i).map_or("?", |n| n).to_string();
        for (i, slot) in self.slots.iter().enumerate() {
            let Some(mut slot) = lock_for_stop(slot) else {
                failures.push((name(i), StopFailure::Held));
                continue;
            };
            let result = match slot.conn.as_mut() {
                Some(conn) => match self.plan.mode {
                    StopMode::TorqueOff => conn.set_torque(&self.plan.ids[i], false),
                    StopMode::HoldRest => conn.write_goals(&self.plan.rest[i]),
                },
                None => Err(BusError::port(
                    slot.lost.clone().unwrap_or_else(|| "not connected".into()),
                )),
            };
            // whatever reached the servos, they are read back before they are driven again
            slot.awake = false;
            if self.plan.mode == StopMode::TorqueOff {
                slot.off_at.get_or_insert_with(std::time::Instant::now);
            }
            if let Err(e) = result {
                failures.push((name(i), StopFailure::Bus(e)));
            }
        }
        if failures.is_empty() {
            Ok(())
        } else {
            Err(StopError { failures })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body that holds its rest on a stop gives each HerkuleX servo the play time that the protocol's one
    /// rule (`herkulex::plan_move`) gives a move across its whole range, one step of its resolution
    /// included: from wherever in its range it stands, the servo reaches rest no faster than its speed
    /// limit. The RC servos on the Maestro keep their speed limits.
    #[test]
    fn holding_rest_gives_herkulex_servos_the_play_time_of_a_move_across_their_range() {
        let mut body = BodyConfig::kaspar_3().unwrap();
        body.stop = StopMode::HoldRest;
        let plan = StopPlan::new(&body);
        assert_eq!(plan.mode, StopMode::HoldRest);
        let unit = herkulex::PLAY_TIME_UNIT.as_secs_f64();
        let (mut herkulex_joints, mut capped) = (0, 0);
        for j in &body.joints {
            let bus = body.bus_of(j);
            let goal = plan.rest[bus].iter().find(|g| g.id == j.id).unwrap();
            assert_eq!(goal.position, j.model.degrees_to_raw(j.rest_deg));
            if j.model != body::ServoModel::Drs0101 {
                assert_eq!(
                    goal.speed,
                    j.model.speed_to_raw(j.speed_limit_deg_s),
                    "{}",
                    j.name
                );
                continue;
            }
            herkulex_joints += 1;
            let step = 1.0 / j.model.steps_per_degree();
            let seconds = goal.speed as f64 * unit;
            // from the end of its range farthest from rest, a step more, at no more than the limit
            let farthest = (j.rest_deg - j.min_deg).max(j.max_deg - j.rest_deg) + step;
            assert!(farthest / seconds <= j.speed_limit_deg_s, "{}", j.name);
            // the play time of a move across the range: the shortest that holds the limit, or the longest
            // there is (255 units, 2.856 s) for a range longer than that allows
            let across = (j.max_deg - j.min_deg + step) / j.speed_limit_deg_s;
            if goal.speed < 255 {
                assert!(across <= seconds && seconds - unit < across, "{}", j.name);
            } else {
                assert!(across > 255.0 * unit, "{}", j.name);
                capped += 1;
            }
        }
        assert_eq!(herkulex_joints, 16);
        // the shoulders' 180 degrees at 60 deg/s take 3 s, more than one command's longest play time
        assert_eq!(capped, 4);
    }
}
