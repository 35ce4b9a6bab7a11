//! The simulated Kaspar: for each bus of a body, a pseudo-terminal whose far end answers the bus's protocol
//! like real servos (ping, read, write, sync write, torque, status packets with the right checksums), with
//! each joint moving toward its goal at the commanded speed. The real drivers open the pseudo-terminal as a
//! serial port, so what is tested is the real serial code path. Everything the servos were told is logged,
//! with any goal outside a joint's safe range, for tests to check from the servos' side.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};

use crate::robot::body::{BodyConfig, JointConfig, Protocol, ServoModel};
use crate::robot::{dynamixel, herkulex, maestro};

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
    /// Raw units per second.
    speed_raw_s: f64,
    torque: bool,
    /// Dynamixel registers (the control table, as bytes).
    regs: Vec<u8>,
    /// The alarms the servo raises, as Dynamixel 1.0 status error bits (overload 0x20, overheating 0x04,
    /// input voltage 0x01, angle limit 0x02); each protocol reports them its own way.
    alarm: u8,
}

/// A healthy servo's temperature and supply, as its registers report them.
const TEMPERATURE_C: u8 = 38;
const HOT_C: u8 = 75;
const SUPPLY_DECIVOLT: u8 = 120;

impl SimServo {
    fn new(joint: &JointConfig) -> Self {
        let rest = joint.model.degrees_to_raw(joint.rest_deg) as f64;
        let mut regs = vec![0u8; 160];
        // model numbers: AX-12 12, MX-28 29, XM430-W350 1020
        let model = match joint.model {
            ServoModel::Ax12 => 12u16,
            ServoModel::Mx28 => 29,
            ServoModel::Xm430 => 1020,
            _ => 0,
        };
        regs[0] = model as u8;
        regs[1] = (model >> 8) as u8;
        regs[3] = joint.id;
        // the control table's defaults that other tools read (the makers' manuals)
        let put = |regs: &mut Vec<u8>, addr: usize, len: usize, v: u32| {
            for k in 0..len {
                regs[addr + k] = (v >> (8 * k)) as u8;
            }
        };
        match joint.model {
            ServoModel::Ax12 | ServoModel::Mx28 => {
                let (lo, hi) = joint.model.raw_limits();
                regs[2] = 24; // firmware
                regs[4] = 16; // baud rate 115200 (2000000 / (16 + 1))
                regs[5] = 250; // return delay, 2 us units
                put(&mut regs, 6, 2, lo as u32); // CW angle limit: joint mode, not wheel mode
                put(&mut regs, 8, 2, hi as u32); // CCW angle limit
                regs[11] = 70; // highest temperature
                regs[12] = 60; // lowest voltage, 0.1 V
                regs[13] = 140; // highest voltage
                put(&mut regs, 14, 2, 1023); // max torque
                regs[16] = 2; // status return level: every instruction answers
                regs[17] = 36; // alarm LED: overheating and overload
                regs[18] = 36; // alarm shutdown: overheating and overload
                put(&mut regs, 34, 2, 1023); // torque limit
            }
            ServoModel::Xm430 => {
                regs[6] = 46; // firmware
                regs[8] = 1; // baud rate 57600
                regs[9] = 250; // return delay
                regs[11] = 3; // operating mode: position control
                regs[31] = 80; // temperature limit
                put(&mut regs, 32, 2, 160); // max voltage, 0.1 V
                put(&mut regs, 34, 2, 95); // min voltage
                put(&mut regs, 48, 4, 4095); // max position limit
                put(&mut regs, 52, 4, 0); // min position limit
                regs[63] = 52; // shutdown: overheating, electrical shock, overload
                regs[68] = 2; // status return level
            }
            _ => {}
        }
        let mut servo = Self {
            joint: joint.clone(),
            pos_raw: rest,
            goal_raw: rest,
            speed_raw_s: 0.0,
            torque: false,
            regs,
            alarm: 0,
        };
        servo.set_alarm(0);
        servo
    }

    /// Raises alarms (Dynamixel 1.0 bits) and shows them where the model keeps them.
    fn set_alarm(&mut self, bits: u8) {
        self.alarm = bits;
        let hot = bits & 0x04 != 0;
        if let Some(r) = self.joint.model.dxl_registers() {
            let (a, _) = r.voltage_temperature;
            let a = a as usize;
            let t = if hot { HOT_C } else { TEMPERATURE_C };
            if r.hardware_error.is_some() {
                self.regs[a] = SUPPLY_DECIVOLT;
                self.regs[a + 1] = 0;
                self.regs[a + 2] = t;
            } else {
                self.regs[a] = SUPPLY_DECIVOLT;
                self.regs[a + 1] = t;
            }
            if let Some(hw) = r.hardware_error {
                self.regs[hw as usize] = bits & 0x25;
            }
        }
    }

    fn advance(&mut self, dt: f64) {
        if !self.torque {
            return;
        }
        let step = self.speed_raw_s * dt;
        let d = self.goal_raw - self.pos_raw;
        if d.abs() <= step {
            self.pos_raw = self.goal_raw;
        } else {
            self.pos_raw += step * d.signum();
        }
    }

    fn raw_per_s(&self, deg_per_s: f64) -> f64 {
        deg_per_s * self.joint.model.steps_per_degree()
    }
}

/// Takes the requests for bus `index` out of a list shared by every bus thread: (bus, id, value).
fn take_mine<T>(shared: &Mutex<Vec<(usize, u8, T)>>, index: usize) -> Vec<(usize, u8, T)> {
    let mut all = shared.lock().unwrap_or_else(|p| p.into_inner());
    let (mine, others): (Vec<_>, Vec<_>) = all.drain(..).partition(|(bus, _, _)| *bus == index);
    *all = others;
    mine
}

/// One simulated bus: its servos and its byte stream.
struct SimBus {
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
}

impl SimBus {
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

    fn log(&self) -> std::sync::MutexGuard<'_, SimLog> {
        self.log.lock().unwrap_or_else(|p| p.into_inner())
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
        for s in &mut self.servos {
            s.advance(dt);
        }
    }

    /// Handles one Dynamixel packet; returns true when more bytes are needed.
    fn step_dxl(&mut self, v2: bool, out: &mut Vec<u8>) -> bool {
        let decoded = if v2 {
            dynamixel::decode_v2(&self.input)
        } else {
            dynamixel::decode_v1(&self.input)
        };
        let (p, used) = match decoded {
            Ok(x) => x,
            Err(dynamixel::Decode::Incomplete) => return true,
            Err(dynamixel::Decode::Skip(n, _)) => {
                self.input.drain(..n);
                self.log().bad_packets += 1;
                return false;
            }
        };
        self.input.drain(..used);
        self.log().packets += 1;
        let alarm = self.servo(p.id).map_or(0, |s| s.alarm);
        // 1.0 puts the alarms in every status; 2.0 sets its alert bit and keeps them in a register
        let status = |id: u8, params: &[u8]| -> Vec<u8> {
            if v2 {
                let mut body = vec![if alarm != 0 { 0x80 } else { 0 }];
                body.extend_from_slice(params);
                dynamixel::encode_v2(id, dynamixel::inst::STATUS_V2, &body)
            } else {
                dynamixel::encode_v1(id, alarm, params)
            }
        };
        let addr_len = |params: &[u8]| -> Option<(usize, usize, usize)> {
            // (address, length or first data index, header size) for read/write
            if v2 {
                (params.len() >= 2).then(|| (params[0] as usize | (params[1] as usize) << 8, 2, 2))
            } else {
                (!params.is_empty()).then(|| (params[0] as usize, 1, 1))
            }
        };
        let exists = self.servos.iter().any(|s| s.joint.id == p.id);
        match p.inst {
            dynamixel::inst::PING if exists => {
                let bus = self.index;
                self.log().events.push(ServoEvent::Ping { bus, id: p.id });
                let mut params = Vec::new();
                if v2 && let Some(s) = self.servo(p.id) {
                    params = vec![s.regs[0], s.regs[1], 0x26];
                }
                out.extend(status(p.id, &params));
            }
            dynamixel::inst::READ if exists => {
                let Some((addr, _, hdr)) = addr_len(&p.params) else {
                    return false;
                };
                let len = if v2 {
                    p.params.get(2).copied().unwrap_or(0) as usize
                        | (p.params.get(3).copied().unwrap_or(0) as usize) << 8
                } else {
                    p.params.get(hdr).copied().unwrap_or(0) as usize
                };
                if let Some(s) = self.servo(p.id) {
                    let regs = s.joint.model.dxl_registers();
                    // keep the present position register current
                    if let Some(r) = regs {
                        let (pa, pl) = r.present_position;
                        let v = s.pos_raw.round() as i64;
                        for k in 0..pl as usize {
                            s.regs[pa as usize + k] = (v >> (8 * k)) as u8;
                        }
                        // the Moving register: 1 while the goal is not reached
                        let moving = s.torque && (s.goal_raw - s.pos_raw).abs() >= 0.5;
                        let at = if r.hardware_error.is_some() { 122 } else { 46 };
                        s.regs[at] = moving as u8;
                    }
                    let end = (addr + len).min(s.regs.len());
                    let data = s.regs[addr.min(end)..end].to_vec();
                    out.extend(status(p.id, &data));
                }
            }
            dynamixel::inst::WRITE if exists || p.id == dynamixel::BROADCAST => {
                let Some((addr, _, hdr)) = addr_len(&p.params) else {
                    return false;
                };
                let data = p.params[hdr..].to_vec();
                let ids: Vec<u8> = if p.id == dynamixel::BROADCAST {
                    self.servos.iter().map(|s| s.joint.id).collect()
                } else {
                    vec![p.id]
                };
                let mut batch = Vec::new();
                for id in ids {
                    self.write_regs(id, addr, &data, &mut batch);
                }
                self.finish_batch(batch);
                if p.id != dynamixel::BROADCAST {
                    out.extend(status(p.id, &[]));
                }
            }
            dynamixel::inst::SYNC_WRITE => {
                let (addr, len, rest) = if v2 {
                    if p.params.len() < 4 {
                        return false;
                    }
                    (
                        p.params[0] as usize | (p.params[1] as usize) << 8,
                        p.params[2] as usize | (p.params[3] as usize) << 8,
                        &p.params[4..],
                    )
                } else {
                    if p.params.len() < 2 {
                        return false;
                    }
                    (p.params[0] as usize, p.params[1] as usize, &p.params[2..])
                };
                let rest = rest.to_vec();
                let mut batch = Vec::new();
                for chunk in rest.chunks(len + 1) {
                    if chunk.len() == len + 1 {
                        self.write_regs(chunk[0], addr, &chunk[1..], &mut batch);
                    }
                }
                self.finish_batch(batch);
            }
            _ => {} // unknown instruction or absent servo: silence, as on a real bus
        }
        false
    }

    fn write_regs(&mut self, id: u8, addr: usize, data: &[u8], batch: &mut Vec<(u8, i32)>) {
        let Some(s) = self.servo(id) else {
            return;
        };
        let Some(r) = s.joint.model.dxl_registers() else {
            return;
        };
        for (k, b) in data.iter().enumerate() {
            if let Some(slot) = s.regs.get_mut(addr + k) {
                *slot = *b;
            }
        }
        let read = |regs: &[u8], (a, l): (u8, u8)| -> i64 {
            (0..l as usize).fold(0i64, |v, k| v | (regs[a as usize + k] as i64) << (8 * k))
        };
        let end = addr + data.len();
        let touches = |(a, l): (u8, u8)| (a as usize) < end && addr < a as usize + l as usize;
        let torque_touched = touches(r.torque_enable);
        let goal_touched = touches(r.goal_position);
        let speed_touched = touches(r.moving_speed);
        let torque_on = read(&s.regs, r.torque_enable) != 0;
        let goal = read(&s.regs, r.goal_position);
        let (unit, top) = s.joint.model.speed_unit();
        // 0 is no speed control: as fast as the servo goes (its largest speed)
        let speed_raw = match read(&s.regs, r.moving_speed) {
            0 => top as f64,
            v => v as f64,
        };
        let speed = s.raw_per_s(speed_raw * unit);
        // a new speed during a move applies at once, as on the servo
        if speed_touched {
            s.speed_raw_s = speed;
        }
        if torque_touched {
            self.set_torque(id, torque_on);
        }
        if goal_touched {
            // a goal turns torque on, as on the real servo
            if let Some(s) = self.servo(id) {
                s.torque = true;
            }
            self.set_goal(id, goal as i32, speed, batch);
        }
    }

    fn step_herkulex(&mut self, out: &mut Vec<u8>) -> bool {
        let (p, used) = match herkulex::decode(&self.input) {
            Ok(x) => x,
            Err(None) => return true,
            Err(Some(n)) => {
                self.input.drain(..n);
                self.log().bad_packets += 1;
                return false;
            }
        };
        self.input.drain(..used);
        self.log().packets += 1;
        let ids: Vec<u8> = if p.id == herkulex::BROADCAST {
            self.servos.iter().map(|s| s.joint.id).collect()
        } else {
            self.servos
                .iter()
                .filter(|s| s.joint.id == p.id)
                .map(|s| s.joint.id)
                .collect()
        };
        match p.cmd {
            herkulex::cmd::STAT => {
                for id in ids {
                    let a = self.servo(id).map_or(0, |s| s.alarm);
                    // HerkuleX: input voltage 0x01, position limit 0x02, temperature 0x04, overload 0x10
                    let err = (a & 0x07) | if a & 0x20 != 0 { 0x10 } else { 0 };
                    out.extend(herkulex::encode(
                        id,
                        herkulex::cmd::STAT | herkulex::cmd::ACK,
                        &[err, 0x00],
                    ));
                }
            }
            herkulex::cmd::RAM_WRITE
                if p.data.len() >= 3 && p.data[0] == herkulex::ram::TORQUE_CONTROL =>
            {
                for id in ids {
                    self.set_torque(id, p.data[2] == herkulex::TORQUE_ON);
                }
            }
            herkulex::cmd::RAM_READ
                if p.data.len() >= 2
                    && p.data[0] == herkulex::ram::CALIBRATED_POSITION
                    && p.id != herkulex::BROADCAST =>
            {
                if let Some(s) = self.servo(p.id) {
                    let v = s.pos_raw.round() as u16;
                    out.extend(herkulex::encode(
                        p.id,
                        herkulex::cmd::RAM_READ | herkulex::cmd::ACK,
                        &[p.data[0], 2, v as u8, (v >> 8) as u8, 0x00, 0x00],
                    ));
                }
            }
            herkulex::cmd::I_JOG => {
                let mut batch = Vec::new();
                for c in p.data.chunks(5) {
                    if c.len() < 5 {
                        continue;
                    }
                    let raw = (c[0] as i32) | ((c[1] as i32) << 8);
                    let id = c[3];
                    let play_s = c[4].max(1) as f64 * herkulex::PLAY_TIME_UNIT.as_secs_f64();
                    let from = self.servo(id).map(|s| s.pos_raw).unwrap_or(raw as f64);
                    let speed = (raw as f64 - from).abs() / play_s;
                    if let Some(s) = self.servo(id) {
                        s.torque = true;
                    }
                    self.set_goal(id, raw, speed.max(1.0), &mut batch);
                }
                self.finish_batch(batch);
            }
            _ => {}
        }
        false
    }

    fn step_maestro(&mut self, out: &mut Vec<u8>) -> bool {
        let (cmd, used) = match maestro::decode(&self.input) {
            Ok(x) => x,
            Err(None) => return true,
            Err(Some(n)) => {
                self.input.drain(..n);
                self.log().bad_packets += 1;
                return false;
            }
        };
        self.input.drain(..used);
        self.log().packets += 1;
        match cmd {
            maestro::Command::SetSpeed { channel, speed } => {
                if let Some(s) = self.servo(channel) {
                    // 0.25 us per 10 ms in quarter-microseconds per second
                    s.speed_raw_s = if speed == 0 {
                        1e6
                    } else {
                        speed as f64 * 100.0
                    };
                }
            }
            maestro::Command::SetTarget { channel, target } => {
                if target == 0 {
                    self.set_torque(channel, false);
                } else {
                    let speed = self.servo(channel).map(|s| s.speed_raw_s).unwrap_or(1e6);
                    if let Some(s) = self.servo(channel) {
                        s.torque = true;
                    }
                    let mut batch = Vec::new();
                    self.set_goal(channel, target as i32, speed, &mut batch);
                    self.finish_batch(batch);
                }
            }
            maestro::Command::GetPosition { channel } => {
                let v = self
                    .servo(channel)
                    .map(|s| s.pos_raw.round() as u16)
                    .unwrap_or(0);
                out.extend([v as u8, (v >> 8) as u8]);
            }
            maestro::Command::GetErrors => out.extend([0, 0]),
        }
        false
    }
}

/// A running simulated Kaspar.
pub struct SimKaspar {
    /// The serial port path of each bus (the pseudo-terminal, or its link).
    pub ports: Vec<PathBuf>,
    links: Vec<PathBuf>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    log: Arc<Mutex<SimLog>>,
    body: BodyConfig,
    /// Joints moved by hand, waiting for their bus thread: (bus, id, raw position).
    hand: Arc<Mutex<Vec<(usize, u8, i32)>>>,
    powered: Arc<AtomicBool>,
    alarms: Arc<Mutex<Vec<(usize, u8, u8)>>>,
}

/// Where bus `i`'s link goes when the first bus's link is `link`: `link` itself, then `link-<bus name>`.
pub fn link_for(link: &Path, body: &BodyConfig, i: usize) -> PathBuf {
    if i == 0 {
        link.to_path_buf()
    } else {
        let mut s = link.as_os_str().to_owned();
        s.push(format!("-{}", body.buses[i].name));
        PathBuf::from(s)
    }
}

fn open_pty() -> anyhow::Result<(File, OwnedFd, PathBuf)> {
    let pty = nix::pty::openpty(None, None).context("opening a pseudo-terminal")?;
    // raw on the servo side too, so nothing is echoed or translated before the driver sets its own modes
    let mut t = nix::sys::termios::tcgetattr(&pty.slave).context("reading terminal modes")?;
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &t)
        .context("setting raw mode")?;
    let path = nix::unistd::ttyname(pty.slave.as_fd()).context("naming the pseudo-terminal")?;
    Ok((File::from(pty.master), pty.slave, path))
}

/// Whether a pseudo-terminal still has its server side (a simulator) open: its far end hung up otherwise.
/// A driver may still hold the terminal open while it retries the lost simulator; that does not count.
fn pty_has_a_server(pts: &Path) -> bool {
    use nix::fcntl::{OFlag, open};
    use nix::sys::stat::Mode;
    let Ok(fd) = open(
        pts,
        OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK,
        Mode::empty(),
    ) else {
        return false;
    };
    let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLOUT)];
    match poll(&mut fds, PollTimeout::ZERO) {
        Ok(_) => !fds[0]
            .revents()
            .is_some_and(|r| r.intersects(PollFlags::POLLHUP | PollFlags::POLLERR)),
        Err(_) => false,
    }
}

/// Makes room for a simulator's link at `link`: nothing there is fine; a link to a pseudo-terminal that is
/// gone or hung up (a simulator that was killed) is removed; anything else (a file, a device, a live simulator's link,
/// a link elsewhere) is refused and left alone.
pub fn clear_stale_link(link: &Path) -> anyhow::Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(link) else {
        return Ok(());
    };
    if !meta.file_type().is_symlink() {
        anyhow::bail!(
            "{} exists and is not a simulator's link: choose another --link path",
            link.display()
        );
    }
    let target = std::fs::read_link(link).with_context(|| format!("reading {}", link.display()))?;
    if !target.starts_with("/dev/pts") {
        anyhow::bail!(
            "{} is a link to {}, not a simulator's: choose another --link path",
            link.display(),
            target.display()
        );
    }
    if pty_has_a_server(&target) {
        anyhow::bail!(
            "{} is the link of a simulator that may still be running ({}): stop it, or choose another path",
            link.display(),
            target.display()
        );
    }
    std::fs::remove_file(link).with_context(|| format!("replacing {}", link.display()))
}

impl SimKaspar {
    /// The links made for the buses, removed when the simulator stops.
    pub fn links(&self) -> &[PathBuf] {
        &self.links
    }

    /// Starts the simulator for a body: one pseudo-terminal per bus, each served by its own thread. With
    /// `link`, bus paths are made symbolic links there (taking over only a dead simulator's link).
    pub fn start(body: &BodyConfig, link: Option<&Path>) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let log = Arc::new(Mutex::new(SimLog::default()));
        let hand = Arc::new(Mutex::new(Vec::new()));
        let powered = Arc::new(AtomicBool::new(true));
        let alarms = Arc::new(Mutex::new(Vec::new()));
        let started = Instant::now();
        let mut ports = Vec::new();
        let mut links = Vec::new();
        let mut threads = Vec::new();
        // the links are checked before any terminal of ours is opened (a new terminal may get the number a
        // dead simulator's link still names)
        if let Some(l) = link {
            for i in 0..body.buses.len() {
                clear_stale_link(&link_for(l, body, i))?;
            }
        }
        for (i, bus) in body.buses.iter().enumerate() {
            let (mut master, slave, path) = open_pty()?;
            let port = match link {
                Some(l) => {
                    let l = link_for(l, body, i);
                    std::os::unix::fs::symlink(&path, &l)
                        .with_context(|| format!("linking {}", l.display()))?;
                    links.push(l.clone());
                    l
                }
                None => path.clone(),
            };
            ports.push(port);
            let servos = body
                .joints
                .iter()
                .filter(|j| body.bus_of(j) == i)
                .map(SimServo::new)
                .collect();
            let mut sim = SimBus {
                index: i,
                protocol: bus.protocol,
                servos,
                input: Vec::new(),
                last: Instant::now(),
                started,
                log: log.clone(),
                hand: hand.clone(),
                powered: powered.clone(),
                was_powered: true,
                alarms: alarms.clone(),
            };
            let stop = stop.clone();
            threads.push(std::thread::spawn(move || {
                // the servo side keeps the terminal's own end open, so a driver can close and reopen it
                let _slave = slave;
                let mut buf = [0u8; 512];
                while !stop.load(Ordering::Relaxed) {
                    let ready = {
                        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
                        poll(&mut fds, PollTimeout::from(50u16)).unwrap_or(0)
                    };
                    if ready == 0 {
                        sim.follow_power();
                        sim.tick();
                        continue;
                    }
                    match master.read(&mut buf) {
                        Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                        // without power the bytes go nowhere
                        Ok(_) if !sim.follow_power() => sim.input.clear(),
                        Ok(n) => {
                            let answer = sim.handle(&buf[..n]);
                            if !answer.is_empty() && master.write_all(&answer).is_err() {
                                break;
                            }
                        }
                        // EIO while no driver holds the port open: wait for one
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                }
            }));
        }
        Ok(Self {
            ports,
            links,
            stop,
            threads,
            log,
            body: body.clone(),
            hand,
            powered,
            alarms,
        })
    }

    /// Makes a joint's servo raise alarms, or clears them with an empty list: it reports them as its protocol
    /// does (a Dynamixel 1.0 status error byte, the 2.0 alert bit and hardware error status, HerkuleX STAT),
    /// and an overheating servo reads hot.
    pub fn set_alarms(&self, joint: &str, alarms: &[crate::robot::bus::Alarm]) {
        use crate::robot::bus::Alarm;
        let b = &self.body;
        if let Some(j) = b.joint_index(joint).map(|i| &b.joints[i]) {
            let bits = alarms.iter().fold(0u8, |m, a| {
                m | match a {
                    Alarm::InputVoltage => 0x01,
                    Alarm::AngleLimit => 0x02,
                    Alarm::Overheating => 0x04,
                    Alarm::Overload => 0x20,
                }
            });
            self.alarms
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((b.bus_of(j), j.id, bits));
        }
    }

    /// Switches the servos' supply off or on (a switch in the supply line, a flat battery): without it the
    /// servos answer nothing and go limp; with it again they answer, still limp until told otherwise.
    pub fn set_powered(&self, on: bool) {
        self.powered.store(on, Ordering::SeqCst);
    }

    /// Moves a joint by hand, as a child moving Kaspar's arm does: it gives way only where its torque is off.
    pub fn move_by_hand(&self, joint: &str, degrees: f64) {
        let b = &self.body;
        if let Some(j) = b.joint_index(joint).map(|i| &b.joints[i]) {
            self.hand.lock().unwrap_or_else(|p| p.into_inner()).push((
                b.bus_of(j),
                j.id,
                j.model.degrees_to_raw(degrees),
            ));
        }
    }

    /// A copy of everything the servos were told so far.
    pub fn log(&self) -> SimLog {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    pub fn body(&self) -> &BodyConfig {
        &self.body
    }

    /// The body with its bus ports pointing at this simulator.
    pub fn body_on_ports(&self) -> BodyConfig {
        let mut b = self.body.clone();
        for (bus, port) in b.buses.iter_mut().zip(&self.ports) {
            bus.port = port.to_string_lossy().into_owned();
        }
        b
    }

    /// Which named pose a goal batch matches exactly (the raw goals of every joint of the pose), if any.
    pub fn pose_of(&self, bus: usize, batch: &[(u8, i32)]) -> Option<String> {
        let b = &self.body;
        b.poses.iter().find_map(|(name, pose)| {
            let expect: Vec<(u8, i32)> = pose
                .iter()
                .filter_map(|(j, deg)| {
                    let joint = &b.joints[b.joint_index(j)?];
                    (b.bus_of(joint) == bus).then(|| {
                        let deg = deg.clamp(joint.min_deg, joint.max_deg);
                        (joint.id, joint.model.degrees_to_raw(deg))
                    })
                })
                .collect();
            let mut got = batch.to_vec();
            let mut want = expect.clone();
            got.sort();
            want.sort();
            (!want.is_empty() && got == want).then(|| name.clone())
        })
    }

    /// Stops the threads and removes the links.
    pub fn shutdown(mut self) {
        self.stop_now();
    }

    fn stop_now(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        for l in self.links.drain(..) {
            let _ = std::fs::remove_file(l);
        }
    }
}

impl Drop for SimKaspar {
    fn drop(&mut self) {
        self.stop_now();
    }
}
