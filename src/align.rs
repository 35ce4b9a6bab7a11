//! Lining up a separate recording of the room (a camcorder's sound) with a session, by Kaspar's own sound:
//! what Kaspar played at the session's times (rendered from the timeline) is cross-correlated with the
//! media's sound. Both are band-limited to the voice's band (300 to 3400 Hz), reduced to their loudness
//! envelopes at 1 kHz (robust to the room's echo and to a different microphone's colour) and normalised; the
//! cross-correlation (by FFT) peaks at the offset, refined to a fraction of a millisecond. The confidence is
//! the correlation coefficient of the two envelopes over their overlap at that offset: close to 1 for the
//! same sound, near 0 for unrelated sound. Plain arithmetic on samples: no file, no clock.
//!
//! Both sounds stream in (a day's camcorder file is never held whole): the media's envelope is correlated
//! block by block ([`correlate`]), so what is held grows with the session's length, not the media's.

#[cfg(test)]
mod batch;
mod correlate;
mod filter;

pub use filter::Resampler;

use correlate::{Correlator, Lag, Reference};
use filter::Envelope;

/// The sample rate both signals are given at.
pub const RATE: u32 = 8000;
/// The envelopes' rate.
pub const ENVELOPE_HZ: u32 = 1000;
/// The weakest match trusted.
pub const MIN_CONFIDENCE: f64 = 0.3;
/// The least sound a media must hold: Kaspar repeats its sentences, so a few seconds match many places.
pub const MIN_MEDIA_S: f64 = 10.0;
/// A second match this close to the best (as a share of its confidence), away from it, makes the answer
/// ambiguous.
pub const AMBIGUOUS: f64 = 0.9;

/// Where the media's sound lines up with the session's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Media time minus session time, seconds.
    pub offset_s: f64,
    /// The envelopes' correlation coefficient at that offset, 0 to 1.
    pub confidence: f64,
}

/// Why two signals cannot be aligned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    #[error("the session played no sound to align by")]
    SilentSession,
    #[error("the media holds no sound")]
    SilentMedia,
    #[error(
        "the media holds {seconds:.1} s of sound: at least {MIN_MEDIA_S} s are needed to tell where in the \
         session it is (Kaspar says the same sentences again and again); give the offset by hand with --offset S"
    )]
    TooShort { seconds: f64 },
    #[error(
        "two places of the session match the media almost equally well (at {first:.3} s, confidence \
         {confidence:.2}, and at {second:.3} s, {second_confidence:.2}): give the offset by hand with --offset S"
    )]
    Ambiguous {
        first: f64,
        confidence: f64,
        second: f64,
        second_confidence: f64,
    },
    #[error(
        "the best match is too weak to trust (confidence {confidence:.2}, at least {MIN_CONFIDENCE} needed): \
         give the offset by hand with --offset S"
    )]
    TooWeak { confidence: f64, offset_s: f64 },
}

/// The session's sound, streamed in at [`RATE`]: its envelope, made into the reference the media is lined
/// up with.
pub struct SessionSound {
    envelope: Envelope,
    values: Vec<f64>,
    loud: bool,
}

impl Default for SessionSound {
    fn default() -> Self {
        Self {
            envelope: Envelope::new(),
            values: Vec::new(),
            loud: false,
        }
    }
}

/// The sound is there at all (not only rounding).
fn loud(x: &[f32]) -> bool {
    x.iter().any(|s| s.abs() > 1e-4)
}

impl SessionSound {
    pub fn push(&mut self, samples: &[f32]) {
        self.loud |= loud(samples);
        let values = &mut self.values;
        self.envelope.push(samples, |v| values.push(v));
    }

    /// The reference to line media up with: the envelope without its mean and scaled to unit power.
    pub fn finish(mut self) -> Result<SessionReference, AlignError> {
        if !self.loud {
            return Err(AlignError::SilentSession);
        }
        let values = &mut self.values;
        self.envelope.finish(|v| values.push(v));
        let mut env = self.values;
        let mean = env.iter().sum::<f64>() / env.len().max(1) as f64;
        for v in &mut env {
            *v -= mean;
        }
        let power = (env.iter().map(|v| v * v).sum::<f64>() / env.len().max(1) as f64).sqrt();
        if power > 0.0 {
            for v in &mut env {
                *v /= power;
            }
        }
        Ok(SessionReference(Reference::new(env)))
    }
}

/// The session's sound as the media is lined up with it.
pub struct SessionReference(Reference);

/// The media's sound, streamed in at [`RATE`], lined up with a session's as it comes.
pub struct MediaSound<'r> {
    envelope: Envelope,
    correlator: Correlator<'r>,
    samples: u64,
    loud: bool,
}

impl<'r> MediaSound<'r> {
    pub fn new(reference: &'r SessionReference) -> Self {
        Self::with_block(reference, 0)
    }

    /// With correlation blocks of at least `min_block` envelope values (the tests pass many small ones).
    fn with_block(reference: &'r SessionReference, min_block: usize) -> Self {
        Self {
            envelope: Envelope::new(),
            correlator: Correlator::new(&reference.0, min_block),
            samples: 0,
            loud: false,
        }
    }

    pub fn push(&mut self, samples: &[f32]) {
        self.loud |= loud(samples);
        self.samples += samples.len() as u64;
        let correlator = &mut self.correlator;
        self.envelope.push(samples, |v| correlator.push(v));
    }

    /// Where the media lines up with the session, once all of it has come.
    pub fn finish(mut self) -> Result<Alignment, AlignError> {
        if !self.loud {
            return Err(AlignError::SilentMedia);
        }
        let seconds = self.samples as f64 / f64::from(RATE);
        if seconds < MIN_MEDIA_S {
            return Err(AlignError::TooShort { seconds });
        }
        let correlator = &mut self.correlator;
        self.envelope.finish(|v| correlator.push(v));
        self.correlator.finish();
        decide(&self.correlator)
    }
}

/// The best lag of all that were kept, its fraction, its confidence, and whether a second lag far from it
/// matches almost as well.
fn decide(c: &Correlator<'_>) -> Result<Alignment, AlignError> {
    let mu = c.media_sum / c.media.max(1) as f64;
    let first = -(c.head.len() as isize);
    let head = c
        .head
        .iter()
        .enumerate()
        .map(|(i, l)| (first + i as isize, *l));
    let tail = c
        .tail
        .iter()
        .enumerate()
        .map(|(i, l)| (c.tail_start + i as isize, *l));
    // every kept lag in order: the first max wins, as in one pass over all of them
    let kept: Vec<(isize, Lag)> = head
        .clone()
        .chain(c.middle.best)
        .chain(tail.clone())
        .collect();
    let Some(&(best, top)) = kept
        .iter()
        .fold(None, |acc: Option<&(isize, Lag)>, x| match acc {
            Some(b) if b.1.value(mu) >= x.1.value(mu) => acc,
            _ => Some(x),
        })
    else {
        return Err(AlignError::SilentMedia);
    };
    let at = |lag: isize| -> Option<Lag> {
        if lag < 0 {
            return c.head.get(usize::try_from(lag - first).ok()?).copied();
        }
        if lag >= c.tail_start {
            return c
                .tail
                .get(usize::try_from(lag - c.tail_start).ok()?)
                .copied();
        }
        let (b, _) = c.middle.best?;
        match lag - b {
            -1 => c.middle.before_best,
            1 => c.middle.after_best,
            _ => None,
        }
    };
    // a parabola through the peak and its neighbours: a fraction of a frame
    let v = top.value(mu);
    let fraction = match (at(best - 1), at(best + 1)) {
        (Some(a), Some(b)) => {
            let (a, b) = (a.value(mu), b.value(mu));
            let d = a - 2.0 * v + b;
            if d < 0.0 {
                (0.5 * (a - b) / d).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    let offset_s = (best as f64 + fraction) / f64::from(ENVELOPE_HZ);
    let confidence = f64::from(top.coef);
    if confidence < MIN_CONFIDENCE {
        return Err(AlignError::TooWeak {
            confidence,
            offset_s,
        });
    }
    // the best match elsewhere (more than 300 ms away): as good, and the answer cannot be told
    let away = 300usize;
    let second = head
        .chain(c.middle.buckets.iter().copied())
        .chain(tail)
        .filter(|(lag, _)| lag.abs_diff(best) > away)
        .fold(None, |acc: Option<(isize, Lag)>, x| match acc {
            Some(b) if b.1.value(mu) >= x.1.value(mu) => acc,
            _ => Some(x),
        });
    if let Some((lag2, l2)) = second {
        let c2 = f64::from(l2.coef);
        if c2 >= AMBIGUOUS * confidence {
            return Err(AlignError::Ambiguous {
                first: offset_s,
                confidence,
                second: lag2 as f64 / f64::from(ENVELOPE_HZ),
                second_confidence: c2,
            });
        }
    }
    Ok(Alignment {
        offset_s,
        confidence,
    })
}

/// `signal` at `from` samples a second brought to [`RATE`] (the [`Resampler`] over the whole of it).
pub fn to_rate(signal: &[f32], from: u32) -> Vec<f32> {
    let mut r = Resampler::new(from);
    let mut out = Vec::new();
    r.push(signal, &mut out);
    r.finish(&mut out);
    out
}

/// Finds where `media` (its sound at [`RATE`]) lines up with `reference` (what Kaspar played in the session,
/// at [`RATE`], from the session's start): [`SessionSound`] and [`MediaSound`] over whole signals.
pub fn align(reference: &[f32], media: &[f32]) -> Result<Alignment, AlignError> {
    let mut session = SessionSound::default();
    session.push(reference);
    let reference = session.finish()?;
    let mut m = MediaSound::new(&reference);
    m.push(media);
    m.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A voice-like test signal: bursts of a few hundred milliseconds of tones in the voice's band, at
    /// irregular times drawn from `seed`.
    fn bursts(seconds: f64, seed: u64) -> Vec<f32> {
        use crate::rng::{below, uniform_f64};
        use rand::SeedableRng;
        let mut rng = crate::rng::SessionRng::seed_from_u64(seed);
        let n = (seconds * f64::from(RATE)) as usize;
        let mut x = vec![0.0f32; n];
        let mut t = 0usize;
        while t < n {
            let len = 800 + below(&mut rng, 3200);
            let hz = 400.0 + 1100.0 * uniform_f64(&mut rng);
            for (i, v) in x.iter_mut().enumerate().take((t + len).min(n)).skip(t) {
                *v = (0.5 * (std::f64::consts::TAU * hz * i as f64 / f64::from(RATE)).sin()) as f32;
            }
            t += len + 1000 + below(&mut rng, 11000);
        }
        x
    }

    fn delayed(x: &[f32], offset_s: f64) -> Vec<f32> {
        let pad = (offset_s * f64::from(RATE)).round() as usize;
        let mut out = vec![0.0; pad];
        out.extend_from_slice(x);
        out
    }

    #[test]
    fn a_delayed_copy_is_found_within_a_millisecond() {
        let x = bursts(30.0, 1);
        for offset in [0.0, 0.8, 3.217, 12.5] {
            let a = align(&x, &delayed(&x, offset)).unwrap();
            assert!((a.offset_s - offset).abs() < 0.001, "{offset}: {a:?}");
            assert!(a.confidence > 0.95, "{a:?}");
        }
        // the media started after the session: a negative offset
        let cut = &x[(2.0 * f64::from(RATE)) as usize..];
        let a = align(&x, cut).unwrap();
        assert!((a.offset_s + 2.0).abs() < 0.001, "{a:?}");
    }

    /// A sentence said twice in the session: an excerpt holding only it could be either; and an excerpt of
    /// a few seconds is too short to tell.
    #[test]
    fn a_repeated_sound_is_ambiguous_and_a_short_excerpt_too_short() {
        let a = bursts(12.0, 1);
        let gap = vec![0.0f32; RATE as usize * 5];
        let session: Vec<f32> = [&a[..], &gap, &bursts(8.0, 2), &gap, &a[..], &gap].concat();
        let excerpt = &session[..a.len()];
        assert!(
            matches!(align(&session, excerpt), Err(AlignError::Ambiguous { .. })),
            "{:?}",
            align(&session, excerpt)
        );
        assert!(matches!(
            align(&session, &session[..RATE as usize * 3]),
            Err(AlignError::TooShort { .. })
        ));
    }

    /// The media pushed in pieces of `piece` samples, with correlation blocks of at least `block` values.
    fn streamed(
        reference: &[f32],
        media: &[f32],
        piece: usize,
        block: usize,
    ) -> Result<Alignment, AlignError> {
        let mut session = SessionSound::default();
        for p in reference.chunks(piece) {
            session.push(p);
        }
        let reference = session.finish()?;
        let mut m = MediaSound::with_block(&reference, block);
        for p in media.chunks(piece) {
            m.push(p);
        }
        m.finish()
    }

    fn same(a: &Result<Alignment, AlignError>, b: &Result<Alignment, AlignError>) -> bool {
        match (a, b) {
            (Ok(a), Ok(b)) => {
                (a.offset_s - b.offset_s).abs() < 1e-6 && (a.confidence - b.confidence).abs() < 1e-4
            }
            (Err(a), Err(b)) => std::mem::discriminant(a) == std::mem::discriminant(b),
            _ => false,
        }
    }

    /// Streamed in pieces and correlated in blocks (many of them, small), the alignment finds what the whole
    /// signals in memory give: media longer and shorter than the session, starting before and after it,
    /// among noise, unrelated, ambiguous.
    #[test]
    fn the_streamed_alignment_finds_what_the_whole_signals_give() {
        use rand::SeedableRng;
        let x = bursts(30.0, 1);
        let mut rng = crate::rng::SessionRng::seed_from_u64(5);
        let noise = |n: usize, rng: &mut crate::rng::SessionRng| -> Vec<f32> {
            (0..n)
                .map(|_| (crate::rng::uniform_f64(rng) - 0.5) as f32 * 0.05)
                .collect()
        };
        let mut long = noise(RATE as usize * 47, &mut rng);
        for (i, v) in x.iter().enumerate() {
            long[RATE as usize * 11 + i] += v;
        }
        let cut = x[(2.5 * f64::from(RATE)) as usize..(20.0 * f64::from(RATE)) as usize].to_vec();
        let repeated: Vec<f32> = [&x[..], &vec![0.0; 40_000], &x[..]].concat();
        let cases: Vec<(&str, Vec<f32>, Vec<f32>)> = vec![
            ("delayed", x.clone(), delayed(&x, 3.217)),
            ("in noise, far longer", x.clone(), long),
            ("cut, shorter", x.clone(), cut),
            ("unrelated", x.clone(), bursts(40.0, 99)),
            ("ambiguous", repeated, x[..RATE as usize * 12].to_vec()),
        ];
        for (name, r, m) in &cases {
            let whole = batch::align(r, m);
            for (piece, block) in [(7919, 0), (1 << 14, 4096), (333, 1 << 15)] {
                let got = streamed(r, m, piece, block);
                assert!(
                    same(&whole, &got),
                    "{name} ({piece}, {block}): {whole:?} whole, {got:?} streamed"
                );
            }
        }
    }

    /// The rate conversion given in pieces gives what it gives whole, sample for sample.
    #[test]
    fn the_rate_conversion_in_pieces_is_the_conversion_whole() {
        let x: Vec<f32> = (0..100_003).map(|i| ((i as f32) * 0.013).sin()).collect();
        for from in [44_100, 48_000, 16_000, RATE, 7_000] {
            let whole = batch::to_rate(&x, from);
            for piece in [1, 97, 4096, 100_003] {
                let mut r = Resampler::new(from);
                let mut out = Vec::new();
                for p in x.chunks(piece) {
                    r.push(p, &mut out);
                }
                r.finish(&mut out);
                assert_eq!(out.len(), whole.len(), "{from} {piece}");
                let worst = out
                    .iter()
                    .zip(&whole)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f32::max);
                assert!(worst < 1e-6, "{from} {piece}: {worst}");
            }
        }
    }

    #[test]
    fn unrelated_or_silent_sound_is_refused() {
        let x = bursts(30.0, 1);
        let other = bursts(40.0, 99);
        assert!(
            matches!(align(&x, &other), Err(AlignError::TooWeak { .. })),
            "{:?}",
            align(&x, &other)
        );
        assert_eq!(align(&x, &vec![0.0; 100_000]), Err(AlignError::SilentMedia));
        assert_eq!(align(&vec![0.0; 1000], &x), Err(AlignError::SilentSession));
    }
}
