//! The sound's branch of the room's recording: the test tone or the microphone, Opus, into the muxer. The
//! microphone's element has a name of its own, so that its failure (unplugged, its device gone) is told
//! apart on the bus and ends the sound alone.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use gstreamer as gst;
use gstreamer::prelude::*;

use super::{MediaError, Source, element};

/// The name of the microphone's element in the pipeline: its errors end the sound alone.
pub(super) const MICROPHONE: &str = "microphone";

/// Whether a bus message came from the microphone (whose failure ends the sound, not the recording).
pub(super) fn from_microphone(msg: &gst::Message) -> bool {
    msg.src().is_some_and(|s| s.name() == MICROPHONE)
}

/// The sound's branch: the test tone or the microphone, Opus, into the muxer. Returns the element after the
/// source, where the sound's end is sent when the microphone fails (the muxer then goes on with the picture
/// alone). With `unplug`, the source fails as an unplugged microphone does once it is set: its sound stops
/// and an error is posted.
pub(super) fn audio_branch(
    pipeline: &gst::Pipeline,
    mux: &gst::Element,
    mic: &Source,
    path: &Path,
    unplug: Option<Arc<AtomicBool>>,
) -> Result<gst::Element, MediaError> {
    let fail = |message: String| MediaError::Record {
        path: path.to_path_buf(),
        message,
    };
    let src = match mic {
        Source::Test => {
            let s = element("audiotestsrc", path)?;
            s.set_property("is-live", true);
            s.set_property("volume", 0.2f64);
            s
        }
        Source::Device(dev) => {
            let s = element("alsasrc", path)?;
            s.set_property("device", dev.as_str());
            s
        }
    };
    src.set_property("name", MICROPHONE);
    if let (Some(unplug), Some(pad)) = (unplug, src.static_pad("src")) {
        let told = AtomicBool::new(false);
        pad.add_probe(gst::PadProbeType::BUFFER, move |pad, _| {
            if !unplug.load(Ordering::SeqCst) {
                return gst::PadProbeReturn::Ok;
            }
            if !told.swap(true, Ordering::SeqCst)
                && let Some(src) = pad.parent_element()
            {
                let _ = src.post_message(
                    gst::message::Error::builder(
                        gst::ResourceError::Read,
                        "the test microphone was pulled out",
                    )
                    .src(&src)
                    .build(),
                );
            }
            gst::PadProbeReturn::Drop
        });
    }
    let chain = [
        src,
        element("audioconvert", path)?,
        element("audioresample", path)?,
        element("opusenc", path)?,
        element("queue", path)?,
    ];
    pipeline.add_many(&chain).map_err(|e| fail(e.to_string()))?;
    gst::Element::link_many(&chain).map_err(|e| fail(e.to_string()))?;
    chain[4].link(mux).map_err(|e| fail(e.to_string()))?;
    Ok(chain[1].clone())
}
