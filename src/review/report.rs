//! Writing a report: the numbers, the figures, the trials CSV and each session's events for ELAN, made in
//! full first and written through the output guard.

use super::analysis::Analysis;

/// Fig. 5 with a line per arm, which `report` writes for a study.
pub const FIG5_BY_ARM: &str = "fig5-entropy-by-trial-by-arm.svg";

/// The questionnaires' figure, which `report` writes when any session has answers.
pub const QUESTIONNAIRE_FIGURE: &str = "questionnaire.svg";

/// Why a report could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("the statistics could not be written as JSON")]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Export(#[from] crate::timeline::export::ExportError),
    /// A file of the report was refused or could not be written (nothing of the report was written then,
    /// unless the failure came in the middle of renaming them into place).
    #[error(transparent)]
    Output(#[from] crate::files::OutputError),
}

/// Each session's name under `elan/`: its file's stem, with its folder's name before it where two sessions
/// of different folders have the same stem (`a/x.ron` and `b/x.ron` give `a-x` and `b-x`), and a number
/// after it where that is not enough.
fn elan_stems(recordings: &[crate::timeline::Recording]) -> Vec<String> {
    let stem = |r: &crate::timeline::Recording| {
        r.path.file_stem().map_or_else(
            || r.session_id().to_string(),
            |s| s.to_string_lossy().into_owned(),
        )
    };
    let plain: Vec<String> = recordings.iter().map(stem).collect();
    let mut taken = std::collections::BTreeSet::new();
    let mut out = Vec::with_capacity(plain.len());
    for (r, s) in recordings.iter().zip(&plain) {
        let shared = plain.iter().filter(|o| *o == s).count() > 1;
        let mut name = if shared {
            let folder = r
                .path
                .parent()
                .and_then(|p| p.file_name())
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            if folder.is_empty() {
                s.clone()
            } else {
                format!("{folder}-{s}")
            }
        } else {
            s.clone()
        };
        let base = name.clone();
        let mut n = 2;
        while !taken.insert(name.clone()) {
            name = format!("{base}-{n}");
            n += 1;
        }
        out.push(name);
    }
    out
}

/// Writes the numbers and figures of the sessions into `out` (created 0700 if needed), and each session's
/// events for ELAN under `out/elan/`, through the output guard: if any of the report's files is already
/// there, nothing is written unless `force`, and no recording or side file is ever written over. Returns the
/// files written.
pub fn write_report(
    analysis: &Analysis,
    out: &std::path::Path,
    force: bool,
) -> Result<Written, ReportError> {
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
    if let Some(arms) = &analysis.arms {
        files.push((
            FIG5_BY_ARM.into(),
            super::figures::entropy_lines(
                &arms.arms,
                analysis.toys.len(),
                "Entropy by trial number (mean ± sd over problems), one line per arm",
            )
            .into_bytes(),
        ));
    }
    if let Some(svg) = super::figures::questionnaire(analysis) {
        files.push((QUESTIONNAIRE_FIGURE.into(), svg.into_bytes()));
    }
    let mut csv = Vec::new();
    if !analysis.recordings.is_empty() {
        crate::timeline::export::write_trials_csv(&mut csv, &analysis.recordings)?;
    }
    files.push(("trials.csv".into(), csv));
    let stems = elan_stems(&analysis.recordings);
    let mut warnings = Vec::new();
    for (rec, stem) in analysis.recordings.iter().zip(stems) {
        let mut text = Vec::new();
        crate::timeline::export::write_elan_with_notes(&mut text, rec)?;
        files.push((format!("elan/{stem}.txt"), text));
        let mut eaf = Vec::new();
        let said = crate::timeline::eaf::write_session_eaf(&mut eaf, rec, &out.join("elan"))?;
        warnings.extend(said.into_iter().map(|w| format!("elan/{stem}.eaf: {w}")));
        files.push((format!("elan/{stem}.eaf"), eaf));
    }
    let mut inputs: Vec<&std::path::Path> = Vec::new();
    let side: Vec<std::path::PathBuf> = analysis
        .recordings
        .iter()
        .flat_map(|r| {
            crate::files::SIDE_FILE_SUFFIXES
                .iter()
                .map(|suffix| crate::timeline::side::path_for(&r.path, suffix))
        })
        .collect();
    inputs.extend(analysis.recordings.iter().map(|r| r.path.as_path()));
    inputs.extend(side.iter().map(std::path::PathBuf::as_path));
    Ok(Written {
        files: crate::files::create_all(out, &files, &inputs, force)?,
        warnings,
    })
}

/// A report written: its files, and what its ELAN documents could not link (a media side file unreadable,
/// media that starts after the session, a media file that is not there).
#[derive(Debug)]
pub struct Written {
    pub files: Vec<std::path::PathBuf>,
    pub warnings: Vec<String>,
}
