//! Exports of recorded sessions. The trials CSV is a contract: header and these columns in this order,
//! `session,round,problem,location,trial,true_toy,guess,overridden,feedback,entropy_bits,p_guess,phrase,` then
//! `q_<toy>` per configured toy (the location's Q values after the trial's update).

use std::io::Write;

use crate::timeline::Recording;

/// The fixed columns before the `q_<toy>` ones.
pub const TRIAL_COLUMNS: [&str; 12] = [
    "session",
    "round",
    "problem",
    "location",
    "trial",
    "true_toy",
    "guess",
    "overridden",
    "feedback",
    "entropy_bits",
    "p_guess",
    "phrase",
];

/// Writes one row per trial of the recordings. All recordings must have the same toys.
pub fn write_trials_csv<W: Write>(out: W, recordings: &[Recording]) -> anyhow::Result<()> {
    let Some(first) = recordings.first() else {
        anyhow::bail!("no recording to export");
    };
    let toys = &first.header.config.toys;
    if let Some(other) = recordings.iter().find(|r| &r.header.config.toys != toys) {
        anyhow::bail!(
            "{} has other toys than {}: export them separately",
            other.path.display(),
            first.path.display()
        );
    }
    let mut w = csv::Writer::from_writer(out);
    let mut header: Vec<String> = TRIAL_COLUMNS.iter().map(|c| c.to_string()).collect();
    header.extend(toys.iter().map(|t| format!("q_{t}")));
    w.write_record(&header)?;
    for rec in recordings {
        for t in rec.trials() {
            let mut row = vec![
                rec.session_id().to_string(),
                (t.round).to_string(),
                t.problem.to_string(),
                t.location.to_string(),
                t.trial.to_string(),
                t.true_toy.clone().unwrap_or_default(),
                t.guess.clone(),
                t.overridden.to_string(),
                t.feedback.to_string(),
                format!("{:.6}", t.entropy_bits),
                format!("{:.6}", t.p_guess),
                t.phrase.clone(),
            ];
            row.extend(t.q_after.iter().map(|q| format!("{q:.6}")));
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    Ok(())
}
