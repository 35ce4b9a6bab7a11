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
        self.render_into(0, &mut track);
        track
    }

    /// The samples of length `length` from sample `from` on, one piece of `piece` samples at a time, each
    /// given to `out` (a long session's sound never held whole): the pieces together are [`Tape::render`]'s.
    pub fn render_pieces(&self, length: Duration, piece: usize, mut out: impl FnMut(&[f32])) {
        let n = (length.as_secs_f64() * RATE as f64).round() as usize;
        let mut buf = vec![0.0f32; piece.max(1)];
        let mut from = 0;
        while from < n {
            let len = buf.len().min(n - from);
            let part = &mut buf[..len];
            part.fill(0.0);
            self.render_into(from, part);
            out(part);
            from += len;
        }
    }

    /// Mixes into `track` (the samples from `from` on) what played there.
    fn render_into(&self, from: usize, track: &mut [f32]) {
        let end = from + track.len();
        for p in &self.played {
            let start = (p.at.as_secs_f64() * RATE as f64).round() as usize;
            let cut = self
                .silenced_at
                .iter()
                .filter(|s| **s >= p.at && p.key != "beep")
                .map(|s| (s.as_secs_f64() * RATE as f64).round() as usize)
                .min()
                .unwrap_or(usize::MAX)
                .min(end);
            let first = from.max(start);
            if first >= cut || start.saturating_add(p.samples.len()) <= first {
                continue;
            }
            for at in first..cut.min(start.saturating_add(p.samples.len())) {
                track[at - from] += p.samples[at - start] * p.volume;
            }
        }
    }

    /// Writes the rendered track as a 32-bit float mono WAV file, through the output guard: never over one of
    /// `inputs`, over an existing file only with `force`, complete or not at all, 0600.
    pub fn write_wav(
        &self,
        path: &Path,
        length: Duration,
        inputs: &[&Path],
        force: bool,
    ) -> Result<(), WavError> {
        let track = self.render(length);
        let fail = |message: String| WavError {
            path: path.to_path_buf(),
            message,
        };
        let mut out = crate::files::create(path, inputs, force).map_err(|e| fail(e.to_string()))?;
        write_float_wav(&mut out, &track, rate().get()).map_err(|e| fail(e.to_string()))?;
        out.commit().map_err(|e| fail(e.to_string()))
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
        self.tape.lock().played.push(p);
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
        self.tape.lock().silenced_at.push(now);
    }

    fn status(&self) -> OutputStatus {
        OutputStatus {
            ok: true,
            detail: "recording what is played".into(),
        }
    }
}

/// A mono WAV file of 32-bit float samples (RIFF, format 3), written by hand: the header is 44 bytes of
/// fixed fields, simpler than routing a guarded file through an encoder that wants a path.
pub fn write_float_wav(
    out: &mut impl std::io::Write,
    samples: &[f32],
    rate: u32,
) -> std::io::Result<()> {
    let data = u32::try_from(samples.len() * 4)
        .map_err(|_| std::io::Error::other("the track is too long for a WAV file"))?;
    let mut h = Vec::with_capacity(44);
    h.extend_from_slice(b"RIFF");
    h.extend_from_slice(&(36 + data).to_le_bytes());
    h.extend_from_slice(b"WAVEfmt ");
    h.extend_from_slice(&16u32.to_le_bytes());
    h.extend_from_slice(&3u16.to_le_bytes()); // IEEE float
    h.extend_from_slice(&1u16.to_le_bytes()); // mono
    h.extend_from_slice(&rate.to_le_bytes());
    h.extend_from_slice(&(rate * 4).to_le_bytes());
    h.extend_from_slice(&4u16.to_le_bytes());
    h.extend_from_slice(&32u16.to_le_bytes());
    h.extend_from_slice(b"data");
    h.extend_from_slice(&data.to_le_bytes());
    out.write_all(&h)?;
    let mut bytes = Vec::with_capacity(samples.len() * 4);
    for s in samples {
        bytes.extend_from_slice(&s.to_le_bytes());
    }
    out.write_all(&bytes)
}

/// A WAV file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing {}: {message}", path.display())]
pub struct WavError {
    pub path: std::path::PathBuf,
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sound in pieces is the sound whole, sample for sample, whatever the pieces' size: clips that
    /// overlap pieces, one cut off by a stop, one past the end.
    #[test]
    fn the_sound_in_pieces_is_the_sound_whole() {
        let clip = |at_ms: u64, n: usize, key: &str| Played {
            at: Duration::from_millis(at_ms),
            key: key.into(),
            silent: false,
            volume: 0.5,
            samples: (0..n)
                .map(|i| (i as f32 * 0.01).sin())
                .collect::<Vec<f32>>()
                .into(),
        };
        let tape = Tape {
            played: vec![
                clip(0, 5000, "a"),
                clip(30, 20_000, "b"),
                clip(500, 9000, "c"),
                clip(990, 40_000, "beep"),
            ],
            silenced_at: vec![Duration::from_millis(700)],
        };
        let length = Duration::from_secs(1);
        let whole = tape.render(length);
        for piece in [1, 777, 4096, 44_100, 100_000] {
            let mut pieces = Vec::new();
            tape.render_pieces(length, piece, |p| pieces.extend_from_slice(p));
            assert_eq!(pieces, whole, "{piece}");
        }
    }
}
