//! The analysis of a folder of sessions, grouped by condition: the paper's numbers (section 6) per group, the
//! two-group comparison, and the data of its figures (Fig. 5: entropy by trial; Fig. 6: final Q values by
//! correct toy; the histogram of trials per problem).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::stats::anova::{Effect, two_way_type2};
use crate::stats::{StatsReport, Summary, compare_groups};
use crate::timeline::stats::reaction_latency;
use crate::timeline::{EventKind, Recording};

/// The mean final Q row of the problems whose correct toy is each toy (the paper's Fig. 6).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FinalQMatrix {
    /// Rows: the correct toy; columns: the toy; `None` where no problem had that correct toy.
    pub mean: Vec<Vec<Option<f64>>>,
    /// Problems behind each row.
    pub problems: Vec<u64>,
}

/// The paper's rule for the trials Fig. 5's analysis of variance takes: up to the largest trial number that
/// at least this many problems of each group reached.
pub const ANOVA_MIN_PROBLEMS: usize = 11;

/// The two-way analysis of variance of Fig. 5: the entropy before each trial, by trial number (a category)
/// and group, over the first `trials` trials of each problem, with Type II sums of squares.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EntropyAnova {
    /// K: the trials taken, 1..=K.
    pub trials: u32,
    /// The rule that chose K.
    pub min_problems: usize,
    pub groups: Vec<String>,
    pub trial: Effect,
    pub group: Effect,
    /// `None` when it cannot be estimated (empty cells that leave it no degree of freedom).
    pub interaction: Option<Effect>,
    pub residual_df: f64,
    /// Trials in the analysis.
    pub n: usize,
}

impl EntropyAnova {
    /// What the analysis is, for a heading.
    pub fn title(&self) -> String {
        format!(
            "Two-way ANOVA (Type II) of the entropy before each trial, trials 1-{} ({} trials)",
            self.trials, self.n
        )
    }

    /// Each effect's name and its "F(df, residual df) = F, p = p".
    pub fn effects(&self) -> [(&'static str, String); 3] {
        let line = |e: &Effect| {
            format!(
                "F({}, {}) = {:.2}, p = {:.3e}",
                e.df, self.residual_df, e.f, e.p
            )
        };
        [
            ("trial number", line(&self.trial)),
            ("group", line(&self.group)),
            (
                "interaction",
                self.interaction.as_ref().map_or_else(
                    || "not estimable (empty cells leave it no degree of freedom)".to_string(),
                    line,
                ),
            ),
        ]
    }
}

/// One group (a condition, or all sessions).
#[derive(Debug, Clone)]
pub struct Group {
    pub condition: String,
    pub sessions: usize,
    pub summary: Summary,
    /// The summary's numbers, computed once.
    pub report: StatsReport,
    pub final_q: FinalQMatrix,
}

/// Everything `report` writes and the analysis window shows.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub toys: Vec<String>,
    pub all: Group,
    /// By condition, in name order (a session without one is in the group "").
    pub groups: Vec<Group>,
    /// The Wilcoxon-Mann-Whitney comparison when there are exactly two groups.
    pub comparison: Option<crate::stats::GroupComparison>,
    pub recordings: Vec<Recording>,
    /// Each recording's questionnaire answers (its `X.answers.ron`), in the recordings' order.
    pub answers: Vec<crate::timeline::answers::Answers>,
    /// The questionnaire the answers are read against.
    pub questionnaire: crate::questionnaire::Questionnaire,
    /// Side files of answers that could not be read.
    pub answer_warnings: Vec<String>,
    /// What reading the recordings went past: files skipped, copies of one session counted once, lines that
    /// could not be read, sessions that did not end normally (the reader's warnings, given by the caller).
    pub read_warnings: Vec<String>,
    /// A study's sessions by arm ([`Analysis::by_arm`]).
    pub arms: Option<super::arms::ByArm>,
}

fn final_q(recordings: &[&Recording], toys: usize) -> FinalQMatrix {
    let mut sum = vec![vec![0.0; toys]; toys];
    let mut n = vec![0u64; toys];
    for rec in recordings {
        let cfg = &rec.header.config;
        let mut last: Option<(u32, Vec<f64>, Option<usize>)> = None;
        for e in rec.effective_events() {
            match &e.kind {
                EventKind::Trial(t) => {
                    let truth = t.true_toy.as_deref().and_then(|name| cfg.toy_index(name));
                    last = Some((t.problem, t.q_after.clone(), truth));
                }
                EventKind::ProblemEnded(p) => {
                    if let Some((problem, q, Some(truth))) = last.take()
                        && problem == p.problem
                        && truth < toys
                        && q.len() == toys
                    {
                        for (s, v) in sum[truth].iter_mut().zip(&q) {
                            *s += v;
                        }
                        n[truth] += 1;
                    }
                }
                _ => {}
            }
        }
    }
    FinalQMatrix {
        mean: sum
            .iter()
            .zip(&n)
            .map(|(row, &k)| row.iter().map(|s| (k > 0).then(|| s / k as f64)).collect())
            .collect(),
        problems: n,
    }
}

/// The numbers of some sessions, named `condition` (a condition, an arm, or "all").
pub(super) fn group(condition: &str, recordings: &[&Recording], toys: usize) -> Group {
    let mut summary = Summary::with_samples();
    for r in recordings {
        summary.add_recording(r);
    }
    Group {
        condition: condition.to_string(),
        sessions: recordings.len(),
        report: summary.report(),
        summary,
        final_q: final_q(recordings, toys),
    }
}

impl Analysis {
    /// Groups the sessions by their recorded condition and computes everything. The toys are the first
    /// session's (sessions of one study share them).
    pub fn new(recordings: Vec<Recording>) -> Self {
        let toys = recordings
            .first()
            .map(|r| r.header.config.toys.clone())
            .unwrap_or_default();
        let all_refs: Vec<&Recording> = recordings.iter().collect();
        let all = group("all", &all_refs, toys.len());
        let mut by: BTreeMap<&str, Vec<&Recording>> = BTreeMap::new();
        for r in &recordings {
            by.entry(r.header.meta.condition.as_str())
                .or_default()
                .push(r);
        }
        let groups: Vec<Group> = by
            .iter()
            .map(|(c, recs)| group(c, recs, toys.len()))
            .collect();
        let comparison = match groups.as_slice() {
            [a, b] => compare_groups(&a.summary, &b.summary),
            _ => None,
        };
        let mut answer_warnings = Vec::new();
        let answers = recordings
            .iter()
            .map(|r| {
                let path = crate::timeline::answers::Answers::path_for(&r.path);
                match crate::timeline::answers::Answers::load(&path) {
                    Ok(a) => {
                        answer_warnings.extend(a.warnings.iter().cloned());
                        a
                    }
                    Err(e) => {
                        answer_warnings.push(crate::files::chain(&e));
                        Default::default()
                    }
                }
            })
            .collect();
        Self {
            toys,
            all,
            groups,
            comparison,
            recordings,
            answers,
            questionnaire: Default::default(),
            answer_warnings,
            read_warnings: Vec::new(),
            arms: None,
        }
    }

    /// The questionnaires' numbers of the sessions whose condition is `condition` (all with `None`); `None`
    /// when none of them has answers.
    pub fn questionnaire_stats(
        &self,
        condition: Option<&str>,
    ) -> Option<Vec<crate::stats::questionnaire::ItemStats>> {
        // children are told apart per session: the same code in two sessions is two children
        let answers: Vec<crate::questionnaire::Answer> = self
            .recordings
            .iter()
            .zip(&self.answers)
            .filter(|(r, _)| condition.is_none_or(|c| r.header.meta.condition == c))
            .flat_map(|(r, a)| {
                a.latest()
                    .into_iter()
                    .map(move |x| crate::questionnaire::Answer {
                        child: format!("{}/{}", r.session_id(), x.child),
                        ..x.clone()
                    })
            })
            .collect();
        if answers.is_empty() {
            return None;
        }
        let refs: Vec<&crate::questionnaire::Answer> = answers.iter().collect();
        Some(crate::stats::questionnaire::item_stats(
            &self.questionnaire,
            &refs,
        ))
    }

    /// The statistics as one JSON object: the whole set's numbers at the top level, `by_condition`,
    /// `comparison` (two groups), `sessions`, `incomplete_sessions`, `reaction_latency_us`, and `final_q_by_toy`
    /// (Fig. 6, per condition).
    pub fn to_json(&self) -> Result<serde_json::Value, serde_json::Error> {
        let mut value = serde_json::to_value(&self.all.report)?;
        let Some(obj) = value.as_object_mut() else {
            return Err(serde::ser::Error::custom("the report is not an object"));
        };
        let mut by = serde_json::Map::new();
        let mut fig6 = serde_json::Map::new();
        for g in &self.groups {
            by.insert(g.condition.clone(), serde_json::to_value(&g.report)?);
            fig6.insert(g.condition.clone(), serde_json::to_value(&g.final_q)?);
        }
        obj.insert("by_condition".into(), by.into());
        if let Some(c) = &self.comparison {
            let names: Vec<&String> = self.groups.iter().map(|g| &g.condition).collect();
            obj.insert(
                "comparison".into(),
                serde_json::json!({ "groups": names, "wilcoxon_mann_whitney": c }),
            );
        }
        obj.insert("sessions".into(), self.recordings.len().into());
        let warnings = self.warnings();
        obj.insert("warnings".into(), warnings.len().into());
        obj.insert("warning_lines".into(), warnings.into());
        if let Some(lat) = reaction_latency(&self.recordings) {
            obj.insert("reaction_latency_us".into(), serde_json::to_value(lat)?);
        }
        obj.insert(
            "incomplete_sessions".into(),
            self.recordings
                .iter()
                .filter(|r| !r.is_complete())
                .count()
                .into(),
        );
        obj.insert("toys".into(), serde_json::to_value(&self.toys)?);
        if let Some(a) = self.entropy_anova(ANOVA_MIN_PROBLEMS) {
            obj.insert("anova_entropy_by_trial".into(), serde_json::to_value(a)?);
        }
        if let Some(all) = self.questionnaire_stats(None) {
            let mut by = serde_json::Map::new();
            for g in &self.groups {
                if let Some(s) = self.questionnaire_stats(Some(&g.condition)) {
                    by.insert(g.condition.clone(), serde_json::to_value(s)?);
                }
            }
            obj.insert(
                "questionnaires".into(),
                serde_json::json!({ "all": all, "by_condition": by }),
            );
        }
        obj.insert("final_q_by_toy".into(), fig6.into());
        if let Some(arms) = &self.arms {
            arms.json_into(obj)?;
        }
        Ok(value)
    }

    /// A plain-text summary: each group's numbers, then the comparison.
    /// Fig. 5's analysis of variance, when there are at least two groups and every group has `min_problems`
    /// problems that reached a second trial.
    pub fn entropy_anova(&self, min_problems: usize) -> Option<EntropyAnova> {
        if self.groups.len() < 2 {
            return None;
        }
        let names: Vec<String> = self.groups.iter().map(|g| g.condition.clone()).collect();
        // (group, trial number, entropy before the trial) of every trial that counts
        let mut rows = Vec::new();
        for rec in &self.recordings {
            let Some(g) = names.iter().position(|n| *n == rec.header.meta.condition) else {
                continue;
            };
            rows.extend(rec.trials().map(|t| (g, t.trial, t.entropy_bits)));
        }
        let reached = |g: usize, k: u32| rows.iter().filter(|r| r.0 == g && r.1 == k).count();
        let mut k = 0;
        while (0..names.len()).all(|g| reached(g, k + 1) >= min_problems) {
            k += 1;
        }
        if k < 2 {
            return None;
        }
        let obs: Vec<(usize, usize, f64)> = rows
            .iter()
            .filter(|r| r.1 >= 1 && r.1 <= k)
            .map(|r| ((r.1 - 1) as usize, r.0, r.2))
            .collect();
        let t = two_way_type2(&obs)?;
        Some(EntropyAnova {
            trials: k,
            min_problems,
            groups: names,
            trial: t.a,
            group: t.b,
            interaction: t.interaction,
            residual_df: t.residual_df,
            n: t.n,
        })
    }

    pub fn to_text(&self) -> String {
        let mut out = format!("sessions            {}\n", self.recordings.len());
        let warnings = self.warnings();
        if !warnings.is_empty() {
            out.push_str(&format!(
                "warnings            {} (what the numbers below do not use)\n",
                warnings.len()
            ));
            for w in &warnings {
                out.push_str(&format!("  - {w}\n"));
            }
        }
        for g in &self.groups {
            let name = if g.condition.is_empty() {
                "(no condition)"
            } else {
                &g.condition
            };
            out.push_str(&format!("\n== {name}: {} sessions\n", g.sessions));
            out.push_str(&g.report.to_text());
        }
        if let (Some(c), [a, b]) = (&self.comparison, self.groups.as_slice()) {
            out.push_str(&format!(
                "\n== Wilcoxon-Mann-Whitney, {} against {}\n",
                a.condition, b.condition
            ));
            for (k, t) in c.measures() {
                out.push_str(&format!("{k:<20}{}\n", t.describe()));
            }
        }
        if let Some(a) = self.entropy_anova(ANOVA_MIN_PROBLEMS) {
            out.push_str(&format!("\n== {}\n", a.title()));
            for (name, line) in a.effects() {
                out.push_str(&format!("{name:<20}{line}\n"));
            }
        }
        if let Some(arms) = &self.arms {
            out.push_str(&arms.to_text());
        }
        if let Some(items) = self.questionnaire_stats(None) {
            out.push_str("\n== Questionnaires (all sessions)\n");
            for i in &items {
                out.push_str(&format!("{}\n", i.item));
                for p in &i.phases {
                    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
                    out.push_str(&format!(
                        "  {:<5} n = {}, missing {}, mean {}, SD {}, median {}, counts {:?}\n",
                        format!("{:?}", p.phase).to_lowercase(),
                        p.n,
                        p.missing,
                        f(p.mean),
                        f(p.sd),
                        f(p.median),
                        p.counts
                    ));
                }
                if let Some(w) = &i.signed_rank {
                    out.push_str(&format!(
                        "  Wilcoxon signed-rank: {} pairs ({} unchanged), W+ = {}, z = {:.3}, p = {:.4}{}\n",
                        w.n,
                        w.zeros,
                        w.w_plus,
                        w.z,
                        w.p,
                        w.p_exact.map_or(String::new(), |p| format!(", exact p = {p:.4}"))
                    ));
                }
                if let Some(m) = &i.mcnemar {
                    out.push_str(&format!(
                        "  McNemar: b = {}, c = {}, exact p = {:.4}\n",
                        m.b, m.c, m.p
                    ));
                }
            }
        }
        out
    }
}

pub use super::report::{FIG5_BY_ARM, QUESTIONNAIRE_FIGURE, ReportError, write_report};

#[cfg(test)]
mod tests {
    use super::*;

    fn session(seed: u64, condition: &str) -> Recording {
        super::super::testing::recorded_in(seed, condition)
    }

    /// Fig. 5's analysis over simulated groups: K follows the paper's rule, the degrees of freedom follow K
    /// and the groups, and the entropy falls with the trial number as the learner learns.
    #[test]
    fn the_entropy_anova_takes_the_trials_enough_problems_reached() {
        let recordings: Vec<Recording> = (0..8)
            .map(|s| session(s, "ASD"))
            .chain((100..108).map(|s| session(s, "TD")))
            .collect();
        let analysis = Analysis::new(recordings);
        let a = analysis.entropy_anova(ANOVA_MIN_PROBLEMS).unwrap();
        assert_eq!(a.groups, vec!["ASD".to_string(), "TD".to_string()]);
        let reached = |k: u32, c: &str| {
            analysis
                .recordings
                .iter()
                .filter(|r| r.header.meta.condition == c)
                .flat_map(crate::timeline::Recording::trials)
                .filter(|t| t.trial == k)
                .count()
        };
        for c in ["ASD", "TD"] {
            assert!(reached(a.trials, c) >= ANOVA_MIN_PROBLEMS);
        }
        assert!(
            ["ASD", "TD"]
                .iter()
                .any(|c| reached(a.trials + 1, c) < ANOVA_MIN_PROBLEMS)
        );
        assert_eq!(a.trial.df, (a.trials - 1) as f64);
        assert_eq!(a.group.df, 1.0);
        let taken: usize = (1..=a.trials)
            .map(|k| reached(k, "ASD") + reached(k, "TD"))
            .sum();
        assert_eq!(a.n, taken);
        assert!(a.trial.p < 1e-3, "{a:?}");
        let interaction = a.interaction.unwrap();
        assert_eq!(interaction.df, (a.trials - 1) as f64);
        for p in [a.trial.p, a.group.p, interaction.p] {
            assert!((0.0..=1.0).contains(&p));
        }
        let json = analysis.to_json().unwrap();
        assert_eq!(json["anova_entropy_by_trial"]["trials"], a.trials);
        assert!(analysis.to_text().contains("Two-way ANOVA"));
        // one group, or too few problems: no analysis
        assert_eq!(analysis.entropy_anova(10_000), None);
    }
}
