//! Lip-sync: the sentence whose envelope the mouth follows (a stop or a new sentence changes its token), and
//! the pacing that keeps a session run faster than live from flooding the bus.

use std::time::Duration;

use super::{Command, Notice, parts};

/// The mouth's share of a session.
#[derive(Debug)]
pub(super) struct LipSync {
    /// The sentence the mouth follows; a step of an older one is dropped.
    token: u64,
    /// Every n-th envelope frame is sent.
    every: usize,
}

impl Default for LipSync {
    fn default() -> Self {
        Self { token: 0, every: 1 }
    }
}

impl LipSync {
    /// The session's time runs `speed` times faster than real time: the mouth moves at most about 33 times
    /// a real second.
    pub fn paced(speed: f64) -> Self {
        let k = (speed * 0.75).ceil();
        let every = if k.is_finite() && k > 1.0 {
            k.min(1e6) as usize
        } else {
            1
        };
        Self { token: 0, every }
    }

    /// Whether a mouth step belongs to the sentence being said.
    pub fn is_current(&self, token: u64) -> bool {
        token == self.token
    }

    /// No step of the sentence being said counts any more (a stop, a failed mouth).
    pub fn cut(&mut self) {
        self.token += 1;
    }

    /// The mouth's steps for a new sentence of `duration` whose envelope is `mouth` (frames at
    /// [`parts::ENVELOPE_HZ`]): only the changes the servo would show, and closed at the end.
    pub fn follow(&mut self, mouth: &[f32], duration: Duration) -> Vec<Notice> {
        self.token += 1;
        let token = self.token;
        let frame = Duration::from_secs(1) / parts::ENVELOPE_HZ;
        let mut last = f32::NAN;
        let mut steps = Vec::new();
        for (i, &open) in mouth.iter().enumerate().step_by(self.every) {
            // the first frame, then only the changes the servo would show
            if last.is_nan() || (open - last).abs() >= 0.05 || (open == 0.0 && last != 0.0) {
                last = open;
                steps.push(Notice::After {
                    delay: frame.saturating_mul(u32::try_from(i).unwrap_or(u32::MAX)),
                    command: Command::Mouth { token, open },
                });
            }
        }
        steps.push(Notice::After {
            delay: duration,
            command: Command::Mouth { token, open: 0.0 },
        });
        steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mouth_follows_only_changes_and_closes_at_the_end() {
        let mut lips = LipSync::default();
        let steps = lips.follow(&[0.5, 0.52, 0.9, 0.0], Duration::from_secs(1));
        let opens: Vec<f32> = steps
            .iter()
            .filter_map(|n| match n {
                Notice::After {
                    command: Command::Mouth { open, .. },
                    ..
                } => Some(*open),
                _ => None,
            })
            .collect();
        assert_eq!(opens, vec![0.5, 0.9, 0.0, 0.0]);
        assert!(lips.is_current(1));
        lips.cut();
        assert!(!lips.is_current(1));
    }

    #[test]
    fn a_session_run_40_times_faster_sends_every_30th_frame() {
        let mut lips = LipSync::paced(40.0);
        let envelope: Vec<f32> = (0..90)
            .map(|i| if i % 2 == 0 { 0.2 } else { 0.8 })
            .collect();
        // frames 0, 30 and 60 (all 0.2: one change), then the close
        assert_eq!(lips.follow(&envelope, Duration::from_secs(1)).len(), 2);
    }
}
