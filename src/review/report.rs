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

/// Writes the numbers and figures of the sessions into `out` (created 0700 if needed), and each session's
/// events for ELAN under `out/elan/`, through the output guard: if any of the report's files is already
/// there, nothing is written unless `force`, and no recording or side file is ever written over. Returns the
/// files written.
pub fn write_report(
    analysis: &Analysis,
    out: &std::path::Path,
    force: bool,
) -> Result<Vec<std::path::PathBuf>, ReportError> {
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
    for rec in &analysis.recordings {
        let mut text = Vec::new();
        crate::timeline::export::write_elan_with_notes(&mut text, rec)?;
        let stem = rec.path.file_stem().map_or_else(
            || rec.session_id().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        files.push((format!("elan/{stem}.txt"), text));
        let mut eaf = Vec::new();
        crate::timeline::eaf::write_session_eaf(&mut eaf, rec, &out.join("elan"))?;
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
    Ok(crate::files::create_all(out, &files, &inputs, force)?)
}
