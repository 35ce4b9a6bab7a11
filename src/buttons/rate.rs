//! The bound on how fast a part passes input on to the session: a token bucket (a burst, then a steady
//! number a second) for the presses of a button box or a remote peer, and the count of what it dropped, said
//! once a second instead of once per dropped press. Plain arithmetic on an injected time, like the debounce.

use std::time::Duration;

/// Presses a part passes on in one go before the steady rate applies (an excited child's ten quick presses
/// are all recorded).
pub const BURST: u32 = 10;

/// Presses a second a part passes on once its burst is spent: more than a child's hand makes.
pub const PER_SECOND: u32 = 5;

/// How long the dropped input of one summary is counted.
pub const SUMMARY_EVERY: Duration = Duration::from_secs(1);

/// A token bucket with a count of what it refused.
#[derive(Debug, Clone)]
pub struct RateLimit {
    per_second: u32,
    burst: u32,
    tokens: f64,
    /// When the tokens were last brought up to date.
    at: Option<Duration>,
    /// Refused since the last summary, and when the first of them was refused.
    dropped: u64,
    since: Option<Duration>,
    /// When the last one was refused.
    last_drop: Option<Duration>,
}

impl Default for RateLimit {
    fn default() -> Self {
        Self::new(PER_SECOND, BURST)
    }
}

impl RateLimit {
    /// A full bucket of `burst`, refilled at `per_second`.
    pub fn new(per_second: u32, burst: u32) -> Self {
        Self {
            per_second,
            burst: burst.max(1),
            tokens: f64::from(burst.max(1)),
            at: None,
            dropped: 0,
            since: None,
            last_drop: None,
        }
    }

    /// The steady rate, for the warnings' words.
    pub fn per_second(&self) -> u32 {
        self.per_second
    }

    fn refill(&mut self, now: Duration) {
        if let Some(at) = self.at {
            let elapsed = now.saturating_sub(at).as_secs_f64();
            self.tokens =
                (self.tokens + elapsed * f64::from(self.per_second)).min(f64::from(self.burst));
        }
        // a clock that goes back (two threads' readings) neither adds nor takes tokens
        if self.at.is_none_or(|at| now > at) {
            self.at = Some(now);
        }
    }

    /// Whether one more may pass at `now`; a refusal is counted for the next summary.
    pub fn admit(&mut self, now: Duration) -> bool {
        self.refill(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            return true;
        }
        self.dropped += 1;
        self.since.get_or_insert(now);
        self.last_drop = Some(now);
        false
    }

    /// One more may pass, because the session said it waits for it (a press announced as awaited). Given
    /// only while nothing was refused for a second: a peer that floods gets no more than the steady rate.
    pub fn grant(&mut self, now: Duration) {
        if self.flooding(now) {
            return;
        }
        self.refill(now);
        self.tokens = (self.tokens + 1.0).min(f64::from(self.burst));
    }

    /// Whether something was refused within the last second.
    pub fn flooding(&self, now: Duration) -> bool {
        self.last_drop
            .is_some_and(|t| now.saturating_sub(t) < SUMMARY_EVERY)
    }

    /// How many were refused in the second since the first refusal not yet told, once that second is over
    /// (at most one summary a second; `None` when there is nothing to tell yet).
    pub fn summary(&mut self, now: Duration) -> Option<u64> {
        let since = self.since?;
        if now.saturating_sub(since) < SUMMARY_EVERY {
            return None;
        }
        self.since = None;
        Some(std::mem::take(&mut self.dropped))
    }

    /// What was refused and not yet told, whatever the time (the part's last words).
    pub fn rest(&mut self) -> Option<u64> {
        self.since = None;
        Some(std::mem::take(&mut self.dropped)).filter(|n| *n > 0)
    }
}

/// The summary's words: "N presses from the broker dropped in the last second: more than M a second".
pub fn dropped_message(count: u64, what: &str, from: &str, per_second: u32) -> String {
    format!(
        "{count} {what} from {from} dropped in the last second: more than {per_second} a second"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_burst_then_the_steady_rate() {
        let mut r = RateLimit::new(5, 10);
        let passed = (0..100).filter(|_| r.admit(ms(0))).count();
        assert_eq!(passed, 10, "the burst");
        assert!(!r.admit(ms(100)), "half a token");
        assert!(r.admit(ms(200)), "a token every 200 ms");
        assert!(!r.admit(ms(210)));
        // a flood for 5 s as fast as it comes (every millisecond) passes the burst and 5 a second
        let mut r = RateLimit::new(5, 10);
        let passed = (0..5000).filter(|i| r.admit(ms(*i))).count();
        assert!((34..=36).contains(&passed), "{passed}");
        // idle for long: the bucket is full again, never fuller
        assert_eq!((0..50).filter(|_| r.admit(ms(60_000))).count(), 10);
    }

    #[test]
    fn drops_are_told_once_a_second_with_their_count() {
        let mut r = RateLimit::new(5, 10);
        let mut told = Vec::new();
        for i in 0..3000u64 {
            let now = ms(i);
            r.admit(now);
            if let Some(n) = r.summary(now) {
                told.push((i, n));
            }
        }
        // the first drop at 10 ms (the burst lasts ten arrivals), then one summary a second
        assert_eq!(told.len(), 2, "{told:?}");
        assert_eq!(told[0].0, 1010);
        assert!(told.windows(2).all(|w| w[1].0 - w[0].0 >= 1000), "{told:?}");
        // a second's drops: its 1001 arrivals less the 5 that passed
        assert!(
            told.iter().all(|(_, n)| (990..=1000).contains(n)),
            "{told:?}"
        );
        // the rest is told once its second is over, even without another arrival, and then nothing
        assert_eq!(r.summary(ms(3000)), None);
        assert!(r.summary(ms(3100)).is_some_and(|n| n > 900));
        assert_eq!(r.summary(ms(9000)), None);
        assert_eq!(r.rest(), None);
        while r.admit(ms(3101)) {}
        assert_eq!(r.rest(), Some(1), "the last words: a refusal not yet told");
    }

    #[test]
    fn an_awaited_press_passes_unless_the_peer_floods() {
        // a module answering each awaited press at once, 20 a second for 10 s: every press passes
        let mut r = RateLimit::new(5, 10);
        for i in 0..200u64 {
            let now = ms(i * 50);
            r.grant(now);
            assert!(r.admit(now), "press {i}");
        }
        assert_eq!(r.rest(), None);
        // a peer that floods gets no grants: the steady rate only
        let mut r = RateLimit::new(5, 10);
        let mut passed = 0;
        for i in 0..5000u64 {
            if i % 50 == 0 {
                r.grant(ms(i));
            }
            passed += usize::from(r.admit(ms(i)));
        }
        assert!((34..=37).contains(&passed), "{passed}");
        assert!(r.flooding(ms(4999)) && !r.flooding(ms(6000)));
    }

    #[test]
    fn a_clock_that_goes_back_changes_nothing() {
        let mut r = RateLimit::new(5, 1);
        assert!(r.admit(ms(1000)));
        assert!(!r.admit(ms(900)));
        assert!(!r.admit(ms(1100)));
        assert!(r.admit(ms(1200)));
        assert_eq!(
            dropped_message(7, "presses", "the broker", 5),
            "7 presses from the broker dropped in the last second: more than 5 a second"
        );
    }
}
