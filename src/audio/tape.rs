//! The recording output: what was played and when, rendered to samples or written as a WAV file (tests,
//! checks, `--wav`).

use super::*;

/// A played segment, as the recording output keeps it.
#[derive(Debug, Clone)]
pub struct Played {
    pub at: Duration,
    pub key: String,
    pub silent: bool,
    pub volume: f32,
    pub samples: Arc<[f32]>,
}

/// What a [`RecordingOutput`] has heard.
#[derive(Debug, Default)]
pub struct Tape {
    pub played: Vec<Played>,
    pub silenced_at: Vec<Duration>,
}

impl Tape {
    /// The keys of the clips that sounded, in order (the beep is `beep`; silences for missing clips left out).
    pub fn keys(&self) -> Vec<String> {
        self.played
            .iter()
            .filter(|p| !p.silent)
            .map(|p| p.key.clone())
            .collect()
    }

    /// Mixes everything that played into one track of `length`, each piece at its time (a sentence cut off by
    /// a stop is cut there too).
    pub fn render(&self, length: Duration) -> Vec<f32> {
        let n = (length.as_secs_f64() * RATE as f64).round() as usize;
        let mut track = vec![0.0f32; n];
        for p in &self.played {
            let start = (p.at.as_secs_f64() * RATE as f64).round() as usize;
            let cut = self
                .silenced_at
                .iter()
                .filter(|s| **s >= p.at && p.key != "beep")
                .map(|s| (s.as_secs_f64() * RATE as f64).round() as usize)
                .min()
                .unwrap_or(usize::MAX);
            for (i, s) in p.samples.iter().enumerate() {
                let at = start.saturating_add(i);
                if at >= n || at >= cut {
                    break;
                }
                track[at] += s * p.volume;
            }
        }
        track
    }

    /// Writes the rendered track as a 32-bit float mono WAV file.
    pub fn write_wav(&self, path: &Path, length: Duration) -> Result<(), WavError> {
        let track = self.render(length);
        let source = rodio::buffer::SamplesBuffer::new(MONO, rate(), track);
        rodio::wav_to_file(source, path).map_err(|e| WavError {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// An output that keeps what was played and when (session time), to check or to write as a WAV file.
#[derive(Debug, Clone, Default)]
pub struct RecordingOutput {
    pub tape: Arc<Mutex<Tape>>,
    volume: f32,
}

impl RecordingOutput {
    pub fn new() -> Self {
        Self {
            tape: Arc::default(),
            volume: 1.0,
        }
    }

    fn push(&self, p: Played) {
        self.tape
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .played
            .push(p);
    }
}

impl AudioOutput for RecordingOutput {
    fn play(&mut self, now: Duration, segments: &[Segment]) {
        let mut at = now;
        for s in segments {
            self.push(Played {
                at,
                key: s.key.clone(),
                silent: s.silent,
                volume: self.volume,
                samples: s.samples.clone(),
            });
            at = at.saturating_add(samples_duration(s.samples.len()));
        }
    }

    fn beep(&mut self, now: Duration) {
        self.push(Played {
            at: now,
            key: "beep".into(),
            silent: false,
            volume: self.volume,
            samples: beep_samples(),
        });
    }

    fn set_volume(&mut self, volume: f32) {
        self.volume = volume.clamp(0.0, 1.0);
    }

    fn silence(&mut self, now: Duration) {
        self.tape
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .silenced_at
            .push(now);
    }

    fn status(&self) -> OutputStatus {
        OutputStatus {
            ok: true,
            detail: "recording what is played".into(),
        }
    }
}

/// A WAV file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing {}: {message}", path.display())]
pub struct WavError {
    pub path: std::path::PathBuf,
    pub message: String,
}
