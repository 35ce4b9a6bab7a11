//! The stop latch: the one gate in front of the servos, shared by the session and the stop path that works
//! without it.
//!
//! Modelled on an emergency stop (ISO 13850, IEC 60204-1) as far as software can be one: engaging it wins over
//! everything and needs nobody's cooperation; it stays engaged until a person releases it; releasing it starts
//! nothing, it only permits a restart, which is its own later action ([`StopLatch::open`]). While the latch is
//! not open, [`crate::robot::Robot`] refuses every goal and every torque-on under each bus's lock, so a path
//! to a servo added later cannot forget the check: there is no other way to a bus.

use parking_lot::Mutex;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};

/// Where the latch stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopState {
    /// Motion is permitted.
    Running,
    /// Stopped and latched: nothing but the stop's own torque-off (or rest hold) reaches a servo.
    Stopped,
    /// A person released the stop: still nothing moves until the operator resumes.
    Released,
}

/// Why the robot was stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StopCause {
    /// The operator's STOP (window button, Esc, a physical stop button).
    Operator(String),
    /// A servo's own alarm (overload, overheating) or a fault seen by the program.
    Fault(String),
    /// The program ends (normally, window closed, interrupted, crashed).
    Exit(String),
}

impl StopCause {
    pub fn describe(&self) -> String {
        match self {
            StopCause::Operator(by) => format!("stopped by the operator ({by})"),
            StopCause::Fault(what) => format!("stopped by a fault: {what}"),
            StopCause::Exit(why) => format!("stopped as the program ends ({why})"),
        }
    }
}

const RUNNING: u8 = 0;
const STOPPED: u8 = 1;
const RELEASED: u8 = 2;

/// The latch. Shared (`Arc`) between the robot, the session and the stop path of the window.
#[derive(Debug, Default)]
pub struct StopLatch {
    state: AtomicU8,
    /// Counts engagements, so a holder can tell that a stop happened since it last looked.
    engaged: AtomicU64,
    cause: Mutex<Option<StopCause>>,
}

impl StopLatch {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn state(&self) -> StopState {
        match self.state.load(Ordering::SeqCst) {
            RUNNING => StopState::Running,
            RELEASED => StopState::Released,
            _ => StopState::Stopped,
        }
    }

    /// Whether motion is permitted.
    pub fn is_open(&self) -> bool {
        self.state.load(Ordering::SeqCst) == RUNNING
    }

    /// Stops (from any state, released included) and latches. Returns true when it was open before.
    pub fn engage(&self, cause: StopCause) -> bool {
        let before = self.state.swap(STOPPED, Ordering::SeqCst);
        self.engaged.fetch_add(1, Ordering::SeqCst);
        *self.cause.lock() = Some(cause);
        before == RUNNING
    }

    /// A person lets go of the stop: permitted only from Stopped. Nothing moves yet.
    pub fn release(&self) -> bool {
        self.state
            .compare_exchange(STOPPED, RELEASED, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    }

    /// The restart after a release (the operator's Resume): permitted only from Released, so a stop engaged
    /// meanwhile wins.
    pub fn open(&self) -> bool {
        self.state
            .compare_exchange(RELEASED, RUNNING, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    }

    /// How many times the latch was engaged.
    pub fn engagements(&self) -> u64 {
        self.engaged.load(Ordering::SeqCst)
    }

    /// The cause of the last engagement.
    pub fn cause(&self) -> Option<StopCause> {
        self.cause.lock().clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn release_permits_and_open_restarts_only_in_that_order() {
        let l = StopLatch::new();
        assert!(l.is_open());
        assert!(!l.release(), "nothing to release while running");
        assert!(!l.open());
        assert!(l.engage(StopCause::Operator("test".into())));
        assert_eq!(l.state(), StopState::Stopped);
        assert!(
            !l.open(),
            "a stopped latch cannot be opened without a release"
        );
        assert!(l.release());
        assert_eq!(l.state(), StopState::Released);
        assert!(!l.is_open(), "releasing starts nothing");
        assert!(!l.engage(StopCause::Fault("overheating".into())));
        assert!(!l.open(), "a stop after the release wins");
        assert!(l.release());
        assert!(l.open());
        assert!(l.is_open());
        assert_eq!(l.engagements(), 2);
        assert_eq!(l.cause(), Some(StopCause::Fault("overheating".into())));
    }
}
