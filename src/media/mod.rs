//! Media files through GStreamer (Debian 12's 1.22, its free plugins): the sound of any audio or video file
//! GStreamer can decode, as mono samples at a chosen rate, for lining it up with a session. Decoding runs in
//! GStreamer's own threads; this waits for the end of the stream, an error, or a deadline, and never
//! panics on a file it cannot read: each failure is a [`MediaError`] naming the file, or the package to
//! install when a plugin is missing.

use std::path::{Path, PathBuf};
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;

pub mod clock_picture;
pub mod frames;
pub mod record;

/// Why a media file's sound could not be had.
#[derive(Debug, thiserror::Error)]
pub enum MediaError {
    #[error(
        "GStreamer could not start ({0}): install gstreamer1.0-plugins-base (tools/setup-debian.sh)"
    )]
    Init(String),
    #[error(
        "GStreamer has no {element} element: install {package} (tools/setup-debian.sh installs it)"
    )]
    MissingPlugin {
        element: &'static str,
        package: &'static str,
    },
    #[error("{}: no such file", .0.display())]
    NotFound(PathBuf),
    /// Recording into this file failed (a device that would not start, a pipeline's error).
    #[error("{}: {message}", path.display())]
    Record { path: PathBuf, message: String },
    /// A camera or microphone that is not there, or not a device.
    #[error("{0}")]
    CannotRecord(String),
    #[error("{}: not a regular file", .0.display())]
    NotAFile(PathBuf),
    #[error("{}: empty", .0.display())]
    Empty(PathBuf),
    #[error("{}: GStreamer cannot decode it: {message}", path.display())]
    Decode { path: PathBuf, message: String },
    #[error("{}: holds no sound (a video without an audio track?)", .0.display())]
    NoSound(PathBuf),
    #[error("{}: holds no picture", .0.display())]
    NoPicture(PathBuf),
    #[error("{}: decoding took longer than {} minutes", path.display(), limit.as_secs() / 60)]
    TooSlow { path: PathBuf, limit: Duration },
    #[error("{}: longer than {} hours of sound", path.display(), MAX_HOURS)]
    TooLong { path: PathBuf },
}

/// The longest media decoded: a school day.
pub const MAX_HOURS: u64 = 8;
/// How long decoding may take at most.
pub const DECODE_LIMIT: Duration = Duration::from_mins(10);

/// The elements the decoding uses, and the Debian package of each.
const ELEMENTS: [(&str, &str); 7] = [
    ("uridecodebin", "gstreamer1.0-plugins-base"),
    ("audioconvert", "gstreamer1.0-plugins-base"),
    ("audioresample", "gstreamer1.0-plugins-base"),
    ("appsink", "gstreamer1.0-plugins-base"),
    ("fakesink", "libgstreamer1.0-0"),
    ("videoconvert", "gstreamer1.0-plugins-base"),
    ("videoscale", "gstreamer1.0-plugins-base"),
];

/// Starts GStreamer and checks the elements decoding needs.
pub fn init() -> Result<(), MediaError> {
    gst::init().map_err(|e| MediaError::Init(e.to_string()))?;
    for (element, package) in ELEMENTS {
        if gst::ElementFactory::find(element).is_none() {
            return Err(MediaError::MissingPlugin { element, package });
        }
    }
    Ok(())
}

/// A pipeline with a decoder of the file at `path` in it (checked, GStreamer started).
pub(crate) fn opened(path: &Path) -> Result<(gst::Pipeline, gst::Element), MediaError> {
    check_file(path)?;
    init()?;
    let decode = |message: String| MediaError::Decode {
        path: path.to_path_buf(),
        message,
    };
    let absolute = std::fs::canonicalize(path).map_err(|e| decode(e.to_string()))?;
    let uri = gst::glib::filename_to_uri(&absolute, None).map_err(|e| decode(e.to_string()))?;
    let pipeline = gst::Pipeline::new();
    let source = make("uridecodebin", path)?;
    source.set_property("uri", uri.as_str());
    pipeline.add(&source).map_err(|e| decode(e.to_string()))?;
    Ok((pipeline, source))
}

/// An element of a decoding pipeline (every one is in the plugins [`init`] checked).
pub(crate) fn make(name: &str, path: &Path) -> Result<gst::Element, MediaError> {
    gst::ElementFactory::make(name)
        .build()
        .map_err(|e| MediaError::Decode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// The sound of the media file at `path`, mono, at `rate` samples a second, given to `out` piece by piece as
/// it is decoded (a day's file is never held whole); returns how many samples there were.
pub fn stream_audio(path: &Path, rate: u32, out: impl FnMut(&[f32])) -> Result<u64, MediaError> {
    let (pipeline, source) = opened(path)?;
    let decode = |message: String| MediaError::Decode {
        path: path.to_path_buf(),
        message,
    };
    let convert = make("audioconvert", path)?;
    let resample = make("audioresample", path)?;
    let sink = gst_app::AppSink::builder()
        .caps(
            &gstreamer_audio::AudioCapsBuilder::new_interleaved()
                .format(gstreamer_audio::AUDIO_FORMAT_F32)
                .channels(1)
                .rate(i32::try_from(rate).unwrap_or(8000))
                .build(),
        )
        .sync(false)
        .build();
    pipeline
        .add_many([&convert, &resample, sink.upcast_ref()])
        .map_err(|e| decode(e.to_string()))?;
    gst::Element::link_many([&convert, &resample, sink.upcast_ref()])
        .map_err(|e| decode(e.to_string()))?;
    // the first audio stream goes to the sink; every other stream (the picture) to a sink of its own
    route_pads(&pipeline, &source, &convert, "audio/");
    // every stream found and none of them sound: nothing will ever reach the sink
    let no_sound = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = no_sound.clone();
    let convert_weak = convert.downgrade();
    source.connect_no_more_pads(move |_| {
        let linked = convert_weak
            .upgrade()
            .and_then(|c| c.static_pad("sink"))
            .is_some_and(|p| p.is_linked());
        if !linked {
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    });
    let result = pull(&pipeline, &sink, path, rate, &no_sound, out);
    let _ = pipeline.set_state(gst::State::Null);
    result
}

/// A media file that can be opened: there, a regular file, not empty.
pub(crate) fn check_file(path: &Path) -> Result<(), MediaError> {
    let meta = std::fs::metadata(path).map_err(|_| MediaError::NotFound(path.to_path_buf()))?;
    if !meta.is_file() {
        return Err(MediaError::NotAFile(path.to_path_buf()));
    }
    if meta.len() == 0 {
        return Err(MediaError::Empty(path.to_path_buf()));
    }
    Ok(())
}

/// Links the first stream of `source` whose caps begin with `kind` (`audio/`, `video/`) to `target`, and
/// every other stream to a sink of its own that throws it away.
pub(crate) fn route_pads(
    pipeline: &gst::Pipeline,
    source: &gst::Element,
    target: &gst::Element,
    kind: &'static str,
) {
    let pipeline_weak = pipeline.downgrade();
    let target_weak = target.downgrade();
    source.connect_pad_added(move |_, pad| {
        let (Some(pipeline), Some(target)) = (pipeline_weak.upgrade(), target_weak.upgrade())
        else {
            return;
        };
        let wanted = pad
            .current_caps()
            .or_else(|| Some(pad.query_caps(None)))
            .and_then(|c| c.structure(0).map(|s| s.name().starts_with(kind)))
            .unwrap_or(false);
        let Some(sink_pad) = target.static_pad("sink") else {
            return;
        };
        if wanted && !sink_pad.is_linked() {
            let _ = pad.link(&sink_pad);
        } else if let Ok(fake) = gst::ElementFactory::make("fakesink")
            .property("sync", false)
            .build()
        {
            let _ = pipeline.add(&fake);
            let _ = fake.sync_state_with_parent();
            if let Some(p) = fake.static_pad("sink") {
                let _ = pad.link(&p);
            }
        }
    });
}

/// Runs the pipeline and gives the sink's samples to `out` until the end of the stream; returns how many.
fn pull(
    pipeline: &gst::Pipeline,
    sink: &gst_app::AppSink,
    path: &Path,
    rate: u32,
    no_sound: &std::sync::atomic::AtomicBool,
    mut out: impl FnMut(&[f32]),
) -> Result<u64, MediaError> {
    let decode = |message: String| MediaError::Decode {
        path: path.to_path_buf(),
        message,
    };
    pipeline
        .set_state(gst::State::Playing)
        .map_err(|e| decode(e.to_string()))?;
    let bus = pipeline.bus().ok_or_else(|| decode("no bus".into()))?;
    let started = std::time::Instant::now();
    let most = MAX_HOURS * 3600 * u64::from(rate);
    let mut count: u64 = 0;
    let mut piece: Vec<f32> = Vec::new();
    loop {
        if started.elapsed() > DECODE_LIMIT {
            return Err(MediaError::TooSlow {
                path: path.to_path_buf(),
                limit: DECODE_LIMIT,
            });
        }
        if let Some(sample) = sink.try_pull_sample(gst::ClockTime::from_mseconds(50)) {
            if let Some(buffer) = sample.buffer()
                && let Ok(map) = buffer.map_readable()
            {
                piece.clear();
                piece.extend(
                    map.as_slice()
                        .chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
                count += piece.len() as u64;
                if count > most {
                    return Err(MediaError::TooLong {
                        path: path.to_path_buf(),
                    });
                }
                out(&piece);
            }
            continue;
        }
        if sink.is_eos() {
            break;
        }
        if no_sound.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(MediaError::NoSound(path.to_path_buf()));
        }
        while let Some(msg) = bus.pop() {
            match msg.view() {
                gst::MessageView::Error(e) => {
                    let message = e.error().to_string();
                    // a file whose streams none went to the sound: no sound in it
                    if message.contains("not-linked") || message.contains("not linked") {
                        return Err(MediaError::NoSound(path.to_path_buf()));
                    }
                    return Err(decode(message));
                }
                gst::MessageView::Eos(_) => {
                    if count == 0 {
                        return Err(MediaError::NoSound(path.to_path_buf()));
                    }
                    return Ok(count);
                }
                _ => {}
            }
        }
    }
    if count == 0 {
        return Err(MediaError::NoSound(path.to_path_buf()));
    }
    Ok(count)
}
