//! A study's table, one row per group (wide, for R, SPSS or JASP): the group, its sessions and how the last
//! ended, the paper's numbers over its sessions that count (not excluded), and the mean answer of its
//! children to each questionnaire item before and after playing.

use std::io::Write;

use super::Study;
use super::status::{StudyStatus, belongs};
use crate::questionnaire::{Phase, Questionnaire};
use crate::stats::Summary;
use crate::timeline::Recording;
use crate::timeline::answers::Answers;

/// The first columns, before the questionnaire's (`ITEM_before`, `ITEM_after` for each item asked then).
pub const COLUMNS: [&str; 14] = [
    "id",
    "condition",
    "arm",
    "state",
    "sessions",
    "last_ended",
    "problems",
    "trials_per_problem",
    "final_entropy",
    "final_q_entropy",
    "lucky_first_guesses",
    "perseverative_errors",
    "win_shifts",
    "children",
];

/// The questionnaire's columns: each item's key with `_before` and `_after`, for the phases it is asked in.
pub fn questionnaire_columns(q: &Questionnaire) -> Vec<(String, String, Phase)> {
    let mut out = Vec::new();
    for i in &q.items {
        for (phase, suffix) in [(Phase::Pre, "before"), (Phase::Post, "after")] {
            if i.asked.includes(phase) {
                out.push((format!("{}_{suffix}", i.key), i.key.clone(), phase));
            }
        }
    }
    out
}

fn number(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or_else(String::new, |v| format!("{v}"))
}

/// Why the table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum StudyExportError {
    #[error("writing the table")]
    Csv(#[from] csv::Error),
    #[error("writing the table")]
    Io(#[from] std::io::Error),
}

/// Writes the table of `study` (its progress in `status`) from the recordings of its folder.
pub fn write_groups_csv<W: Write>(
    out: W,
    study: &Study,
    status: &StudyStatus,
    recordings: &[(Recording, Answers)],
    questionnaire: &Questionnaire,
) -> Result<(), StudyExportError> {
    let items = questionnaire_columns(questionnaire);
    let mut w = csv::Writer::from_writer(out);
    let header: Vec<&str> = COLUMNS
        .iter()
        .copied()
        .chain(items.iter().map(|(c, _, _)| c.as_str()))
        .collect();
    w.write_record(&header)?;
    for g in &status.groups {
        let kept: Vec<&(Recording, Answers)> = recordings
            .iter()
            .filter(|(r, _)| belongs(r, study, &g.id) && study.exclusion(r.session_id()).is_none())
            .collect();
        let mut summary = Summary::new();
        for (r, _) in &kept {
            summary.add_recording(r);
        }
        let report = summary.report();
        let last = kept
            .iter()
            .max_by(|a, b| a.0.header.started_wall.cmp(&b.0.header.started_wall))
            .map(|(r, _)| super::status::ending(r))
            .unwrap_or_default();
        let answers: Vec<&crate::questionnaire::Answer> = kept
            .iter()
            .flat_map(|(_, a)| a.latest())
            .filter(|a| super::status::countable(questionnaire, a))
            .collect();
        let mut children: Vec<String> = kept
            .iter()
            .flat_map(|(r, a)| {
                a.latest()
                    .into_iter()
                    .filter(|x| super::status::countable(questionnaire, x))
                    .map(move |x| format!("{}/{}", r.session_id(), x.child))
            })
            .collect();
        children.sort_unstable();
        children.dedup();
        let has_problems = report.problems > 0;
        let mut row: Vec<String> = vec![
            g.id.clone(),
            g.condition.clone(),
            g.arm.clone(),
            g.state.as_str().into(),
            kept.len().to_string(),
            last,
            // a group with no session that counts has no numbers, not a count of none
            if kept.is_empty() {
                String::new()
            } else {
                report.problems.to_string()
            },
            number(report.trials_per_problem.mean),
            number(report.final_entropy.mean),
            number(report.final_q_entropy.mean),
            if has_problems {
                report.lucky_first_guesses.to_string()
            } else {
                String::new()
            },
            if has_problems {
                report.perseverative_errors.to_string()
            } else {
                String::new()
            },
            if has_problems {
                report.win_shifts.to_string()
            } else {
                String::new()
            },
            children.len().to_string(),
        ];
        for (_, key, phase) in &items {
            let values: Vec<f64> = answers
                .iter()
                .filter(|a| a.item == *key && a.phase == *phase)
                .filter_map(|a| a.value.map(f64::from))
                .collect();
            row.push(if values.is_empty() {
                String::new()
            } else {
                number(Some(values.iter().sum::<f64>() / values.len() as f64))
            });
        }
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}
