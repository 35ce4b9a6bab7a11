//! HerkuleX DRS-0101/0201 serial protocol, written by hand: no maintained Rust crate speaks it. Packets are
//! `FF FF SIZE ID CMD CS1 CS2 DATA..` with SIZE the whole packet's length, `CS1 = (SIZE ^ ID ^ CMD ^ DATA..) &
//! 0xFE` and `CS2 = !CS1 & 0xFE` (Dongbu/DST Robot manual). Answers carry the command plus 0x40 and end with
//! the two status bytes. Positions are written with I_JOG, which gives each servo its own play time, so each
//! joint keeps its own speed limit.

use std::io::{Read, Write};
use std::time::Duration;

use serialport::SerialPort;

use crate::robot::bus::{Alarm, BusError, RawGoal, ServoBus, ServoHealth};

pub const BROADCAST: u8 = 0xFE;

pub mod cmd {
    pub const EEP_WRITE: u8 = 0x01;
    pub const EEP_READ: u8 = 0x02;
    pub const RAM_WRITE: u8 = 0x03;
    pub const RAM_READ: u8 = 0x04;
    pub const I_JOG: u8 = 0x05;
    pub const S_JOG: u8 = 0x06;
    pub const STAT: u8 = 0x07;
    pub const ROLLBACK: u8 = 0x08;
    pub const REBOOT: u8 = 0x09;
    /// Added to a command in its answer.
    pub const ACK: u8 = 0x40;
}

/// RAM registers used here.
pub mod ram {
    /// Torque control: 0x60 on, 0x40 brake, 0x00 free.
    /// Status error and status detail: latched until written 0.
    pub const STATUS_ERROR: u8 = 48;
    pub const TORQUE_CONTROL: u8 = 52;
    pub const CALIBRATED_POSITION: u8 = 58;
}

pub const TORQUE_ON: u8 = 0x60;
pub const TORQUE_FREE: u8 = 0x00;
/// I_JOG "SET" byte: position control with the green LED.
pub const JOG_SET_GREEN: u8 = 0x04;
/// The play-time unit of a JOG command.
pub const PLAY_TIME_UNIT: Duration = Duration::from_micros(11_200);

/// A move planned for a HerkuleX servo, which is given a play time rather than a speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayTime {
    /// The play time in [`PLAY_TIME_UNIT`]s (1 to 255).
    pub units: u32,
    /// How long the move takes, seconds.
    pub seconds: f64,
    /// Where the move ends: the target, or short of it when the longest play time cannot reach it.
    pub reach_deg: f64,
}

/// The motion-timing rule of a HerkuleX servo. A JOG gives the servo a time to reach its goal from wherever it
/// is, so the speed it moves at depends on where it stands: the time is never shorter than `speed` (deg/s)
/// allows from the farthest point the servo may be at (`span`, the lowest and highest degrees its motions
/// under way cover; one step of its resolution added, since what it reports is rounded to a step). A move
/// longer than the longest play time (255 units) goes as far towards `target` as that time allows from the
/// farthest point, never past the target. `from` is the last goal. Every input must be finite, `speed` and
/// `step_deg` positive.
pub fn plan_move(from: f64, span: (f64, f64), target: f64, speed: f64, step_deg: f64) -> PlayTime {
    let (lo, hi) = span;
    let unit = PLAY_TIME_UNIT.as_secs_f64();
    let farthest = |to: f64| (to - lo).abs().max((to - hi).abs()) + step_deg;
    let seconds = farthest(target) / speed;
    let units = (seconds / unit).ceil().max(1.0);
    if units <= 255.0 {
        return PlayTime {
            units: units as u32,
            seconds,
            reach_deg: target,
        };
    }
    let reach = speed * 255.0 * unit;
    let behind = (from - lo).abs().max((from - hi).abs()) + step_deg;
    let go = (reach - behind).clamp(0.0, (target - from).abs());
    PlayTime {
        units: 255,
        seconds: 255.0 * unit,
        reach_deg: from + (target - from).signum() * go,
    }
}

pub fn checksums(size: u8, id: u8, cmd: u8, data: &[u8]) -> (u8, u8) {
    let x = data.iter().fold(size ^ id ^ cmd, |a, b| a ^ b);
    let cs1 = x & 0xFE;
    (cs1, !cs1 & 0xFE)
}

pub fn encode(id: u8, cmd: u8, data: &[u8]) -> Vec<u8> {
    let size = (7 + data.len()) as u8;
    let (cs1, cs2) = checksums(size, id, cmd, data);
    let mut p = vec![0xFF, 0xFF, size, id, cmd, cs1, cs2];
    p.extend_from_slice(data);
    p
}

/// A decoded packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    pub id: u8,
    pub cmd: u8,
    pub data: Vec<u8>,
}

/// Finds a packet at the start of `buf`: `Ok((packet, bytes used))`, `Err(None)` for more bytes, or
/// `Err(Some(n))` to drop `n` bytes of garbage.
pub fn decode(buf: &[u8]) -> Result<(Packet, usize), Option<usize>> {
    match buf.windows(2).position(|w| w == [0xFF, 0xFF]) {
        Some(0) => {}
        Some(n) => return Err(Some(n)),
        None if buf.len() > 1 => return Err(Some(buf.len() - 1)),
        None => return Err(None),
    }
    if buf.get(2) == Some(&0xFF) {
        return Err(Some(1));
    }
    if buf.len() < 7 {
        return Err(None);
    }
    let size = buf[2] as usize;
    if !(7..=223).contains(&size) {
        return Err(Some(2));
    }
    if buf.len() < size {
        return Err(None);
    }
    let data = &buf[7..size];
    let (cs1, cs2) = checksums(buf[2], buf[3], buf[4], data);
    if (cs1, cs2) != (buf[5], buf[6]) {
        return Err(Some(2));
    }
    Ok((
        Packet {
            id: buf[3],
            cmd: buf[4],
            data: data.to_vec(),
        },
        size,
    ))
}

/// The host side over a serial port.
pub struct HerkulexBus {
    port: Box<dyn SerialPort>,
    buf: Vec<u8>,
}

impl HerkulexBus {
    pub fn new(port: Box<dyn SerialPort>) -> Self {
        Self {
            port,
            buf: Vec::new(),
        }
    }

    fn send(&mut self, packet: &[u8]) -> Result<(), BusError> {
        self.port
            .write_all(packet)
            .and_then(|()| self.port.flush())
            .map_err(BusError::from)
    }

    /// Waits for the answer of `id` to `cmd`.
    fn answer(&mut self, id: u8, cmd: u8) -> Result<Packet, BusError> {
        self.buf.clear();
        let mut chunk = [0u8; 64];
        loop {
            match decode(&self.buf) {
                Ok((p, used)) => {
                    self.buf.drain(..used);
                    if p.id == id && p.cmd == cmd | cmd::ACK {
                        return Ok(p);
                    }
                }
                Err(Some(n)) => {
                    self.buf.drain(..n);
                }
                Err(None) => match self.port.read(&mut chunk) {
                    Ok(0) => return Err(BusError::port("the port closed")),
                    Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                        return Err(BusError::NoAnswer(id, "timed out".into()));
                    }
                    Err(e) => return Err(e.into()),
                },
            }
        }
    }
}

impl ServoBus for HerkulexBus {
    /// STAT: the status error byte (input voltage 0x01, position limit 0x02, temperature 0x04, overload 0x10).
    /// Temperature and voltage are raw ADC values in RAM on the DRS-0101; they are not read.
    fn health(&mut self, id: u8) -> Result<ServoHealth, BusError> {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.send(&encode(id, cmd::STAT, &[]))?;
        let p = self.answer(id, cmd::STAT)?;
        let err = p.data.first().copied().unwrap_or(0);
        Ok(ServoHealth {
            alarms: Alarm::from_bits(err, [0x01, 0x02, 0x04, 0x10]),
            ..ServoHealth::default()
        })
    }

    fn ping(&mut self, id: u8) -> Result<bool, BusError> {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.send(&encode(id, cmd::STAT, &[]))?;
        match self.answer(id, cmd::STAT) {
            Ok(_) => Ok(true),
            Err(BusError::NoAnswer(..)) => Ok(false),
            Err(e) => Err(e),
        }
    }

    fn read_position(&mut self, id: u8) -> Result<i32, BusError> {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.send(&encode(id, cmd::RAM_READ, &[ram::CALIBRATED_POSITION, 2]))?;
        let p = self.answer(id, cmd::RAM_READ)?;
        // address, length, LSB, MSB, status error, status detail
        if p.data.len() < 4 {
            return Err(BusError::NoAnswer(id, "short answer".into()));
        }
        Ok((((p.data[3] as i32) & 0x03) << 8) | p.data[2] as i32)
    }

    fn write_goals(&mut self, goals: &[RawGoal]) -> Result<(), BusError> {
        if goals.is_empty() {
            return Ok(());
        }
        let mut data = Vec::with_capacity(goals.len() * 5);
        for g in goals {
            let pos = g.position.clamp(0, 1023) as u16;
            data.extend_from_slice(&[
                pos as u8,
                (pos >> 8) as u8,
                JOG_SET_GREEN,
                g.id,
                g.speed.clamp(1, 255) as u8,
            ]);
        }
        self.send(&encode(BROADCAST, cmd::I_JOG, &data))
    }

    /// Torque on first clears the servo's latched status error (RAM 48-49): a servo whose error is in its
    /// torque policy keeps its torque free until then. If the fault is still there (still too hot), the
    /// servo raises it again at once and stays free, which the next health check reports.
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        let value = if on { TORQUE_ON } else { TORQUE_FREE };
        for &id in ids {
            if on {
                self.send(&encode(id, cmd::RAM_WRITE, &[ram::STATUS_ERROR, 2, 0, 0]))?;
            }
            self.send(&encode(
                id,
                cmd::RAM_WRITE,
                &[ram::TORQUE_CONTROL, 1, value],
            ))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::hex;

    // Examples of the HerkuleX manual
    #[test]
    fn requests() {
        assert_eq!(encode(0xFD, cmd::REBOOT, &[]), hex("FF FF 07 FD 09 F2 0C"));
        assert_eq!(encode(0xFE, cmd::STAT, &[]), hex("FF FF 07 FE 07 FE 00"));
        assert_eq!(
            encode(0xFD, cmd::RAM_WRITE, &[ram::TORQUE_CONTROL, 1, TORQUE_ON]),
            hex("FF FF 0A FD 03 A0 5E 34 01 60")
        );
        // LED on (green): RAM 53
        assert_eq!(
            encode(0xFD, cmd::RAM_WRITE, &[0x35, 0x01, 0x01]),
            hex("FF FF 0A FD 03 C0 3E 35 01 01")
        );
        // read the calibrated position
        assert_eq!(
            encode(0xFD, cmd::RAM_READ, &[ram::CALIBRATED_POSITION, 2]),
            hex("FF FF 09 FD 04 C8 36 3A 02")
        );
        // I_JOG to 542 (10 degrees) with the blue LED, play time 60
        assert_eq!(
            encode(0xFD, cmd::I_JOG, &hex("1E 02 08 FD 3C")),
            hex("FF FF 0C FD 05 20 DE 1E 02 08 FD 3C")
        );
    }

    #[test]
    fn a_play_time_is_long_enough_from_the_farthest_point_the_servo_may_be_at() {
        let step = 0.325;
        // at rest at 0: 30 degrees at 60 deg/s take half a second and one step more
        let p = plan_move(0.0, (0.0, 0.0), 30.0, 60.0, step);
        assert_eq!(p.reach_deg, 30.0);
        assert!((p.seconds - (30.0 + step) / 60.0).abs() < 1e-12);
        assert_eq!(p.units, ((30.0 + step) / 60.0 / 0.0112f64).ceil() as u32);
        // still on its way from -40: the time counts from -40
        let q = plan_move(0.0, (-40.0, 0.0), 30.0, 60.0, step);
        assert!(q.seconds > p.seconds);
        assert!(70.0 / (q.units as f64 * 0.0112) <= 60.0);
        // too far for 255 units (2.856 s) at 10 deg/s: stops short, in the right direction
        let r = plan_move(0.0, (0.0, 0.0), 100.0, 10.0, step);
        assert_eq!(r.units, 255);
        assert!(r.reach_deg > 0.0 && r.reach_deg < 100.0);
        assert!((r.reach_deg + step) / r.seconds <= 10.0 + 1e-9);
    }

    #[test]
    fn answers() {
        // position answers at 10 and 90 degrees
        let (p, n) = decode(&hex("FF FF 0D FD 44 B2 4C 3A 02 1F 62 00 42")).unwrap();
        assert_eq!((p.id, p.cmd, n), (0xFD, cmd::RAM_READ | cmd::ACK, 13));
        assert_eq!(p.data, hex("3A 02 1F 62 00 42"));
        assert_eq!(
            encode(0xFD, cmd::RAM_READ | cmd::ACK, &hex("3A 02 13 63 00 42")),
            hex("FF FF 0D FD 44 BE 40 3A 02 13 63 00 42")
        );
        assert_eq!(
            decode(&hex("FF FF 0D FD 44 B2 4D 3A 02 1F 62 00 42")),
            Err(Some(2))
        );
        assert_eq!(decode(&hex("FF FF 0D FD 44")), Err(None));
        assert_eq!(decode(&hex("00 FF FF")), Err(Some(1)));
    }
}
