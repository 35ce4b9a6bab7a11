//! The simulated Dynamixel servos (Protocol 1.0: AX-12, MX-28; Protocol 2.0: XM430): ping, read, write and
//! sync write on the control table, with the manuals' defaults for the registers Kaspar and the usual tools use.

use super::{ServoEvent, SimBus, SimServo};
use crate::robot::body::{JointConfig, ServoModel};
use crate::robot::dynamixel;

/// A healthy servo's temperature and supply, as its registers report them.
const TEMPERATURE_C: u8 = 38;
const HOT_C: u8 = 75;
const SUPPLY_DECIVOLT: u8 = 120;
/// The X series' velocity limit register (address, length).
const VELOCITY_LIMIT: (u8, u8) = (44, 4);

/// The control table as the servo leaves the factory, for the registers that other tools read (the makers'
/// manuals), with the joint's id.
pub(super) fn control_table(joint: &JointConfig) -> Vec<u8> {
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
    let put = |regs: &mut Vec<u8>, addr: usize, len: usize, v: u32| {
        for k in 0..len {
            regs[addr + k] = (v >> (8 * k)) as u8;
        }
    };
    match joint.model {
        ServoModel::Ax12 | ServoModel::Mx28 => {
            let (lo, hi) = joint.model.raw_limits();
            regs[2] = 24; // firmware
            regs[3] = joint.id;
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
            regs[7] = joint.id;
            regs[8] = 1; // baud rate 57600
            regs[9] = 250; // return delay
            regs[11] = 3; // operating mode: position control
            regs[31] = 80; // temperature limit
            put(&mut regs, 32, 2, 160); // max voltage, 0.1 V
            put(&mut regs, 34, 2, 95); // min voltage
            put(&mut regs, VELOCITY_LIMIT.0 as usize, 4, 200); // velocity limit: 45.8 rpm
            put(&mut regs, 48, 4, 4095); // max position limit
            put(&mut regs, 52, 4, 0); // min position limit
            regs[63] = 52; // shutdown: overheating, electrical shock, overload
            regs[68] = 2; // status return level
        }
        _ => {}
    }
    regs
}

/// Shows a servo's alarms in its registers: temperature, supply and (2.0) the hardware error status.
pub(super) fn show_alarm(s: &mut SimServo) {
    let bits = s.alarm;
    let hot = bits & 0x04 != 0;
    if let Some(r) = s.joint.model.dxl_registers() {
        let (a, _) = r.voltage_temperature;
        let a = a as usize;
        let t = if hot { HOT_C } else { TEMPERATURE_C };
        if r.hardware_error.is_some() {
            s.regs[a] = SUPPLY_DECIVOLT;
            s.regs[a + 1] = 0;
            s.regs[a + 2] = t;
        } else {
            s.regs[a] = SUPPLY_DECIVOLT;
            s.regs[a + 1] = t;
        }
        if let Some(hw) = r.hardware_error {
            s.regs[hw as usize] = bits & 0x25;
        }
    }
}

/// A Sync Write's (start address, data length per servo, the servos' blocks), when its parameters hold them.
fn sync_write_header(v2: bool, params: &[u8]) -> Option<(usize, usize, &[u8])> {
    if v2 {
        (params.len() >= 4).then(|| {
            (
                params[0] as usize | (params[1] as usize) << 8,
                params[2] as usize | (params[3] as usize) << 8,
                &params[4..],
            )
        })
    } else {
        (params.len() >= 2).then(|| (params[0] as usize, params[1] as usize, &params[2..]))
    }
}

impl SimBus {
    /// The registers `addr..addr + len` of servo `id`, with its present position and Moving registers made
    /// current first.
    fn read_dxl(&mut self, id: u8, addr: usize, len: usize) -> Option<Vec<u8>> {
        let s = self.servo(id)?;
        if let Some(r) = s.joint.model.dxl_registers() {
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
        Some(s.regs[addr.min(end)..end].to_vec())
    }

    /// Handles one Dynamixel packet; returns true when more bytes are needed.
    pub(super) fn step_dxl(&mut self, v2: bool, out: &mut Vec<u8>) -> bool {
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
                if let Some(data) = self.read_dxl(p.id, addr, len) {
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
                let Some((addr, len, rest)) = sync_write_header(v2, &p.params) else {
                    return false;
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
        // 2.0: the profile velocity is capped by the velocity limit
        let top = if s.joint.model == ServoModel::Xm430 {
            read(&s.regs, VELOCITY_LIMIT).max(1)
        } else {
            top as i64
        };
        // 0 is no speed control: as fast as the servo goes (its largest speed)
        let speed_raw = match read(&s.regs, r.moving_speed) {
            0 => top as f64,
            v => v.min(top) as f64,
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
            let Some(s) = self.servo(id) else {
                return;
            };
            // a goal turns torque on on an AX-12 or MX-28; an X-series servo moves only with its torque on
            if s.joint.model == ServoModel::Xm430 && !s.torque {
                return;
            }
            s.torque = true;
            self.set_goal(id, goal as i32, speed, batch);
        }
    }
}
