//! The room's recording beside a run: started once the session's recording exists (the mapping between the
//! two recorded as `MediaStarted`), finished before the session's end is recorded (`MediaEnded`); a camera
//! that cannot start or fails is a `MediaWarning` and the session goes on. A run killed by a signal leaves
//! the video cut off where it was, and it plays up to there.

use std::path::Path;
use std::time::Duration;

use crate::media::record::{MediaRecorder, RecordOptions, SessionClock, video_path_for};
use crate::timeline::{EventKind, GuardedRecorder, Recorder};

/// The room being recorded.
pub struct Camera {
    recorder: MediaRecorder,
    file: String,
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Starts recording the room for the session recorded at `timeline`; `speed` is the session clock's pace.
pub fn start(
    opts: &RecordOptions,
    timeline: &Path,
    clock: &SessionClock,
    speed: f64,
    recorder: &GuardedRecorder,
) -> Option<Camera> {
    let path = video_path_for(timeline);
    let mut rec = recorder.clone();
    let opts = RecordOptions {
        pace: speed,
        ..opts.clone()
    };
    match MediaRecorder::start(&path, &opts, clock) {
        Ok(m) => {
            let file = file_name(&path);
            let _ = rec.record(
                clock(),
                EventKind::MediaStarted {
                    file: file.clone(),
                    session_us_at_media_zero: m.session_us_at_media_zero(),
                    speed,
                },
            );
            Some(Camera { recorder: m, file })
        }
        Err(e) => {
            let message = format!("the room is not recorded: {}", crate::files::chain(&e));
            tracing::warn!("{message}");
            let _ = rec.record(clock(), EventKind::MediaWarning { message });
            None
        }
    }
}

impl Camera {
    /// Finishes the video (its index written) and records the end, or what went wrong.
    pub fn finish(self, now: Duration, recorder: &GuardedRecorder) {
        let mut rec = recorder.clone();
        let warning = self.recorder.error();
        let file = self.file;
        let ended = self.recorder.stop();
        for e in warning.into_iter().chain(ended.err()) {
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
