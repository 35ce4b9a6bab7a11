//! Writing a session: the recorder trait, the append-only file writer (one flushed RON line per event, so
//! nothing is lost when the program dies), the guarded recorder that ends a recording exactly once, and the
//! in-memory recorders tests and the console use.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::*;

/// Where a session's events go.
pub trait Recorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()>;
}

impl<R: Recorder + ?Sized> Recorder for Box<R> {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        (**self).record(t, kind)
    }
}

/// Keeps events in memory (tests, and the simulator's checks).
#[derive(Debug, Default, Clone)]
pub struct MemoryRecorder {
    pub events: Vec<Event>,
}

impl Recorder for MemoryRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        self.events.push(Event::at(t, kind));
        Ok(())
    }
}

/// A recorder whose events stay readable from outside the session (tests, and the window's live view).
#[derive(Debug, Default, Clone)]
pub struct SharedRecorder {
    events: std::sync::Arc<parking_lot::Mutex<Vec<Event>>>,
}

impl SharedRecorder {
    pub fn events(&self) -> Vec<Event> {
        self.events.lock().clone()
    }
}

impl Recorder for SharedRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        self.events.lock().push(Event::at(t, kind));
        Ok(())
    }
}

/// A recorder shared by the session and the program's last-resort paths (a signal, a panic, the session
/// thread's death): whichever comes first writes the one `Ended`; a later end is not written twice, and
/// nothing is written after it.
#[derive(Clone)]
pub struct GuardedRecorder {
    inner: std::sync::Arc<parking_lot::Mutex<Guarded>>,
    /// The file behind it, for the last resort when the recorder is held by a thread that is stuck or
    /// panicking inside it: the `Ended` line is then appended to the file directly.
    path: Option<PathBuf>,
    last_t_us: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// Set when the `Ended` line was appended past a recorder held by a stuck thread: that thread writes
    /// nothing more when it comes back.
    ended_past: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// The session's clock, where it runs in real time: an end by a signal or a crash is stamped when it
    /// came, not at the last event.
    clock: std::sync::Arc<parking_lot::Mutex<Option<SessionClock>>>,
}

/// A session's time now, for the last-resort end.
pub type SessionClock = std::sync::Arc<dyn Fn() -> Duration + Send + Sync>;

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
            ended_past: Default::default(),
            clock: Default::default(),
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

    /// Gives the session's clock (a session paced in real time): [`GuardedRecorder::end`] then stamps the end
    /// when it comes, never before the last event.
    pub fn set_clock(&self, clock: SessionClock) {
        *self.clock.lock() = Some(clock);
    }

    /// Now on the session's clock (the last event's time without one), never before the last event.
    pub fn now(&self) -> Duration {
        let last = self
            .inner
            .try_lock_for(Duration::from_millis(100))
            .map(|g| g.last_t)
            .unwrap_or_default();
        self.end_time(last)
    }

    /// The time to stamp an end with: now on the session's clock, never before `last`.
    fn end_time(&self, last: Duration) -> Duration {
        let now = self
            .clock
            .try_lock_for(Duration::from_millis(50))
            .and_then(|c| c.as_ref().map(|f| f()));
        now.map_or(last, |n| n.max(last))
    }

    /// Appends the `Ended` line to the file itself (one write call, in append mode).
    fn append_end(&self, reason: EndReason, detail: &str) -> io::Result<bool> {
        let Some(path) = &self.path else {
            return Err(io::Error::other("the recorder is held by a stuck thread"));
        };
        let last = Duration::from_micros(self.last_t_us.load(std::sync::atomic::Ordering::SeqCst));
        let line = to_line(&Event {
            t_us: u64::try_from(self.end_time(last).as_micros()).unwrap_or(u64::MAX),
            kind: EventKind::Ended {
                reason: reason.as_str().to_string(),
                detail: detail.to_string(),
            },
        })?;
        if self
            .ended_past
            .swap(true, std::sync::atomic::Ordering::SeqCst)
        {
            return Ok(false);
        }
        let mut file = OpenOptions::new().append(true).open(path)?;
        file.write_all(format!("\n{line}\n").as_bytes())?;
        file.sync_data()?;
        Ok(true)
    }

    /// Records a part's warning just before the end (a stop that did not reach every bus as the program
    /// goes), unless the recording has ended; waits at most 200 ms for the recorder and skips the warning
    /// past a stuck thread (the `Ended` line still goes in, by [`GuardedRecorder::end`]).
    pub fn warn_before_end(&self, part: &str, message: &str) -> io::Result<()> {
        let Some(mut guard) = self.inner.try_lock_for(Duration::from_millis(200)) else {
            return Ok(());
        };
        if guard.ended || self.ended_past.load(std::sync::atomic::Ordering::SeqCst) {
            return Ok(());
        }
        let t = guard.last_t;
        guard.out.record(
            t,
            EventKind::Warning {
                part: part.to_string(),
                message: message.to_string(),
            },
        )
    }

    /// Writes `Ended { reason, detail }` at the time of the last event, unless the recording has ended
    /// already. Waits at most 200 ms for the recorder (a panic may have left it held); returns whether it
    /// wrote.
    pub fn end(&self, reason: EndReason, detail: &str) -> io::Result<bool> {
        // parking_lot's lock: a thread that panicked inside the recorder has let it go (no poisoning); one
        // that is stuck in it, or the panicking thread itself in the panic hook, still holds it
        let Some(mut guard) = self.inner.try_lock_for(Duration::from_millis(200)) else {
            return self.append_end(reason, detail);
        };
        if guard.ended || self.ended_past.load(std::sync::atomic::Ordering::SeqCst) {
            return Ok(false);
        }
        let t = self.end_time(guard.last_t);
        guard.ended = true;
        guard.out.record(
            t,
            EventKind::Ended {
                reason: reason.as_str().to_string(),
                detail: detail.to_string(),
            },
        )?;
        Ok(true)
    }
}

impl GuardedRecorder {
    /// Records `kind` unless the recording has ended, and says whether it was written (a part that must know
    /// whether the timeline names what it did, as the room's video its start).
    pub fn record_if_open(&mut self, t: Duration, kind: EventKind) -> io::Result<bool> {
        let mut g = self.inner.lock();
        // `Ended` is the last line: whatever a thread still records after it (a session thread that had not
        // yet heard of a signal's end) is not written
        if g.ended || self.ended_past.load(std::sync::atomic::Ordering::SeqCst) {
            g.ended = true;
            return Ok(false);
        }
        if matches!(kind, EventKind::Ended { .. }) {
            g.ended = true;
        }
        g.last_t = g.last_t.max(t);
        self.last_t_us.store(
            g.last_t.as_micros() as u64,
            std::sync::atomic::Ordering::SeqCst,
        );
        g.out.record(t, kind).map(|()| true)
    }
}

impl Recorder for GuardedRecorder {
    fn record(&mut self, t: Duration, kind: EventKind) -> io::Result<()> {
        self.record_if_open(t, kind).map(|_| ())
    }
}

/// Appends one RON line per event to a file and hands it to the operating system at once: a process killed at
/// any point leaves every event written before the kill. `sync` also asks the disk to keep it (power loss).
pub struct TimelineWriter {
    file: File,
    path: PathBuf,
    line: String,
}

fn to_line<T: serde::Serialize>(value: &T) -> io::Result<String> {
    ron::to_string(value).map_err(|e| io::Error::other(e.to_string()))
}

/// Creates the folder `path` is in, if it is not there, readable by its owner only (0700).
/// Whether the recording at `path` is still being written by a running session (its writer holds the
/// file's lock); false when it cannot be told.
pub fn is_being_recorded(path: &Path) -> bool {
    File::open(path)
        .is_ok_and(|f| matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)))
}

/// Creates the parent folder of `path` (0700).
pub fn create_parent(path: &Path) -> io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir),
        None => Ok(()),
    }
}

impl TimelineWriter {
    /// Creates the file (and its folder) and writes the header line. Refuses to overwrite an existing file.
    /// A recording holds data about children: the file is readable by its owner only (0600), and so is a
    /// folder created for it (0700).
    pub fn create(path: &Path, header: &Header) -> io::Result<Self> {
        use std::os::unix::fs::OpenOptionsExt;
        create_parent(path)?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)?;
        // held while the session records (the kernel drops it when the process ends, however it ends), so
        // that a reader can tell a session still running from one that was killed; a file system without
        // locks only loses that distinction
        let _ = file.try_lock();
        let mut writer = Self {
            file,
            path: path.to_path_buf(),
            line: String::new(),
        };
        let line = to_line(header)?;
        writer.write_line(&line)?;
        writer.file.sync_data()?;
        Ok(writer)
    }

    pub fn path(&self) -> &Path {
        &self.path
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
        let line = to_line(&Event::at(t, kind))?;
        self.write_line(&line)
    }
}

impl Drop for TimelineWriter {
    fn drop(&mut self) {
        let _ = self.file.sync_data();
    }
}
