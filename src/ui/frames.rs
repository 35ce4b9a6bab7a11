//! Frame times of the console's own work, for the status line, the guide's figure and `--report-frames`.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The frame times of a run: the newest 600 for the footer, and (up to a million) all of them.
#[derive(Debug, Default)]
pub struct FrameStats {
    recent: VecDeque<f64>,
    all: Vec<f64>,
    /// Print slow frames, the statistics every 10 s and when the window closes.
    pub report: bool,
    last_report: Option<Instant>,
}

/// Frame times summed up: how many frames, and their median, 99th percentile and longest (ms).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSummary {
    pub frames: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl FrameSummary {
    fn of(values: &[f64]) -> Self {
        Self {
            frames: values.len(),
            p50_ms: percentile(values, 0.5),
            p99_ms: percentile(values, 0.99),
            max_ms: values.iter().copied().fold(0.0, f64::max),
        }
    }
}

impl std::fmt::Display for FrameSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "console frames: {}, p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.frames, self.p50_ms, self.p99_ms, self.max_ms
        )
    }
}

fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

impl FrameStats {
    /// A frame took `ms`; with `report`, a slow one is said, and the statistics every 10 s.
    pub(super) fn push(&mut self, ms: f64) {
        if self.report && ms > 2.0 {
            eprintln!("slow frame {}: {ms:.2} ms", self.all.len());
        }
        if self.recent.len() == 600 {
            self.recent.pop_front();
        }
        self.recent.push_back(ms);
        if self.all.len() < 1_000_000 {
            self.all.push(ms);
        }
        if self.report
            && self
                .last_report
                .is_none_or(|t| t.elapsed() > Duration::from_secs(10))
        {
            self.last_report = Some(Instant::now());
            self.print();
        }
    }

    /// The whole run.
    pub fn summary(&self) -> FrameSummary {
        FrameSummary::of(&self.all)
    }

    /// The newest 600 frames.
    pub fn recent(&self) -> FrameSummary {
        let recent: Vec<f64> = self.recent.iter().copied().collect();
        FrameSummary::of(&recent)
    }

    /// Prints the whole run's statistics.
    pub(super) fn print(&self) {
        eprintln!("{}", self.summary());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_takes_the_nearest_rank_percentiles() {
        let mut f = FrameStats::default();
        for ms in [4.0, 1.0, 3.0, 2.0] {
            f.push(ms);
        }
        // nearest rank: p50 of 4 is the 2nd, p99 the 4th
        assert_eq!(
            f.summary(),
            FrameSummary {
                frames: 4,
                p50_ms: 2.0,
                p99_ms: 4.0,
                max_ms: 4.0
            }
        );
        assert_eq!(
            f.summary().to_string(),
            "console frames: 4, p50 2.000 ms, p99 4.000 ms, max 4.000 ms"
        );
    }
}
