//! The questionnaire answers of a session's children, kept beside the recording and never inside it
//! (`X.answers.ron` beside `X.ron`): one RON line per answer, appended with one write and flushed to disk, so
//! that a crash loses nothing already entered. Readable by its owner only, like the recording.

use std::path::{Path, PathBuf};

use crate::questionnaire::Answer;

/// The side file's suffix.
pub const SUFFIX: &str = ".answers.ron";

/// Why the answers could not be read or added to.
pub type AnswersError = super::side::SideFileError;

/// The answers of one session, in the order they were entered (a later answer to the same child, item and
/// phase replaces an earlier one: a corrected tap).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Answers {
    pub answers: Vec<Answer>,
    /// Lines of the side file that could not be read.
    pub warnings: Vec<String>,
}

impl Answers {
    /// `sessions/X.ron` gives `sessions/X.answers.ron`.
    pub fn path_for(session: &Path) -> PathBuf {
        super::side::path_for(session, SUFFIX)
    }

    /// Reads a side file; none yet is no answers.
    pub fn load(path: &Path) -> Result<Self, AnswersError> {
        Ok(match super::side::read::<Answer>(path)? {
            Some((answers, warnings)) => Self { answers, warnings },
            None => Self::default(),
        })
    }

    /// Appends an answer to the side file (created 0600 if new), flushed to disk, and keeps it.
    pub fn add(&mut self, path: &Path, answer: Answer) -> Result<(), AnswersError> {
        super::side::append(path, &answer)?;
        self.answers.push(answer);
        Ok(())
    }

    /// The last answer of each child to each item in each phase (corrections replace what they correct).
    pub fn latest(&self) -> Vec<&Answer> {
        let mut out: Vec<&Answer> = Vec::new();
        for a in &self.answers {
            match out
                .iter_mut()
                .find(|o| o.child == a.child && o.item == a.item && o.phase == a.phase)
            {
                Some(o) => *o = a,
                None => out.push(a),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::questionnaire::Phase;
    use std::os::unix::fs::PermissionsExt;

    fn answer(child: &str, item: &str, phase: Phase, value: Option<u8>) -> Answer {
        Answer::new(child, item, phase, value)
    }

    #[test]
    fn answers_go_to_their_side_file_and_come_back_latest_first() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("S1.ron");
        let path = Answers::path_for(&session);
        assert!(path.ends_with("S1.answers.ron"));
        let mut a = Answers::load(&path).unwrap();
        assert!(a.answers.is_empty());
        a.add(&path, answer("C1", "fun", Phase::Post, Some(4)))
            .unwrap();
        a.add(&path, answer("C2", "fun", Phase::Post, None))
            .unwrap();
        a.add(&path, answer("C1", "fun", Phase::Post, Some(5)))
            .unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("not an answer\n");
        std::fs::write(&path, text).unwrap();
        let back = Answers::load(&path).unwrap();
        assert_eq!(back.answers.len(), 3);
        assert_eq!(back.warnings.len(), 1);
        let latest = back.latest();
        assert_eq!(latest.len(), 2);
        assert_eq!(latest[0].value, Some(5));
        assert_eq!(latest[1].value, None, "a missing answer stays missing");
    }
}
