//! The analysis of a folder of sessions, grouped by condition: the paper's numbers (section 6) per group, the
//! two-group comparison, and the data of its figures (Fig. 5: entropy by trial; Fig. 6: final Q values by
//! correct toy; the histogram of trials per problem).

use std::collections::BTreeMap;

use serde::Serialize;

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
    pub comparison: Option<serde_json::Value>,
    pub recordings: Vec<Recording>,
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

fn group(condition: &str, recordings: &[&Recording], toys: usize) -> Group {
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
        Self {
            toys,
            all,
            groups,
            comparison,
            recordings,
        }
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
        obj.insert("final_q_by_toy".into(), fig6.into());
        Ok(value)
    }

    /// A plain-text summary: each group's numbers, then the comparison.
    pub fn to_text(&self) -> String {
        let mut out = format!("sessions            {}\n", self.recordings.len());
        for g in &self.groups {
            let name = if g.condition.is_empty() {
                "(no condition)"
            } else {
                &g.condition
            };
            out.push_str(&format!("\n== {name}: {} sessions\n", g.sessions));
            out.push_str(&g.report.to_text());
        }
        if let Some(serde_json::Value::Object(c)) = &self.comparison {
            let names: Vec<&str> = self.groups.iter().map(|g| g.condition.as_str()).collect();
            out.push_str(&format!(
                "\n== Wilcoxon-Mann-Whitney, {} against {}\n",
                names[0], names[1]
            ));
            for (k, v) in c {
                let z = v.get("z").and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
                let p = v.get("p").and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
                out.push_str(&format!("{k:<20}z = {z:.3}, p = {p:.4}\n"));
            }
        }
        out
    }
}

/// What `report` writes into its folder, by file name.
pub const REPORT_FILES: [&str; 6] = [
    "summary.json",
    "summary.txt",
    "fig5-entropy-by-trial.svg",
    "fig6-final-q.svg",
    "trials-per-problem.svg",
    "trials.csv",
];

/// Why a report could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("the statistics could not be written as JSON")]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Export(#[from] crate::timeline::export::ExportError),
    /// Creating the folder or writing a file failed (`what` is the verb).
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Writes the numbers and figures of the sessions into `out` (created if needed), and each session's events
/// for ELAN under `out/elan/`. Returns the files written.
pub fn write_report(
    analysis: &Analysis,
    out: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, ReportError> {
    let io = |what, path: &std::path::Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { what, path, source }
    };
    // everything is made first: a report that cannot be made (sessions with different toys) writes nothing
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (
            "summary.json".into(),
            serde_json::to_string_pretty(&analysis.to_json()?)?.into_bytes(),
        ),
        ("summary.txt".into(), analysis.to_text().into_bytes()),
        (
            "fig5-entropy-by-trial.svg".into(),
            super::figures::entropy_by_trial(analysis).into_bytes(),
        ),
        (
            "fig6-final-q.svg".into(),
            super::figures::final_q(analysis).into_bytes(),
        ),
        (
            "trials-per-problem.svg".into(),
            super::figures::trials_per_problem(analysis).into_bytes(),
        ),
    ];
    let mut csv = Vec::new();
    if !analysis.recordings.is_empty() {
        crate::timeline::export::write_trials_csv(&mut csv, &analysis.recordings)?;
    }
    files.push(("trials.csv".into(), csv));
    for rec in &analysis.recordings {
        let mut text = Vec::new();
        crate::timeline::export::write_elan_with_notes(&mut text, rec)?;
        let stem = rec
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| rec.session_id().to_string());
        files.push((format!("elan/{stem}.txt"), text));
    }
    std::fs::create_dir_all(out.join("elan")).map_err(io("creating", out))?;
    let mut written = Vec::new();
    for (name, bytes) in files {
        let path = out.join(name);
        std::fs::write(&path, bytes).map_err(io("writing", &path))?;
        written.push(path);
    }
    Ok(written)
}
