//! The room's recording beside a run: started once the session's recording exists (the mapping between the
//! two recorded as `MediaStarted`), finished before the session's end is recorded (`MediaEnded`); a camera
//! that cannot start, or fails while it records, is a `MediaWarning` recorded when it happens, a part shown
//! on the console's status line (missing, LOST), and the session goes on. A run killed by a signal leaves
//! the video cut off where it was, and it plays up to there.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use parking_lot::Mutex;

use crate::media::frames::Frame;
use crate::media::record::{MediaRecorder, RecordOptions, SessionClock, Watchers, video_path_for};
use crate::timeline::{EventKind, GuardedRecorder, Recorder};

/// The room being recorded.
pub struct Camera {
    recorder: MediaRecorder,
    file: String,
    /// The folder it is written in (whose disk is watched).
    dir: std::path::PathBuf,
    watch: CameraWatch,
}

/// How the room's recording goes, for the status line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CameraState {
    Recording,
    /// It could not start: why.
    Missing(String),
    /// It failed while recording: why (the video plays up to there).
    Lost(String),
}

/// A small picture of the room, as the camera saw it.
#[derive(Clone)]
pub struct Preview {
    /// Its number: each new picture has the next.
    pub n: u64,
    pub frame: Arc<Frame>,
    /// The session's time when it came.
    pub at: Duration,
}

/// The console's view of the room's recording: its state and the latest small picture (numbered, so the
/// window uploads each once).
#[derive(Clone)]
pub struct CameraWatch(Arc<Watched>);

struct Watched {
    state: Mutex<CameraState>,
    preview: Mutex<Option<Preview>>,
    unplug: Arc<AtomicBool>,
    unplug_microphone: Arc<AtomicBool>,
    /// Set once the recording has started: a failure before it is the start's own, said as "not recorded".
    started: AtomicBool,
    /// The disk's watch finds it full (the tests of a full disk).
    fill_disk: AtomicBool,
}

impl CameraWatch {
    fn new(state: CameraState) -> Self {
        Self(Arc::new(Watched {
            state: Mutex::new(state),
            preview: Mutex::new(None),
            unplug: Arc::default(),
            unplug_microphone: Arc::default(),
            started: AtomicBool::new(false),
            fill_disk: AtomicBool::new(false),
        }))
    }

    pub fn state(&self) -> CameraState {
        self.0.state.lock().clone()
    }

    /// The latest preview picture.
    pub fn preview(&self) -> Option<Preview> {
        self.0.preview.lock().clone()
    }

    /// Makes the test picture fail as a camera pulled out does (the tests of a lost camera).
    #[doc(hidden)]
    pub fn unplug_test_camera(&self) {
        self.0.unplug.store(true, Ordering::SeqCst);
    }

    /// Makes the microphone fail as one pulled out does (the tests of a lost microphone).
    #[doc(hidden)]
    pub fn unplug_microphone(&self) {
        self.0.unplug_microphone.store(true, Ordering::SeqCst);
    }

    /// Makes the disk's watch find the disk full, as a recording that filled it would (the tests).
    #[doc(hidden)]
    pub fn fill_disk_for_test(&self) {
        self.0.fill_disk.store(true, Ordering::SeqCst);
    }

    fn watchers(&self, clock: &SessionClock, recorder: &GuardedRecorder) -> Watchers {
        let preview = {
            let (watched, clock) = (self.0.clone(), clock.clone());
            Arc::new(move |f: Frame| {
                let at = clock();
                let mut slot = watched.preview.lock();
                let n = slot.as_ref().map_or(0, |p| p.n + 1);
                *slot = Some(Preview {
                    n,
                    frame: Arc::new(f),
                    at,
                });
            })
        };
        let failed = {
            let (watched, clock, recorder) = (self.0.clone(), clock.clone(), recorder.clone());
            Arc::new(move |why: String| {
                if !watched.started.load(Ordering::SeqCst) {
                    return;
                }
                let message = format!("the room's recording was lost: {why}");
                tracing::warn!("{message}");
                *watched.state.lock() = CameraState::Lost(why);
                let mut rec = recorder.clone();
                let _ = rec.record(clock(), EventKind::MediaWarning { message });
            })
        };
        let sound_lost = {
            let (clock, recorder) = (clock.clone(), recorder.clone());
            Arc::new(move |why: String| {
                let message =
                    format!("the room's sound was lost: {why}; the picture goes on without sound");
                tracing::warn!("{message}");
                let mut rec = recorder.clone();
                let _ = rec.record(clock(), EventKind::MediaWarning { message });
            })
        };
        Watchers {
            preview: Some(preview),
            failed: Some(failed),
            unplug_test_camera: Some(self.0.unplug.clone()),
            sound_lost: Some(sound_lost),
            unplug_microphone: Some(self.0.unplug_microphone.clone()),
        }
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Starts recording the room for the session recorded at `timeline`; `speed` is the session clock's pace.
/// The watch says how it goes, also when it could not start.
pub fn start(
    opts: &RecordOptions,
    timeline: &Path,
    clock: &SessionClock,
    speed: f64,
    recorder: &GuardedRecorder,
) -> (Option<Camera>, CameraWatch) {
    let path = video_path_for(timeline);
    let mut rec = recorder.clone();
    let opts = RecordOptions {
        pace: speed,
        ..opts.clone()
    };
    let watch = CameraWatch::new(CameraState::Recording);
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // a signal while the recording starts (before the timeline names it) leaves no video behind that
    // nothing places
    crate::exit::remove_on_exit_unless_kept(&path);
    let started = room_for_video(&dir, KEEP_FREE_BYTES)
        .map_err(crate::media::MediaError::CannotRecord)
        .and_then(|()| MediaRecorder::start(&path, &opts, clock, &watch.watchers(clock, recorder)));
    match started {
        Ok(m) => {
            watch.0.started.store(true, Ordering::SeqCst);
            let file = file_name(&path);
            crate::exit::keep_if(&path, || {
                rec.record_if_open(
                    clock(),
                    EventKind::MediaStarted {
                        file: file.clone(),
                        session_us_at_media_zero: m.session_us_at_media_zero(),
                        speed,
                    },
                )
                .unwrap_or(false)
            });
            let camera = Camera {
                recorder: m,
                file,
                dir,
                watch: watch.clone(),
            };
            (Some(camera), watch)
        }
        Err(e) => {
            let why = crate::files::chain(&e);
            let message = format!("the room is not recorded: {why}");
            tracing::warn!("{message}");
            let _ = rec.record(clock(), EventKind::MediaWarning { message });
            *watch.0.state.lock() = CameraState::Missing(why);
            (None, watch)
        }
    }
}

impl Camera {
    /// Finishes the video (its index written) and records the end, or what went wrong.
    pub fn finish(self, now: Duration, recorder: &GuardedRecorder) {
        self.finish_within(now, recorder, Duration::from_secs(15));
    }

    /// Finishes the video, waiting at most `wait` for its end, and records the end.
    pub fn finish_within(self, now: Duration, recorder: &GuardedRecorder, wait: Duration) {
        let mut rec = recorder.clone();
        // a loss was recorded when it happened
        let lost = matches!(self.watch.state(), CameraState::Lost(_));
        let warning = self.recorder.error();
        let file = self.file;
        let path = self.recorder.path().to_path_buf();
        let ended = self.recorder.stop_within(wait);
        for e in warning.into_iter().chain(ended.err()).filter(|_| !lost) {
            let _ = rec.record(
                now,
                EventKind::MediaWarning {
                    message: crate::files::chain(&e),
                },
            );
        }
        // a video of which nothing reached the disk (a signal within its first moments on a busy machine)
        // plays nothing: it is removed, and the recording says so
        if std::fs::metadata(&path).is_ok_and(|m| m.len() == 0)
            && std::fs::remove_file(&path).is_ok()
        {
            let message = format!(
                "{file} removed: nothing of the room's video had been written when the recording ended"
            );
            tracing::warn!("{message}");
            let _ = rec.record(now, EventKind::MediaWarning { message });
        }
        let _ = rec.record(now, EventKind::MediaEnded { file });
    }
}

/// What is kept free on the recording's disk for the session's own recording: the video stops (and is
/// finished, playable) when less is left, and does not start with less than twice as much.
pub const KEEP_FREE_BYTES: u64 = 64 << 20;
/// How long a signal's exit path waits for the video's end.
const EXIT_WAIT: Duration = Duration::from_millis(400);
/// How often the disk's free space is looked at.
const DISK_LOOK: Duration = Duration::from_secs(1);

/// The bytes free for this user on the file system of `dir`.
pub fn free_bytes(dir: &Path) -> std::io::Result<u64> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let s = nix::sys::statvfs::statvfs(dir).map_err(std::io::Error::from)?;
    Ok(s.blocks_available().saturating_mul(s.fragment_size()))
}

/// Whether the disk of `dir` has room for the video beside the session's recording.
pub fn room_for_video(dir: &Path, keep: u64) -> Result<(), String> {
    match free_bytes(dir) {
        Ok(free) if free < keep.saturating_mul(2) => Err(format!(
            "only {} free on the disk of {}: the video needs more than the {} kept for the session's recording",
            megabytes(free),
            dir.display(),
            megabytes(keep)
        )),
        // a file system that does not say is not refused
        _ => Ok(()),
    }
}

fn megabytes(bytes: u64) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}

/// The room's video as the session's recorder, the exit path and the disk's watch share it: whichever comes
/// first finishes it (the session's end, a signal, a disk nearly full), once.
type Slot = Arc<Mutex<Option<Camera>>>;

/// The session's recorder, which finishes the room's video just before the session's end is recorded (the
/// game's end, an exit through the session), so that `MediaEnded` comes before `Ended`; a signal's exit
/// path finishes it too (in less than half a second), and a disk nearly full stops it with the session
/// going on.
pub fn ends_camera(
    inner: Box<dyn Recorder + Send>,
    camera: Option<Camera>,
    guarded: &GuardedRecorder,
    registration: &crate::exit::Registration,
) -> Box<dyn Recorder + Send> {
    let Some(camera) = camera else {
        return inner;
    };
    let dir = camera.dir.clone();
    let slot: Slot = Arc::new(Mutex::new(Some(camera)));
    {
        let (slot, guarded) = (slot.clone(), guarded.clone());
        registration.also_before_end(Arc::new(move || {
            let taken = slot
                .try_lock_for(Duration::from_millis(100))
                .and_then(|mut s| s.take());
            if let Some(c) = taken {
                c.finish_within(guarded.now(), &guarded, EXIT_WAIT);
            }
        }));
    }
    {
        let (slot, guarded) = (slot.clone(), guarded.clone());
        let spawned = std::thread::Builder::new()
            .name("video-disk".into())
            .spawn(move || watch_disk(&slot, &guarded, &dir));
        if let Err(e) = spawned {
            tracing::warn!("the video's disk is not watched: {e}");
        }
    }
    Box::new(EndsCamera {
        inner,
        camera: slot,
        guarded: guarded.clone(),
    })
}

/// Stops the video, finished and playable, when the disk keeps less than [`KEEP_FREE_BYTES`] free: the
/// session's own recording must never be the one that finds the disk full.
fn watch_disk(slot: &Slot, guarded: &GuardedRecorder, dir: &Path) {
    loop {
        std::thread::sleep(DISK_LOOK);
        let mut held = slot.lock();
        let Some(camera) = held.as_ref() else {
            return;
        };
        let full = camera.watch.0.fill_disk.load(Ordering::SeqCst);
        let free = if full { Ok(0) } else { free_bytes(dir) };
        let Ok(free) = free else {
            continue;
        };
        if free >= KEEP_FREE_BYTES {
            continue;
        }
        let Some(camera) = held.take() else {
            return;
        };
        drop(held);
        let why = format!(
            "the disk is nearly full ({} left on {}): the video stopped here, the rest kept for the session's recording",
            megabytes(free),
            dir.display()
        );
        tracing::warn!("{why}");
        *camera.watch.0.state.lock() = CameraState::Lost(why.clone());
        let mut rec = guarded.clone();
        let _ = rec.record(
            guarded.now(),
            EventKind::MediaWarning {
                message: format!("the room's recording was lost: {why}"),
            },
        );
        camera.finish_within(guarded.now(), guarded, Duration::from_secs(5));
        return;
    }
}

struct EndsCamera {
    inner: Box<dyn Recorder + Send>,
    camera: Slot,
    guarded: GuardedRecorder,
}

impl Recorder for EndsCamera {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        if matches!(kind, EventKind::Ended { .. }) {
            let taken = self.camera.lock().take();
            if let Some(c) = taken {
                c.finish(t, &self.guarded);
            }
        }
        self.inner.record(t, kind)
    }
}
