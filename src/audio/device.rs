//! The sound card through rodio: sentences and the beep go straight into the output's mixer, which takes new
//! sounds at its next sample, so the beep's first samples leave with the next buffer the card asks for. The
//! buffer is kept small (256 frames, about 5 ms) where the card allows it.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use rodio::Source;
use rodio::mixer::Mixer;

use super::{AudioOutput, MONO, OutputStatus, Segment, beep_samples, rate};

/// Frames per buffer asked of the sound card.
pub const BUFFER_FRAMES: u32 = 256;

/// Volume and the stop generation shared by the playing sources and the output.
#[derive(Debug, Default)]
struct Controls {
    volume_bits: AtomicU32,
    generation: AtomicU64,
}

impl Controls {
    fn volume(&self) -> f32 {
        f32::from_bits(self.volume_bits.load(Ordering::Relaxed))
    }
}

/// A sentence (or the beep) as a rodio source: its segments one after another, at the shared volume, ending
/// early when the output is silenced.
pub struct SentenceSource {
    segments: Vec<Arc<[f32]>>,
    segment: usize,
    pos: usize,
    controls: Arc<Controls>,
    generation: Option<u64>,
    gain: f32,
}

impl SentenceSource {
    fn remaining(&self) -> usize {
        let rest: usize = self
            .segments
            .iter()
            .skip(self.segment)
            .map(|s| s.len())
            .sum();
        rest.saturating_sub(self.pos)
    }
}

impl Iterator for SentenceSource {
    type Item = f32;

    fn next(&mut self) -> Option<f32> {
        if let Some(g) = self.generation
            && g != self.controls.generation.load(Ordering::Relaxed)
        {
            return None;
        }
        loop {
            let seg = self.segments.get(self.segment)?;
            if let Some(s) = seg.get(self.pos) {
                self.pos += 1;
                return Some(s * self.gain * self.controls.volume());
            }
            self.segment += 1;
            self.pos = 0;
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.remaining();
        (n, Some(n))
    }
}

impl Source for SentenceSource {
    fn current_span_len(&self) -> Option<usize> {
        Some(self.remaining())
    }

    fn channels(&self) -> rodio::ChannelCount {
        MONO
    }

    fn sample_rate(&self) -> rodio::SampleRate {
        rate()
    }

    fn total_duration(&self) -> Option<Duration> {
        let n: usize = self.segments.iter().map(|s| s.len()).sum();
        Some(crate::bounds::seconds(n as f64 / super::RATE as f64))
    }
}

/// Plays into a rodio mixer: the sound card's (see [`DeviceOutput::open`]) or any other (benchmarks).
pub struct DeviceOutput {
    mixer: Mixer,
    controls: Arc<Controls>,
    beep: Arc<[f32]>,
    detail: String,
    /// The card's last error while playing, if any.
    failed: Arc<parking_lot::Mutex<Option<String>>>,
    /// Keeps the card's stream open; `None` when playing into a mixer given by the caller.
    _sink: Option<rodio::MixerDeviceSink>,
}

/// No sound card could be opened (the first attempt's reason).
#[derive(Debug, thiserror::Error)]
#[error("no sound card ({0})")]
pub struct NoSoundCard(pub rodio::DeviceSinkError);

impl DeviceOutput {
    /// Opens the default sound card with a small buffer (or, failing that, its own settings).
    pub fn open() -> Result<Self, NoSoundCard> {
        // a card that fails while playing (a USB speaker pulled out) is reported, not ignored
        let failed: Arc<parking_lot::Mutex<Option<String>>> = Arc::default();
        let report = failed.clone();
        let small = rodio::DeviceSinkBuilder::from_default_device()
            .map(|b| {
                b.with_buffer_size(rodio::cpal::BufferSize::Fixed(BUFFER_FRAMES))
                    .with_error_callback(move |e| {
                        *report.lock() = Some(e.to_string());
                    })
            })
            .and_then(rodio::DeviceSinkBuilder::open_stream);
        let (mut sink, buffer) = match small {
            Ok(s) => (s, format!("{BUFFER_FRAMES}-frame buffer")),
            Err(first) => match rodio::DeviceSinkBuilder::open_default_sink() {
                Ok(s) => (s, "the card's own buffer".to_string()),
                Err(_) => return Err(NoSoundCard(first)),
            },
        };
        sink.log_on_drop(false);
        let config = *sink.config();
        let detail = format!(
            "sound card, {} Hz, {} channel(s), {buffer}",
            config.sample_rate(),
            config.channel_count()
        );
        let mut out = Self::on_mixer(sink.mixer().clone());
        out.detail = detail;
        out._sink = Some(sink);
        out.failed = failed;
        Ok(out)
    }

    /// Plays into the given mixer.
    pub fn on_mixer(mixer: Mixer) -> Self {
        let controls = Arc::new(Controls::default());
        controls
            .volume_bits
            .store(1.0f32.to_bits(), Ordering::Relaxed);
        Self {
            mixer,
            controls,
            beep: beep_samples(),
            detail: "mixer".into(),
            failed: Arc::default(),
            _sink: None,
        }
    }

    fn source(&self, segments: Vec<Arc<[f32]>>, stoppable: bool) -> SentenceSource {
        SentenceSource {
            segments,
            segment: 0,
            pos: 0,
            controls: self.controls.clone(),
            generation: stoppable.then(|| self.controls.generation.load(Ordering::Relaxed)),
            gain: 1.0,
        }
    }
}

impl AudioOutput for DeviceOutput {
    fn play(&mut self, _now: Duration, segments: &[Segment]) {
        let source = self.source(segments.iter().map(|s| s.samples.clone()).collect(), true);
        self.mixer.add(source);
    }

    fn beep(&mut self, _now: Duration) {
        let source = self.source(vec![self.beep.clone()], false);
        self.mixer.add(source);
    }

    fn set_volume(&mut self, volume: f32) {
        self.controls
            .volume_bits
            .store(volume.clamp(0.0, 1.0).to_bits(), Ordering::Relaxed);
    }

    fn silence(&mut self, _now: Duration) {
        self.controls.generation.fetch_add(1, Ordering::Relaxed);
    }

    fn status(&self) -> OutputStatus {
        match self.failed.lock().as_ref() {
            Some(e) => OutputStatus {
                ok: false,
                detail: format!(
                    "the sound card failed while playing ({e}); Kaspar may not be heard"
                ),
            },
            None => OutputStatus {
                ok: true,
                detail: self.detail.clone(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mixer() -> (DeviceOutput, rodio::mixer::MixerSource) {
        let (mixer, source) = rodio::mixer::mixer(MONO, rate());
        // keeps the mixer producing (silence) when nothing plays, like a card's stream
        mixer.add(rodio::source::Zero::new(MONO, rate()));
        (DeviceOutput::on_mixer(mixer), source)
    }

    fn seg(v: Vec<f32>) -> Segment {
        Segment {
            key: "k".into(),
            samples: v.into(),
            silent: false,
        }
    }

    #[test]
    fn the_beep_is_in_the_very_next_samples() {
        let (mut out, mut mix) = mixer();
        for _ in 0..100 {
            assert_eq!(mix.next(), Some(0.0));
        }
        out.beep(Duration::ZERO);
        let first: Vec<f32> = mix.by_ref().take(32).collect();
        assert_eq!(first[0], 0.0, "a sine starts at zero");
        assert!(first.iter().any(|s| s.abs() > 1e-3), "{first:?}");
    }

    #[test]
    fn a_card_that_fails_while_playing_is_reported() {
        let (out, _mix) = mixer();
        assert!(out.status().ok);
        *out.failed.lock() = Some("device unplugged".into());
        let s = out.status();
        assert!(!s.ok);
        assert!(s.detail.contains("device unplugged"), "{}", s.detail);
    }

    #[test]
    fn segments_play_in_order_at_the_volume_and_stop_when_silenced() {
        let (mut out, mut mix) = mixer();
        out.set_volume(0.5);
        out.play(Duration::ZERO, &[seg(vec![1.0, 1.0]), seg(vec![0.5])]);
        let got: Vec<f32> = mix.by_ref().take(4).collect();
        assert_eq!(got, [0.5, 0.5, 0.25, 0.0]);
        out.play(Duration::ZERO, &[seg(vec![1.0; 1000])]);
        assert_eq!(mix.next(), Some(0.5));
        out.silence(Duration::ZERO);
        assert_eq!(mix.next(), Some(0.0));
        // the beep is not cut by a stop, and what plays after it is heard again
        out.play(Duration::ZERO, &[seg(vec![1.0])]);
        assert_eq!(mix.next(), Some(0.5));
    }
}
