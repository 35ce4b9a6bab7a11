//! Reading sessions back: the tolerant reader (bounded lines, a cut last line, warnings for what it cannot
//! read), and the session files of a folder, each session counted once.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::*;

/// The longest line a timeline may have (a decision or a trial takes a few hundred bytes).
pub const MAX_LINE_BYTES: usize = 1 << 20;
/// The largest timeline read: a session of three hours writes a few megabytes, so a file past this is no
/// session of this program's, and reading it would hold gigabytes.
pub const MAX_TIMELINE_BYTES: u64 = 256 << 20;

/// A session read back from its file.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    pub header: Header,
    pub events: Vec<Event>,
    /// Lines that could not be read (a torn last line after a crash, or damage), with their line numbers.
    pub warnings: Vec<String>,
}

impl Recording {
    /// Whether the session ended normally (it has an `Ended` event).
    pub fn is_complete(&self) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Ended { .. }))
    }

    /// The trials that count: an undone press takes its trial (and the problem end it caused) out.
    pub fn trials(&self) -> impl Iterator<Item = &TrialRecord> {
        self.effective_events()
            .into_iter()
            .filter_map(|e| match &e.kind {
                EventKind::Trial(t) => Some(t),
                _ => None,
            })
    }

    /// The events without the trials that were undone (and the problem ends they caused). The undo itself
    /// stays, as an operator action and a deviation.
    pub fn effective_events(&self) -> Vec<&Event> {
        let mut kept: Vec<&Event> = Vec::with_capacity(self.events.len());
        for e in &self.events {
            if let EventKind::Undone { problem, trial } = &e.kind {
                let undone = kept.iter().rposition(|k| {
                    matches!(&k.kind, EventKind::Trial(t) if t.problem == *problem && t.trial == *trial)
                });
                if let Some(i) = undone {
                    kept.remove(i);
                    let tail_end = kept[i..].iter().position(
                        |k| matches!(&k.kind, EventKind::ProblemEnded(p) if p.problem == *problem),
                    );
                    if let Some(j) = tail_end {
                        kept.remove(i + j);
                    }
                }
            }
            kept.push(e);
        }
        kept
    }

    /// The session's name for tables: its id.
    pub fn session_id(&self) -> &str {
        &self.header.session_id
    }
}

/// Why a file could not be read as a timeline. Each says which file.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{} is not a timeline", path.display())]
    NotAFile {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{what} {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{}: line {line} is longer than {MAX_LINE_BYTES} bytes: not a timeline", path.display())]
    LineTooLong { path: PathBuf, line: usize },
    #[error(
        "{}: {bytes} bytes, more than a timeline's {MAX_TIMELINE_BYTES} (a three-hour session writes a few MB): not read",
        path.display()
    )]
    TooBig { path: PathBuf, bytes: u64 },
    #[error("{} is empty: not a timeline", path.display())]
    Empty { path: PathBuf },
    #[error("{}: line 1 is not a timeline header: {excerpt}", path.display())]
    BadHeader { path: PathBuf, excerpt: String },
    #[error("{}: not a kaspar-teach timeline", path.display())]
    Foreign { path: PathBuf },
    #[error(
        "{}: timeline format version {version} is newer than this program reads ({FORMAT_VERSION})",
        path.display()
    )]
    TooNew { path: PathBuf, version: u32 },
    #[error(
        "{}: its header's configuration names no toys (toys: []), which no session plays: not a whole recording",
        path.display()
    )]
    NoToys { path: PathBuf },
}

/// Reads a timeline. A last line cut short (the program died while writing it) is dropped with a warning;
/// an unreadable line elsewhere is skipped with a warning naming it. A missing or foreign header is an error.
pub fn read_timeline(path: &Path) -> Result<Recording, ReadError> {
    let at = || path.to_path_buf();
    crate::files::check_regular(path)
        .map_err(|source| ReadError::NotAFile { path: at(), source })?;
    let file = File::open(path).map_err(|source| ReadError::Io {
        what: "opening",
        path: at(),
        source,
    })?;
    if let Ok(meta) = file.metadata()
        && meta.len() > MAX_TIMELINE_BYTES
    {
        return Err(ReadError::TooBig {
            path: at(),
            bytes: meta.len(),
        });
    }
    let mut lines = Lines {
        reader: BufReader::new(file),
        path,
        number: 0,
    };
    // a file ends with '\n' after every complete line; split leaves no empty tail for it
    let Some(first) = lines.next_line()? else {
        return Err(ReadError::Empty { path: at() });
    };
    let first = String::from_utf8_lossy(&first);
    // a byte-order mark (an editor's) is not part of the header
    let first = first.strip_prefix('\u{feff}').unwrap_or(&first);
    let header: Header = ron::from_str(first).map_err(|e| ReadError::BadHeader {
        path: at(),
        excerpt: crate::files::excerpt(&e.to_string(), 300),
    })?;
    if header.format != FORMAT_NAME {
        return Err(ReadError::Foreign { path: at() });
    }
    if header.version > FORMAT_VERSION {
        return Err(ReadError::TooNew {
            path: at(),
            version: header.version,
        });
    }
    if header.config.toys.is_empty() {
        return Err(ReadError::NoToys { path: at() });
    }
    let (events, warnings) = parse_events(&mut lines)?;
    Ok(Recording {
        path: path.to_path_buf(),
        header,
        events,
        warnings,
    })
}

/// The file's lines (without their `\n`), one at a time, each at most [`MAX_LINE_BYTES`]: a huge line is
/// refused, not swallowed, and no more than one line is held at once.
struct Lines<'a> {
    reader: BufReader<File>,
    path: &'a Path,
    /// The number of the last line read (from 1).
    number: usize,
}

impl Lines<'_> {
    fn next_line(&mut self) -> Result<Option<Vec<u8>>, ReadError> {
        let mut line = Vec::new();
        let n = (&mut self.reader)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut line)
            .map_err(|source| ReadError::Io {
                what: "reading",
                path: self.path.to_path_buf(),
                source,
            })?;
        if n == 0 {
            return Ok(None);
        }
        self.number += 1;
        if line.last() == Some(&b'\n') {
            line.pop();
        } else if line.len() > MAX_LINE_BYTES {
            return Err(ReadError::LineTooLong {
                path: self.path.to_path_buf(),
                line: self.number,
            });
        }
        Ok(Some(line))
    }
}

/// The most warnings of one kind listed for a file; past it they are counted in one last line.
pub const MAX_WARNINGS: usize = 20;

/// The reader's warnings: the first [`MAX_WARNINGS`] of each kind listed, the rest counted.
#[derive(Default)]
struct Said {
    lines: Vec<String>,
    unreadable: usize,
    repeated: usize,
}

impl Said {
    fn unreadable(&mut self, line: String) {
        self.unreadable += 1;
        if self.unreadable <= MAX_WARNINGS {
            self.lines.push(line);
        }
    }

    fn done(mut self) -> Vec<String> {
        if self.unreadable > MAX_WARNINGS {
            self.lines.push(format!(
                "{} more unreadable lines skipped (the first {MAX_WARNINGS} are listed)",
                self.unreadable - MAX_WARNINGS
            ));
        }
        if self.repeated > 0 {
            self.lines.push(format!(
                "{} line{} repeated the line before {} exactly, which a recording never does (a copy's \
                 damage): read once",
                self.repeated,
                if self.repeated == 1 { "" } else { "s" },
                if self.repeated == 1 { "it" } else { "them" },
            ));
        }
        self.lines
    }
}

/// The events of the lines after the header; what a writer never produces is said once each (a line that
/// repeats the one before it exactly is read once), a last line cut short is dropped and an unreadable line
/// elsewhere skipped, each with a warning (the first [`MAX_WARNINGS`] listed, the rest counted).
fn parse_events(lines: &mut Lines<'_>) -> Result<(Vec<Event>, Vec<String>), ReadError> {
    let mut events: Vec<Event> = Vec::new();
    let mut said = Said::default();
    let (mut backwards, mut bad_clip) = (false, false);
    let mut previous: Vec<u8> = Vec::new();
    let mut next = lines.next_line()?;
    while let Some(raw) = next.take() {
        let number = lines.number;
        next = lines.next_line()?;
        let last = next.is_none();
        let text = String::from_utf8_lossy(&raw);
        if text.trim().is_empty() {
            continue;
        }
        if raw == previous {
            said.repeated += 1;
            continue;
        }
        match ron::from_str::<Event>(&text) {
            Ok(e) => {
                // what a writer never produces: said once each, the events still read as they are
                if let Some(before) = events.last()
                    && e.t_us < before.t_us
                    && !backwards
                {
                    backwards = true;
                    said.lines.push(format!(
                        "line {number}: time goes backwards ({} us after {} us); the times after it are suspect",
                        e.t_us, before.t_us
                    ));
                }
                if let EventKind::Clip {
                    key,
                    begin_us,
                    end_us,
                    ..
                } = &e.kind
                    && end_us < begin_us
                    && !bad_clip
                {
                    bad_clip = true;
                    said.lines.push(format!(
                        "line {number}: the clip {key} ends ({end_us} us) before it begins ({begin_us} us)"
                    ));
                }
                events.push(e);
            }
            Err(e) if last => said.lines.push(format!(
                "line {number}: the last line is incomplete (the session was cut off while writing it); dropped ({e})"
            )),
            Err(e) => said.unreadable(format!(
                "line {number}: unreadable, skipped ({})",
                crate::files::excerpt(&e.to_string(), 300)
            )),
        }
        previous = raw;
    }
    Ok((events, said.done()))
}

impl Recording {
    /// The pointing poses taught during the session, in order: (location from 1, joint angles).
    pub fn taught_poses(&self) -> impl Iterator<Item = (u32, &[(String, f64)])> {
        self.events.iter().filter_map(|e| match &e.kind {
            EventKind::PoseTaught { location, joints } => Some((*location, joints.as_slice())),
            _ => None,
        })
    }
}

/// The suffix of the review's notes beside a session (`X.notes.ron` beside `X.ron`).
pub const NOTES_SUFFIX: &str = ".notes.ron";
/// The side files kept beside sessions, which folder listings skip: they are not timelines.
pub const SIDE_FILE_SUFFIXES: &[&str] = &crate::files::SIDE_FILE_SUFFIXES;

/// The timeline files in a folder (sorted), or the file itself.
pub fn timeline_files(path: &Path) -> Result<Vec<PathBuf>, ReadError> {
    if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|source| ReadError::Io {
                what: "listing",
                path: path.to_path_buf(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "ron"))
            // the side files beside a session are not sessions
            .filter(|p| {
                let name = p.to_string_lossy();
                !SIDE_FILE_SUFFIXES.iter().any(|s| name.ends_with(s))
            })
            .collect();
        files.sort();
        Ok(files)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

/// The sessions of several files and folders, each once: a file named by the user that cannot be read is an
/// error; a file in a folder that cannot be read (an empty file, a config, a link to nowhere) is skipped with
/// a warning naming it; the same session reached twice (named twice, or as a file and in its folder) is
/// counted once, with a warning. Returns the recordings and the warnings, in the order met.
pub fn read_sessions(paths: &[PathBuf]) -> Result<(Vec<Recording>, Vec<String>), ReadError> {
    let mut out: Vec<Recording> = Vec::new();
    let mut warnings = Vec::new();
    let mut seen: Vec<(String, String, PathBuf)> = Vec::new();
    for p in paths {
        let in_folder = p.is_dir();
        for file in timeline_files(p)? {
            let rec = match read_timeline(&file) {
                Ok(r) => r,
                Err(e) if in_folder => {
                    warnings.push(format!(
                        "{}: skipped: {}",
                        file.display(),
                        crate::files::chain(&e)
                    ));
                    continue;
                }
                Err(e) => return Err(e),
            };
            let key = (
                rec.header.session_id.clone(),
                rec.header.started_wall.clone(),
            );
            if let Some(i) = seen
                .iter()
                .position(|(id, at, _)| (id, at) == (&key.0, &key.1))
            {
                // a copy cut short (a torn copy, a backup taken mid-session) never hides the whole one
                let kept = &out[i];
                let fuller =
                    (rec.is_complete(), rec.events.len()) > (kept.is_complete(), kept.events.len());
                let (counted, other) = if fuller {
                    (file.clone(), seen[i].2.clone())
                } else {
                    (seen[i].2.clone(), file.clone())
                };
                warnings.push(if other == counted {
                    format!("{}: the same session reached twice ({}), counted once", counted.display(), key.0)
                } else {
                    format!(
                        "{} and {} hold the same session ({}): counted once, from {}, the more complete",
                        other.display(),
                        counted.display(),
                        key.0,
                        counted.display()
                    )
                });
                if fuller {
                    seen[i].2.clone_from(&file);
                    out[i] = rec;
                }
                continue;
            }
            seen.push((key.0, key.1, file.clone()));
            for w in &rec.warnings {
                warnings.push(format!("{}: {w}", file.display()));
            }
            if !rec.is_complete() && !super::writer::is_being_recorded(&file) {
                warnings.push(format!(
                    "{}: the session did not end normally; reading what it holds",
                    file.display()
                ));
            } else if !rec.is_complete() {
                warnings.push(format!(
                    "{}: the session is being recorded now; reading what it holds so far",
                    file.display()
                ));
            }
            out.push(rec);
        }
    }
    Ok((out, warnings))
}

#[cfg(test)]
mod side_file_names {
    /// The side files the readers skip are the names the output guard keeps for them.
    #[test]
    fn the_side_files_are_the_names_the_output_guard_keeps() {
        assert_eq!(
            super::SIDE_FILE_SUFFIXES,
            [
                super::NOTES_SUFFIX,
                crate::timeline::answers::SUFFIX,
                crate::timeline::media::SUFFIX,
                crate::timeline::media::VIDEO_SUFFIX
            ]
        );
    }
}

#[cfg(test)]
mod size_bound {
    /// A file past the size bound is refused before it is read, naming it and the bound.
    #[test]
    fn a_timeline_past_the_size_bound_is_refused_before_it_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge.ron");
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(super::MAX_TIMELINE_BYTES + 1).unwrap(); // sparse: no disk used
        let e = super::read_timeline(&path).unwrap_err().to_string();
        assert!(
            e.contains("huge.ron") && e.contains("more than a timeline's"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod versions {
    use crate::game::{Feedback, Outcome};
    use crate::timeline::{Event, EventKind};

    const V1: &str = r#"(t_us:8396712,kind:Trial((round:1,problem:1,location:1,trial:1,true_toy:Some("cat"),guess:"cat",overridden:true,feedback:-1,source:Script,entropy_bits:2.5,p_guess:0.16,phrase:"I have no idea.",q_after:[0.0,0.6],outcome:"Solved",reaction_latency_us:Some(64))))"#;

    fn trial(line: &str) -> (Feedback, Outcome) {
        match ron::from_str::<Event>(line).unwrap().kind {
            EventKind::Trial(t) => (t.feedback, t.outcome),
            other => panic!("{other:?}"),
        }
    }

    /// A version-1 trial (`feedback: -1`, `outcome: "Solved"`) reads as the enums; version 2 writes the enums
    /// and reads them back the same.
    #[test]
    fn a_version_1_trial_reads_as_the_enums_and_version_2_writes_them() {
        assert_eq!(trial(V1), (Feedback::Red, Outcome::Solved));
        let v2 = ron::to_string(&ron::from_str::<Event>(V1).unwrap()).unwrap();
        assert!(
            v2.contains("feedback:Red") && v2.contains("outcome:Solved"),
            "{v2}"
        );
        assert_eq!(trial(&v2), (Feedback::Red, Outcome::Solved));
        assert_eq!(
            trial(&V1.replace("feedback:-1", "feedback:1")).0,
            Feedback::Green
        );
        // what is neither says so in the researcher's words, never a type's name
        for (from, to, said) in [
            ("feedback:-1", "feedback:0", "the press 0 is neither"),
            (
                "feedback:-1",
                "feedback:Blue",
                "the press is none of Green, Red",
            ),
            (
                "feedback:-1",
                "feedback:1.0",
                "the press is none of Green, Red",
            ),
            (
                "feedback:-1",
                "feedback:true",
                "the press is none of Green, Red",
            ),
            ("feedback:-1", "feedback:255", "the press 255 is neither"),
            (
                "\"Solved\"",
                "\"Won\"",
                "the outcome \"Won\" is none of Continue, Solved or GaveUp",
            ),
            (
                "\"Solved\"",
                "Some(\"Solved\")",
                "the outcome is none of Continue",
            ),
        ] {
            let e = ron::from_str::<Event>(&V1.replace(from, to))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(said) && !e.contains("OnDisk") && !e.contains("untagged"),
                "{to}: {e}"
            );
        }
    }
}
