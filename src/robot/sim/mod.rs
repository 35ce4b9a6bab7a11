//! The simulated Kaspar: for each bus of a body, a pseudo-terminal whose far end answers the bus's protocol
//! like real servos (ping, read, write, sync write, torque, status packets with the right checksums), with
//! each joint moving toward its goal at the commanded speed. The real drivers open the pseudo-terminal as a
//! serial port, so what is tested is the real serial code path. Everything the servos were told is logged,
//! with any goal outside a joint's safe range, for tests to check from the servos' side.
//!
//! Here: one bus's servos ([`SimBus`]: bytes in, answers out, each joint moving in time); per protocol the
//! servos' side of it (`dynamixel.rs`, `herkulex.rs`, `maestro.rs`, each after its manual); `kaspar.rs` runs
//! the buses of a body on pseudo-terminals.

use parking_lot::Mutex;
use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};

use crate::robot::body::{BodyConfig, JointConfig, Protocol, ServoModel};

mod dynamixel;
mod herkulex;
mod kaspar;
mod maestro;

pub use kaspar::{SimError, SimKaspar, clear_stale_link, link_for};

/// One goal batch as it arrived: time since the simulator started, bus, and (id, raw goal) pairs.
pub type GoalBatch = (Duration, usize, Vec<(u8, i32)>);

/// One thing a servo was told, in the order the bytes arrived on its bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoEvent {
    /// A goal position (raw) and the speed it was to be reached at, degrees per second.
    Goal {
        bus: usize,
        id: u8,
        raw: i32,
        speed_deg_s: f64,
    },
    Torque {
        bus: usize,
        id: u8,
        on: bool,
    },
    /// A ping the servo answered (the health check).
    Ping {
        bus: usize,
        id: u8,
    },
}

/// What the simulated servos were told.
#[derive(Debug, Default, Clone)]
pub struct SimLog {
    /// Goals and torque changes of every bus, in the order they arrived (the servos' own view).
    pub events: Vec<ServoEvent>,
    /// Every goal batch as it arrived: (bus, [(id, raw goal)]), with the time since the simulator started.
    pub batches: Vec<GoalBatch>,
    /// Torque changes: (bus, id, on).
    pub torque: Vec<(usize, u8, bool)>,
    /// Goals outside a joint's safe range (should stay empty).
    pub out_of_range: Vec<String>,
    /// Packets that did not decode (bad checksum, garbage).
    pub bad_packets: usize,
    pub packets: usize,
}

#[derive(Debug, Clone)]
struct SimServo {
    joint: JointConfig,
    pos_raw: f64,
    goal_raw: f64,
    /// The speed limit, raw units per second.
    speed_raw_s: f64,
    /// The acceleration limit, raw units per second squared (0: none; the Maestro's Set Acceleration).
    accel_raw_s2: f64,
    /// The present speed while accelerating, raw units per second.
    vel_raw_s: f64,
    torque: bool,
    /// The register file: a Dynamixel control table, or the HerkuleX RAM map (empty for an RC servo).
    regs: Vec<u8>,
    /// The HerkuleX EEP map (its RAM holds a copy of EEP 6.. from address 0 on); empty for other servos.
    eep: Vec<u8>,
    /// The alarms the servo raises, as Dynamixel 1.0 status error bits (overload 0x20, overheating 0x04,
    /// input voltage 0x01, angle limit 0x02); each protocol reports them its own way.
    alarm: u8,
}

impl SimServo {
    fn new(joint: &JointConfig) -> Self {
        let rest = joint.model.degrees_to_raw(joint.rest_deg) as f64;
        let (regs, eep) = match joint.model {
            ServoModel::Ax12 | ServoModel::Mx28 | ServoModel::Xm430 => {
                (dynamixel::control_table(joint), Vec::new())
            }
            ServoModel::Drs0101 => {
                let eep = herkulex::factory_eep(joint.id);
                (herkulex::ram_from(&eep), eep)
            }
            ServoModel::Rc => (Vec::new(), Vec::new()),
        };
        let mut servo = Self {
            joint: joint.clone(),
            pos_raw: rest,
            goal_raw: rest,
            speed_raw_s: 0.0,
            accel_raw_s2: 0.0,
            vel_raw_s: 0.0,
            torque: false,
            regs,
            eep,
            alarm: 0,
        };
        servo.set_alarm(0);
        servo
    }

    /// Raises alarms (Dynamixel 1.0 bits) and shows them where the model keeps them.
    fn set_alarm(&mut self, bits: u8) {
        self.alarm = bits;
        match self.joint.model {
            ServoModel::Ax12 | ServoModel::Mx28 | ServoModel::Xm430 => dynamixel::show_alarm(self),
            ServoModel::Drs0101 => herkulex::show_alarm(self),
            ServoModel::Rc => {}
        }
    }

    fn advance(&mut self, dt: f64) {
        if !self.torque {
            self.vel_raw_s = 0.0;
            return;
        }
        let d = self.goal_raw - self.pos_raw;
        let vel = if self.accel_raw_s2 > 0.0 {
            // speeds up by the acceleration, and slows down in time to stop at the goal
            let can_stop = (2.0 * self.accel_raw_s2 * d.abs()).sqrt();
            (self.vel_raw_s + self.accel_raw_s2 * dt)
                .min(self.speed_raw_s)
                .min(can_stop.max(self.accel_raw_s2 * dt))
        } else {
            self.speed_raw_s
        };
        let step = vel * dt;
        if d.abs() <= step {
            self.pos_raw = self.goal_raw;
            self.vel_raw_s = 0.0;
        } else {
            self.pos_raw += step * d.signum();
            self.vel_raw_s = vel;
        }
    }

    /// Whether the servo is still on its way to its goal.
    fn moving(&self) -> bool {
        self.torque && (self.goal_raw - self.pos_raw).abs() >= 0.5
    }

    fn raw_per_s(&self, deg_per_s: f64) -> f64 {
        deg_per_s * self.joint.model.steps_per_degree()
    }
}

/// Takes the requests for bus `index` out of a list shared by every bus thread: (bus, id, value).
fn take_mine<T>(shared: &Mutex<Vec<(usize, u8, T)>>, index: usize) -> Vec<(usize, u8, T)> {
    let mut all = shared.lock();
    let (mine, others): (Vec<_>, Vec<_>) = all.drain(..).partition(|(bus, _, _)| *bus == index);
    *all = others;
    mine
}

/// Bytes that reach a bus from the line itself, waiting for the bus thread: (bus, 0, bytes).
pub(super) type LineNoise = Arc<Mutex<Vec<(usize, u8, Vec<u8>)>>>;

/// One simulated bus: its servos and its byte stream.
pub struct SimBus {
    index: usize,
    protocol: Protocol,
    servos: Vec<SimServo>,
    input: Vec<u8>,
    last: Instant,
    started: Instant,
    log: Arc<Mutex<SimLog>>,
    hand: Arc<Mutex<Vec<(usize, u8, i32)>>>,
    /// The servos' supply: while off they hear nothing and answer nothing, and come back limp.
    powered: Arc<AtomicBool>,
    was_powered: bool,
    /// Alarms to raise, waiting for the bus thread: (bus, id, Dynamixel 1.0 bits).
    alarms: Arc<Mutex<Vec<(usize, u8, u8)>>>,
    /// Bytes that reach the bus from the line itself (a loose wire, another program on the port): (bus, 0,
    /// bytes), taken before what the driver sends next.
    noise: LineNoise,
    /// The Maestro's error bits since they were last read.
    maestro_errors: u16,
    /// Time stands still but for [`SimBus::run_for`] (tests of the servos' behaviour).
    frozen: bool,
}

impl SimBus {
    /// The servos of bus `index` of a body on their own, without a terminal or a thread: bytes in, answers
    /// out ([`SimBus::answer`]). For tests of the servos' behaviour and for fuzzing the servos' side.
    pub fn model(body: &BodyConfig, index: usize) -> Self {
        let protocol = body
            .buses
            .get(index)
            .map_or(Protocol::Dynamixel1, |b| b.protocol);
        let servos = body
            .joints
            .iter()
            .filter(|j| body.bus_of(j) == index)
            .map(SimServo::new)
            .collect();
        Self {
            index,
            protocol,
            servos,
            input: Vec::new(),
            last: Instant::now(),
            started: Instant::now(),
            log: Arc::new(Mutex::new(SimLog::default())),
            hand: Arc::new(Mutex::new(Vec::new())),
            powered: Arc::new(AtomicBool::new(true)),
            was_powered: true,
            alarms: Arc::new(Mutex::new(Vec::new())),
            noise: Arc::new(Mutex::new(Vec::new())),
            maestro_errors: 0,
            frozen: false,
        }
    }

    /// What the servos answer to `bytes` (which may hold several packets, or part of one).
    pub fn answer(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.handle(bytes)
    }

    /// Puts servo `id` at `raw` without moving it there (where a hand or gravity left it while it was off).
    pub fn stand(&mut self, id: u8, raw: i32) {
        if let Some(s) = self.servo(id) {
            s.pos_raw = raw as f64;
            s.goal_raw = raw as f64;
        }
    }

    /// Stops the wall clock for this bus: the servos move only in [`SimBus::run_for`] (for the servos'
    /// unit tests, which step time by hand).
    #[cfg(test)]
    pub(crate) fn freeze(&mut self) {
        self.frozen = true;
    }

    /// Lets `d` pass for the servos, in steps of 10 ms at most.
    pub fn run_for(&mut self, d: Duration) {
        let mut left = d.as_secs_f64();
        while left > 1e-9 {
            let dt = left.min(0.01);
            for s in &mut self.servos {
                s.advance(dt);
            }
            left -= dt;
        }
    }

    /// Follows the servos' supply: losing it leaves every servo limp, as a real servo without power.
    fn follow_power(&mut self) -> bool {
        let on = self.powered.load(Ordering::SeqCst);
        if on != self.was_powered {
            self.was_powered = on;
            if !on {
                for s in &mut self.servos {
                    s.torque = false;
                    s.goal_raw = s.pos_raw;
                }
            }
        }
        on
    }

    fn servo(&mut self, id: u8) -> Option<&mut SimServo> {
        self.servos.iter_mut().find(|s| s.joint.id == id)
    }

    fn tick(&mut self) {
        self.advance_only();
        self.apply_hand();
    }

    /// Joints moved by hand since the last look. Called after the bytes that arrived are handled, so a torque
    /// off that was sent before the hand moved is in force.
    fn apply_hand(&mut self) {
        let moved = take_mine(&self.hand, self.index);
        for (_, id, raw) in moved {
            if let Some(s) = self.servo(id) {
                // only a servo without torque gives way to a hand
                if !s.torque {
                    s.pos_raw = raw as f64;
                    s.goal_raw = raw as f64;
                }
            }
        }
    }

    fn log(&self) -> parking_lot::MutexGuard<'_, SimLog> {
        self.log.lock()
    }

    fn set_goal(&mut self, id: u8, raw: i32, speed_raw_s: f64, batch: &mut Vec<(u8, i32)>) {
        let range_msg = self.servo(id).and_then(|s| {
            let deg = s.joint.model.raw_to_degrees(raw);
            let tol = 1.0 / s.joint.model.steps_per_degree();
            (deg < s.joint.min_deg - tol || deg > s.joint.max_deg + tol).then(|| {
                format!(
                    "{} (id {id}) got {deg:.2} deg, outside [{}, {}]",
                    s.joint.name, s.joint.min_deg, s.joint.max_deg
                )
            })
        });
        if let Some(m) = range_msg {
            self.log().out_of_range.push(m);
        }
        let bus = self.index;
        if let Some(s) = self.servo(id) {
            s.goal_raw = raw as f64;
            s.speed_raw_s = speed_raw_s;
            let speed_deg_s = speed_raw_s / s.joint.model.steps_per_degree();
            batch.push((id, raw));
            self.log().events.push(ServoEvent::Goal {
                bus,
                id,
                raw,
                speed_deg_s,
            });
        }
    }

    fn set_torque(&mut self, id: u8, on: bool) {
        let index = self.index;
        if let Some(s) = self.servo(id) {
            s.torque = on;
            if !on {
                s.goal_raw = s.pos_raw;
            }
            self.log().torque.push((index, id, on));
            self.log()
                .events
                .push(ServoEvent::Torque { bus: index, id, on });
        }
    }

    fn finish_batch(&mut self, batch: Vec<(u8, i32)>) {
        if !batch.is_empty() {
            let t = self.started.elapsed();
            let index = self.index;
            self.log().batches.push((t, index, batch));
        }
    }

    /// Consumes what arrived; returns the answers to send.
    fn handle(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.advance_only();
        let raised = take_mine(&self.alarms, self.index);
        for (_, id, bits) in raised {
            if let Some(s) = self.servo(id) {
                s.set_alarm(bits);
            }
        }
        for (_, _, noise) in take_mine(&self.noise, self.index) {
            self.input.extend_from_slice(&noise);
        }
        self.input.extend_from_slice(bytes);
        let mut out = Vec::new();
        loop {
            let done = match self.protocol {
                Protocol::Dynamixel1 => self.step_dxl(false, &mut out),
                Protocol::Dynamixel2 => self.step_dxl(true, &mut out),
                Protocol::Herkulex => self.step_herkulex(&mut out),
                Protocol::Maestro => self.step_maestro(&mut out),
            };
            if done {
                break;
            }
        }
        self.apply_hand();
        out
    }

    fn advance_only(&mut self) {
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64();
        self.last = now;
        if self.frozen {
            return;
        }
        for s in &mut self.servos {
            s.advance(dt);
        }
    }
}
