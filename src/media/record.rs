//! Recording the room beside a session: a camera (or the test picture, the session's clock drawn in every
//! frame) and a microphone (or the test tone) into `X.video.mkv` beside `X.ron` (VP8 and Opus in Matroska,
//! GStreamer's free plugins), created 0600 like the recording. The media time of the session's start is
//! measured from the first frame (the session's clock and the pipeline's running time read together), so
//! the mapping between the two is recorded, not estimated. A camera that fails is reported, never stops the
//! session; [`MediaRecorder::stop`] finishes the file (its index written), and a file cut off by a kill
//! still plays up to the cut.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;

use super::MediaError;

/// Where a picture or a sound comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The generated test picture (the session's clock drawn in it) or test tone (a 440 Hz sine).
    Test,
    /// A device: a camera's `/dev/videoN`, a microphone's ALSA name.
    Device(String),
}

/// What to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    pub camera: Source,
    pub microphone: Option<Source>,
    pub width: usize,
    pub height: usize,
    pub fps: u32,
    /// How many times as fast as real time the session's clock runs (1 live, more for a paced test).
    pub pace: f64,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            camera: Source::Test,
            microphone: Some(Source::Test),
            width: 640,
            height: 480,
            fps: 15,
            pace: 1.0,
        }
    }
}

/// The session's clock, read by the recorder's threads.
pub type SessionClock = Arc<dyn Fn() -> Duration + Send + Sync>;

/// Who hears of a recording as it goes: a small picture a few times a second (the console's preview), and
/// the first failure (a camera unplugged, a disk full) as it happens. Both are called on GStreamer's
/// threads and must return at once.
#[derive(Clone, Default)]
pub struct Watchers {
    pub preview: Option<Arc<dyn Fn(super::frames::Frame) + Send + Sync>>,
    pub failed: Option<Arc<dyn Fn(String) + Send + Sync>>,
    /// Set to make the test picture fail as an unplugged camera does (its frames stop, an error is posted).
    pub unplug_test_camera: Option<Arc<AtomicBool>>,
    /// The microphone failed while recording (unplugged, its device gone): why. Its sound ends there and the
    /// picture goes on; `failed` is not told.
    pub sound_lost: Option<Arc<dyn Fn(String) + Send + Sync>>,
    /// Set to make the microphone fail as an unplugged one does (its sound stops, an error is posted).
    pub unplug_microphone: Option<Arc<AtomicBool>>,
}

/// Who hears of a failure as it happens: why.
pub type Told = Arc<dyn Fn(String) + Send + Sync>;

mod sound;
use sound::{audio_branch, from_microphone};
mod watch;
use watch::{preview_branch, watch_bus};

/// The preview's size.
pub const PREVIEW_WIDTH: usize = 192;
pub const PREVIEW_HEIGHT: usize = 144;
/// The preview's pictures a second.
const PREVIEW_FPS: u64 = 5;

/// A recording in progress.
pub struct MediaRecorder {
    pipeline: gst::Pipeline,
    path: PathBuf,
    stop: Arc<AtomicBool>,
    frames: Option<std::thread::JoinHandle<()>>,
    zero_us: Arc<AtomicU64>,
}

/// The video file just created, removed again if the recording cannot start (it holds nothing then).
struct Created(PathBuf);

impl Drop for Created {
    fn drop(&mut self) {
        if std::fs::metadata(&self.0).is_ok_and(|m| m.len() == 0) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

/// `sessions/X.ron` gives `sessions/X.video.mkv`.
pub fn video_path_for(session: &Path) -> PathBuf {
    crate::timeline::side::path_for(session, crate::timeline::media::VIDEO_SUFFIX)
}

/// An element of the recording's pipeline, or which package to install for it.
fn element(name: &'static str, path: &Path) -> Result<gst::Element, MediaError> {
    gst::ElementFactory::make(name).build().map_err(|_| {
        tracing::warn!("{}: {name} missing", path.display());
        MediaError::MissingPlugin {
            element: name,
            package: match name {
                "vp8enc" | "matroskamux" | "v4l2src" => "gstreamer1.0-plugins-good",
                "alsasrc" => "gstreamer1.0-alsa",
                _ => "gstreamer1.0-plugins-base",
            },
        }
    })
}

/// A camera named by a path must be a character device that is there: a typo is said as such, before
/// GStreamer's own "failed to change its state".
fn check_device(camera: &Source) -> Result<(), MediaError> {
    use std::os::unix::fs::FileTypeExt;
    let Source::Device(dev) = camera else {
        return Ok(());
    };
    if !dev.starts_with('/') {
        return Err(MediaError::CannotRecord(format!(
            "the camera {dev:?} is not a device path such as /dev/video0 (or test, or none)"
        )));
    }
    match std::fs::metadata(dev) {
        Err(e) => Err(MediaError::CannotRecord(format!(
            "the camera {dev}: {e} (plugged in? ls /dev/video* lists the cameras)"
        ))),
        Ok(m) if !m.file_type().is_char_device() => Err(MediaError::CannotRecord(format!(
            "the camera {dev} is not a video device (ls /dev/video* lists the cameras)"
        ))),
        Ok(_) => Ok(()),
    }
}

/// The camera and microphone asked for, for a message.
fn sources(opts: &RecordOptions) -> String {
    let name = |s: &Source| match s {
        Source::Test => "the test source".to_string(),
        Source::Device(d) => d.clone(),
    };
    match &opts.microphone {
        Some(m) => format!("camera {}, microphone {}", name(&opts.camera), name(m)),
        None => format!("camera {}", name(&opts.camera)),
    }
}

impl MediaRecorder {
    /// Starts recording into `path` (a new file, 0600); `clock` is the session's. Returns once the pipeline
    /// plays, with [`Self::session_us_at_media_zero`] known.
    pub fn start(
        path: &Path,
        opts: &RecordOptions,
        clock: &SessionClock,
        watchers: &Watchers,
    ) -> Result<Self, MediaError> {
        check_device(&opts.camera)?;
        super::init()?;
        let fail = |message: String| MediaError::Record {
            path: path.to_path_buf(),
            message,
        };
        {
            use std::os::unix::fs::OpenOptionsExt;
            // created new and private before GStreamer writes into it
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(path)
                .map_err(|e| fail(format!("creating it: {e}")))?;
        }
        // a start that fails leaves no empty video behind
        let created = Created(path.to_path_buf());
        let pipeline = gst::Pipeline::new();
        let mux = element("matroskamux", path)?;
        // each cluster written as the muxer closes it (every half second), not kept in a 64 KB buffer: a
        // program killed outright loses about a second of the room, not the last few
        let sink = gst::ElementFactory::make("filesink")
            .property("location", path.to_string_lossy().as_ref())
            .property_from_str("buffer-mode", "unbuffered")
            .build()
            .map_err(|e| fail(e.to_string()))?;
        pipeline
            .add_many([&mux, &sink])
            .map_err(|e| fail(e.to_string()))?;
        mux.link(&sink).map_err(|e| fail(e.to_string()))?;

        let stop = Arc::new(AtomicBool::new(false));
        let zero_us = Arc::new(AtomicU64::new(u64::MAX));
        let (appsrc, tee) = video_branch(&pipeline, &mux, opts, path)?;
        if let Some(preview) = &watchers.preview {
            preview_branch(&pipeline, &tee, preview.clone(), path)?;
        }
        let sound = match &opts.microphone {
            Some(mic) => Some(audio_branch(
                &pipeline,
                &mux,
                mic,
                path,
                watchers.unplug_microphone.clone(),
            )?),
            None => None,
        };
        watch_bus(
            &pipeline,
            watchers.failed.clone(),
            sound.map(|convert| (convert, watchers.sound_lost.clone())),
        );
        pipeline
            .set_state(gst::State::Playing)
            .map_err(|e| fail(format!("{e} ({})", sources(opts))))?;
        let unplug = watchers.unplug_test_camera.clone().unwrap_or_default();
        let frames = appsrc.map(|src| spawn_frames(src, opts, clock.clone(), stop.clone(), unplug));
        let rec = Self {
            pipeline,
            path: path.to_path_buf(),
            stop,
            frames: frames.flatten(),
            zero_us,
        };
        // playing: the session's clock and the pipeline's running time (every frame's time stamp, from the
        // test picture or a camera) read together give the mapping
        let (changed, _, _) = rec.pipeline.state(gst::ClockTime::from_seconds(5));
        if changed.is_err() {
            return Err(rec
                .error()
                .unwrap_or_else(|| fail("it did not start within 5 s".into())));
        }
        let Some(running) = rec.pipeline.current_running_time() else {
            return Err(rec
                .error()
                .unwrap_or_else(|| fail("it has no running time".into())));
        };
        let before = clock();
        let running = rec
            .pipeline
            .current_running_time()
            .unwrap_or(running)
            .nseconds();
        let after = clock();
        let at = u64::try_from(((before + after) / 2).as_micros()).unwrap_or(u64::MAX);
        // the session's clock runs `pace` times as fast as the media's
        let media_us = (running as f64 / 1000.0 * opts.pace) as u64;
        rec.zero_us
            .store(at.saturating_sub(media_us), Ordering::SeqCst);
        std::mem::forget(created);
        Ok(rec)
    }

    /// The session's time (microseconds) at the media's time zero.
    pub fn session_us_at_media_zero(&self) -> u64 {
        self.zero_us.load(Ordering::SeqCst)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What went wrong in the pipeline since the last look (a camera gone, a disk full), if anything.
    pub fn error(&self) -> Option<MediaError> {
        let bus = self.pipeline.bus()?;
        while let Some(msg) = bus.pop() {
            // the microphone's failure ended its sound only, and was told when it came
            if from_microphone(&msg) {
                continue;
            }
            if let gst::MessageView::Error(e) = msg.view() {
                return Some(MediaError::Record {
                    path: self.path.clone(),
                    message: e.error().to_string(),
                });
            }
        }
        None
    }

    /// Ends the recording: the sources end their streams, the muxer writes its index, the file is closed
    /// (waiting at most 15 s for a backlog of about a second to be encoded).
    pub fn stop(self) -> Result<(), MediaError> {
        self.stop_within(Duration::from_secs(15))
    }

    /// Ends the recording as [`MediaRecorder::stop`] does, waiting at most `wait` for the file's end (the
    /// exit path of a signal, which has less than a second in all).
    pub fn stop_within(mut self, wait: Duration) -> Result<(), MediaError> {
        let ns = u64::try_from(wait.as_nanos()).unwrap_or(u64::MAX);
        self.finish(gst::ClockTime::from_nseconds(ns))
    }

    fn finish(&mut self, wait: gst::ClockTime) -> Result<(), MediaError> {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.frames.take() {
            let _ = t.join();
        }
        self.pipeline.send_event(gst::event::Eos::new());
        let mut result = Ok(());
        if let Some(bus) = self.pipeline.bus() {
            for msg in bus.iter_timed(wait) {
                match msg.view() {
                    gst::MessageView::Eos(_) => break,
                    gst::MessageView::Error(_) if from_microphone(&msg) => {}
                    gst::MessageView::Error(e) => {
                        result = Err(MediaError::Record {
                            path: self.path.clone(),
                            message: e.error().to_string(),
                        });
                        break;
                    }
                    _ => {}
                }
            }
        }
        let _ = self.pipeline.set_state(gst::State::Null);
        result
    }
}

impl Drop for MediaRecorder {
    fn drop(&mut self) {
        // dropped without a stop (a panic unwinding the session, an early return): what comes after (the
        // crash's stop of the robot among it) waits a moment at most; a file cut short still plays
        if !self.stop.load(Ordering::SeqCst) {
            let _ = self.finish(gst::ClockTime::from_mseconds(500));
        }
    }
}

/// The picture's branch: the test picture's source (returned, for its thread to feed) or the camera, a tee
/// (returned, for the preview), the VP8 encoder, into the muxer.
fn video_branch(
    pipeline: &gst::Pipeline,
    mux: &gst::Element,
    opts: &RecordOptions,
    path: &Path,
) -> Result<(Option<gst_app::AppSrc>, gst::Element), MediaError> {
    let fail = |message: String| MediaError::Record {
        path: path.to_path_buf(),
        message,
    };
    let appsrc = match &opts.camera {
        Source::Test => {
            let src = gst_app::AppSrc::builder()
                .caps(
                    &gst::Caps::builder("video/x-raw")
                        .field("format", "RGB")
                        .field("width", i32::try_from(opts.width).unwrap_or(640))
                        .field("height", i32::try_from(opts.height).unwrap_or(480))
                        .field(
                            "framerate",
                            gst::Fraction::new(i32::try_from(opts.fps).unwrap_or(15), 1),
                        )
                        .build(),
                )
                .is_live(true)
                // each frame stamped by its thread when its clock is read (below), not when the pipeline
                // takes it from the queue: a frame that waited is still stamped with the time it shows
                .do_timestamp(false)
                .format(gst::Format::Time)
                // a few frames at most, the oldest dropped: a machine too busy to encode loses frames, as a
                // camera does, and never piles them up in memory
                .max_bytes(u64::try_from(opts.width * opts.height * 3 * 3).unwrap_or(u64::MAX))
                .build();
            src.set_property_from_str("leaky-type", "downstream");
            Some(src)
        }
        Source::Device(_) => None,
    };
    let video_head: gst::Element = match (&opts.camera, &appsrc) {
        (Source::Test, Some(src)) => src.clone().upcast(),
        (Source::Device(dev), _) => {
            let src = element("v4l2src", path)?;
            src.set_property("device", dev.as_str());
            src
        }
        _ => return Err(fail("no camera".into())),
    };
    let tee = element("tee", path)?;
    let convert = element("videoconvert", path)?;
    let enc = element("vp8enc", path)?;
    // real time, and the encoder's fastest settings: one thread keeps 640x480 at 15 frames a second with a
    // twenty-fifth of a core (41 ms of CPU a second: the guide's Performance chapter), on the cores the
    // recording keeps to (`watch::off_the_first_core`)
    enc.set_property("deadline", 1i64);
    enc.set_property("cpu-used", 8i32);
    enc.set_property("threads", 1i32);
    enc.set_property("keyframe-max-dist", i32::try_from(opts.fps).unwrap_or(15));
    let queue = element("queue", path)?;
    // before the encoder: about a second of pictures, the oldest dropped when the encoder falls behind (the
    // camera never waits, memory stays bounded)
    let head_queue = element("queue", path)?;
    head_queue.set_property_from_str("leaky", "downstream");
    pipeline
        .add_many([&video_head, &tee, &head_queue, &convert, &enc, &queue])
        .map_err(|e| fail(e.to_string()))?;
    gst::Element::link_many([&video_head, &tee, &head_queue, &convert, &enc, &queue, mux])
        .map_err(|e| fail(e.to_string()))?;
    Ok((appsrc, tee))
}

/// The test picture's thread: a frame of the session's clock every period, until `stop`.
fn spawn_frames(
    src: gst_app::AppSrc,
    opts: &RecordOptions,
    clock: SessionClock,
    stop: Arc<AtomicBool>,
    unplug: Arc<AtomicBool>,
) -> Option<std::thread::JoinHandle<()>> {
    let (w, h, fps) = (opts.width, opts.height, opts.fps.max(1));
    std::thread::Builder::new()
        .name("test-camera".into())
        .spawn(move || {
            watch::off_the_first_core();
            let period = Duration::from_secs(1) / fps;
            // frames on a fixed schedule: the rate the caps say, however long one takes to draw
            let mut start = std::time::Instant::now();
            let mut n = 0u32;
            while !stop.load(Ordering::SeqCst) {
                if unplug.load(Ordering::SeqCst) {
                    // as a camera pulled out: no more frames, an error, no end of stream
                    let _ = src.post_message(
                        gst::message::Error::builder(
                            gst::ResourceError::Read,
                            "the test camera was unplugged",
                        )
                        .src(&src)
                        .build(),
                    );
                    return;
                }
                // the pipeline's running time and the session's clock read together, as the mapping is; until
                // the pipeline plays it has no running time, and a picture without one would be shown from the
                // media's start with a clock that is not that of the start
                let Some(pts) = src.current_running_time() else {
                    std::thread::sleep(Duration::from_millis(1));
                    start = std::time::Instant::now();
                    continue;
                };
                let ms = u64::try_from(clock().as_millis()).unwrap_or(u64::MAX);
                let mut buffer = gst::Buffer::from_mut_slice(super::clock_picture::draw(ms, w, h));
                if let Some(b) = buffer.get_mut() {
                    b.set_pts(pts);
                }
                if src.push_buffer(buffer).is_err() {
                    break;
                }
                n = n.saturating_add(1);
                let due = start + period * n;
                std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
            }
            let _ = src.end_of_stream();
        })
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_that_is_not_there_or_not_a_device_is_named_in_its_message() {
        let said = |dev: &str| {
            check_device(&Source::Device(dev.into()))
                .unwrap_err()
                .to_string()
        };
        let e = said("/dev/nonexistent");
        assert!(
            e.contains("/dev/nonexistent") && e.contains("plugged in"),
            "{e}"
        );
        let e = said("/etc/passwd");
        assert!(e.contains("not a video device"), "{e}");
        let e = said("bogus");
        assert!(e.contains("\"bogus\"") && e.contains("/dev/video0"), "{e}");
        check_device(&Source::Test).unwrap();
        // a character device passes the check (GStreamer says whether it is a camera)
        check_device(&Source::Device("/dev/null".into())).unwrap();
    }
}
