//! The Pololu Maestro compact protocol, written by hand: it is four commands of two to four bytes, simpler than
//! any crate's abstraction of it. Set Target `84 ch lo7 hi7` (quarter-microseconds; 0 stops the pulses, which is
//! the RC servo's "torque off"), Set Speed `87 ch lo7 hi7`, Get Position `90 ch` (answer: low, high byte) and
//! Get Errors `A1` (answer: two bytes), as in Pololu's Maestro user's guide.

use std::io::{Read, Write};

use serialport::SerialPort;

use crate::robot::bus::{BusError, RawGoal, ServoBus};

pub const SET_TARGET: u8 = 0x84;
pub const SET_SPEED: u8 = 0x87;
pub const GET_POSITION: u8 = 0x90;
pub const GET_ERRORS: u8 = 0xA1;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    SetTarget { channel: u8, target: u16 },
    SetSpeed { channel: u8, speed: u16 },
    GetPosition { channel: u8 },
    GetErrors,
}

/// Finds a command at the start of `buf`: `Ok((command, used))`, `Err(None)` for more bytes, `Err(Some(n))`
/// to drop `n` bytes (a data byte without a command, or an unknown command).
pub fn decode(buf: &[u8]) -> Result<(Command, usize), Option<usize>> {
    let Some(&first) = buf.first() else {
        return Err(None);
    };
    let need = match first {
        SET_TARGET | SET_SPEED => 4,
        GET_POSITION => 2,
        GET_ERRORS => 1,
        _ => return Err(Some(1)),
    };
    if buf.len() < need {
        return Err(None);
    }
    if buf[1..need].iter().any(|b| b & 0x80 != 0) {
        return Err(Some(1));
    }
    let word = |i: usize| buf[i] as u16 | (buf[i + 1] as u16) << 7;
    let cmd = match first {
        SET_TARGET => Command::SetTarget {
            channel: buf[1],
            target: word(2),
        },
        SET_SPEED => Command::SetSpeed {
            channel: buf[1],
            speed: word(2),
        },
        GET_POSITION => Command::GetPosition { channel: buf[1] },
        _ => Command::GetErrors,
    };
    Ok((cmd, need))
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
            .and_then(|_| self.port.flush())
            .map_err(|e| BusError::Io(e.to_string()))
    }

    fn read2(&mut self, id: u8) -> Result<[u8; 2], BusError> {
        let mut answer = [0u8; 2];
        let mut got = 0;
        while got < 2 {
            match self.port.read(&mut answer[got..]) {
                Ok(0) => return Err(BusError::Io("the port closed".into())),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    return Err(BusError::NoAnswer(id, "timed out".into()));
                }
                Err(e) => return Err(BusError::Io(e.to_string())),
            }
        }
        Ok(answer)
    }
}

impl ServoBus for MaestroBus {
    /// The controller answers for all its channels: a ping asks for the channel's position.
    fn ping(&mut self, id: u8) -> Result<bool, BusError> {
        match self.read_position(id) {
            Ok(_) => Ok(true),
            Err(BusError::NoAnswer(..)) => Ok(false),
            Err(e) => Err(e),
        }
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
        assert_eq!(
            decode(&[0x84, 0x00, 0x70, 0x2E]),
            Ok((
                Command::SetTarget {
                    channel: 0,
                    target: 6000
                },
                4
            ))
        );
        assert_eq!(decode(&[0x84, 0x00]), Err(None));
        assert_eq!(decode(&[0x2E, 0x84]), Err(Some(1)));
        assert_eq!(decode(&[GET_ERRORS]), Ok((Command::GetErrors, 1)));
    }
}
