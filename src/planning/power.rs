//! `power`: how often a study of a given size finds a difference between two conditions. For each group
//! count, many simulated studies, each with that many groups under condition a and as many under condition b
//! (their own seeds, derived from one), each analysed with the Wilcoxon-Mann-Whitney comparison that `stats`
//! makes between two conditions (over problems, the paper's unit). The power is the share of studies with
//! p below the level.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use serde::Serialize;

use super::{Param, PlanError, configured};
use crate::config::Config;
use crate::montecarlo::Worker;
use crate::stats::{Summary, mann_whitney};
use crate::svg::Svg;

/// What a study compares between the conditions, per problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    TrialsPerProblem,
    FinalEntropy,
    FinalQEntropy,
    /// 1 for a problem that ended with the highest Q value on a toy that is not the one there, else 0.
    WrongToy,
}

impl Measure {
    pub const ALL: [Measure; 4] = [
        Measure::TrialsPerProblem,
        Measure::FinalEntropy,
        Measure::FinalQEntropy,
        Measure::WrongToy,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Measure::TrialsPerProblem => "trials_per_problem",
            Measure::FinalEntropy => "final_entropy",
            Measure::FinalQEntropy => "final_q_entropy",
            Measure::WrongToy => "wrong_toy",
        }
    }

    pub fn from_name(name: &str) -> Option<Measure> {
        let n = name.trim().replace('-', "_");
        Measure::ALL.into_iter().find(|m| m.name() == n)
    }

    fn of(self, p: &crate::stats::ProblemSample) -> f64 {
        match self {
            Measure::TrialsPerProblem => p.trials as f64,
            Measure::FinalEntropy => p.final_entropy,
            Measure::FinalQEntropy => p.final_q_entropy,
            Measure::WrongToy => p.wrong_toy.map_or(f64::NAN, f64::from),
        }
    }
}

/// A condition as the command line gives it: `false-positive=0.08,beta=4`.
pub fn parse_condition(text: &str) -> Result<Vec<(Param, f64)>, PlanError> {
    let mut out = Vec::new();
    for part in text.split(',').filter(|p| !p.trim().is_empty()) {
        let Some((key, value)) = part.split_once('=') else {
            return Err(PlanError::Values {
                what: "a condition".into(),
                text: text.into(),
                why: format!("{:?} is not KEY=VALUE", part.trim()),
            });
        };
        let param = Param::from_key(key).ok_or_else(|| PlanError::UnknownKey(key.trim().into()))?;
        let v = super::parse_values(param.name(), value)?;
        let [v] = v[..] else {
            return Err(PlanError::Values {
                what: param.name().into(),
                text: value.into(),
                why: "a condition takes one value".into(),
            });
        };
        if out.iter().any(|(p, _)| *p == param) {
            return Err(PlanError::Values {
                what: "a condition".into(),
                text: text.into(),
                why: format!("{} is given twice", param.name()),
            });
        }
        out.push((param, v));
    }
    Ok(out)
}

/// The power at one group count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerRow {
    pub groups: u64,
    pub studies: u64,
    /// Studies with p below the level.
    pub significant: u64,
    pub power: f64,
}

/// A planned two-condition study.
#[derive(Debug, Clone)]
pub struct Plan {
    pub a: Config,
    pub b: Config,
    pub measure: Measure,
    pub level: f64,
    pub studies: u64,
    pub seed: u64,
}

impl Plan {
    /// The conditions' configurations (checked) from a base configuration.
    pub fn new(
        base: &Config,
        a: &[(Param, f64)],
        b: &[(Param, f64)],
        measure: Measure,
        level: f64,
        studies: u64,
        seed: u64,
    ) -> Result<Self, PlanError> {
        Ok(Self {
            a: configured(base, a)?,
            b: configured(base, b)?,
            measure,
            level,
            studies,
            seed,
        })
    }

    /// The p-value of study `study` with `groups` groups per condition (None when the test cannot be made).
    fn study(&self, workers: &mut (Worker, Worker), groups: u64, study: u64) -> Option<f64> {
        let sample = |worker: &mut Worker, cfg: &Config, condition: u64| -> Vec<f64> {
            let seed = crate::rng::derive(self.seed, &[groups, study, condition]);
            let mut summary = Summary::with_samples();
            for g in 0..groups {
                worker.group(cfg, seed, g, &mut summary, None);
            }
            summary
                .per_problem
                .unwrap_or_default()
                .iter()
                .map(|p| self.measure.of(p))
                .filter(|v| !v.is_nan())
                .collect()
        };
        let xa = sample(&mut workers.0, &self.a, 0);
        let xb = sample(&mut workers.1, &self.b, 1);
        mann_whitney(&xa, &xb)
            .map(|t| t.p)
            .filter(|p| p.is_finite())
    }

    /// The power at each group count, on `threads` threads; `progress` counts the studies done. The result
    /// depends on the seed only, not on the threads.
    pub fn power(&self, counts: &[u64], threads: usize, progress: &AtomicU64) -> Vec<PowerRow> {
        let jobs: Vec<(usize, u64)> = (0..counts.len())
            .flat_map(|c| (0..self.studies).map(move |s| (c, s)))
            .collect();
        let next = AtomicUsize::new(0);
        let significant: Vec<AtomicU64> = counts.iter().map(|_| AtomicU64::new(0)).collect();
        std::thread::scope(|scope| {
            for _ in 0..threads.clamp(1, jobs.len().max(1)) {
                scope.spawn(|| {
                    let mut workers = (Worker::new(&self.a), Worker::new(&self.b));
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&(c, s)) = jobs.get(i) else { break };
                        if self
                            .study(&mut workers, counts[c], s)
                            .is_some_and(|p| p < self.level)
                        {
                            significant[c].fetch_add(1, Ordering::Relaxed);
                        }
                        progress.fetch_add(1, Ordering::Relaxed);
                    }
                });
            }
        });
        counts
            .iter()
            .zip(&significant)
            .map(|(&groups, n)| {
                let significant = n.load(Ordering::Relaxed);
                PowerRow {
                    groups,
                    studies: self.studies,
                    significant,
                    power: if self.studies == 0 {
                        0.0
                    } else {
                        significant as f64 / self.studies as f64
                    },
                }
            })
            .collect()
    }
}

/// The smallest group count whose power reaches `target`.
pub fn smallest_reaching(rows: &[PowerRow], target: f64) -> Option<u64> {
    rows.iter().find(|r| r.power >= target).map(|r| r.groups)
}

/// Group counts as the command line gives them: `A:B` (every count) or `A:B:STEP`.
pub fn parse_counts(text: &str) -> Result<Vec<u64>, PlanError> {
    let bad = |why: &str| PlanError::Values {
        what: "--groups-range".into(),
        text: text.into(),
        why: why.into(),
    };
    let parts: Vec<&str> = text.split(':').map(str::trim).collect();
    let num = |s: &str| {
        s.parse::<u64>()
            .map_err(|_| bad(&format!("{s:?} is not a whole number")))
    };
    let (a, b, step) = match parts[..] {
        [a, b] => (num(a)?, num(b)?, 1),
        [a, b, s] => (num(a)?, num(b)?, num(s)?),
        _ => return Err(bad("a range is A:B or A:B:STEP")),
    };
    if a < 2 {
        return Err(bad("a study needs at least 2 groups per condition"));
    }
    if b < a || step == 0 {
        return Err(bad("A:B:STEP with B at least A and STEP at least 1"));
    }
    if b > 10_000 || (b - a) / step >= 200 {
        return Err(bad("at most 200 group counts of at most 10000 groups"));
    }
    Ok((a..=b).step_by(step as usize).collect())
}

/// The power curve: power against the group count, the level and 0.8 drawn as guides.
pub fn curve_svg(rows: &[PowerRow], level: f64, title: &str) -> String {
    let (w, h, left, right, top, bottom) = (640.0, 400.0, 70.0, 30.0, 50.0, 60.0);
    let mut svg = Svg::new(w, h, title);
    let (lo, hi) = (
        rows.first().map_or(0, |r| r.groups) as f64,
        rows.last().map_or(1, |r| r.groups) as f64,
    );
    let x = |g: f64| left + (g - lo) / (hi - lo).max(1.0) * (w - left - right);
    let y = |p: f64| h - bottom - p * (h - top - bottom);
    for i in 0..=5 {
        let p = i as f64 / 5.0;
        svg.line(left, y(p), w - right, y(p), "#e0e0e0");
        svg.text(left - 8.0, y(p) + 4.0, "end", &format!("{p:.1}"));
    }
    svg.line(left, y(0.8), w - right, y(0.8), "#2ca02c");
    svg.text(w - right, y(0.8) - 4.0, "end", "0.8");
    svg.line(left, y(level), w - right, y(level), "#d62728");
    svg.text(w - right, y(level) - 4.0, "end", &format!("level {level}"));
    svg.line(left, y(0.0), w - right, y(0.0), "black");
    svg.line(left, y(0.0), left, y(1.0), "black");
    let step = (rows.len() / 12).max(1);
    for r in rows.iter().step_by(step) {
        svg.text(
            x(r.groups as f64),
            y(0.0) + 18.0,
            "middle",
            &r.groups.to_string(),
        );
    }
    svg.text(
        (left + w - right) / 2.0,
        h - 16.0,
        "middle",
        "groups per condition",
    );
    let points: Vec<String> = rows
        .iter()
        .map(|r| format!("{:.1},{:.1}", x(r.groups as f64), y(r.power)))
        .collect();
    let _ = std::fmt::Write::write_fmt(
        &mut svg.out,
        format_args!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\"/>\n",
            points.join(" ")
        ),
    );
    for r in rows {
        let _ = std::fmt::Write::write_fmt(
            &mut svg.out,
            format_args!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"#1f77b4\"/>\n",
                x(r.groups as f64),
                y(r.power)
            ),
        );
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions_and_counts_are_parsed_and_checked() {
        assert_eq!(
            parse_condition("false-positive=0.08, beta=4").unwrap(),
            [(Param::FalsePositive, 0.08), (Param::Beta, 4.0)]
        );
        assert!(parse_condition("delta=1").is_err());
        assert!(parse_condition("beta").is_err());
        assert!(parse_condition("beta=1:3:1").is_err());
        assert_eq!(parse_counts("2:5").unwrap(), [2, 3, 4, 5]);
        assert_eq!(parse_counts("4:20:8").unwrap(), [4, 12, 20]);
        for bad in ["1:5", "5:4", "2:5:0", "2", "a:b", "2:100000"] {
            assert!(parse_counts(bad).is_err(), "{bad}");
        }
    }

    fn plan(a: &[(Param, f64)], b: &[(Param, f64)], measure: Measure, studies: u64) -> Plan {
        Plan::new(&Config::default(), a, b, measure, 0.05, studies, 9).unwrap()
    }

    /// Two identical conditions: a difference is found about as often as the level says (the test's
    /// false alarms); the result does not depend on the thread count.
    #[test]
    fn identical_conditions_are_found_different_about_as_often_as_the_level() {
        let p = plan(&[], &[], Measure::TrialsPerProblem, 400);
        let rows = p.power(&[6, 12], 2, &AtomicU64::new(0));
        for r in &rows {
            assert!((0.02..=0.09).contains(&r.power), "{r:?}");
        }
        assert_eq!(rows, p.power(&[6, 12], 1, &AtomicU64::new(0)));
    }

    /// Children who never press green by mistake against children who do three times in ten: a wrong name
    /// learned (two false greens in a row confirm a wrong toy) tells them apart in nearly every study of 16
    /// groups. (Their trials per problem hardly differ: a false green lengthens a problem when the children
    /// correct it and shortens it when a second one confirms the wrong toy.)
    #[test]
    fn very_different_conditions_reach_full_power_with_few_groups() {
        let p = plan(
            &[(Param::FalsePositive, 0.0)],
            &[(Param::FalsePositive, 0.3)],
            Measure::WrongToy,
            200,
        );
        let rows = p.power(&[2, 8, 16], 2, &AtomicU64::new(0));
        assert!(
            rows[0].power < 0.2 && rows[0].power < rows[1].power,
            "{rows:?}"
        );
        assert!(rows[2].power >= 0.97, "{rows:?}");
        let n = smallest_reaching(&rows, 0.8).unwrap();
        assert!(n == 8 || n == 16, "{rows:?}");
    }
}
