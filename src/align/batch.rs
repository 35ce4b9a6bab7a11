//! The alignment as it was first written, on whole signals in memory: kept for the tests, which check that
//! the streaming alignment finds what it finds.
#![allow(clippy::cast_precision_loss, clippy::cast_possible_wrap)]

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use super::{AMBIGUOUS, AlignError, Alignment, ENVELOPE_HZ, MIN_CONFIDENCE, MIN_MEDIA_S, RATE};

/// A second-order section (the RBJ cookbook's high- and low-pass filters), run in place.
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    fn new(kind: Pass, hz: f64, rate: f64) -> Self {
        let w = std::f64::consts::TAU * hz / rate;
        let (sin, cos) = w.sin_cos();
        let alpha = sin / std::f64::consts::SQRT_2;
        let a0 = 1.0 + alpha;
        let b = match kind {
            Pass::Low => [(1.0 - cos) / 2.0, 1.0 - cos, (1.0 - cos) / 2.0],
            Pass::High => [
                f64::midpoint(1.0, cos),
                -(1.0 + cos),
                f64::midpoint(1.0, cos),
            ],
        };
        Self {
            b: b.map(|x| x / a0),
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
        }
    }

    fn run(&self, x: &mut [f64]) {
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        for v in x.iter_mut() {
            let y =
                self.b[0] * *v + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            (x2, x1, y2, y1) = (x1, *v, y1, y);
            *v = y;
        }
    }
}

#[derive(Clone, Copy)]
enum Pass {
    Low,
    High,
}

/// The loudness envelope of `signal` (at [`RATE`]) in the voice's band, at [`ENVELOPE_HZ`], without its
/// mean and scaled to unit power.
fn envelope(signal: &[f32]) -> Vec<f64> {
    let rate = f64::from(RATE);
    let mut x: Vec<f64> = signal.iter().map(|&s| f64::from(s)).collect();
    for f in [
        Biquad::new(Pass::High, 300.0, rate),
        Biquad::new(Pass::High, 300.0, rate),
        Biquad::new(Pass::Low, 3400.0, rate),
    ] {
        f.run(&mut x);
    }
    let frame = (RATE / ENVELOPE_HZ) as usize;
    let mut env: Vec<f64> = x
        .chunks(frame)
        .map(|c| (c.iter().map(|v| v * v).sum::<f64>() / c.len() as f64).sqrt())
        .collect();
    // smoothed over 10 ms, so that a voice's syllables rather than its pitch are compared
    Biquad::new(Pass::Low, 40.0, f64::from(ENVELOPE_HZ)).run(&mut env);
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
    env
}

/// The cross-correlation of `media` with `reference` for every lag `l` in `-(reference.len() - 1)
/// ..media.len()`: `c[l] = sum_t media[t + l] * reference[t]`, index `l + reference.len() - 1`.
fn cross_correlation(reference: &[f64], media: &[f64]) -> Vec<f64> {
    let n = (reference.len() + media.len()).next_power_of_two();
    let mut planner = FftPlanner::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
    let spectrum = |x: &[f64]| {
        let mut v: Vec<Complex<f64>> = x.iter().map(|&r| Complex::new(r, 0.0)).collect();
        v.resize(n, Complex::new(0.0, 0.0));
        fwd.process(&mut v);
        v
    };
    let (r, m) = (spectrum(reference), spectrum(media));
    let mut prod: Vec<Complex<f64>> = m.iter().zip(&r).map(|(a, b)| a * b.conj()).collect();
    inv.process(&mut prod);
    // lag l >= 0 sits at index l, a negative one at n + l
    let len_r = reference.len();
    (0..len_r - 1 + media.len())
        .map(|i| {
            let lag = i as isize - (len_r as isize - 1);
            let at = if lag >= 0 {
                lag as usize
            } else {
                (n as isize + lag) as usize
            };
            prod[at].re / n as f64
        })
        .collect()
}

/// The correlation coefficient of the two envelopes where they overlap when the media is `lag` frames
/// later than the session.
fn coefficient(reference: &[f64], media: &[f64], lag: isize) -> f64 {
    let (mut sxy, mut sxx, mut syy, mut sx, mut sy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (t, &x) in reference.iter().enumerate() {
        let Some(&y) = usize::try_from(t as isize + lag)
            .ok()
            .and_then(|i| media.get(i))
        else {
            continue;
        };
        sxy += x * y;
        sxx += x * x;
        syy += y * y;
        sx += x;
        sy += y;
        n += 1.0;
    }
    if n < 2.0 {
        return 0.0;
    }
    let cov = sxy - sx * sy / n;
    let var = (sxx - sx * sx / n) * (syy - sy * sy / n);
    if var <= 0.0 {
        0.0
    } else {
        (cov / var.sqrt()).max(0.0)
    }
}

/// `signal` at `from` samples a second brought to [`RATE`], low-passed below the new half rate first (so
/// that nothing above the voice's band folds into it).
pub fn to_rate(signal: &[f32], from: u32) -> Vec<f32> {
    if from == RATE {
        return signal.to_vec();
    }
    let mut x: Vec<f64> = signal.iter().map(|&s| f64::from(s)).collect();
    for _ in 0..2 {
        Biquad::new(Pass::Low, 3500.0, f64::from(from)).run(&mut x);
    }
    let step = f64::from(from) / f64::from(RATE);
    let n = (x.len() as f64 / step) as usize;
    (0..n)
        .map(|i| {
            let at = i as f64 * step;
            let j = at as usize;
            let f = at - j as f64;
            let a = x.get(j).copied().unwrap_or(0.0);
            let b = x.get(j + 1).copied().unwrap_or(a);
            (a + (b - a) * f) as f32
        })
        .collect()
}

/// Finds where `media` (its sound at [`RATE`]) lines up with `reference` (what Kaspar played in the session,
/// at [`RATE`], from the session's start).
pub fn align(reference: &[f32], media: &[f32]) -> Result<Alignment, AlignError> {
    let loud = |x: &[f32]| x.iter().any(|s| s.abs() > 1e-4);
    if !loud(reference) {
        return Err(AlignError::SilentSession);
    }
    if !loud(media) {
        return Err(AlignError::SilentMedia);
    }
    let seconds = media.len() as f64 / f64::from(RATE);
    if seconds < MIN_MEDIA_S {
        return Err(AlignError::TooShort { seconds });
    }
    let (r, m) = (envelope(reference), envelope(media));
    let c = cross_correlation(&r, &m);
    let (best, _) = c.iter().enumerate().fold(
        (0, f64::MIN),
        |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc },
    );
    let lag = best as isize - (r.len() as isize - 1);
    // a parabola through the peak and its neighbours: a fraction of a frame
    let fraction = match (best.checked_sub(1).map(|i| c[i]), c.get(best + 1)) {
        (Some(a), Some(&b)) => {
            let d = a - 2.0 * c[best] + b;
            if d < 0.0 {
                (0.5 * (a - b) / d).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    let offset_s = (lag as f64 + fraction) / f64::from(ENVELOPE_HZ);
    let confidence = coefficient(&r, &m, lag);
    if confidence < MIN_CONFIDENCE {
        return Err(AlignError::TooWeak {
            confidence,
            offset_s,
        });
    }
    // the best match elsewhere (more than 300 ms away): as good, and the answer cannot be told
    let away = 300usize;
    let second = c
        .iter()
        .enumerate()
        .filter(|(i, _)| i.abs_diff(best) > away)
        .fold(None, |acc: Option<(usize, f64)>, (i, &v)| match acc {
            Some((_, b)) if b >= v => acc,
            _ => Some((i, v)),
        });
    if let Some((i, _)) = second {
        let lag2 = i as isize - (r.len() as isize - 1);
        let c2 = coefficient(&r, &m, lag2);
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
