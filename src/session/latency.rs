//! The reaction latency: from a press reaching the session to Kaspar's reaction handed to the serial port,
//! on a real clock the runner gives (the session's own time may be virtual).

use std::time::Duration;

/// Measures one press's reaction at a time.
#[derive(Default)]
pub(super) struct Latency {
    stopwatch: Option<Box<dyn Fn() -> Duration + Send>>,
    press_started: Option<Duration>,
    reaction: Option<Duration>,
}

impl Latency {
    pub fn with_stopwatch(stopwatch: Box<dyn Fn() -> Duration + Send>) -> Self {
        Self {
            stopwatch: Some(stopwatch),
            ..Self::default()
        }
    }

    /// A press is accepted: its reaction is measured from now.
    pub fn pressed(&mut self) {
        self.press_started = self.stopwatch.as_ref().map(|w| w());
        self.reaction = None;
    }

    /// Kaspar reacted (its gesture was handed to the port).
    pub fn reacted(&mut self) {
        if let (Some(start), Some(w)) = (self.press_started.take(), &self.stopwatch) {
            self.reaction = Some(w().saturating_sub(start));
        }
    }

    /// The measured reaction of the press, once; the press is over.
    pub fn take(&mut self) -> Option<Duration> {
        self.press_started = None;
        self.reaction.take()
    }

    /// A stop: the press's reaction will not come.
    pub fn cancel(&mut self) {
        self.press_started = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};

    #[test]
    fn the_reaction_is_measured_from_the_press_on_the_stopwatch() {
        let us = Arc::new(AtomicU64::new(1_000));
        let clock = us.clone();
        let mut l = Latency::with_stopwatch(Box::new(move || {
            Duration::from_micros(clock.load(Ordering::SeqCst))
        }));
        l.pressed();
        us.store(3_500, Ordering::SeqCst);
        l.reacted();
        assert_eq!(l.take(), Some(Duration::from_micros(2_500)));
        assert_eq!(l.take(), None);
        l.pressed();
        l.cancel();
        l.reacted();
        assert_eq!(l.take(), None, "a stopped press has no reaction");
    }
}
