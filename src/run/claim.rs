//! A claim on a study's group while its session is being set up, so that two runs started at once (two
//! consoles, a console and a headless run) never record the same group: the claim waits for another run's,
//! refuses a group a running session records, and is held until the recording exists (which then holds its
//! own lock, as [`crate::timeline::is_being_recorded`] reads).

use std::path::Path;

use crate::study::StudyDir;

/// A claim on a study while a session of one of its groups is being set up: nobody else starts the same group
/// until the recording exists (and holds its own lock). Dropped, it lets the next claim in.
#[derive(Debug)]
pub struct Claim(
    #[allow(dead_code, reason = "held for its lock")] crate::study::exclude::StudyLock,
);

/// Why a group could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    #[error("group {group} is being run by another session now ({session}): choose another group")]
    Running { group: String, session: String },
    #[error("taking the study's lock")]
    Lock(#[source] Box<crate::study::StudyError>),
}

impl ClaimError {
    /// Whether the claim was refused (another session runs the group, or is starting): the researcher's to
    /// sort out, as a usage error is, rather than a failure of the machine.
    pub fn is_refusal(&self) -> bool {
        matches!(self, ClaimError::Running { .. })
    }
}

/// Claims `group` of the study in `dir` for a session about to be recorded: waits for another run's claim,
/// then refuses a group a running session records. Hold the claim until the recording is created.
pub fn claim(dir: &Path, group: &str) -> Result<Claim, ClaimError> {
    // the study's own lock, which an exclusion being written holds too: held for milliseconds
    let lock = StudyDir(dir.to_path_buf())
        .lock()
        .map_err(|e| ClaimError::Lock(Box::new(e)))?;
    let sessions = StudyDir(dir.to_path_buf()).sessions();
    for file in crate::timeline::timeline_files(&sessions).unwrap_or_default() {
        if crate::timeline::is_being_recorded(&file)
            && let Ok(rec) = crate::timeline::read_timeline(&file)
            && rec.header.meta.group_id == group
        {
            return Err(ClaimError::Running {
                group: group.into(),
                session: rec.session_id().to_string(),
            });
        }
    }
    Ok(Claim(lock))
}
