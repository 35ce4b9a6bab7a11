//! Kaspar's body: the body files, the servo buses (Dynamixel through rustypot; HerkuleX and Maestro by hand),
//! the one place where every command is clamped to its joint's range and speed limit, the stop, the bus that
//! reconnects by itself, and the simulated Kaspar that answers the same protocols on a pseudo-terminal.

pub mod body;
pub mod bus;
pub mod dynamixel;
pub mod herkulex;
pub mod maestro;
pub mod sim;

use std::sync::Arc;

use parking_lot::{Mutex, MutexGuard};
use std::time::Duration;

pub use body::{BodyConfig, Pose, Protocol, StopMode};
use bus::{BusError, RawGoal, ServoBus, ServoHealth};

use crate::session::parts::{Body, PartError};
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

/// One bus: its connection (None while lost) and why it is lost. Behind a lock shared with the stop path, so
/// that a stop waits for at most the packet in flight (every port has a 30 ms timeout) and then goes first.
struct Slot {
    conn: Option<Box<dyn ServoBus>>,
    lost: Option<String>,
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

/// What the stop sends, worked out once from the body.
#[derive(Debug)]
struct StopPlan {
    mode: StopMode,
    /// Per bus: the ids on it, and their rest goals at their speed limits (for `HoldRest`).
    ids: Vec<Vec<u8>>,
    rest: Vec<Vec<RawGoal>>,
}

impl StopPlan {
    fn new(body: &BodyConfig) -> Self {
        let n = body.buses.len();
        let mut ids = vec![Vec::new(); n];
        let mut rest = vec![Vec::new(); n];
        for j in &body.joints {
            let bus = body.bus_of(j);
            ids[bus].push(j.id);
            let speed = if j.model == body::ServoModel::Drs0101 {
                // the play time of the longest move across the range at the speed limit
                let unit = herkulex::PLAY_TIME_UNIT.as_secs_f64();
                ((j.max_deg - j.min_deg) / j.speed_limit_deg_s / unit)
                    .ceil()
                    .clamp(1.0, 255.0) as u32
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

/// The stop path: its own handle on every bus and the latch. Cloned into the window, the panic hook and the
/// signal handler, it reaches the servos whatever the session thread is doing (busy, blocked, dead).
#[derive(Clone)]
pub struct StopHandle {
    latch: Arc<StopLatch>,
    slots: Vec<SharedSlot>,
    plan: Arc<StopPlan>,
    names: Arc<Vec<String>>,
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
    pub fn stop(&self, cause: StopCause) -> Result<(), String> {
        self.latch.engage(cause);
        self.send_stop()
    }

    /// Sends the stop behaviour without touching the latch (it is already engaged).
    fn send_stop(&self) -> Result<(), String> {
        let mut failures = Vec::new();
        for (i, slot) in self.slots.iter().enumerate() {
            let Some(mut slot) = lock_for_stop(slot) else {
                failures.push(format!(
                    "bus {}: held by a thread that does not let go",
                    self.names.get(i).map_or("?", |n| n)
                ));
                continue;
            };
            let result = match slot.conn.as_mut() {
                Some(conn) => match self.plan.mode {
                    StopMode::TorqueOff => conn.set_torque(&self.plan.ids[i], false),
                    StopMode::HoldRest => conn.write_goals(&self.plan.rest[i]),
                },
                None => Err(BusError::Io(
                    slot.lost.clone().unwrap_or_else(|| "not connected".into()),
                )),
            };
            if let Err(e) = result {
                failures.push(format!("bus {}: {e}", self.names.get(i).map_or("?", |n| n)));
            }
        }
        if failures.is_empty() {
            Ok(())
        } else {
            Err(failures.join("; "))
        }
    }
}

/// The robot: a body and its buses. Every motion goes through [`Robot::command`], which clamps targets to each
/// joint's range and speeds to its limit; the buses are private, so no caller can bypass it. Every goal and
/// every torque-on passes the stop latch, checked under the bus's lock.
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
    pub fn connect_gated(body: BodyConfig, opener: Opener, latch: Arc<StopLatch>) -> Self {
        let goal_deg: Vec<f64> = body.joints.iter().map(|j| j.rest_deg).collect();
        let span_deg = goal_deg.iter().map(|&d| (d, d)).collect();
        let settles = vec![std::time::Instant::now(); goal_deg.len()];
        let slots: Vec<SharedSlot> = body
            .buses
            .iter()
            .map(|_| {
                Arc::new(Mutex::new(Slot {
                    conn: None,
                    lost: Some("not connected yet".into()),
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
            warnings: Vec::new(),
            latch,
            stopper,
            silent: Vec::new(),
            health: Vec::new(),
        };
        robot.reconnect();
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

    pub fn is_connected(&self) -> bool {
        self.slots.iter().all(|s| lock(s).conn.is_some())
    }

    /// Warnings since the last call (clamped targets, servos that did not answer).
    pub fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn bus_label(&self, i: usize) -> String {
        let b = &self.body.buses[i];
        format!("robot bus {} ({})", b.name, b.port)
    }

    fn lose(&self, i: usize, slot: &mut Slot, why: String) -> PartError {
        slot.conn = None;
        slot.lost = Some(why.clone());
        PartError::new(self.bus_label(i), why)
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
            Err(WriteError::Bus(e)) if e.is_lost() => Err(self.lose(i, &mut slot, e.to_string())),
            Err(WriteError::Bus(e)) => Err(PartError::new(self.bus_label(i), e.to_string())),
        }
    }

    fn ids_on(&self, i: usize) -> Vec<(u8, String)> {
        self.body
            .joints
            .iter()
            .filter(|j| self.body.bus_of(j) == i)
            .map(|j| (j.id, j.name.clone()))
            .collect()
    }

    /// Tries to open every lost bus; returns the names of the buses that came back. A bus that opens gets its
    /// servos pinged (the missing ones are warned about) and its torque on, or, while the robot is stopped,
    /// its torque off: a reconnect never re-energises a stopped Kaspar.
    pub fn reconnect(&mut self) -> Vec<String> {
        let mut back = Vec::new();
        for i in 0..self.slots.len() {
            if lock(&self.slots[i]).conn.is_some() {
                continue;
            }
            let cfg = self.body.buses[i].clone();
            let mut conn = match (self.opener)(&self.body, i, &cfg) {
                Ok(conn) => conn,
                Err(e) => {
                    lock(&self.slots[i]).lost = Some(e.to_string());
                    continue;
                }
            };
            let joints = self.ids_on(i);
            let mut failed = None;
            let mut silent = Vec::new();
            for (id, name) in &joints {
                match conn.ping(*id) {
                    Ok(true) => {}
                    Ok(false) | Err(BusError::NoAnswer(..)) => silent.push((*id, name.clone())),
                    Err(e) => {
                        failed = Some(e.to_string());
                        break;
                    }
                }
            }
            if failed.is_none() && !joints.is_empty() && silent.len() == joints.len() {
                // the port is there but nothing behind it: not back yet
                failed = Some(no_servo_answers(joints.len()));
            } else {
                for (id, name) in silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) did not answer the ping"));
                }
            }
            let mut slot = lock(&self.slots[i]);
            if let Some(why) = failed {
                slot.lost = Some(why);
                continue;
            }
            let ids: Vec<u8> = joints.iter().map(|(id, _)| *id).collect();
            // under the bus's lock, as every write: a stop engaged meanwhile keeps the torque off
            let on = self.latch.is_open();
            if let Err(e) = conn.set_torque(&ids, on) {
                slot.lost = Some(e.to_string());
                continue;
            }
            slot.conn = Some(conn);
            slot.lost = None;
            back.push(cfg.name.clone());
        }
        back
    }

    /// The idle health check: asks every servo of every connected bus how it is. A bus on which no servo
    /// answers is lost: its adapter is unplugged or the servos' supply is off. Servos that stop or start
    /// answering, and new alarms, are reported once; an overload or overheating servo stops the robot
    /// (latched, with the reason). Returns the first bus lost.
    pub fn check(&mut self) -> Result<(), PartError> {
        let mut first = None;
        let mut health = Vec::new();
        for i in 0..self.slots.len() {
            if lock(&self.slots[i]).conn.is_none() {
                continue;
            }
            let joints = self.ids_on(i);
            let mut answered = 0;
            let mut silent = Vec::new();
            // servos that answered last time and now fall silent one after another, with none answering:
            // the supply or the adapter is gone, and waiting out every servo's timeout would only delay it
            let mut newly_silent_run = 0;
            for (id, _) in &joints {
                if answered == 0 && newly_silent_run >= 3 {
                    silent.push(*id);
                    continue;
                }
                let answer = {
                    let mut slot = lock(&self.slots[i]);
                    match slot.conn.as_mut() {
                        Some(conn) => conn.health(*id),
                        None => Err(BusError::Io("not connected".into())),
                    }
                };
                match answer {
                    Ok(h) => {
                        answered += 1;
                        health.push((*id, h));
                    }
                    Err(BusError::NoAnswer(..)) | Err(BusError::UnknownServo(_)) => {
                        if !self.silent.contains(id) {
                            newly_silent_run += 1;
                        }
                        silent.push(*id)
                    }
                    Err(e) => {
                        let mut slot = lock(&self.slots[i]);
                        first.get_or_insert(self.lose(i, &mut slot, e.to_string()));
                        break;
                    }
                }
            }
            if first.is_some() {
                break;
            }
            if answered == 0 && !joints.is_empty() {
                let why = no_servo_answers(joints.len());
                let mut slot = lock(&self.slots[i]);
                first.get_or_insert(self.lose(i, &mut slot, why));
                break;
            }
            for (id, name) in &joints {
                let now_silent = silent.contains(id);
                let was_silent = self.silent.contains(id);
                if now_silent && !was_silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) does not answer"));
                    self.silent.push(*id);
                } else if !now_silent && was_silent {
                    self.warnings
                        .push(format!("servo {id} ({name}) answers again"));
                    self.silent.retain(|s| s != id);
                }
            }
        }
        let mut stop_for = Vec::new();
        for (id, h) in &health {
            let name = self
                .body
                .joints
                .iter()
                .find(|j| j.id == *id)
                .map_or("?", |j| j.name.as_str());
            let before = self
                .health
                .iter()
                .find(|(i, _)| i == id)
                .map(|(_, h)| h.alarms.clone())
                .unwrap_or_default();
            for a in &h.alarms {
                if !before.contains(a) {
                    self.warnings
                        .push(format!("servo {id} ({name}) reports {}", a.describe()));
                }
            }
            for a in h.alarms.iter().filter(|a| a.stops()) {
                stop_for.push(format!("servo {id} ({name}) reports {}", a.describe()));
            }
        }
        if !health.is_empty() {
            self.health = health;
        }
        if !stop_for.is_empty() && self.latch.is_open() {
            let why = stop_for.join(", ");
            if let Err(e) = self.stopper.stop(StopCause::Fault(why)) {
                self.warnings
                    .push(format!("the stop after a servo alarm failed: {e}"));
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// The hottest servo and the lowest supply voltage of the last health check, where reported.
    pub fn health_summary(&self) -> Option<String> {
        let hottest = self
            .health
            .iter()
            .filter_map(|(_, h)| h.temperature_c)
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))));
        let lowest = self
            .health
            .iter()
            .filter_map(|(_, h)| h.voltage_v)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))));
        match (hottest, lowest) {
            (None, None) => None,
            (t, v) => Some(
                [
                    t.map(|t| format!("hottest servo {t:.0} °C")),
                    v.map(|v| format!("supply {v:.1} V")),
                ]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>()
                .join(", "),
            ),
        }
    }

    /// Moves joints (by index) towards targets in degrees, at `speed_scale` (0 to 1) of their speed limits.
    /// The one place where motion reaches a bus: every target is clamped to its joint's range (and a warning
    /// kept), every speed to its limit, and nothing passes while the robot is stopped. Returns how long the
    /// slowest joint takes.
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
        let mut per_bus: Vec<Vec<RawGoal>> = vec![Vec::new(); self.slots.len()];
        let mut longest = 0.0f64;
        let mut new_goals = Vec::new();
        for &(j, target) in targets {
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
                // HerkuleX moves by play time: never shorter than the speed limit allows from wherever the
                // servo may still be (a motion under way has not reached its goal), at most 255 units
                // (plus one step of its resolution: what it reports of its position is rounded to a step)
                let (lo, hi) = span_now(&mut self.span_deg, &self.settles, &self.goal_deg, j);
                let step = 1.0 / model.steps_per_degree();
                seconds = ((deg - lo).abs().max((deg - hi).abs()) + step) / speed;
                let unit = herkulex::PLAY_TIME_UNIT.as_secs_f64();
                let units = (seconds / unit).ceil().max(1.0);
                if units > 255.0 {
                    // as far towards the target as the longest play time allows from the farthest point:
                    // never past the target, so never out of the range
                    let reach = speed * 255.0 * unit;
                    let behind = (from - lo).abs().max((from - hi).abs()) + step;
                    let go = (reach - behind).clamp(0.0, (deg - from).abs());
                    let shortened = from + (deg - from).signum() * go;
                    self.warnings.push(format!(
                        "{}: a move from {from:.1} to {deg:.1} deg is too long for one HerkuleX command at \
                         {speed:.0} deg/s; it stops at {shortened:.1}",
                        joint.name
                    ));
                    deg = shortened;
                    seconds = 255.0 * unit;
                }
                units.min(255.0) as u32
            } else {
                model.speed_to_raw(speed)
            };
            longest = longest.max(seconds);
            per_bus[self.body.bus_of(joint)].push(RawGoal {
                id: joint.id,
                position: model.degrees_to_raw(deg),
                speed: raw_speed,
            });
            new_goals.push((j, deg));
        }
        for (i, goals) in per_bus.iter().enumerate() {
            if goals.is_empty() {
                continue;
            }
            self.on_bus(i, true, |b| b.write_goals(goals))?;
        }
        let now = std::time::Instant::now();
        for (j, deg) in new_goals {
            let (lo, hi) = span_now(&mut self.span_deg, &self.settles, &self.goal_deg, j);
            // the slowest the motion can take: from the farthest point, at the joint's own limit
            let seconds =
                (deg - lo).abs().max((deg - hi).abs()) / self.body.joints[j].speed_limit_deg_s;
            self.span_deg[j] = (lo.min(deg), hi.max(deg));
            let until =
                now + Duration::try_from_secs_f64(seconds / scale).unwrap_or(Duration::ZERO);
            self.settles[j] = self.settles[j].max(until);
            self.goal_deg[j] = deg;
        }
        Ok(Duration::from_secs_f64(longest))
    }

    /// Joint `j` is known to be at `deg` (read back from the servo).
    fn known_at(&mut self, j: usize, deg: f64) {
        self.goal_deg[j] = deg;
        self.span_deg[j] = (deg, deg);
        self.settles[j] = std::time::Instant::now();
    }

    /// Moves to a named pose at full permitted speed.
    pub fn pose(&mut self, name: &str) -> Result<Duration, PartError> {
        let Some(pose) = self.body.poses.get(name) else {
            return Err(PartError::new(
                "robot",
                format!("the body has no pose {name:?}"),
            ));
        };
        let targets: Vec<(usize, f64)> = pose
            .iter()
            .filter_map(|(joint, deg)| self.body.joint_index(joint).map(|j| (j, *deg)))
            .collect();
        self.command(&targets, 1.0)
    }

    fn rest_targets(&self) -> Vec<(usize, f64)> {
        self.body
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| (j, joint.rest_deg))
            .collect()
    }

    /// The rest pose: every joint at its rest position.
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
            .map_err(|e| PartError::new("robot", e))
    }

    /// The restart after a released stop (the operator's Resume): reads every joint's present position back,
    /// opens the latch, holds each joint where it is, switches torque on, and then goes to the rest pose at
    /// [`RESUME_SPEED_SCALE`] of each speed limit. Refused unless the stop was released. Returns how long the
    /// rest motion takes.
    pub fn resume_to_rest(&mut self) -> Result<Duration, PartError> {
        if self.latch.state() != StopState::Released {
            return Err(PartError::refused(
                "robot",
                "the stop has not been released",
            ));
        }
        let all: Vec<usize> = (0..self.body.joints.len()).collect();
        let present = self.read_degrees(&all)?;
        for (&j, &deg) in all.iter().zip(&present) {
            let joint = &self.body.joints[j];
            let raw = joint.model.degrees_to_raw(deg);
            let (lo, hi) = joint.model.raw_limits();
            // an RC servo without pulses reads 0: where it is is unknown, so the last goal stands
            if raw > lo && raw < hi {
                let deg = deg.clamp(joint.min_deg, joint.max_deg);
                self.known_at(j, deg);
            }
        }
        if !self.latch.open() {
            return Err(PartError::refused(
                "robot",
                "stopped again before the restart",
            ));
        }
        let here: Vec<(usize, f64)> = all.iter().map(|&j| (j, self.goal_deg[j])).collect();
        self.command(&here, RESUME_SPEED_SCALE)?;
        self.set_torque(&all, true)?;
        let rest = self.rest_targets();
        self.command(&rest, RESUME_SPEED_SCALE)
    }

    /// Turns torque on or off for some joints (the pointing arm while children move it). Torque on is motion:
    /// refused while the robot is stopped.
    pub fn set_torque(&mut self, joints: &[usize], on: bool) -> Result<(), PartError> {
        for i in 0..self.slots.len() {
            let ids: Vec<u8> = joints
                .iter()
                .filter_map(|&j| self.body.joints.get(j))
                .filter(|j| self.body.bus_of(j) == i)
                .map(|j| j.id)
                .collect();
            if ids.is_empty() {
                continue;
            }
            self.on_bus(i, on, |b| b.set_torque(&ids, on))?;
        }
        Ok(())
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

/// Kaspar's body for a session: pointing poses, reaction gestures, the stop.
pub struct RobotBody {
    robot: Robot,
}

impl RobotBody {
    pub fn new(robot: Robot) -> Self {
        Self { robot }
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

    fn gesture(&mut self, name: &str) -> Result<Vec<(Duration, String)>, PartError> {
        let Some(steps) = self.robot.body.gestures.get(name).cloned() else {
            return Ok(Vec::new());
        };
        let Some(first) = steps.first() else {
            return Ok(Vec::new());
        };
        let moving = self.robot.pose(&first.pose)?;
        // the later steps, each after the previous one's motion and hold (validated finite at load; a value
        // that is not still cannot panic here)
        let hold = |s: f64| Duration::try_from_secs_f64(s).unwrap_or(Duration::ZERO);
        let mut at = moving + hold(first.hold_s);
        let mut later = Vec::new();
        for s in &steps[1..] {
            later.push((at, s.pose.clone()));
            at += hold(s.hold_s);
        }
        Ok(later)
    }

    fn pose(&mut self, name: &str) -> Result<Duration, PartError> {
        self.robot.pose(name)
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
        self.robot.set_torque(&joints, !release)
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
