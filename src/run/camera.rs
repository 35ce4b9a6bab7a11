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
    /// Set once the recording has started: a failure before it is the start's own, said as "not recorded".
    started: AtomicBool,
}

impl CameraWatch {
    fn new(state: CameraState) -> Self {
        Self(Arc::new(Watched {
            state: Mutex::new(state),
            preview: Mutex::new(None),
            unplug: Arc::default(),
            started: AtomicBool::new(false),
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
        Watchers {
            preview: Some(preview),
            failed: Some(failed),
            unplug_test_camera: Some(self.0.unplug.clone()),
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
    match MediaRecorder::start(&path, &opts, clock, &watch.watchers(clock, recorder)) {
        Ok(m) => {
            watch.0.started.store(true, Ordering::SeqCst);
            let file = file_name(&path);
            let _ = rec.record(
                clock(),
                EventKind::MediaStarted {
                    file: file.clone(),
                    session_us_at_media_zero: m.session_us_at_media_zero(),
                    speed,
                },
            );
            let camera = Camera {
                recorder: m,
                file,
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
        let mut rec = recorder.clone();
        // a loss was recorded when it happened
        let lost = matches!(self.watch.state(), CameraState::Lost(_));
        let warning = self.recorder.error();
        let file = self.file;
        let ended = self.recorder.stop();
        for e in warning.into_iter().chain(ended.err()).filter(|_| !lost) {
            let _ = rec.record(
                now,
                EventKind::MediaWarning {
                    message: crate::files::chain(&e),
                },
            );
        }
        let _ = rec.record(now, EventKind::MediaEnded { file });
    }
}

/// The session's recorder, which finishes the room's video just before the session's end is recorded (the
/// game's end, an exit through the session), so that `MediaEnded` comes before `Ended`.
pub fn ends_camera(
    inner: Box<dyn Recorder + Send>,
    camera: Option<Camera>,
    guarded: &GuardedRecorder,
) -> Box<dyn Recorder + Send> {
    match camera {
        None => inner,
        Some(c) => Box::new(EndsCamera {
            inner,
            camera: Some(c),
            guarded: guarded.clone(),
        }),
    }
}

struct EndsCamera {
    inner: Box<dyn Recorder + Send>,
    camera: Option<Camera>,
    guarded: GuardedRecorder,
}

impl Recorder for EndsCamera {
    fn record(&mut self, t: Duration, kind: EventKind) -> std::io::Result<()> {
        if matches!(kind, EventKind::Ended { .. })
            && let Some(c) = self.camera.take()
        {
            c.finish(t, &self.guarded);
        }
        self.inner.record(t, kind)
    }
}
