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
    pub pts: Duration,
}

/// A video file held open for pictures.
pub struct FrameReader {
    pipeline: gst::Pipeline,
    sink: gst_app::AppSink,
    path: PathBuf,
    width: usize,
    height: usize,
}

/// How long a seek may take to bring its frame.
const SEEK_LIMIT: Duration = Duration::from_secs(10);

impl FrameReader {
    /// Opens `path` for pictures of `width` by `height`.
    pub fn open(path: &Path, width: usize, height: usize) -> Result<Self, MediaError> {
        let (pipeline, source) = super::opened(path)?;
        let decode = |message: String| MediaError::Decode {
            path: path.to_path_buf(),
            message,
        };
        let convert = super::make("videoconvert", path)?;
        let scale = super::make("videoscale", path)?;
        let sink = gst_app::AppSink::builder()
            .caps(
                &gst::Caps::builder("video/x-raw")
                    .field("format", "RGB")
                    .field("width", i32::try_from(width).unwrap_or(640))
                    .field("height", i32::try_from(height).unwrap_or(480))
                    .field("pixel-aspect-ratio", gst::Fraction::new(1, 1))
                    .build(),
            )
            .sync(false)
            .build();
        pipeline
            .add_many([&convert, &scale, sink.upcast_ref()])
            .map_err(|e| decode(e.to_string()))?;
        gst::Element::link_many([&convert, &scale, sink.upcast_ref()])
            .map_err(|e| decode(e.to_string()))?;
        super::route_pads(&pipeline, &source, &convert, "video/");
        let reader = Self {
            pipeline,
            sink,
            path: path.to_path_buf(),
            width,
            height,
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
        let map = buffer.map_readable().map_err(|e| MediaError::Decode {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        // rows are padded to four bytes
        let stride = (self.width * 3).div_ceil(4) * 4;
        let mut rgb = Vec::with_capacity(self.width * self.height * 3);
        for row in map.as_slice().chunks(stride).take(self.height) {
            rgb.extend_from_slice(&row[..(self.width * 3).min(row.len())]);
        }
        Ok(Frame {
            rgb,
            width: self.width,
            height: self.height,
            pts,
        })
    }
}

impl Drop for FrameReader {
    fn drop(&mut self) {
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}
