//! Kaspar's body: the body files, the servo buses (Dynamixel through rustypot; HerkuleX and Maestro by hand),
//! the one place where every command is clamped to its joint's range and speed limit, the stop, the bus that
//! reconnects by itself, and the simulated Kaspar that answers the same protocols on a pseudo-terminal.

pub use crate::body;
pub mod bus;
mod control;
pub mod dynamixel;
mod health;
pub mod herkulex;
pub mod maestro;
mod motion;
mod port;
mod readback;
pub mod sim;
mod stop_path;

pub use crate::body::keyframes::Slowed;
pub use port::RobotBody;
pub use stop_path::StopHandle;
use stop_path::StopPlan;

use std::sync::Arc;

use parking_lot::{Mutex, MutexGuard};
use std::time::Duration;

pub use body::{BodyConfig, Pose, Protocol, StopMode};
use bus::{BusError, RawGoal, ServoBus, ServoHealth};

use crate::session::parts::{Body, Part, PartError};
use crate::stop::{StopCause, StopLatch, StopState};

/// Bytes from "FF FF 01": the makers' manuals print their example packets this way.
#[cfg(test)]
pub(crate) fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap_or(0))
        .collect()
}

/// Opens bus `i` of a body (real ports, or the simulator's pseudo-terminals).
pub type Opener = Box<
    dyn FnMut(&BodyConfig, usize, &body::BusConfig) -> Result<Box<dyn ServoBus>, BusError> + Send,
>;

/// The opener of real serial ports.
pub fn serial_opener() -> Opener {
    Box::new(bus::open_bus)
}

/// One bus: its connection (None while lost), why it is lost, and whether its servos are under control where
/// they stand. Behind a lock shared with the stop path, so that a stop waits for at most the packet in flight
/// (every port has a 30 ms timeout) and then goes first.
struct Slot {
    conn: Option<Box<dyn ServoBus>>,
    lost: Option<String>,
    /// The servos' present positions were read since the bus (re)connected or the stop last freed them, and
    /// each was held there with its torque on: only an awake bus takes goals ([`Robot::wake`]).
    awake: bool,
    /// When the bus's servos lost their drive (the stop's torque off, the bus lost), if they have not been
    /// woken since: an RC servo stands where its pulses stopped, and its first pulse goes there.
    off_at: Option<std::time::Instant>,
}

/// parking_lot's lock: a thread that panicked while holding a bus leaves it usable (no poisoning), it can be
/// waited for with a deadline, and it is handed on fairly, so a stop is not starved by a busy session.
type SharedSlot = Arc<Mutex<Slot>>;

fn lock(slot: &SharedSlot) -> MutexGuard<'_, Slot> {
    slot.lock()
}

/// The stop's way to a bus: it waits for the packet in flight (every write is bounded by the port's 30 ms
/// timeout), but not for ever: a thread that panicked inside a write still holds the lock while the panic
/// hook runs, on that same thread.
fn lock_for_stop(slot: &SharedSlot) -> Option<MutexGuard<'_, Slot>> {
    slot.try_lock_for(Duration::from_millis(150))
}

fn no_servo_answers(n: usize) -> String {
    format!("none of its {n} servos answers: the adapter is unplugged or the servos' power is off")
}

/// Whether a raw position read back from a servo of `model` says where it is (an RC servo without pulses
/// does not).
fn position_readable(model: body::ServoModel, raw: i32) -> bool {
    if model == body::ServoModel::Rc {
        maestro::position_known(raw)
    } else {
        let (lo, hi) = model.raw_limits();
        (lo..=hi).contains(&raw)
    }
}

/// A bus's state, for the window and the timeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusStatus {
    pub name: String,
    pub port: String,
    /// None when connected, else why not.
    pub lost: Option<String>,
}

/// The share of each joint's speed limit at which Kaspar returns to rest when the operator resumes after a
/// stop: gentle, since a child may be standing where the arm was when it went limp.
pub const RESUME_SPEED_SCALE: f64 = 0.25;

/// Where joint `j` may be now: at its goal once its motions are over, else anywhere they covered.
fn span_now(
    span: &mut [(f64, f64)],
    settles: &[std::time::Instant],
    goal: &[f64],
    j: usize,
) -> (f64, f64) {
    if std::time::Instant::now() >= settles[j] {
        span[j] = (goal[j], goal[j]);
    }
    span[j]
}

/// A joint's move as it was sent: from where, to where, when, and in how long.
#[derive(Debug, Clone, Copy)]
struct Move {
    from_deg: f64,
    to_deg: f64,
    start: std::time::Instant,
    seconds: f64,
}

impl Move {
    fn still(deg: f64) -> Self {
        Self {
            from_deg: deg,
            to_deg: deg,
            start: std::time::Instant::now(),
            seconds: 0.0,
        }
    }

    /// Where the move had brought the joint at `t`.
    fn at(&self, t: std::time::Instant) -> f64 {
        let moved = t.saturating_duration_since(self.start).as_secs_f64();
        maestro::along_move(self.from_deg, self.to_deg, moved, self.seconds)
    }
}

/// The robot: a body and its buses. Every motion goes through [`Robot::command`], which clamps targets to each
/// joint's range and speeds to its limit; the buses are private, so no caller can bypass it. Every goal and
/// every torque-on passes the stop latch, checked under the bus's lock. No goal reaches a bus whose servos
/// were not read back since it (re)connected or the stop freed them ([`Robot::wake`]), none reaches a joint
/// whose position is not known, and none reaches a joint held free for a child's hand.
pub struct Robot {
    body: BodyConfig,
    slots: Vec<SharedSlot>,
    opener: Opener,
    /// The last commanded position of each joint (degrees), for motion times.
    goal_deg: Vec<f64>,
    /// Where each joint may be while its last motions are still under way (lowest, highest degrees), and
    /// when they are over: a servo moved by play time (HerkuleX) is given the time for the farthest point.
    span_deg: Vec<(f64, f64)>,
    settles: Vec<std::time::Instant>,
    /// Each joint's last move as it was sent (an RC servo's pulse moves at its speed from where it was).
    moves: Vec<Move>,
    /// Whether each joint's position is known (read back, or driven since): a joint that is not is not
    /// driven until it is read.
    known: Vec<bool>,
    /// Joints free for a child's hand (teaching a pointing pose): no motion may use them.
    held: Vec<bool>,
    warnings: Vec<String>,
    latch: Arc<StopLatch>,
    stopper: StopHandle,
    /// Servos that did not answer the last health check, so each change is reported once.
    silent: Vec<u8>,
    /// What each servo said at the last health check (id, its health).
    health: Vec<(u8, ServoHealth)>,
}

/// Why a write did not reach a bus.
enum WriteError {
    /// The latch is engaged: motion is refused.
    Refused,
    Lost(String),
    Bus(BusError),
}

impl Robot {
    /// Opens every bus of the body; a bus that cannot be opened is reported as lost and retried later.
    pub fn connect(body: BodyConfig, opener: Opener) -> Self {
        Self::connect_gated(body, opener, Arc::new(StopLatch::new()))
    }

    /// Like [`Robot::connect`], behind a latch shared with a session: while it is engaged, torque stays off.
    /// Connecting sends nothing that moves: torque goes on only with the first motion (or
    /// [`Robot::wake_all`]), after the servos were read back, so whoever connects can register the exit
    /// paths before Kaspar is energised.
    pub fn connect_gated(body: BodyConfig, opener: Opener, latch: Arc<StopLatch>) -> Self {
        let goal_deg: Vec<f64> = body.joints.iter().map(|j| j.rest_deg).collect();
        let span_deg = goal_deg.iter().map(|&d| (d, d)).collect();
        let n = goal_deg.len();
        let settles = vec![std::time::Instant::now(); n];
        let moves = goal_deg.iter().map(|&d| Move::still(d)).collect();
        let slots: Vec<SharedSlot> = body
            .buses
            .iter()
            .map(|_| {
                Arc::new(Mutex::new(Slot {
                    conn: None,
                    lost: Some("not connected yet".into()),
                    awake: false,
                    off_at: None,
                }))
            })
            .collect();
        let stopper = StopHandle {
            latch: latch.clone(),
            slots: slots.clone(),
            plan: Arc::new(StopPlan::new(&body)),
            names: Arc::new(body.buses.iter().map(|b| b.name.clone()).collect()),
        };
        let mut robot = Self {
            body,
            slots,
            opener,
            goal_deg,
            span_deg,
            settles,
            moves,
            known: vec![false; n],
            held: vec![false; n],
            warnings: Vec::new(),
            latch,
            stopper,
            silent: Vec::new(),
            health: Vec::new(),
        };
        robot.open_lost(false);
        robot
    }

    pub fn body(&self) -> &BodyConfig {
        &self.body
    }

    /// The stop path, to hand to whoever must be able to stop Kaspar without the session.
    pub fn stop_handle(&self) -> StopHandle {
        self.stopper.clone()
    }

    pub fn latch(&self) -> &Arc<StopLatch> {
        &self.latch
    }

    pub fn status(&self) -> Vec<BusStatus> {
        self.body
            .buses
            .iter()
            .zip(&self.slots)
            .map(|(b, s)| BusStatus {
                name: b.name.clone(),
                port: b.port.clone(),
                lost: lock(s).lost.clone(),
            })
            .collect()
    }

    /// Whether one of the buses is lost (without building the status lines).
    pub fn any_bus_lost(&self) -> bool {
        self.slots.iter().any(|s| lock(s).lost.is_some())
    }

    pub fn is_connected(&self) -> bool {
        self.slots.iter().all(|s| lock(s).conn.is_some())
    }

    /// Warnings since the last call (clamped targets, servos that did not answer).
    pub fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    /// The joints free for a child's hand (teaching), by name.
    pub fn held_joints(&self) -> Vec<String> {
        self.body
            .joints
            .iter()
            .zip(&self.held)
            .filter(|(_, h)| **h)
            .map(|(j, _)| j.name.clone())
            .collect()
    }

    fn bus_label(&self, i: usize) -> Part {
        let b = &self.body.buses[i];
        Part::RobotBus {
            name: b.name.clone(),
            port: b.port.clone(),
        }
    }

    fn lose(&self, i: usize, slot: &mut Slot, why: String) -> PartError {
        slot.conn = None;
        slot.lost = Some(why.clone());
        slot.awake = false;
        slot.off_at.get_or_insert_with(std::time::Instant::now);
        PartError::new(self.bus_label(i), why)
    }

    fn joints_on(&self, i: usize) -> Vec<usize> {
        (0..self.body.joints.len())
            .filter(|&j| self.body.bus_of(&self.body.joints[j]) == i)
            .collect()
    }

    /// Runs `f` on bus `i`. With `motion` (goals, torque on) only while the latch is open: the check is made
    /// under the bus's lock, and the stop path engages the latch before it takes that lock, so nothing that
    /// passes the gate can reach a servo after the stop's own packets.
    fn on_bus<T>(
        &self,
        i: usize,
        motion: bool,
        f: impl FnOnce(&mut dyn ServoBus) -> Result<T, BusError>,
    ) -> Result<T, PartError> {
        let mut slot = lock(&self.slots[i]);
        self.on_slot(i, &mut slot, motion, f)
    }

    fn on_slot<T>(
        &self,
        i: usize,
        slot: &mut Slot,
        motion: bool,
        f: impl FnOnce(&mut dyn ServoBus) -> Result<T, BusError>,
    ) -> Result<T, PartError> {
        let result = if motion && !self.latch.is_open() {
            Err(WriteError::Refused)
        } else {
            match slot.conn.as_mut() {
                Some(conn) => f(conn.as_mut()).map_err(WriteError::Bus),
                None => Err(WriteError::Lost(slot.lost.clone().unwrap_or_default())),
            }
        };
        match result {
            Ok(v) => Ok(v),
            Err(WriteError::Refused) => Err(PartError::refused(
                self.bus_label(i),
                "the robot is stopped".to_string(),
            )),
            Err(WriteError::Lost(why)) => {
                Err(PartError::new(self.bus_label(i), format!("lost: {why}")))
            }
            Err(WriteError::Bus(e)) if e.is_lost() => Err(self.lose(i, slot, e.to_string())),
            Err(WriteError::Bus(e)) => Err(PartError::new(self.bus_label(i), e.to_string())),
        }
    }

    /// Joint `j` is known to be at `deg` (read back from the servo).
    fn known_at(&mut self, j: usize, deg: f64) {
        self.goal_deg[j] = deg;
        self.span_deg[j] = (deg, deg);
        self.settles[j] = std::time::Instant::now();
        self.moves[j] = Move::still(deg);
        self.known[j] = true;
    }

    /// A named pose's targets, by joint index.
    fn pose_targets(&self, name: &str) -> Result<Vec<(usize, f64)>, PartError> {
        let Some(pose) = self.body.poses.get(name) else {
            return Err(PartError::no_such_motion(
                Part::Robot,
                format!("the body has no pose {name:?}"),
            ));
        };
        Ok(pose
            .iter()
            .filter_map(|(joint, deg)| self.body.joint_index(joint).map(|j| (j, *deg)))
            .collect())
    }

    /// Moves to a named pose at full permitted speed.
    pub fn pose(&mut self, name: &str) -> Result<Duration, PartError> {
        let targets = self.pose_targets(name)?;
        self.command(&targets, 1.0)
    }

    /// Moves to a named pose in `move_s` seconds (a gesture's keyframe), each joint no faster than its limit;
    /// without a time, at full permitted speed. Returns how long it takes and the joints slowed down.
    pub fn pose_in(
        &mut self,
        name: &str,
        move_s: Option<f64>,
    ) -> Result<(Duration, Vec<Slowed>), PartError> {
        let Some(seconds) = move_s else {
            return self.pose(name).map(|d| (d, Vec::new()));
        };
        let targets = self.pose_targets(name)?;
        self.command_timed(&targets, seconds)
    }

    /// The joints a named pose moves (by name), if the body has it.
    pub fn pose_joints(&self, name: &str) -> Option<Vec<String>> {
        self.body
            .poses
            .get(name)
            .map(|p| p.keys().cloned().collect())
    }

    fn rest_targets(&self) -> Vec<(usize, f64)> {
        self.body
            .joints
            .iter()
            .enumerate()
            .filter(|(j, _)| !self.held[*j])
            .map(|(j, joint)| (j, joint.rest_deg))
            .collect()
    }

    /// The rest pose: every joint at its rest position (but those free for a child's hand).
    pub fn rest(&mut self) -> Result<Duration, PartError> {
        let targets = self.rest_targets();
        self.command(&targets, 1.0)
    }

    /// Stops at once: torque off on every servo, or the rest pose held, as the body says. Engages the latch
    /// first when it is open. Tries every bus even when one fails, and reports the failures.
    pub fn stop(&mut self) -> Result<(), PartError> {
        if self.latch.is_open() {
            self.latch
                .engage(StopCause::Operator("the robot's stop".into()));
        }
        self.stopper
            .send_stop()
            .map_err(|e| PartError::new(Part::Robot, e.to_string()))
    }

    /// The restart after a released stop (the operator's Resume): opens the latch, reads every joint's
    /// present position back, holds each where it is and switches its torque on ([`Robot::wake`]), and then
    /// goes to the rest pose at [`RESUME_SPEED_SCALE`] of each speed limit. Joints free for a child's hand stay
    /// free. Refused unless the stop was released. Returns how long the rest motion takes.
    pub fn resume_to_rest(&mut self) -> Result<Duration, PartError> {
        if self.latch.state() != StopState::Released {
            return Err(PartError::refused(
                Part::Robot,
                "the stop has not been released",
            ));
        }
        if !self.latch.open() {
            return Err(PartError::refused(
                Part::Robot,
                "stopped again before the restart",
            ));
        }
        self.wake_all()?;
        let rest = self.rest_targets();
        self.command(&rest, RESUME_SPEED_SCALE)
    }

    /// Reads the present position of joints, in degrees.
    pub fn read_degrees(&mut self, joints: &[usize]) -> Result<Vec<f64>, PartError> {
        let mut out = Vec::with_capacity(joints.len());
        for &j in joints {
            let Some(joint) = self.body.joints.get(j).cloned() else {
                continue;
            };
            let i = self.body.bus_of(&joint);
            let raw = self.on_bus(i, false, |b| b.read_position(joint.id))?;
            out.push(joint.model.raw_to_degrees(raw));
        }
        Ok(out)
    }

    /// Stores a pose (for instance a taught pointing pose) in the body held in memory.
    pub fn set_pose(&mut self, name: &str, pose: Pose) {
        self.body.poses.insert(name.to_string(), pose);
    }
}

/// A robot that goes away while connected (the end of a run, a start that failed after connecting, a panic
/// that unwinds) leaves Kaspar in its stop behaviour: no code path leaves it energised.
impl Drop for Robot {
    fn drop(&mut self) {
        let connected = self.slots.iter().any(|s| {
            s.try_lock_for(Duration::from_millis(150))
                .is_some_and(|s| s.conn.is_some())
        });
        if connected
            && let Err(e) = self
                .stopper
                .stop(StopCause::Exit("the robot's driver closed".into()))
        {
            tracing::warn!("stopping the robot as its driver closed: {e}");
        }
    }
}
