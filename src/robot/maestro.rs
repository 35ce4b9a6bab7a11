//! The Pololu Maestro serial protocol, written by hand: its commands are two to a few bytes each, simpler than
//! any crate's abstraction of it. The driver uses four of them in the compact protocol: Set Target
//! `84 ch lo7 hi7` (quarter-microseconds; 0 stops the pulses, which is the RC servo's "torque off"), Set Speed
//! `87 ch lo7 hi7`, Get Position `90 ch` (answer: low, high byte) and Get Errors `A1` (answer: two bytes), as
//! in Pololu's Maestro user's guide. The decoder reads every servo command of the guide, in the compact form
//! and in the Pololu form (`AA device command&7F ...`), for the simulated controller.

use std::io::{Read, Write};

use serialport::SerialPort;

use crate::robot::bus::{Alarm, BusError, RawGoal, ServoBus, ServoHealth};

pub const SET_TARGET: u8 = 0x84;
pub const SET_SPEED: u8 = 0x87;
pub const SET_ACCELERATION: u8 = 0x89;
pub const GET_POSITION: u8 = 0x90;
pub const GET_MOVING_STATE: u8 = 0x93;
pub const SET_MULTIPLE_TARGETS: u8 = 0x9F;
pub const GET_ERRORS: u8 = 0xA1;
pub const GO_HOME: u8 = 0xA2;
pub const STOP_SCRIPT: u8 = 0xA4;
pub const GET_SCRIPT_STATUS: u8 = 0xAE;
/// The first byte of a command in the Pololu protocol, followed by the device number.
pub const POLOLU: u8 = 0xAA;
/// A Maestro's device number as it leaves the factory.
pub const DEFAULT_DEVICE: u8 = 12;

/// Get Errors bits (the guide's "Errors" section).
pub mod error {
    pub const SERIAL_SIGNAL: u16 = 1 << 0;
    pub const SERIAL_OVERRUN: u16 = 1 << 1;
    pub const SERIAL_BUFFER_FULL: u16 = 1 << 2;
    pub const SERIAL_CRC: u16 = 1 << 3;
    pub const SERIAL_PROTOCOL: u16 = 1 << 4;
    pub const SERIAL_TIMEOUT: u16 = 1 << 5;
}

/// Whether a Get Position answer says where an RC servo is: 0 means the channel sends no pulses, and an RC
/// servo without pulses tells nothing of where it stands (a hand or gravity may have moved it).
pub fn position_known(raw: i32) -> bool {
    raw != 0
}

/// The motion-timing rule of an RC servo on a Maestro: Set Speed limits how fast the pulse changes from the
/// pulse the channel sends now, so a move is at most its speed from wherever the controller is. But the first
/// target of a channel without pulses (after power-up, a stop, a controller that came back) is applied at
/// once: the servo goes there as fast as it can. The driver therefore sends a channel's first pulse where the
/// servo stood when its pulses stopped ([`along_move`] of its last move at that moment; its rest pose at the
/// start), the nearest to where it stands that anyone knows, and moves on from there at the speed limit.
pub fn first_pulse_deg(where_pulses_stopped_deg: f64) -> f64 {
    where_pulses_stopped_deg
}

/// Where a pulse moving at a constant speed from `from_deg` to `to_deg` in `seconds` is after `moved_s`.
pub fn along_move(from_deg: f64, to_deg: f64, moved_s: f64, seconds: f64) -> f64 {
    if !(seconds.is_finite() && seconds > 0.0) || moved_s >= seconds {
        return to_deg;
    }
    let share = (moved_s / seconds).clamp(0.0, 1.0);
    from_deg + (to_deg - from_deg) * share
}

/// The names of the Get Errors bits that are set (the guide's "Errors" section), joined.
pub fn describe_errors(bits: u16) -> String {
    const NAMES: [&str; 9] = [
        "serial signal error",
        "serial overrun error",
        "serial buffer full",
        "serial CRC error",
        "serial protocol error",
        "serial timeout",
        "script stack error",
        "script call stack error",
        "script program counter error",
    ];
    let named: Vec<&str> = NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| bits & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect();
    if named.is_empty() {
        format!("0x{bits:04X}")
    } else {
        named.join(", ")
    }
}

pub fn set_target(channel: u8, quarter_us: u16) -> [u8; 4] {
    [
        SET_TARGET,
        channel,
        (quarter_us & 0x7F) as u8,
        ((quarter_us >> 7) & 0x7F) as u8,
    ]
}

pub fn set_speed(channel: u8, speed: u16) -> [u8; 4] {
    [
        SET_SPEED,
        channel,
        (speed & 0x7F) as u8,
        ((speed >> 7) & 0x7F) as u8,
    ]
}

pub fn get_position(channel: u8) -> [u8; 2] {
    [GET_POSITION, channel]
}

/// A command as the controller reads it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    SetTarget {
        channel: u8,
        target: u16,
    },
    /// Targets for `targets.len()` channels from `first` on (Mini Maestro 12, 18 and 24).
    SetMultipleTargets {
        first: u8,
        targets: Vec<u16>,
    },
    SetSpeed {
        channel: u8,
        speed: u16,
    },
    SetAcceleration {
        channel: u8,
        acceleration: u16,
    },
    GetPosition {
        channel: u8,
    },
    GetMovingState,
    GetErrors,
    GoHome,
    StopScript,
    GetScriptStatus,
}

/// A command and the device it is for: `None` in the compact protocol (every Maestro on the line), the
/// device number in the Pololu protocol.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub device: Option<u8>,
    pub command: Command,
}

/// The number of bytes after the command byte, or None for a byte that is not a command. Set Multiple Targets
/// needs its count byte first: `Some(None)`.
fn data_len(command: u8, rest: &[u8]) -> Option<Option<usize>> {
    Some(Some(match command {
        SET_TARGET | SET_SPEED | SET_ACCELERATION => 3,
        GET_POSITION => 1,
        GET_MOVING_STATE | GET_ERRORS | GO_HOME | STOP_SCRIPT | GET_SCRIPT_STATUS => 0,
        SET_MULTIPLE_TARGETS => match rest.first() {
            Some(&n) if n & 0x80 == 0 => 2 + 2 * n as usize,
            // a count with its top bit set is not a data byte: the decoder drops the command
            Some(_) => 1,
            None => return Some(None),
        },
        _ => return None,
    }))
}

/// Finds a command at the start of `buf`: `Ok((frame, used))`, `Err(None)` for more bytes, `Err(Some(n))`
/// to drop `n` bytes (a data byte without a command, an unknown command, or a command cut short by the next
/// command byte: the controller's "serial protocol error").
pub fn decode(buf: &[u8]) -> Result<(Frame, usize), Option<usize>> {
    let Some(&first) = buf.first() else {
        return Err(None);
    };
    let (device, at) = if first == POLOLU {
        match buf.get(1) {
            None => return Err(None),
            Some(&d) if d & 0x80 != 0 => return Err(Some(1)),
            Some(&d) => (Some(d), 2),
        }
    } else {
        (None, 0)
    };
    let Some(&raw) = buf.get(at) else {
        return Err(None);
    };
    // the Pololu protocol sends the command with its top bit cleared; a set top bit there is a new command
    let command = match device {
        Some(_) if raw & 0x80 != 0 => return Err(Some(at)),
        Some(_) => raw | 0x80,
        None => raw,
    };
    let rest = &buf[at + 1..];
    let len = match data_len(command, rest) {
        None => return Err(Some(at.max(1))),
        Some(None) => return Err(None),
        Some(Some(n)) => n,
    };
    if rest.len() < len {
        // a command byte inside the data ends the command early
        return match rest.iter().position(|b| b & 0x80 != 0) {
            Some(i) => Err(Some(at + 1 + i)),
            None => Err(None),
        };
    }
    if let Some(i) = rest[..len].iter().position(|b| b & 0x80 != 0) {
        return Err(Some(at + 1 + i));
    }
    let word = |i: usize| rest[i] as u16 | (rest[i + 1] as u16) << 7;
    let command = match command {
        SET_TARGET => Command::SetTarget {
            channel: rest[0],
            target: word(1),
        },
        SET_SPEED => Command::SetSpeed {
            channel: rest[0],
            speed: word(1),
        },
        SET_ACCELERATION => Command::SetAcceleration {
            channel: rest[0],
            acceleration: word(1),
        },
        SET_MULTIPLE_TARGETS => Command::SetMultipleTargets {
            first: rest[1],
            targets: (0..rest[0] as usize).map(|k| word(2 + 2 * k)).collect(),
        },
        GET_POSITION => Command::GetPosition { channel: rest[0] },
        GET_MOVING_STATE => Command::GetMovingState,
        GET_ERRORS => Command::GetErrors,
        GO_HOME => Command::GoHome,
        STOP_SCRIPT => Command::StopScript,
        _ => Command::GetScriptStatus,
    };
    Ok((Frame { device, command }, at + 1 + len))
}

/// The host side over the Maestro's command port.
pub struct MaestroBus {
    port: Box<dyn SerialPort>,
}

impl MaestroBus {
    pub fn new(port: Box<dyn SerialPort>) -> Self {
        Self { port }
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        self.port
            .write_all(bytes)
            .and_then(|()| self.port.flush())
            .map_err(BusError::from)
    }

    fn read2(&mut self, id: u8) -> Result<[u8; 2], BusError> {
        let mut answer = [0u8; 2];
        let mut got = 0;
        while got < 2 {
            match self.port.read(&mut answer[got..]) {
                Ok(0) => return Err(BusError::port("the port closed")),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    return Err(BusError::NoAnswer(id, "timed out".into()));
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(answer)
    }
}

impl ServoBus for MaestroBus {
    /// The controller answers for all its channels: a ping asks for the channel's position.
    fn ping(&mut self, id: u8) -> Result<bool, BusError> {
        match self.read_position(id) {
            // the request's own bytes came back: an echoing line, or by chance a position of that value; Get
            // Errors (one byte out, two back) tells them apart
            Ok(raw) if (raw as u16).to_le_bytes() == get_position(id) => {
                let _ = self.port.clear(serialport::ClearBuffer::Input);
                self.send(&[GET_ERRORS])?;
                match self.read2(id) {
                    Ok(a) if a != [GET_ERRORS, GET_ERRORS] => Ok(true),
                    Ok(_) | Err(BusError::NoAnswer(..)) => Ok(false),
                    Err(e) => Err(e),
                }
            }
            Ok(_) => Ok(true),
            Err(BusError::NoAnswer(..)) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// The channel answers its position, and the controller's error register is read (Get Errors, which
    /// also clears it): a fault on the line or a command it could not take is reported as the channel's
    /// alarm, so the health check shows it like a servo's.
    fn health(&mut self, id: u8) -> Result<ServoHealth, BusError> {
        if !self.ping(id)? {
            return Err(BusError::NoAnswer(id, "no answer to Get Position".into()));
        }
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.send(&[GET_ERRORS])?;
        let bits = u16::from_le_bytes(self.read2(id)?);
        Ok(ServoHealth {
            alarms: if bits == 0 {
                Vec::new()
            } else {
                vec![Alarm::Controller(bits)]
            },
            ..ServoHealth::default()
        })
    }

    fn read_position(&mut self, id: u8) -> Result<i32, BusError> {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.send(&get_position(id))?;
        let a = self.read2(id)?;
        Ok(a[0] as i32 | (a[1] as i32) << 8)
    }

    fn write_goals(&mut self, goals: &[RawGoal]) -> Result<(), BusError> {
        let mut bytes = Vec::with_capacity(goals.len() * 8);
        for g in goals {
            bytes.extend_from_slice(&set_speed(g.id, g.speed.min(0x3FFF) as u16));
            bytes.extend_from_slice(&set_target(g.id, g.position.clamp(0, 0x3FFF) as u16));
        }
        self.send(&bytes)
    }

    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        if on {
            return Ok(()); // pulses start again with the next target
        }
        let bytes: Vec<u8> = ids.iter().flat_map(|&id| set_target(id, 0)).collect();
        self.send(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Examples of Pololu's Maestro guide
    #[test]
    fn commands() {
        // channel 0 to 1500 us (6000 quarter-microseconds)
        assert_eq!(set_target(0, 6000), [0x84, 0x00, 0x70, 0x2E]);
        // speed 140 on channel 1
        assert_eq!(set_speed(1, 140), [0x87, 0x01, 0x0C, 0x01]);
        assert_eq!(get_position(2), [0x90, 0x02]);
        let compact = |command| Frame {
            device: None,
            command,
        };
        assert_eq!(
            decode(&[0x84, 0x00, 0x70, 0x2E]),
            Ok((
                compact(Command::SetTarget {
                    channel: 0,
                    target: 6000
                }),
                4
            ))
        );
        assert_eq!(decode(&[0x84, 0x00]), Err(None));
        assert_eq!(decode(&[0x2E, 0x84]), Err(Some(1)));
        assert_eq!(decode(&[GET_ERRORS]), Ok((compact(Command::GetErrors), 1)));
        // the guide's Pololu-protocol example: device 12, channel 0 to 1500 us
        assert_eq!(
            decode(&[0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E]),
            Ok((
                Frame {
                    device: Some(12),
                    command: Command::SetTarget {
                        channel: 0,
                        target: 6000
                    }
                },
                6
            ))
        );
        // the guide's Set Multiple Targets example: channel 3 to 1500 us and channel 4 to 1750 us
        assert_eq!(
            decode(&[0x9F, 0x02, 0x03, 0x70, 0x2E, 0x58, 0x36]),
            Ok((
                compact(Command::SetMultipleTargets {
                    first: 3,
                    targets: vec![6000, 7000]
                }),
                7
            ))
        );
        // acceleration 4 on channel 5, the moving state, go home
        assert_eq!(
            decode(&[0x89, 0x05, 0x04, 0x00]),
            Ok((
                compact(Command::SetAcceleration {
                    channel: 5,
                    acceleration: 4
                }),
                4
            ))
        );
        assert_eq!(decode(&[0x93]), Ok((compact(Command::GetMovingState), 1)));
        assert_eq!(decode(&[0xA2]), Ok((compact(Command::GoHome), 1)));
        // a command cut short by the next one: drop up to the next command byte
        assert_eq!(decode(&[0x84, 0x01, 0x90, 0x01]), Err(Some(2)));
        assert_eq!(decode(&[0xAA, 0x0C, 0x84, 0x01]), Err(Some(2)));
        assert_eq!(decode(&[0x9F]), Err(None));
        assert_eq!(decode(&[0x9F, 0x02, 0x03, 0x70]), Err(None));
    }
}
