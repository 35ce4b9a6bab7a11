//! The simulated Pololu Mini Maestro (Kaspar's RC servos: eyes, lids, brows), as its user's guide describes
//! it, in the compact and the Pololu protocol (device number 12, as from the factory):
//!
//! - every channel starts off (no pulses, as the factory's "off" home mode has it) and reads position 0 while
//!   off: an RC servo tells nothing of where it is;
//! - Set Target clamps to the channel's range; the simulated controller's channel ranges are the joints'
//!   ranges of the body file, as a lab sets them in the Maestro Control Center. Target 0 stops the pulses;
//! - speed is in 0.25 us per 10 ms, acceleration in 0.25 us per 10 ms per 80 ms; 0 means no limit. A change
//!   applies to the move under way;
//! - Set Multiple Targets, Get Moving State, Go Home (every channel off), Stop Script and Get Script Status
//!   (no script: stopped) are answered as on the Mini Maestro;
//! - a malformed command or a channel the controller does not have sets the serial protocol error bit, which
//!   Get Errors reports and clears. The Mini SSC protocol (0xFF) is not simulated and counts as malformed.

use super::{SimBus, SimServo};
use crate::robot::maestro::{self, Command, error};

/// A channel's speed and acceleration units, in quarter-microseconds per second (and per second squared).
const SPEED_UNIT: f64 = 100.0;
const ACCELERATION_UNIT: f64 = 1250.0;
/// "No limit": faster than any RC servo turns.
const UNLIMITED: f64 = 1e6;

/// The channel's range in quarter-microseconds: the joint's range.
fn range(s: &SimServo) -> (u16, u16) {
    let j = &s.joint;
    let a = j.model.degrees_to_raw(j.min_deg);
    let b = j.model.degrees_to_raw(j.max_deg);
    (a.min(b).max(0) as u16, a.max(b).max(0) as u16)
}

impl SimBus {
    /// Handles one Maestro command; returns true when more bytes are needed.
    pub(super) fn step_maestro(&mut self, out: &mut Vec<u8>) -> bool {
        let (frame, used) = match maestro::decode(&self.input) {
            Ok(x) => x,
            Err(None) => return true,
            Err(Some(n)) => {
                self.input.drain(..n);
                self.log().bad_packets += 1;
                self.maestro_errors |= error::SERIAL_PROTOCOL;
                return false;
            }
        };
        self.input.drain(..used);
        self.log().packets += 1;
        if frame.device.is_some_and(|d| d != maestro::DEFAULT_DEVICE) {
            return false; // for another controller on the line
        }
        match frame.command {
            Command::SetSpeed { channel, speed } => match self.servo(channel) {
                Some(s) => {
                    s.speed_raw_s = if speed == 0 {
                        UNLIMITED
                    } else {
                        speed as f64 * SPEED_UNIT
                    };
                }
                None => self.maestro_errors |= error::SERIAL_PROTOCOL,
            },
            Command::SetAcceleration {
                channel,
                acceleration,
            } => match self.servo(channel) {
                Some(s) => s.accel_raw_s2 = (acceleration.min(255)) as f64 * ACCELERATION_UNIT,
                None => self.maestro_errors |= error::SERIAL_PROTOCOL,
            },
            Command::SetTarget { channel, target } => {
                let mut batch = Vec::new();
                self.maestro_target(channel, target, &mut batch);
                self.finish_batch(batch);
            }
            Command::SetMultipleTargets { first, targets } => {
                let mut batch = Vec::new();
                for (k, target) in targets.into_iter().enumerate() {
                    let channel = first.saturating_add(k as u8);
                    self.maestro_target(channel, target, &mut batch);
                }
                self.finish_batch(batch);
            }
            Command::GetPosition { channel } => match self.servo(channel) {
                Some(s) => {
                    let v = if s.torque {
                        s.pos_raw.round() as u16
                    } else {
                        0
                    };
                    out.extend(v.to_le_bytes());
                }
                None => self.maestro_errors |= error::SERIAL_PROTOCOL,
            },
            Command::GetMovingState => {
                let moving = self.servos.iter().any(super::SimServo::moving);
                out.push(moving as u8);
            }
            Command::GetErrors => {
                out.extend(self.maestro_errors.to_le_bytes());
                self.maestro_errors = 0;
            }
            Command::GoHome => {
                let channels: Vec<u8> = self.servos.iter().map(|s| s.joint.id).collect();
                for c in channels {
                    self.set_torque(c, false);
                }
            }
            Command::StopScript => {}
            Command::GetScriptStatus => out.push(1),
        }
        false
    }

    /// Set Target on one channel: 0 stops its pulses, anything else is clamped to the channel's range.
    fn maestro_target(&mut self, channel: u8, target: u16, batch: &mut Vec<(u8, i32)>) {
        let Some(s) = self.servo(channel) else {
            self.maestro_errors |= error::SERIAL_PROTOCOL;
            return;
        };
        if target == 0 {
            self.set_torque(channel, false);
            return;
        }
        if s.speed_raw_s == 0.0 {
            s.speed_raw_s = UNLIMITED;
        }
        let (lo, hi) = range(s);
        let speed = s.speed_raw_s;
        let started = !s.torque;
        s.torque = true;
        if started {
            // the first pulse puts the servo where it is told at once (it has no speed to start from)
            s.pos_raw = target.clamp(lo, hi) as f64;
        }
        // the log keeps what was asked, so a target beyond a joint's range shows as asked
        self.set_goal(channel, target as i32, speed, batch);
        if let Some(s) = self.servo(channel) {
            s.goal_raw = target.clamp(lo, hi) as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::body::BodyConfig;
    use crate::robot::maestro::{get_position, set_speed, set_target};
    use std::time::Duration;

    fn eyes() -> SimBus {
        let body = BodyConfig::kaspar_3().unwrap();
        let mut bus = SimBus::model(&body, 1);
        bus.freeze();
        bus
    }

    fn position(bus: &mut SimBus, channel: u8) -> u16 {
        let a = bus.answer(&get_position(channel));
        u16::from_le_bytes([a[0], a[1]])
    }

    fn errors(bus: &mut SimBus) -> u16 {
        let a = bus.answer(&[maestro::GET_ERRORS]);
        u16::from_le_bytes([a[0], a[1]])
    }

    #[test]
    fn channels_start_off_and_read_zero_until_a_target() {
        let mut bus = eyes();
        assert_eq!(position(&mut bus, 0), 0);
        bus.answer(&set_target(0, 6000));
        assert_eq!(position(&mut bus, 0), 6000);
        bus.answer(&set_target(0, 0));
        assert_eq!(position(&mut bus, 0), 0);
    }

    #[test]
    fn speed_and_acceleration_limit_the_move_and_change_it_under_way() {
        let mut bus = eyes();
        bus.answer(&set_target(0, 6000));
        // speed 10: 1000 quarter-us a second
        bus.answer(&set_speed(0, 10));
        bus.answer(&set_target(0, 6400));
        bus.run_for(Duration::from_millis(200));
        assert_eq!(position(&mut bus, 0), 6200);
        assert_eq!(bus.answer(&[maestro::GET_MOVING_STATE]), [1]);
        // speed 0 under way: no limit, there at once
        bus.answer(&set_speed(0, 0));
        bus.run_for(Duration::from_millis(20));
        assert_eq!(position(&mut bus, 0), 6400);
        assert_eq!(bus.answer(&[maestro::GET_MOVING_STATE]), [0]);
        // acceleration 1 (1250 quarter-us/s^2) and no speed limit: 0.2 s gives about 25 quarter-us
        bus.answer(&[maestro::SET_ACCELERATION, 0, 1, 0]);
        bus.answer(&set_target(0, 5600));
        bus.run_for(Duration::from_millis(200));
        let moved = 6400 - position(&mut bus, 0);
        assert!((20..=32).contains(&moved), "moved {moved}");
    }

    #[test]
    fn targets_are_clamped_to_the_channels_range() {
        let mut bus = eyes();
        // EYES_LR: -25..25 degrees
        let (lo, hi) = range(bus.servo(0).unwrap());
        bus.answer(&set_target(0, 9000));
        assert_eq!(position(&mut bus, 0), hi);
        bus.answer(&set_target(0, 3000));
        bus.run_for(Duration::from_secs(1));
        assert_eq!(position(&mut bus, 0), lo);
        assert_eq!(
            bus.log().out_of_range.len(),
            2,
            "both asked for beyond the range"
        );
    }

    #[test]
    fn the_pololu_protocol_multiple_targets_go_home_and_errors() {
        let mut bus = eyes();
        // device 12 answers, device 13 does not
        bus.answer(&[0xAA, 12, 0x04, 1, 0x70, 0x2E]);
        assert_eq!(position(&mut bus, 1), 6000);
        bus.answer(&[0xAA, 13, 0x04, 1, 0x00, 0x30]);
        assert_eq!(position(&mut bus, 1), 6000);
        assert!(bus.answer(&[0xAA, 13, 0x10, 1]).is_empty());
        // channels 2 and 3 at once
        bus.answer(&[0x9F, 2, 2, 0x70, 0x2E, 0x70, 0x2E]);
        assert_eq!((position(&mut bus, 2), position(&mut bus, 3)), (6000, 6000));
        // go home: every channel off
        bus.answer(&[maestro::GO_HOME]);
        assert_eq!(position(&mut bus, 1), 0);
        assert_eq!(errors(&mut bus), 0);
        // a data byte without a command, a channel the controller does not have
        bus.answer(&[0x12]);
        assert_eq!(errors(&mut bus), error::SERIAL_PROTOCOL);
        assert_eq!(errors(&mut bus), 0, "read and cleared");
        bus.answer(&set_target(40, 6000));
        assert_eq!(errors(&mut bus), error::SERIAL_PROTOCOL);
        assert_eq!(bus.answer(&[maestro::GET_SCRIPT_STATUS]), [1]);
    }
}
