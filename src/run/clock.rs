//! Where a session's time comes from: real time, optionally sped up (a paced run), or a virtual clock that
//! jumps from event to event (`--fast`). The speed factor is bounded ([`SPEED`]) and every conversion between
//! session and real time saturates, so no factor panics the clock.

use std::time::{Duration, Instant};

use crate::bounds::{self, Range};

/// Where time comes from.
pub trait Clock {
    /// Time since the session started.
    fn now(&self) -> Duration;
    /// Returns when `t` has come (at once for a virtual clock).
    fn wait_until(&mut self, t: Duration);
    /// Waits before retrying a lost part: real time passes even on a virtual clock, since the part comes back
    /// in real time.
    fn wait_retry(&mut self, t: Duration) {
        self.wait_until(t);
    }
    /// How often, in session time, the robot's health is checked while waiting (none for a virtual clock:
    /// nothing happens between its events).
    fn health_every(&self) -> Option<Duration> {
        None
    }
    /// How long to wait in real time for `t` to come (nothing for a virtual clock).
    fn real_wait(&self, t: Duration) -> Duration {
        let _ = t;
        Duration::ZERO
    }
    /// Real time passed while waiting for a person (a press from another module): a virtual clock moves on
    /// by as much, so that the recording's times stay true; a real clock saw it pass.
    fn waited(&mut self, real: Duration) {
        let _ = real;
    }
}

/// How often a lost part is retried.
pub const RETRY_EVERY: Duration = Duration::from_millis(250);

/// How often the robot's buses are checked while the session runs (real time).
pub const HEALTH_EVERY: Duration = Duration::from_secs(1);

/// A seed from the clock, for a session or a simulation given none (it is recorded or reported with it).
pub fn clock_seed() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64 % 1_000_000_000)
}

/// The wall clock's stopwatch for the reaction latency ([`crate::session::Session::with_stopwatch`]).
pub fn real_stopwatch() -> Box<dyn Fn() -> Duration + Send> {
    let start = Instant::now();
    Box::new(move || start.elapsed())
}

/// The speed factors of a paced session (`--speed`): a hundredth of live pace to a thousand times it.
pub const SPEED: Range = Range::new(0.01, 1000.0, "times live pace");

/// Real time, optionally sped up (`speed` 10 makes a 5 s motion take 0.5 s).
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    start: Instant,
    speed: f64,
}

impl RealClock {
    /// A clock at `speed` times live pace (within [`SPEED`]; live pace for a speed that is not a number
    /// above 0).
    pub fn new(speed: f64) -> Self {
        Self {
            start: Instant::now(),
            speed: if speed > 0.0 {
                speed.clamp(SPEED.min, SPEED.max)
            } else {
                1.0
            },
        }
    }

    /// The speed factor in use.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// How long `d` of session time takes in real time.
    pub fn real(&self, d: Duration) -> Duration {
        bounds::div(d, self.speed)
    }

    /// How much session time `d` of real time is.
    pub fn session(&self, d: Duration) -> Duration {
        bounds::mul(d, self.speed)
    }
}

impl Clock for RealClock {
    fn now(&self) -> Duration {
        self.session(self.start.elapsed())
    }

    fn wait_until(&mut self, t: Duration) {
        let now = self.now();
        if t > now {
            std::thread::sleep(self.real(t.checked_sub(now).unwrap()));
        }
    }

    fn health_every(&self) -> Option<Duration> {
        Some(self.session(HEALTH_EVERY))
    }

    fn real_wait(&self, t: Duration) -> Duration {
        self.real(t.saturating_sub(self.now()))
    }
}

/// Time that jumps to the next event: no waiting at all.
#[derive(Debug, Default)]
pub struct VirtualClock {
    now: Duration,
}

impl Clock for VirtualClock {
    fn now(&self) -> Duration {
        self.now
    }

    fn wait_until(&mut self, t: Duration) {
        self.now = self.now.max(t);
    }

    fn waited(&mut self, real: Duration) {
        self.now = self.now.saturating_add(real);
    }

    fn wait_retry(&mut self, t: Duration) {
        std::thread::sleep(RETRY_EVERY);
        self.wait_until(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A speed factor that is no speed (0, negative, NaN) is live pace, and one beyond [`SPEED`] is held to
    /// it: the clock's arithmetic never overflows (a speed of 1e308 used to panic in `mul_f64`).
    #[test]
    fn a_real_clock_takes_any_speed_without_a_panic() {
        for (speed, kept) in [
            (1e308, SPEED.max),
            (f64::INFINITY, SPEED.max),
            (1e-320, SPEED.min),
            (0.0, 1.0),
            (-0.0, 1.0),
            (-3.0, 1.0),
            (f64::NAN, 1.0),
            (4.0, 4.0),
        ] {
            let mut clock = RealClock::new(speed);
            assert_eq!(clock.speed(), kept, "{speed}");
            let now = clock.now();
            let _ = clock.health_every();
            let _ = clock.real_wait(Duration::MAX);
            clock.wait_until(now);
            assert!(clock.real(Duration::from_hours(1)) <= Duration::from_hours(100));
        }
    }
}
