//! The signal code: decoding a clip to mono samples at the voice's rate, resampling, the loudness envelope
//! that moves the mouth, and the synthesised feedback beep.

use super::*;

pub(super) const MONO: NonZero<u16> = NonZero::<u16>::MIN;

pub(super) fn rate() -> NonZero<u32> {
    NonZero::new(RATE).unwrap_or(NonZero::<u32>::MIN)
}

/// Why an audio file's bytes gave no clip.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The decoder could not read the file (its message).
    #[error("{0}")]
    Format(String),
    #[error("the decoder failed on this file")]
    DecoderPanicked,
    #[error("the file holds no audio")]
    Empty,
    #[error("the file decodes to invalid samples")]
    NotFinite,
}

/// Decodes an audio file's bytes to mono samples at [`RATE`]. Never panics on a broken file.
pub fn decode(bytes: Vec<u8>) -> Result<Vec<f32>, DecodeError> {
    let decoded = std::panic::catch_unwind(move || {
        let decoder = rodio::Decoder::new(Cursor::new(bytes))
            .map_err(|e| DecodeError::Format(e.to_string()))?;
        let channels = usize::from(decoder.channels().get());
        let from = decoder.sample_rate().get();
        let interleaved: Vec<f32> = decoder.collect();
        let mono: Vec<f32> = interleaved
            .chunks(channels)
            .map(|frame| frame.iter().sum::<f32>() / frame.len() as f32)
            .collect();
        Ok::<Vec<f32>, DecodeError>(resample(&mono, from, RATE))
    })
    .map_err(|_| DecodeError::DecoderPanicked)??;
    if decoded.is_empty() {
        return Err(DecodeError::Empty);
    }
    if decoded.iter().any(|s| !s.is_finite()) {
        return Err(DecodeError::NotFinite);
    }
    Ok(decoded)
}

/// Linear-interpolation resampling of a mono track (ample for speech and for the mouth's envelope).
pub fn resample(samples: &[f32], from: u32, to: u32) -> Vec<f32> {
    if from == to || samples.is_empty() {
        return samples.to_vec();
    }
    let n = (samples.len() as u64 * u64::from(to) / u64::from(from.max(1))) as usize;
    let step = f64::from(from) / f64::from(to);
    (0..n)
        .map(|i| {
            let x = i as f64 * step;
            let j = x as usize;
            let frac = (x - j as f64) as f32;
            let a = samples.get(j).copied().unwrap_or(0.0);
            let b = samples.get(j + 1).copied().unwrap_or(a);
            a + (b - a) * frac
        })
        .collect()
}

/// The loudness envelope: RMS per frame, scaled so that the clip's loud frames (its 90th percentile) open
/// the mouth fully, with frames under a tenth of that closed.
pub fn envelope(samples: &[f32]) -> Vec<f32> {
    let frame = (RATE / ENVELOPE_HZ) as usize;
    let rms: Vec<f32> = samples
        .chunks(frame)
        .map(|c| (c.iter().map(|s| s * s).sum::<f32>() / c.len() as f32).sqrt())
        .collect();
    let mut sorted = rms.clone();
    sorted.sort_by(f32::total_cmp);
    let reference = sorted
        .get((sorted.len() * 9 / 10).min(sorted.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    if reference <= 1e-6 {
        return vec![0.0; rms.len()];
    }
    rms.iter()
        .map(|r| {
            let v = r / reference;
            if v < 0.1 { 0.0 } else { v.min(1.0) }
        })
        .collect()
}

/// The feedback beep: a short 1.2 kHz tone with soft edges, synthesised (no file to go missing or to load).
pub fn beep_samples() -> Arc<[f32]> {
    let n = (RATE as f64 * 0.08) as usize;
    let ramp = (RATE as f64 * 0.004) as usize;
    (0..n)
        .map(|i| {
            let t = i as f64 / RATE as f64;
            let edge = (i.min(n - 1 - i) as f64 / ramp as f64).min(1.0);
            (0.5 * edge * (2.0 * std::f64::consts::PI * 1200.0 * t).sin()) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_broken_file_is_a_typed_error_not_a_panic() {
        assert!(matches!(
            decode(b"this is not audio".to_vec()),
            Err(DecodeError::Format(_))
        ));
        assert!(matches!(decode(Vec::new()), Err(DecodeError::Format(_))));
        // a WAV header with no samples holds no audio
        let mut wav = Vec::new();
        wav.extend_from_slice(b"RIFF");
        wav.extend_from_slice(&36u32.to_le_bytes());
        wav.extend_from_slice(b"WAVEfmt ");
        wav.extend_from_slice(&16u32.to_le_bytes());
        wav.extend_from_slice(&1u16.to_le_bytes()); // PCM
        wav.extend_from_slice(&1u16.to_le_bytes()); // mono
        wav.extend_from_slice(&44_100u32.to_le_bytes());
        wav.extend_from_slice(&88_200u32.to_le_bytes());
        wav.extend_from_slice(&2u16.to_le_bytes());
        wav.extend_from_slice(&16u16.to_le_bytes());
        wav.extend_from_slice(b"data");
        wav.extend_from_slice(&0u32.to_le_bytes());
        assert!(matches!(decode(wav), Err(DecodeError::Empty)));
    }
}
