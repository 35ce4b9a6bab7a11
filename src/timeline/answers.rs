//! The questionnaire answers of a session's children, kept beside the recording and never inside it
//! (`X.answers.ron` beside `X.ron`): one RON line per answer, appended with one write and flushed to disk, so
//! that a crash loses nothing already entered. Readable by its owner only, like the recording.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::questionnaire::Answer;

/// The side file's suffix.
pub const SUFFIX: &str = ".answers.ron";

/// Why the answers could not be read or added to.
#[derive(Debug, thiserror::Error)]
pub enum AnswersError {
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("an answer could not be written as RON")]
    Encode(#[from] ron::Error),
}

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
        let stem = session
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        session.with_file_name(format!("{stem}{SUFFIX}"))
    }

    /// Reads a side file; none yet is no answers.
    pub fn load(path: &Path) -> Result<Self, AnswersError> {
        let text = match crate::files::read_text(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(source) => {
                return Err(AnswersError::Io {
                    what: "reading",
                    path: path.to_path_buf(),
                    source,
                });
            }
        };
        let mut out = Self::default();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match ron::from_str::<Answer>(line) {
                Ok(a) => out.answers.push(a),
                Err(e) => out.warnings.push(format!(
                    "{} line {}: {}",
                    path.display(),
                    i + 1,
                    crate::files::excerpt(&e.to_string(), 300)
                )),
            }
        }
        Ok(out)
    }

    /// Appends an answer to the side file (created 0600 if new), flushed to disk, and keeps it.
    pub fn add(&mut self, path: &Path, answer: Answer) -> Result<(), AnswersError> {
        use std::os::unix::fs::OpenOptionsExt;
        let io = |what| {
            let path = path.to_path_buf();
            move |source| AnswersError::Io { what, path, source }
        };
        let mut line = ron::to_string(&answer)?;
        line.push('\n');
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .mode(0o600)
            .open(path)
            .map_err(io("opening"))?;
        file.write_all(line.as_bytes()).map_err(io("writing"))?;
        file.sync_data().map_err(io("writing"))?;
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
        Answer {
            child: child.into(),
            item: item.into(),
            phase,
            value,
            time: String::new(),
        }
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
