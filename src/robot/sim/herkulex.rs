//! The simulated HerkuleX DRS-0101: the EEP and RAM register maps of the Dongbu/DST Robot manual with their
//! factory defaults, and the commands a host sends: EEP_WRITE/EEP_READ, RAM_WRITE/RAM_READ of any register,
//! I_JOG and S_JOG, STAT, ROLLBACK and REBOOT. As on the servo:
//!
//! - the ACK policy (RAM 1, factory 1) decides what is answered: 0 only STAT, 1 also the reads, 2 everything;
//!   a broadcast is never answered except by STAT;
//! - a JOG moves the servo only while its torque is on (RAM 52 = 0x60); the play time (11.2 ms units) sets the
//!   speed, and a goal outside the position limits (RAM 20-23) stops at the limit and raises "exceed allowed
//!   POT limit";
//! - the status error (RAM 48) latches until a host writes 0 to it; an error named in the torque policy (RAM 3,
//!   factory 0x35: voltage, temperature, overload, driver fault) frees the torque, and torque cannot be turned
//!   on again while it stands;
//! - a bad checksum, an unknown command or a register out of the map sets "invalid packet" with its detail bit.
//!
//! The simulator keeps the servo's id: a write to the ID register is refused as out of range, so a tool
//! pointed at the simulated Kaspar cannot renumber its joints. The temperature (RAM 55) is in the servo's own
//! ADC units; it reads below the limit (RAM 5) while healthy and above it while overheating.

use super::{SimBus, SimServo};
use crate::robot::herkulex::{self, cmd};

/// The length of the EEP map (0..=53) and of the RAM map (0..=72).
pub(super) const EEP_LEN: usize = 54;
pub(super) const RAM_LEN: usize = 73;
/// RAM 0..=47 is the working copy of EEP 6..=53.
const EEP_COPY_FROM: usize = 6;
const EEP_COPIED: usize = EEP_LEN - EEP_COPY_FROM;

/// RAM addresses.
pub(super) mod ram {
    pub const ID: usize = 0;
    pub const ACK_POLICY: usize = 1;
    pub const TORQUE_POLICY: usize = 3;
    pub const MAX_TEMPERATURE: usize = 5;
    pub const MIN_VOLTAGE: usize = 6;
    pub const MIN_POSITION: usize = 20;
    pub const MAX_POSITION: usize = 22;
    pub const INPOSITION_MARGIN: usize = 44;
    pub const STATUS_ERROR: usize = 48;
    pub const STATUS_DETAIL: usize = 49;
    pub const TORQUE_CONTROL: usize = 52;
    pub const VOLTAGE: usize = 54;
    pub const TEMPERATURE: usize = 55;
    pub const CALIBRATED_POSITION: usize = 58;
    pub const ABSOLUTE_POSITION: usize = 60;
    pub const ABSOLUTE_GOAL_POSITION: usize = 68;
    /// The first register a host cannot write (the measurements).
    pub const READ_ONLY_FROM: usize = 54;
}

/// Status error bits (RAM 48).
pub(super) mod error {
    pub const INPUT_VOLTAGE: u8 = 0x01;
    pub const POT_LIMIT: u8 = 0x02;
    pub const TEMPERATURE: u8 = 0x04;
    pub const INVALID_PACKET: u8 = 0x08;
    pub const OVERLOAD: u8 = 0x10;
}

/// Status detail bits (RAM 49).
pub(super) mod detail {
    pub const MOVING: u8 = 0x01;
    pub const INPOSITION: u8 = 0x02;
    pub const CHECKSUM: u8 = 0x04;
    pub const UNKNOWN_COMMAND: u8 = 0x08;
    pub const EXCEED_REG_RANGE: u8 = 0x10;
    pub const GARBAGE: u8 = 0x20;
    pub const MOTOR_ON: u8 = 0x40;
    /// The bits the servo keeps until they are cleared; the others follow its state.
    pub const LATCHED: u8 = CHECKSUM | UNKNOWN_COMMAND | EXCEED_REG_RANGE | GARBAGE;
}

/// The supply in the servo's units (0.074 V): 7.4 V.
const SUPPLY_RAW: u8 = 100;

/// The EEP map as a DRS-0101 leaves the factory (the manual's register table), with `id`.
pub(super) fn factory_eep(id: u8) -> Vec<u8> {
    let mut e = vec![0u8; EEP_LEN];
    let put2 = |e: &mut Vec<u8>, a: usize, v: u16| {
        e[a] = v as u8;
        e[a + 1] = (v >> 8) as u8;
    };
    e[0] = 0x01; // model: DRS-0101
    e[1] = 0x01;
    e[2] = 0x01; // firmware version
    e[3] = 0x00;
    e[4] = 0x10; // baud rate: 115200
    e[6] = id;
    e[7] = 0x01; // ACK policy: answer reads
    e[8] = 0x7F; // alarm LED policy
    e[9] = 0x35; // torque policy: voltage, temperature, overload, driver fault free the torque
    e[11] = 0xDF; // max temperature
    e[12] = 0x5B; // min voltage (6.7 V)
    e[13] = 0x89; // max voltage (10.1 V)
    e[14] = 0x19; // acceleration ratio
    e[15] = 0x2D; // max acceleration time
    put2(&mut e, 22, 0x03FF); // max PWM
    put2(&mut e, 24, 0x03FE); // overload PWM threshold
    put2(&mut e, 26, 0x0015); // min position
    put2(&mut e, 28, 0x03EA); // max position
    put2(&mut e, 30, 0x01B8); // position Kp
    put2(&mut e, 32, 0x1F40); // position Kd
    e[44] = 0x2D; // LED blink period
    e[45] = 0x2D; // ADC fault check period
    e[46] = 0x12; // packet garbage check period
    e[47] = 0x1B; // stop detection period
    e[48] = 0x96; // overload detection period
    e[49] = 0x03; // stop threshold
    e[50] = 0x03; // inposition margin
    e
}

/// The RAM map after power-up or REBOOT: the copy of the EEP, torque free, no errors.
pub(super) fn ram_from(eep: &[u8]) -> Vec<u8> {
    let mut r = vec![0u8; RAM_LEN];
    r[..EEP_COPIED].copy_from_slice(&eep[EEP_COPY_FROM..EEP_LEN]);
    r[ram::VOLTAGE] = SUPPLY_RAW;
    r
}

fn get2(r: &[u8], a: usize) -> u16 {
    r[a] as u16 | (r[a + 1] as u16) << 8
}

fn put2(r: &mut [u8], a: usize, v: u16) {
    r[a] = v as u8;
    r[a + 1] = (v >> 8) as u8;
}

/// Shows the simulator's alarms in the RAM map: they latch in the status error, read in the voltage and
/// temperature, and free the torque as the torque policy says.
pub(super) fn show_alarm(s: &mut SimServo) {
    let a = s.alarm;
    let r = &mut s.regs;
    let mut err = 0;
    if a & 0x01 != 0 {
        err |= error::INPUT_VOLTAGE;
    }
    if a & 0x02 != 0 {
        err |= error::POT_LIMIT;
    }
    if a & 0x04 != 0 {
        err |= error::TEMPERATURE;
    }
    if a & 0x20 != 0 {
        err |= error::OVERLOAD;
    }
    r[ram::STATUS_ERROR] |= err;
    // an input-voltage alarm reads 1.5 V below the lowest permitted supply
    r[ram::VOLTAGE] = if a & 0x01 != 0 {
        r[ram::MIN_VOLTAGE].saturating_sub(20)
    } else {
        SUPPLY_RAW
    };
    let limit = r[ram::MAX_TEMPERATURE];
    r[ram::TEMPERATURE] = if a & 0x04 != 0 {
        limit.saturating_add(2)
    } else {
        limit.saturating_sub(0x40)
    };
    if r[ram::STATUS_ERROR] & r[ram::TORQUE_POLICY] != 0 {
        r[ram::TORQUE_CONTROL] = 0;
        s.torque = false;
        s.goal_raw = s.pos_raw;
    }
}

/// Brings the measured registers up to date: positions, goal, the moving, in-position and motor-on bits.
fn refresh(s: &mut SimServo) {
    let pos = s.pos_raw.round().clamp(0.0, 1023.0) as u16;
    let moving = s.moving();
    let margin = s.regs[ram::INPOSITION_MARGIN] as f64;
    let inposition = (s.goal_raw - s.pos_raw).abs() <= margin.max(0.5);
    let r = &mut s.regs;
    put2(r, ram::CALIBRATED_POSITION, pos);
    put2(r, ram::ABSOLUTE_POSITION, pos);
    put2(
        r,
        ram::ABSOLUTE_GOAL_POSITION,
        s.goal_raw.round().clamp(0.0, 1023.0) as u16,
    );
    let mut d = r[ram::STATUS_DETAIL] & detail::LATCHED;
    if moving {
        d |= detail::MOVING;
    }
    if inposition {
        d |= detail::INPOSITION;
    }
    if s.torque {
        d |= detail::MOTOR_ON;
    }
    r[ram::STATUS_DETAIL] = d;
}

/// Marks a packet the servo could not take: invalid packet, with the reason in the detail.
fn invalid(s: &mut SimServo, why: u8) {
    s.regs[ram::STATUS_ERROR] |= error::INVALID_PACKET;
    s.regs[ram::STATUS_DETAIL] |= why;
}

impl SimBus {
    /// Handles one HerkuleX packet; returns true when more bytes are needed.
    pub(super) fn step_herkulex(&mut self, out: &mut Vec<u8>) -> bool {
        let (p, used) = match herkulex::decode(&self.input) {
            Ok(x) => x,
            Err(None) => return true,
            Err(Some(n)) => {
                // a whole packet with a bad checksum is seen by the servo it names
                if self.input.len() >= 7 && self.input[..2] == [0xFF, 0xFF] {
                    let id = self.input[3];
                    if let Some(s) = self.servo(id) {
                        invalid(s, detail::CHECKSUM);
                    }
                }
                self.input.drain(..n);
                self.log().bad_packets += 1;
                return false;
            }
        };
        self.input.drain(..used);
        self.log().packets += 1;
        let broadcast = p.id == herkulex::BROADCAST;
        let ids: Vec<u8> = self
            .servos
            .iter()
            .filter(|s| broadcast || s.joint.id == p.id)
            .map(|s| s.joint.id)
            .collect();
        if p.cmd == cmd::I_JOG || p.cmd == cmd::S_JOG {
            self.herkulex_jog(&p);
        }
        for id in ids {
            // the policy in force when the packet arrived
            let Some(policy) = self.servo(id).map(|s| s.regs[ram::ACK_POLICY]) else {
                continue;
            };
            let Some(reply) = self.herkulex_command(id, &p) else {
                continue;
            };
            let Some(s) = self.servo(id) else {
                continue;
            };
            let answers = match p.cmd {
                cmd::STAT => true,
                cmd::EEP_READ | cmd::RAM_READ => policy >= 1 && !broadcast,
                _ => policy >= 2 && !broadcast,
            };
            if answers {
                refresh(s);
                let mut data = reply;
                data.push(s.regs[ram::STATUS_ERROR]);
                data.push(s.regs[ram::STATUS_DETAIL]);
                out.extend(herkulex::encode(id, p.cmd | cmd::ACK, &data));
            }
        }
        false
    }

    /// What servo `id` does with a packet; returns the data of its answer (before the two status bytes).
    fn herkulex_command(&mut self, id: u8, p: &herkulex::Packet) -> Option<Vec<u8>> {
        let mut torque_change = None;
        let s = self.servo(id)?;
        let reply = match p.cmd {
            cmd::STAT | cmd::I_JOG | cmd::S_JOG => Vec::new(),
            cmd::EEP_READ | cmd::RAM_READ => {
                refresh(s);
                let (&addr, &len) = (p.data.first()?, p.data.get(1)?);
                let map = if p.cmd == cmd::EEP_READ {
                    &s.eep
                } else {
                    &s.regs
                };
                let (a, n) = (addr as usize, len as usize);
                if a + n > map.len() || n == 0 {
                    invalid(s, detail::EXCEED_REG_RANGE);
                    vec![addr, 0]
                } else {
                    let mut d = vec![addr, len];
                    d.extend_from_slice(&map[a..a + n]);
                    d
                }
            }
            cmd::EEP_WRITE | cmd::RAM_WRITE => {
                let (&addr, &len) = (p.data.first()?, p.data.get(1)?);
                let (a, n) = (addr as usize, len as usize);
                let values = &p.data[2..];
                let eep = p.cmd == cmd::EEP_WRITE;
                let (size, id_at, writable_to) = if eep {
                    (EEP_LEN, EEP_COPY_FROM, EEP_LEN)
                } else {
                    (RAM_LEN, ram::ID, ram::READ_ONLY_FROM)
                };
                let model_info = eep && a < EEP_COPY_FROM;
                if values.len() != n
                    || n == 0
                    || a + n > writable_to.min(size)
                    || (a..a + n).contains(&id_at)
                    || model_info
                {
                    invalid(s, detail::EXCEED_REG_RANGE);
                } else if eep {
                    s.eep[a..a + n].copy_from_slice(values);
                } else {
                    s.regs[a..a + n].copy_from_slice(values);
                    if (a..a + n).contains(&ram::TORQUE_CONTROL) {
                        // 0x60 drives the motor; brake (0x40) and free (0x00) do not
                        let on = s.regs[ram::TORQUE_CONTROL] == herkulex::TORQUE_ON;
                        // torque stays free while an error of the torque policy stands
                        let blocked = s.regs[ram::STATUS_ERROR] & s.regs[ram::TORQUE_POLICY] != 0;
                        if on && blocked {
                            s.regs[ram::TORQUE_CONTROL] = 0;
                        } else {
                            torque_change = Some(on);
                        }
                    }
                    if (a..a + n).contains(&ram::STATUS_ERROR) {
                        // clearing the errors: the alarms still present come back at once
                        let alarm = s.alarm;
                        s.regs[ram::STATUS_DETAIL] &= !detail::LATCHED;
                        s.set_alarm(alarm);
                    }
                }
                Vec::new()
            }
            cmd::REBOOT => {
                s.regs = ram_from(&s.eep);
                let alarm = s.alarm;
                s.set_alarm(alarm);
                torque_change = Some(false);
                Vec::new()
            }
            cmd::ROLLBACK => {
                let keep_id = s.eep[EEP_COPY_FROM];
                let keep_baud = s.eep[4];
                s.eep = factory_eep(keep_id);
                if p.data.get(1) == Some(&1) {
                    s.eep[4] = keep_baud;
                }
                Vec::new()
            }
            _ => {
                invalid(s, detail::UNKNOWN_COMMAND);
                return None;
            }
        };
        if let Some(on) = torque_change {
            self.set_torque(id, on);
        }
        Some(reply)
    }

    /// I_JOG (each servo its own play time) and S_JOG (one play time for all): position goals, taken only by
    /// servos whose torque is on.
    fn herkulex_jog(&mut self, p: &herkulex::Packet) {
        // (position, SET, id, play time)
        let jogs: Vec<(u16, u8, u8, u8)> = if p.cmd == cmd::I_JOG {
            p.data
                .chunks_exact(5)
                .map(|c| (c[0] as u16 | (c[1] as u16) << 8, c[2], c[3], c[4]))
                .collect()
        } else {
            let Some((&play, rest)) = p.data.split_first() else {
                return;
            };
            rest.chunks_exact(4)
                .map(|c| (c[0] as u16 | (c[1] as u16) << 8, c[2], c[3], play))
                .collect()
        };
        let mut batch = Vec::new();
        for (pos, set, id, play) in jogs {
            // SET: bit 0 stop, bit 1 speed (wheel) mode, bit 5 "no action"
            let Some(s) = self.servo(id) else {
                continue;
            };
            if set & 0x20 != 0 || !s.torque {
                continue;
            }
            if set & 0x03 != 0 {
                // stop here (the wheel mode is not a mode Kaspar's joints are used in: held as a stop)
                s.goal_raw = s.pos_raw;
                continue;
            }
            let lo = get2(&s.regs, ram::MIN_POSITION) as i32;
            let hi = get2(&s.regs, ram::MAX_POSITION) as i32;
            let raw = (pos & 0x7FFF) as i32;
            let goal = raw.clamp(lo.min(hi), hi.max(lo));
            if goal != raw {
                s.regs[ram::STATUS_ERROR] |= error::POT_LIMIT;
            }
            let play_s = play.max(1) as f64 * herkulex::PLAY_TIME_UNIT.as_secs_f64();
            let speed = (goal as f64 - s.pos_raw).abs() / play_s;
            // the log keeps what was asked, so a goal beyond a joint's range shows as asked
            self.set_goal(id, raw, speed.max(1.0), &mut batch);
            if let Some(s) = self.servo(id) {
                s.goal_raw = goal as f64;
            }
        }
        self.finish_batch(batch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::body::BodyConfig;
    use crate::robot::herkulex::{BROADCAST, TORQUE_ON, decode, encode};
    use std::time::Duration;

    fn kaspar3() -> SimBus {
        let body = BodyConfig::kaspar_3().unwrap();
        SimBus::model(&body, 0)
    }

    /// The one answer to a request, decoded.
    fn ask(bus: &mut SimBus, id: u8, command: u8, data: &[u8]) -> Option<herkulex::Packet> {
        let out = bus.answer(&encode(id, command, data));
        if out.is_empty() {
            return None;
        }
        let (p, used) = decode(&out).expect("a whole answer");
        assert_eq!(used, out.len(), "one answer");
        Some(p)
    }

    fn read_ram(bus: &mut SimBus, id: u8, addr: usize, len: u8) -> Vec<u8> {
        let p = ask(bus, id, cmd::RAM_READ, &[addr as u8, len]).expect("an answer to a read");
        assert_eq!(p.cmd, cmd::RAM_READ | cmd::ACK);
        p.data[2..2 + len as usize].to_vec()
    }

    #[test]
    fn registers_read_the_manuals_factory_defaults() {
        let mut bus = kaspar3();
        let p = ask(&mut bus, 2, cmd::EEP_READ, &[0, 2]).unwrap();
        assert_eq!(&p.data[..4], &[0, 2, 0x01, 0x01], "model DRS-0101");
        let p = ask(&mut bus, 2, cmd::EEP_READ, &[4, 1]).unwrap();
        assert_eq!(p.data[2], 0x10, "115200 baud");
        let p = ask(&mut bus, 2, cmd::EEP_READ, &[6, 4]).unwrap();
        assert_eq!(
            &p.data[2..6],
            &[2, 0x01, 0x7F, 0x35],
            "id, ACK policy, alarm LED, torque policy"
        );
        // RAM holds the working copy: limits 21..1002, inposition margin 3
        assert_eq!(
            read_ram(&mut bus, 2, ram::MIN_POSITION, 4),
            [0x15, 0, 0xEA, 0x03]
        );
        assert_eq!(read_ram(&mut bus, 2, ram::INPOSITION_MARGIN, 1), [3]);
        assert_eq!(read_ram(&mut bus, 2, ram::VOLTAGE, 1), [SUPPLY_RAW]);
        // torque free at power-up, no errors
        assert_eq!(read_ram(&mut bus, 2, ram::TORQUE_CONTROL, 1), [0]);
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_eq!(stat.data[0], 0);
        assert_eq!(stat.data[1] & detail::MOTOR_ON, 0);
    }

    #[test]
    fn the_ack_policy_decides_what_is_answered() {
        let mut bus = kaspar3();
        let torque_on = [ram::TORQUE_CONTROL as u8, 1, TORQUE_ON];
        // factory policy 1: reads and STAT answer, writes do not
        assert!(ask(&mut bus, 2, cmd::RAM_WRITE, &torque_on).is_none());
        assert!(ask(&mut bus, 2, cmd::RAM_READ, &[ram::TORQUE_CONTROL as u8, 1]).is_some());
        // policy 2: a write is answered with the status
        assert!(ask(&mut bus, 2, cmd::RAM_WRITE, &[ram::ACK_POLICY as u8, 1, 2]).is_none());
        let p = ask(&mut bus, 2, cmd::RAM_WRITE, &torque_on).unwrap();
        assert_eq!(p.cmd, cmd::RAM_WRITE | cmd::ACK);
        assert_ne!(p.data[1] & detail::MOTOR_ON, 0);
        // policy 0: only STAT
        assert!(ask(&mut bus, 2, cmd::RAM_WRITE, &[ram::ACK_POLICY as u8, 1, 0]).is_some());
        assert!(ask(&mut bus, 2, cmd::RAM_READ, &[ram::TORQUE_CONTROL as u8, 1]).is_none());
        assert!(ask(&mut bus, 2, cmd::STAT, &[]).is_some());
        // a broadcast read is never answered
        assert!(
            bus.answer(&encode(BROADCAST, cmd::RAM_READ, &[0, 1]))
                .is_empty()
        );
    }

    #[test]
    fn a_jog_moves_only_with_torque_on_and_stops_at_the_position_limits() {
        let mut bus = kaspar3();
        bus.freeze();
        let jog = |pos: u16, play: u8| [pos as u8, (pos >> 8) as u8, 0x04, 2, play];
        // torque free: the jog is ignored
        bus.answer(&encode(BROADCAST, cmd::I_JOG, &jog(600, 10)));
        bus.run_for(Duration::from_millis(500));
        let at = u16::from_le_bytes(
            read_ram(&mut bus, 2, ram::CALIBRATED_POSITION, 2)
                .try_into()
                .unwrap(),
        );
        assert_eq!(at, 512);
        // torque on: 88 steps in 10 x 11.2 ms
        bus.answer(&encode(
            2,
            cmd::RAM_WRITE,
            &[ram::TORQUE_CONTROL as u8, 1, TORQUE_ON],
        ));
        bus.answer(&encode(BROADCAST, cmd::I_JOG, &jog(600, 10)));
        bus.run_for(Duration::from_millis(56));
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_ne!(stat.data[1] & detail::MOVING, 0, "half way: moving");
        let at = u16::from_le_bytes(
            read_ram(&mut bus, 2, ram::CALIBRATED_POSITION, 2)
                .try_into()
                .unwrap(),
        );
        assert!((550..=562).contains(&at), "half way at {at}");
        bus.run_for(Duration::from_millis(100));
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_eq!(
            stat.data[1] & (detail::MOVING | detail::INPOSITION),
            detail::INPOSITION
        );
        // S_JOG beyond the max position (1002): stops there and says so
        bus.answer(&encode(BROADCAST, cmd::S_JOG, &[20, 0x10, 0x04, 0x04, 2]));
        bus.run_for(Duration::from_secs(1));
        let at = u16::from_le_bytes(
            read_ram(&mut bus, 2, ram::CALIBRATED_POSITION, 2)
                .try_into()
                .unwrap(),
        );
        assert_eq!(at, 1002);
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_ne!(stat.data[0] & error::POT_LIMIT, 0);
    }

    #[test]
    fn errors_latch_free_the_torque_and_clear_when_written_zero() {
        let mut bus = kaspar3();
        let on = [ram::TORQUE_CONTROL as u8, 1, TORQUE_ON];
        bus.answer(&encode(2, cmd::RAM_WRITE, &on));
        // overheating: in the torque policy, so the torque goes free
        bus.servo(2).unwrap().set_alarm(0x04);
        assert_eq!(read_ram(&mut bus, 2, ram::TORQUE_CONTROL, 1), [0]);
        let t = read_ram(&mut bus, 2, ram::TEMPERATURE, 1)[0];
        assert!(t > 0xDF, "reads above the limit: {t:#x}");
        // torque on is refused while the error stands
        bus.answer(&encode(2, cmd::RAM_WRITE, &on));
        assert_eq!(read_ram(&mut bus, 2, ram::TORQUE_CONTROL, 1), [0]);
        // cooled down, the error still latched until it is cleared
        bus.servo(2).unwrap().set_alarm(0);
        assert_ne!(
            ask(&mut bus, 2, cmd::STAT, &[]).unwrap().data[0] & error::TEMPERATURE,
            0
        );
        bus.answer(&encode(
            2,
            cmd::RAM_WRITE,
            &[ram::STATUS_ERROR as u8, 2, 0, 0],
        ));
        assert_eq!(ask(&mut bus, 2, cmd::STAT, &[]).unwrap().data[0], 0);
        bus.answer(&encode(2, cmd::RAM_WRITE, &on));
        assert_eq!(read_ram(&mut bus, 2, ram::TORQUE_CONTROL, 1), [TORQUE_ON]);
    }

    #[test]
    fn bad_packets_and_registers_are_reported_not_obeyed() {
        let mut bus = kaspar3();
        // a register beyond the map
        let p = ask(&mut bus, 2, cmd::RAM_READ, &[80, 2]).unwrap();
        assert_ne!(p.data[p.data.len() - 2] & error::INVALID_PACKET, 0);
        assert_ne!(p.data[p.data.len() - 1] & detail::EXCEED_REG_RANGE, 0);
        // the id cannot be rewritten
        bus.answer(&encode(2, cmd::RAM_WRITE, &[ram::ID as u8, 1, 9]));
        bus.answer(&encode(2, cmd::EEP_WRITE, &[6, 1, 9]));
        assert!(ask(&mut bus, 9, cmd::STAT, &[]).is_none());
        assert_eq!(read_ram(&mut bus, 2, ram::ID, 1), [2]);
        // a bad checksum: nothing done, the servo says so
        let mut bad = encode(
            2,
            cmd::RAM_WRITE,
            &[ram::TORQUE_CONTROL as u8, 1, TORQUE_ON],
        );
        bad[5] ^= 0x02;
        assert!(bus.answer(&bad).is_empty());
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_ne!(stat.data[1] & detail::CHECKSUM, 0);
        assert_eq!(read_ram(&mut bus, 2, ram::TORQUE_CONTROL, 1), [0]);
        // an unknown command
        assert!(ask(&mut bus, 2, 0x0C, &[]).is_none());
        let stat = ask(&mut bus, 2, cmd::STAT, &[]).unwrap();
        assert_ne!(stat.data[1] & detail::UNKNOWN_COMMAND, 0);
        // REBOOT: the RAM from the EEP, errors gone, torque free; ROLLBACK: the factory EEP
        bus.answer(&encode(
            2,
            cmd::EEP_WRITE,
            &[ram::INPOSITION_MARGIN as u8 + 6, 1, 7],
        ));
        bus.answer(&encode(2, cmd::REBOOT, &[]));
        assert_eq!(ask(&mut bus, 2, cmd::STAT, &[]).unwrap().data[0], 0);
        assert_eq!(read_ram(&mut bus, 2, ram::INPOSITION_MARGIN, 1), [7]);
        bus.answer(&encode(2, cmd::ROLLBACK, &[1, 1]));
        bus.answer(&encode(2, cmd::REBOOT, &[]));
        assert_eq!(read_ram(&mut bus, 2, ram::INPOSITION_MARGIN, 1), [3]);
    }
}
