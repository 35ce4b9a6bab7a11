//! What watches a recording as it goes: the preview's branch off the tee, the bus (the first failure told as
//! it is posted, each new streaming thread kept off the session's core).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;

use super::{PREVIEW_FPS, PREVIEW_HEIGHT, PREVIEW_WIDTH, element};
use crate::media::MediaError;

/// The preview's branch off the tee: a leaky queue (the recording never waits for it), scaled down, a
/// picture every fifth of a second handed to `preview`.
pub(super) fn preview_branch(
    pipeline: &gst::Pipeline,
    tee: &gst::Element,
    preview: Arc<dyn Fn(crate::media::frames::Frame) + Send + Sync>,
    path: &Path,
) -> Result<(), MediaError> {
    let fail = |message: String| MediaError::Record {
        path: path.to_path_buf(),
        message,
    };
    let queue = element("queue", path)?;
    queue.set_property_from_str("leaky", "downstream");
    queue.set_property("max-size-buffers", 1u32);
    let convert = element("videoconvert", path)?;
    let scale = element("videoscale", path)?;
    let sink = gst_app::AppSink::builder()
        .caps(
            &gst::Caps::builder("video/x-raw")
                .field("format", "RGB")
                .field("width", i32::try_from(PREVIEW_WIDTH).unwrap_or(192))
                .field("height", i32::try_from(PREVIEW_HEIGHT).unwrap_or(144))
                .build(),
        )
        .sync(false)
        .drop(true)
        .max_buffers(1)
        .build();
    let last = AtomicU64::new(u64::MAX);
    sink.set_callbacks(
        gst_app::AppSinkCallbacks::builder()
            .new_sample(move |sink| {
                let sample = sink.pull_sample().map_err(|_| gst::FlowError::Eos)?;
                let Some(buffer) = sample.buffer() else {
                    return Ok(gst::FlowSuccess::Ok);
                };
                let pts = buffer.pts().map_or(0, gst::ClockTime::nseconds);
                let due = last.load(Ordering::Relaxed);
                if due != u64::MAX && pts < due.saturating_add(1_000_000_000 / PREVIEW_FPS) {
                    return Ok(gst::FlowSuccess::Ok);
                }
                last.store(pts, Ordering::Relaxed);
                if let Ok(map) = buffer.map_readable() {
                    let stride = (PREVIEW_WIDTH * 3).div_ceil(4) * 4;
                    let mut rgb = Vec::with_capacity(PREVIEW_WIDTH * PREVIEW_HEIGHT * 3);
                    for row in map.as_slice().chunks(stride).take(PREVIEW_HEIGHT) {
                        rgb.extend_from_slice(&row[..(PREVIEW_WIDTH * 3).min(row.len())]);
                    }
                    if rgb.len() == PREVIEW_WIDTH * PREVIEW_HEIGHT * 3 {
                        preview(crate::media::frames::Frame {
                            rgb,
                            width: PREVIEW_WIDTH,
                            height: PREVIEW_HEIGHT,
                            pts: Duration::from_nanos(pts),
                            end: None,
                        });
                    }
                }
                Ok(gst::FlowSuccess::Ok)
            })
            .build(),
    );
    let chain = [queue, convert, scale, sink.upcast()];
    pipeline.add_many(&chain).map_err(|e| fail(e.to_string()))?;
    gst::Element::link_many(&chain).map_err(|e| fail(e.to_string()))?;
    tee.link(&chain[0]).map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// The pipeline's bus, as it is posted to: the first error told to `failed` (the message stays on the bus
/// for [`super::MediaRecorder::error`]).
///
/// An error of the microphone (`sound`: the element after it, and who hears of it) ends the sound alone: its
/// end is sent down the sound's branch, so that the muxer goes on with the picture, and `failed` is not told.
pub(super) fn watch_bus(
    pipeline: &gst::Pipeline,
    failed: Option<Arc<dyn Fn(String) + Send + Sync>>,
    sound: Option<(gst::Element, Option<super::Told>)>,
) {
    let Some(bus) = pipeline.bus() else {
        return;
    };
    let told = AtomicBool::new(false);
    let sound_told = AtomicBool::new(false);
    bus.set_sync_handler(move |_, msg| {
        match msg.view() {
            gst::MessageView::Error(e) if super::from_microphone(msg) => {
                if let Some((after, lost)) = &sound
                    && !sound_told.swap(true, Ordering::SeqCst)
                {
                    if let Some(lost) = lost {
                        lost(e.error().to_string());
                    }
                    // from a thread of its own: the one posting may be the source's own streaming thread
                    let after = after.clone();
                    let _ = std::thread::Builder::new()
                        .name("microphone-end".into())
                        .spawn(move || {
                            if let Some(pad) = after.static_pad("sink") {
                                pad.send_event(gst::event::Eos::new());
                            }
                        });
                }
            }
            // posted by the new streaming thread itself, before it streams: the encoders' own threads, which
            // it starts, inherit where it may run
            gst::MessageView::StreamStatus(s) if s.type_() == gst::StreamStatusType::Enter => {
                off_the_first_core();
            }
            gst::MessageView::Error(e) if !told.swap(true, Ordering::SeqCst) => {
                if let Some(failed) = &failed {
                    failed(e.error().to_string());
                }
            }
            _ => {}
        }
        gst::BusSyncReply::Pass
    });
}

/// Keeps the calling thread, and the threads it starts, off the first of the cores the process may use, when
/// it may use several. The session's thread is left where the kernel puts it: with the recording's work on the
/// other cores, a press wakes it on a core the encoders never hold, so the recording adds nothing to the
/// reaction (priorities would not do: a lowered encoder drops pictures whenever another program keeps the
/// cores busy, while a core of its own still leaves it its share of that core).
pub(super) fn off_the_first_core() {
    #[cfg(target_os = "linux")]
    {
        use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
        use nix::unistd::Pid;
        let this = Pid::from_raw(0);
        let Ok(mine) = sched_getaffinity(this) else {
            return;
        };
        let allowed: Vec<usize> = (0..CpuSet::count())
            .filter(|&c| mine.is_set(c).unwrap_or(false))
            .collect();
        let Some((_, rest)) = allowed.split_first() else {
            return;
        };
        if rest.is_empty() {
            return;
        }
        let mut set = CpuSet::new();
        for &c in rest {
            let _ = set.set(c);
        }
        if let Err(e) = sched_setaffinity(this, &set) {
            tracing::debug!("the recording's thread may run on every core: {e}");
        }
    }
}
