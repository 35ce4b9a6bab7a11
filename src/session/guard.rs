//! The motion guard of a session: the stop latch it follows, the stops it has acted on, the epoch that
//! cancels a motion queued before the last stop, and a body that is lost with the motion it owes.

use std::sync::Arc;

use crate::stop::StopLatch;

/// What decides whether a queued motion may still go.
pub(super) struct MotionGuard {
    /// The gate in front of the servos, shared with the robot and the window's stop path.
    latch: Arc<StopLatch>,
    /// The latch's engagements acted on: one more means a stop to act on.
    stops_seen: u64,
    /// Counts stops: a motion queued before the last stop carries an older number and is cancelled.
    epoch: u64,
    /// A pointing motion (action id, location) that failed because the body was lost: redone when it is back.
    stalled: Option<(u64, usize)>,
    body_lost: bool,
}

impl Default for MotionGuard {
    fn default() -> Self {
        Self::new(Arc::new(StopLatch::new()))
    }
}

impl MotionGuard {
    /// A guard following `latch`; the stops engaged before are not this session's to act on.
    pub fn new(latch: Arc<StopLatch>) -> Self {
        Self {
            stops_seen: latch.engagements(),
            latch,
            epoch: 0,
            stalled: None,
            body_lost: false,
        }
    }

    pub fn latch(&self) -> &Arc<StopLatch> {
        &self.latch
    }

    /// A stop engaged since the last look: counted as seen, every queued motion cancelled. False when none.
    pub fn new_stop(&mut self) -> bool {
        let engaged = self.latch.engagements();
        if engaged == self.stops_seen {
            return false;
        }
        self.stops_seen = engaged;
        self.epoch += 1;
        self.stalled = None;
        true
    }

    /// The stops engaged so far are acted on (the session engaged one itself at its end).
    pub fn all_seen(&mut self) {
        self.stops_seen = self.latch.engagements();
    }

    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    pub fn is_current(&self, epoch: u64) -> bool {
        epoch == self.epoch
    }

    pub fn is_lost(&self) -> bool {
        self.body_lost
    }

    /// The body is lost; true the first time (record it once).
    pub fn lose(&mut self) -> bool {
        !std::mem::replace(&mut self.body_lost, true)
    }

    pub fn found(&mut self) {
        self.body_lost = false;
    }

    /// Keeps the pointing motion `(id, location)` until the body is back.
    pub fn stall(&mut self, id: u64, location: usize) {
        self.stalled = Some((id, location));
    }

    pub fn take_stalled(&mut self) -> Option<(u64, usize)> {
        self.stalled.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stop::StopCause;

    #[test]
    fn a_stop_is_acted_on_once_and_cancels_what_was_queued_before_it() {
        let latch = Arc::new(StopLatch::new());
        latch.engage(StopCause::Operator("before the session".into()));
        let mut guard = MotionGuard::new(latch.clone());
        assert!(!guard.new_stop(), "a stop from before the session");
        guard.stall(3, 1);
        let queued = guard.epoch();
        latch.release();
        latch.open();
        latch.engage(StopCause::Operator("test".into()));
        assert!(guard.new_stop());
        assert!(!guard.new_stop());
        assert!(!guard.is_current(queued));
        assert_eq!(guard.take_stalled(), None);
        assert!(guard.lose());
        assert!(!guard.lose());
        guard.found();
        assert!(!guard.is_lost());
    }
}
