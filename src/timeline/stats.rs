//! The paper's statistics read from recordings: a recording's problems added to a [`Summary`], and the
//! reaction latency the sessions measured. The statistics themselves are in [`crate::stats`].

use serde::Serialize;

use crate::stats::Summary;
use crate::timeline::{EventKind, Recording};

impl Summary {
    /// Adds the problems of a recording. Trials of a problem the recording does not end (a crash) count as
    /// trials but not as a problem.
    pub fn add_recording(&mut self, rec: &Recording) {
        let toys = &rec.header.config.toys;
        let index = |name: &str| toys.iter().position(|t| t == name);
        let mut open: Option<(u32, Vec<f64>)> = None;
        for e in rec.effective_events() {
            match &e.kind {
                EventKind::Trial(t) => {
                    if open.as_ref().map(|(p, _)| *p) != Some(t.problem) {
                        self.begin_problem();
                    }
                    let Some(guess) = index(&t.guess) else {
                        continue;
                    };
                    let feedback = t.feedback;
                    let truth = t.true_toy.as_deref().and_then(index);
                    self.trial(guess, truth, feedback, t.entropy_bits);
                    open = Some((t.problem, t.q_after.clone()));
                }
                EventKind::ProblemEnded(p) => {
                    if let Some((problem, q)) = open.take()
                        && problem == p.problem
                    {
                        self.end_problem(p.solved, &q, rec.header.config.learner.beta);
                    }
                }
                _ => {}
            }
        }
    }
}

/// What the statistics of a recording cannot use and would otherwise drop without a word: trials that name
/// a toy its header does not have (not counted), and entropies that are not numbers (counted, without their
/// entropy); a press that is neither green nor red does not read (the reader skips its line with a warning). One line each, naming the session, problem and trial.
pub fn data_warnings(rec: &Recording) -> Vec<String> {
    let toys = &rec.header.config.toys;
    let name = rec.path.file_name().map_or_else(
        || rec.session_id().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut out = Vec::new();
    for e in rec.effective_events() {
        let EventKind::Trial(t) = &e.kind else {
            continue;
        };
        let at = format!("{name}: trial {} of problem {}", t.trial, t.problem);
        if !toys.contains(&t.guess) {
            out.push(format!(
                "{at} names the toy {:?}, which its header does not have: not counted",
                crate::files::excerpt(&t.guess, 40)
            ));
        }
        if let Some(truth) = &t.true_toy
            && !toys.contains(truth)
        {
            out.push(format!(
                "{at} names the true toy {:?}, which its header does not have: counted without it",
                crate::files::excerpt(truth, 40)
            ));
        }
        if !t.entropy_bits.is_finite() {
            out.push(format!(
                "{at} has an entropy of {}: counted without its entropy",
                t.entropy_bits
            ));
        }
    }
    out
}

/// Percentiles of the reaction latency (press to the reaction's bytes on the serial port), microseconds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LatencyReport {
    pub n: usize,
    pub p50: u64,
    pub p99: u64,
    pub max: u64,
}

/// The nearest-rank percentile of sorted values.
fn percentile(sorted: &[u64], q: f64) -> u64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The reaction latency over the trials of recordings that measured it.
pub fn reaction_latency(recordings: &[Recording]) -> Option<LatencyReport> {
    let mut v: Vec<u64> = recordings
        .iter()
        .flat_map(|r| r.trials().filter_map(|t| t.reaction_latency_us))
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    Some(LatencyReport {
        n: v.len(),
        p50: percentile(&v, 0.50),
        p99: percentile(&v, 0.99),
        max: v[v.len() - 1],
    })
}

#[cfg(test)]
mod latency_tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(percentile(&v, 0.5), 50);
        assert_eq!(percentile(&v, 0.99), 99);
        assert_eq!(percentile(&[7], 0.99), 7);
    }
}
