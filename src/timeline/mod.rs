//! Recorded sessions: the versioned event schema, the append-only writer that loses nothing when the program
//! dies, the tolerant reader, the statistics and the exports.

pub mod describe;
pub mod export;
pub mod notes;
pub mod schema;
pub mod stats;

use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use schema::*;

/// Where a session's events go.
pub trait Recorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()>;
}

/// Keeps events in memory (tests, and the simulator's checks).
#[derive(Debug, Default, Clone)]
pub struct MemoryRecorder {
    pub events: Vec<Event>,
}

impl Recorder for MemoryRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        self.events.push(Event {
            t_us: t.as_micros() as u64,
            kind,
        });
        Ok(())
    }
}

/// A recorder whose events stay readable from outside the session (tests, and the window's live view).
#[derive(Debug, Default, Clone)]
pub struct SharedRecorder {
    events: std::sync::Arc<std::sync::Mutex<Vec<Event>>>,
}

impl SharedRecorder {
    pub fn events(&self) -> Vec<Event> {
        self.events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

impl Recorder for SharedRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        self.events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(Event {
                t_us: t.as_micros() as u64,
                kind,
            });
        Ok(())
    }
}

/// A recorder shared by the session and the program's last-resort paths (a signal, a panic, the session
/// thread's death): whichever comes first writes the one `Ended`; a later end is not written twice.
#[derive(Clone)]
pub struct GuardedRecorder {
    inner: std::sync::Arc<parking_lot::Mutex<Guarded>>,
    /// The file behind it, for the last resort when the recorder is held by a thread that is stuck or
    /// panicking inside it: the `Ended` line is then appended to the file directly.
    path: Option<PathBuf>,
    last_t_us: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

struct Guarded {
    out: Box<dyn Recorder + Send>,
    last_t: Duration,
    ended: bool,
}

impl GuardedRecorder {
    pub fn new(out: Box<dyn Recorder + Send>) -> Self {
        Self {
            inner: std::sync::Arc::new(parking_lot::Mutex::new(Guarded {
                out,
                last_t: Duration::ZERO,
                ended: false,
            })),
            path: None,
            last_t_us: Default::default(),
        }
    }

    /// A guarded timeline file.
    pub fn for_file(writer: TimelineWriter) -> Self {
        let path = writer.path().to_path_buf();
        Self {
            path: Some(path),
            ..Self::new(Box::new(writer))
        }
    }

    /// Appends the `Ended` line to the file itself (one write call, in append mode).
    fn append_end(&self, reason: &str, detail: &str) -> io::Result<bool> {
        let Some(path) = &self.path else {
            return Err(io::Error::other("the recorder is held by a stuck thread"));
        };
        let line = to_line(&Event {
            t_us: self.last_t_us.load(std::sync::atomic::Ordering::SeqCst),
            kind: EventKind::Ended {
                reason: reason.to_string(),
                detail: detail.to_string(),
            },
        })?;
        let mut file = OpenOptions::new().append(true).open(path)?;
        file.write_all(format!("\n{line}\n").as_bytes())?;
        file.sync_data()?;
        Ok(true)
    }

    /// Writes `Ended { reason, detail }` at the time of the last event, unless the recording has ended
    /// already. Waits at most 200 ms for the recorder (a panic may have left it held); returns whether it
    /// wrote.
    pub fn end(&self, reason: &str, detail: &str) -> io::Result<bool> {
        // parking_lot's lock: a thread that panicked inside the recorder has let it go (no poisoning); one
        // that is stuck in it, or the panicking thread itself in the panic hook, still holds it
        let Some(mut guard) = self.inner.try_lock_for(Duration::from_millis(200)) else {
            return self.append_end(reason, detail);
        };
        if guard.ended {
            return Ok(false);
        }
        let t = guard.last_t;
        guard.ended = true;
        guard.out.record(
            t,
            EventKind::Ended {
                reason: reason.to_string(),
                detail: detail.to_string(),
            },
        )?;
        Ok(true)
    }
}

impl Recorder for GuardedRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        let mut g = self.inner.lock();
        if matches!(kind, EventKind::Ended { .. }) {
            if g.ended {
                return Ok(());
            }
            g.ended = true;
        }
        g.last_t = g.last_t.max(t);
        self.last_t_us.store(
            g.last_t.as_micros() as u64,
            std::sync::atomic::Ordering::SeqCst,
        );
        g.out.record(t, kind)
    }
}

/// Appends one RON line per event to a file and hands it to the operating system at once: a process killed at
/// any point leaves every event written before the kill. `sync` also asks the disk to keep it (power loss).
pub struct TimelineWriter {
    file: File,
    path: PathBuf,
    line: String,
    events: u64,
}

fn to_line<T: serde::Serialize>(value: &T) -> io::Result<String> {
    ron::to_string(value).map_err(|e| io::Error::other(e.to_string()))
}

impl TimelineWriter {
    /// Creates the file (and its folder) and writes the header line. Refuses to overwrite an existing file.
    /// A recording holds data about children: the file is readable by its owner only (0600), and so is a
    /// folder created for it (0700).
    pub fn create(path: &Path, header: &Header) -> io::Result<Self> {
        use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(dir)?;
        }
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)?;
        let mut writer = Self {
            file,
            path: path.to_path_buf(),
            line: String::new(),
            events: 0,
        };
        let line = to_line(header)?;
        writer.write_line(&line)?;
        writer.file.sync_data()?;
        Ok(writer)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn events_written(&self) -> u64 {
        self.events
    }

    fn write_line(&mut self, line: &str) -> io::Result<()> {
        self.line.clear();
        self.line.push_str(line);
        self.line.push('\n');
        // one write call per line, no user-space buffer: what returns Ok is in the kernel's hands
        self.file.write_all(self.line.as_bytes())
    }

    /// Asks the disk to keep everything written so far.
    pub fn sync(&mut self) -> io::Result<()> {
        self.file.sync_data()
    }
}

impl Recorder for TimelineWriter {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        let line = to_line(&Event {
            t_us: t.as_micros() as u64,
            kind,
        })?;
        self.write_line(&line)?;
        self.events += 1;
        Ok(())
    }
}

impl Drop for TimelineWriter {
    fn drop(&mut self) {
        let _ = self.file.sync_data();
    }
}

/// The longest line a timeline may have (a decision or a trial takes a few hundred bytes).
pub const MAX_LINE_BYTES: usize = 1 << 20;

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
    let mut reader = BufReader::new(file);
    let mut lines = Vec::new();
    loop {
        // one line at a time and at most MAX_LINE_BYTES of it: a huge line is refused, not swallowed
        let mut line = Vec::new();
        let n = (&mut reader)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut line)
            .map_err(|source| ReadError::Io {
                what: "reading",
                path: at(),
                source,
            })?;
        if n == 0 {
            break;
        }
        if line.last() == Some(&b'\n') {
            line.pop();
        } else if line.len() > MAX_LINE_BYTES {
            return Err(ReadError::LineTooLong {
                path: at(),
                line: lines.len() + 1,
            });
        }
        lines.push(line);
    }
    // a file ends with '\n' after every complete line; split leaves no empty tail for it
    let Some(first) = lines.first() else {
        return Err(ReadError::Empty { path: at() });
    };
    let first = String::from_utf8_lossy(first);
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
    let mut events: Vec<Event> = Vec::with_capacity(lines.len());
    let mut warnings = Vec::new();
    let (mut backwards, mut bad_clip) = (false, false);
    let n = lines.len();
    for (i, raw) in lines.iter().enumerate().skip(1) {
        let text = String::from_utf8_lossy(raw);
        if text.trim().is_empty() {
            continue;
        }
        match ron::from_str::<Event>(&text) {
            Ok(e) => {
                // what a writer never produces: said once each, the events still read as they are
                if let Some(last) = events.last()
                    && e.t_us < last.t_us
                    && !backwards
                {
                    backwards = true;
                    warnings.push(format!(
                        "line {}: time goes backwards ({} us after {} us); the times after it are suspect",
                        i + 1,
                        e.t_us,
                        last.t_us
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
                    warnings.push(format!(
                        "line {}: the clip {key} ends ({end_us} us) before it begins ({begin_us} us)",
                        i + 1
                    ));
                }
                events.push(e)
            }
            Err(e) if i + 1 == n => warnings.push(format!(
                "line {}: the last line is incomplete (the session was cut off while writing it); dropped ({e})",
                i + 1
            )),
            Err(e) => warnings.push(format!(
                "line {}: unreadable, skipped ({})",
                i + 1,
                crate::files::excerpt(&e.to_string(), 300)
            )),
        }
    }
    Ok(Recording {
        path: path.to_path_buf(),
        header,
        events,
        warnings,
    })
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
pub const SIDE_FILE_SUFFIXES: &[&str] = &[NOTES_SUFFIX];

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
            if let Some((_, _, first)) =
                seen.iter().find(|(id, at, _)| (id, at) == (&key.0, &key.1))
            {
                warnings.push(format!(
                    "{}: the same session as {} ({}), counted once",
                    file.display(),
                    first.display(),
                    key.0
                ));
                continue;
            }
            seen.push((key.0, key.1, file.clone()));
            for w in &rec.warnings {
                warnings.push(format!("{}: {w}", file.display()));
            }
            if !rec.is_complete() {
                warnings.push(format!(
                    "{}: the session did not end normally; reading what it holds",
                    file.display()
                ));
            }
            out.push(rec);
        }
    }
    Ok((out, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_errors_say_what_is_wrong_and_with_which_file() {
        let dir = tempfile::tempdir().unwrap();
        let put = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let empty = put("empty.ron", "");
        assert!(matches!(read_timeline(&empty), Err(ReadError::Empty { path }) if path == empty));
        let config = put("config.ron", "(toys: [\"cat\"])\n");
        assert!(matches!(
            read_timeline(&config),
            Err(ReadError::BadHeader { .. })
        ));
        assert!(matches!(
            read_timeline(dir.path()),
            Err(ReadError::NotAFile { .. })
        ));
        let e = read_timeline(dir.path()).unwrap_err();
        // the cause comes with it on one line
        assert!(
            crate::files::chain(&e)
                .starts_with(&format!("{} is not a timeline: ", dir.path().display()))
        );
    }
    use crate::config::Config;

    fn header() -> Header {
        Header {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            session_id: "test".into(),
            started_wall: "2026-01-01T00:00:00Z".into(),
            seed: 1,
            software: "test".into(),
            meta: SessionMeta::default(),
            config: Config::default(),
        }
    }

    /// Times that go backwards and clips that end before they begin are read, with a warning each.
    #[test]
    fn impossible_times_are_read_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::from_millis(5), EventKind::Started)
                .unwrap();
            w.record(Duration::from_millis(2), EventKind::Started)
                .unwrap();
            w.record(Duration::from_millis(1), EventKind::Started)
                .unwrap();
            w.record(
                Duration::from_millis(6),
                EventKind::Clip {
                    id: 1,
                    key: "no_idea".into(),
                    file: String::new(),
                    begin_us: 9,
                    end_us: 3,
                },
            )
            .unwrap();
        }
        let rec = read_timeline(&path).unwrap();
        assert_eq!(rec.events.len(), 4);
        assert_eq!(rec.warnings.len(), 2, "{:?}", rec.warnings);
        assert!(rec.warnings[0].contains("line 3: time goes backwards"));
        assert!(rec.warnings[1].contains("ends (3 us) before it begins (9 us)"));
    }

    /// Recordings hold data about children: owner-only, whatever the umask.
    #[test]
    fn a_recording_and_the_folder_made_for_it_are_private() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sessions/g1/s.ron");
        let old = set_umask(0);
        let made = TimelineWriter::create(&path, &header());
        set_umask(old);
        made.unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), 0o600);
        assert_eq!(mode(&dir.path().join("sessions/g1")), 0o700);
        assert_eq!(mode(&dir.path().join("sessions")), 0o700);
    }

    /// Sets the process's umask (the test above wants the loosest one, for a moment), returning the old one.
    fn set_umask(mask: u32) -> u32 {
        nix::sys::stat::umask(nix::sys::stat::Mode::from_bits_truncate(mask)).bits()
    }

    #[test]
    fn round_trip_and_torn_last_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::from_millis(1), EventKind::Started)
                .unwrap();
            w.record(
                Duration::from_millis(2),
                EventKind::Note {
                    text: "a \"quoted\"\nnote".into(),
                },
            )
            .unwrap();
            assert!(
                TimelineWriter::create(&path, &header()).is_err(),
                "never overwrites"
            );
        }
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 2);
        assert!(r.warnings.is_empty());
        assert_eq!(r.header, header());
        assert_eq!(
            r.events[1].kind,
            EventKind::Note {
                text: "a \"quoted\"\nnote".into()
            }
        );

        // cut the file in the middle of the last line
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 7]).unwrap();
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 1);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("incomplete"), "{:?}", r.warnings);
        assert!(!r.is_complete());
    }

    #[test]
    fn damaged_middle_line_is_skipped_with_its_number() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.ron");
        {
            let mut w = TimelineWriter::create(&path, &header()).unwrap();
            w.record(Duration::ZERO, EventKind::Started).unwrap();
        }
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("garbage(\n");
        text.push_str(
            &ron::to_string(&Event {
                t_us: 5,
                kind: EventKind::Paused,
            })
            .unwrap(),
        );
        text.push('\n');
        std::fs::write(&path, text).unwrap();
        let r = read_timeline(&path).unwrap();
        assert_eq!(r.events.len(), 2);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].starts_with("line 3"), "{:?}", r.warnings);
    }

    #[test]
    fn foreign_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.ron");
        std::fs::write(&path, "(a: 1)\n").unwrap();
        assert!(read_timeline(&path).is_err());
        std::fs::write(&path, "").unwrap();
        assert!(read_timeline(&path).is_err());
    }
}
