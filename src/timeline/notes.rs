//! Notes and bookmarks added while reviewing a session. They go to a side file next to the recording
//! (`X.notes.ron` beside `X.ron`), one RON line each, appended with one write: the recording itself is never
//! opened for writing.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Why the side file of notes could not be read or added to.
#[derive(Debug, thiserror::Error)]
pub enum NotesError {
    /// Reading, opening or writing the side file failed (`what` is the verb).
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("a note could not be written as RON")]
    Encode(#[from] ron::Error),
}

fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> NotesError {
    let path = path.to_path_buf();
    move |source| NotesError::Io { what, path, source }
}

/// One note or bookmark of a review, at a time of the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReviewNote {
    pub t_us: u64,
    pub bookmark: bool,
    pub text: String,
}

/// The review notes of one session.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SideNotes {
    pub notes: Vec<ReviewNote>,
    /// Lines of the side file that could not be read.
    pub warnings: Vec<String>,
}

/// The suffix of side files (they are not timelines).
pub const SUFFIX: &str = super::NOTES_SUFFIX;

impl SideNotes {
    /// `sessions/X.ron` gives `sessions/X.notes.ron`.
    pub fn path_for(session: &Path) -> PathBuf {
        let stem = session
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        session.with_file_name(format!("{stem}{SUFFIX}"))
    }

    /// Reads a side file; none yet is an empty set.
    pub fn load(path: &Path) -> Result<Self, NotesError> {
        // like every text a user's folder holds: a regular file, bounded, a byte-order mark dropped
        let text = match crate::files::read_text(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(e) => return Err(io("reading", path)(e)),
        };
        let mut out = Self::default();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match ron::from_str::<ReviewNote>(line) {
                Ok(n) => out.notes.push(n),
                Err(e) => out.warnings.push(format!(
                    "{} line {}: {}",
                    path.display(),
                    i + 1,
                    crate::files::excerpt(&e.to_string(), 300)
                )),
            }
        }
        out.notes.sort_by_key(|n| n.t_us);
        Ok(out)
    }

    /// Appends a note to the side file and keeps it.
    pub fn add(&mut self, path: &Path, note: ReviewNote) -> Result<(), NotesError> {
        let mut line = ron::to_string(&note)?;
        line.push('\n');
        use std::os::unix::fs::OpenOptionsExt;
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .mode(0o600)
            .open(path)
            .map_err(io("opening", path))?;
        file.write_all(line.as_bytes())
            .map_err(io("writing", path))?;
        let at = self.notes.partition_point(|n| n.t_us <= note.t_us);
        self.notes.insert(at, note);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A side file that is a device (a link to /dev/zero) is refused at once, not read for ever.
    #[test]
    fn a_side_file_that_is_no_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let side = dir.path().join("S1.notes.ron");
        std::os::unix::fs::symlink("/dev/zero", &side).unwrap();
        let e = SideNotes::load(&side).unwrap_err();
        let e = crate::files::chain(&e);
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn notes_go_to_the_side_file_and_come_back() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("S1.ron");
        std::fs::write(&session, "the recording\n").unwrap();
        let side = SideNotes::path_for(&session);
        assert_eq!(side, dir.path().join("S1.notes.ron"));
        let mut notes = SideNotes::load(&side).unwrap();
        assert!(notes.notes.is_empty());
        notes
            .add(
                &side,
                ReviewNote {
                    t_us: 5_000_000,
                    bookmark: false,
                    text: "child looks away".into(),
                },
            )
            .unwrap();
        notes
            .add(
                &side,
                ReviewNote {
                    t_us: 1_000_000,
                    bookmark: true,
                    text: "start".into(),
                },
            )
            .unwrap();
        let back = SideNotes::load(&side).unwrap();
        assert_eq!(back.notes, notes.notes);
        assert_eq!(back.notes[0].text, "start");
        assert_eq!(
            std::fs::read_to_string(&session).unwrap(),
            "the recording\n"
        );
    }
}
