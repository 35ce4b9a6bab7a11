//! Pictures of a video file at chosen times, through GStreamer: the file held open paused, each request a
//! flushing, accurate seek and the frame that comes to the sink (scaled to the size asked). For the review's
//! picture at the cursor and for checking a recording's frames.

use std::path::{Path, PathBuf};
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;

use super::MediaError;

/// One picture: RGB, `width * height * 3` bytes, and its time in the media.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub rgb: Vec<u8>,
    pub width: usize,
    pub height: usize,
    /// When it is shown from: the time asked for when that fell inside the frame.
    pub pts: Duration,
    /// When the next frame takes over, when the stream says.
    pub end: Option<Duration>,
}

/// A video file held open for pictures.
pub struct FrameReader {
    pipeline: gst::Pipeline,
    sink: gst_app::AppSink,
    path: PathBuf,
    width: usize,
    height: usize,
    period: Option<Duration>,
}

/// How long a seek may take to bring its frame.
const SEEK_LIMIT: Duration = Duration::from_secs(10);

impl FrameReader {
    /// Opens `path` for pictures of `width` by `height`.
    pub fn open(path: &Path, width: usize, height: usize) -> Result<Self, MediaError> {
        Self::open_sized(path, width, Some(height))
    }

    /// Opens `path` for pictures `width` wide, as high as the video's shape gives.
    pub fn open_width(path: &Path, width: usize) -> Result<Self, MediaError> {
        Self::open_sized(path, width, None)
    }

    fn open_sized(path: &Path, width: usize, height: Option<usize>) -> Result<Self, MediaError> {
        let (pipeline, source) = super::opened(path)?;
        let decode = |message: String| MediaError::Decode {
            path: path.to_path_buf(),
            message,
        };
        let convert = super::make("videoconvert", path)?;
        let scale = super::make("videoscale", path)?;
        let mut caps = gst::Caps::builder("video/x-raw")
            .field("format", "RGB")
            .field("width", i32::try_from(width).unwrap_or(640))
            .field("pixel-aspect-ratio", gst::Fraction::new(1, 1));
        if let Some(h) = height {
            caps = caps.field("height", i32::try_from(h).unwrap_or(480));
        }
        let sink = gst_app::AppSink::builder()
            .caps(&caps.build())
            .sync(false)
            .build();
        pipeline
            .add_many([&convert, &scale, sink.upcast_ref()])
            .map_err(|e| decode(e.to_string()))?;
        gst::Element::link_many([&convert, &scale, sink.upcast_ref()])
            .map_err(|e| decode(e.to_string()))?;
        super::route_pads(&pipeline, &source, &convert, "video/");
        let mut reader = Self {
            pipeline,
            sink,
            path: path.to_path_buf(),
            width,
            height: height.unwrap_or(0),
            period: None,
        };
        reader
            .pipeline
            .set_state(gst::State::Paused)
            .map_err(|e| decode(e.to_string()))?;
        let (done, _, _) = reader
            .pipeline
            .state(gst::ClockTime::from_seconds(SEEK_LIMIT.as_secs()));
        if done.is_err() {
            return Err(reader
                .bus_error()
                .unwrap_or_else(|| MediaError::NoPicture(path.to_path_buf())));
        }
        reader.period = reader.negotiated_period();
        Ok(reader)
    }

    /// The error the pipeline reported, if any.
    fn bus_error(&self) -> Option<MediaError> {
        let bus = self.pipeline.bus()?;
        while let Some(msg) = bus.pop() {
            if let gst::MessageView::Error(e) = msg.view() {
                let message = e.error().to_string();
                if message.contains("not-linked") || message.contains("not linked") {
                    return Some(MediaError::NoPicture(self.path.clone()));
                }
                return Some(MediaError::Decode {
                    path: self.path.clone(),
                    message,
                });
            }
        }
        None
    }

    /// One frame's duration, from the frame rate the stream gives (none for a still or a variable rate).
    fn negotiated_period(&self) -> Option<Duration> {
        let caps = self.sink.static_pad("sink")?.current_caps()?;
        let rate = caps.structure(0)?.get::<gst::Fraction>("framerate").ok()?;
        let (n, d) = (
            u64::try_from(rate.numer()).ok()?,
            u64::try_from(rate.denom()).ok()?,
        );
        (n > 0 && d > 0).then(|| Duration::from_nanos(d * 1_000_000_000 / n))
    }

    /// One frame's duration in the media, when the stream has a fixed frame rate.
    pub fn period(&self) -> Option<Duration> {
        self.period
    }

    /// How long the video lasts, when its container says.
    pub fn duration(&self) -> Option<Duration> {
        self.pipeline
            .query_duration::<gst::ClockTime>()
            .map(|d| Duration::from_nanos(d.nseconds()))
    }

    /// The frame shown at `t` in the media.
    pub fn frame_at(&self, t: Duration) -> Result<Frame, MediaError> {
        let at = gst::ClockTime::from_nseconds(u64::try_from(t.as_nanos()).unwrap_or(u64::MAX));
        self.pipeline
            .seek_simple(gst::SeekFlags::FLUSH | gst::SeekFlags::ACCURATE, at)
            .map_err(|e| MediaError::Decode {
                path: self.path.clone(),
                message: format!("seeking to {:.3} s: {e}", t.as_secs_f64()),
            })?;
        let sample = self
            .sink
            .try_pull_preroll(gst::ClockTime::from_seconds(SEEK_LIMIT.as_secs()))
            .ok_or_else(|| {
                self.bus_error()
                    .unwrap_or_else(|| MediaError::NoPicture(self.path.clone()))
            })?;
        let buffer = sample
            .buffer()
            .ok_or_else(|| MediaError::NoPicture(self.path.clone()))?;
        let pts = buffer
            .pts()
            .map_or(t, |p| Duration::from_nanos(p.nseconds()));
        // an accurate seek clips the frame it lands in: its time stamp is the seek's, its duration what is
        // left of it, so it ends where the frame ends
        let end = buffer
            .duration()
            .map(|d| pts + Duration::from_nanos(d.nseconds()));
        let map = buffer.map_readable().map_err(|e| MediaError::Decode {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        // the size negotiated (the height follows the video's shape when it was not asked)
        let size = |field: &str, asked: usize| {
            sample
                .caps()
                .and_then(|c| c.structure(0))
                .and_then(|s| s.get::<i32>(field).ok())
                .and_then(|v| usize::try_from(v).ok())
                .unwrap_or(asked)
        };
        let (width, height) = (size("width", self.width), size("height", self.height));
        // rows are padded to four bytes
        let stride = (width * 3).div_ceil(4) * 4;
        let mut rgb = Vec::with_capacity(width * height * 3);
        for row in map.as_slice().chunks(stride).take(height) {
            rgb.extend_from_slice(&row[..(width * 3).min(row.len())]);
        }
        if rgb.len() != width * height * 3 {
            return Err(MediaError::NoPicture(self.path.clone()));
        }
        Ok(Frame {
            rgb,
            width,
            height,
            pts,
            end,
        })
    }
}

impl Drop for FrameReader {
    fn drop(&mut self) {
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}
