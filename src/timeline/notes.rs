//! Notes and bookmarks added while reviewing a session. They go to a side file next to the recording
//! (`X.notes.ron` beside `X.ron`), one RON line each, appended with one write: the recording itself is never
//! opened for writing.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Why the side file of notes could not be read or added to.
pub type NotesError = super::side::SideFileError;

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
        super::side::path_for(session, SUFFIX)
    }

    /// Reads a side file; none yet is an empty set.
    pub fn load(path: &Path) -> Result<Self, NotesError> {
        let Some((mut notes, warnings)) = super::side::read::<ReviewNote>(path)? else {
            return Ok(Self::default());
        };
        notes.sort_by_key(|n: &ReviewNote| n.t_us);
        Ok(Self { notes, warnings })
    }

    /// Appends a note to the side file and keeps it.
    pub fn add(&mut self, path: &Path, note: ReviewNote) -> Result<(), NotesError> {
        super::side::append(path, &note)?;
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
        // one RON line each, in the order they were added, readable by the owner only
        assert_eq!(
            std::fs::read_to_string(&side).unwrap(),
            "(t_us:5000000,bookmark:false,text:\"child looks away\")\n\
             (t_us:1000000,bookmark:true,text:\"start\")\n"
        );
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&side).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // read back in the session's order, the bookmark at 1 s first
        let back = SideNotes::load(&side).unwrap();
        assert_eq!(back.notes, notes.notes);
        assert_eq!(
            back.notes[0],
            ReviewNote {
                t_us: 1_000_000,
                bookmark: true,
                text: "start".into()
            }
        );
        assert_eq!(back.notes[1].t_us, 5_000_000);
        assert!(back.warnings.is_empty());
        assert_eq!(
            std::fs::read_to_string(&session).unwrap(),
            "the recording\n"
        );
    }
}
