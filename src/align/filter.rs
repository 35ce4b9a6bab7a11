//! The signals' filters, run as the samples stream in (each keeps its state from one piece to the next, so a
//! sound given in pieces gives what it gives whole): second-order sections, the rate conversion to [`RATE`]
//! and the loudness envelope at [`ENVELOPE_HZ`].

use super::{ENVELOPE_HZ, RATE};

/// A second-order section (the RBJ cookbook's high- and low-pass filters) with its state.
#[derive(Clone)]
pub(super) struct Section {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

#[derive(Clone, Copy)]
pub(super) enum Pass {
    Low,
    High,
}

impl Section {
    pub(super) fn new(kind: Pass, hz: f64, rate: f64) -> Self {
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
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    /// The next output for input `v`.
    pub(super) fn step(&mut self, v: f64) -> f64 {
        let y = self.b[0] * v + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [v, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

/// A sound at `from` samples a second brought to [`RATE`], low-passed below the new half rate first (so that
/// nothing above the voice's band folds into it), then read at every output instant between its two
/// neighbours.
pub struct Resampler {
    filters: Option<[Section; 2]>,
    step: f64,
    /// Input samples seen.
    seen: usize,
    /// The last filtered input sample (index `seen - 1`).
    last: f64,
    /// The next output sample's index.
    next: usize,
}

impl Resampler {
    pub fn new(from: u32) -> Self {
        let filters = (from != RATE).then(|| {
            [
                Section::new(Pass::Low, 3500.0, f64::from(from)),
                Section::new(Pass::Low, 3500.0, f64::from(from)),
            ]
        });
        Self {
            filters,
            step: f64::from(from) / f64::from(RATE),
            seen: 0,
            last: 0.0,
            next: 0,
        }
    }

    /// The output samples `signal` completes, appended to `out`.
    pub fn push(&mut self, signal: &[f32], out: &mut Vec<f32>) {
        let Some(filters) = self.filters.as_mut() else {
            out.extend_from_slice(signal);
            return;
        };
        for &s in signal {
            let low = filters[0].step(f64::from(s));
            let v = filters[1].step(low);
            // every output whose right neighbour is this sample (index `seen`)
            loop {
                let at = self.next as f64 * self.step;
                let j = at as usize;
                if j + 1 != self.seen {
                    break;
                }
                let f = at - j as f64;
                out.push((self.last + (v - self.last) * f) as f32);
                self.next += 1;
            }
            self.last = v;
            self.seen += 1;
        }
    }

    /// The last output samples (those whose right neighbour is past the end take their left one), as a
    /// conversion of the whole sound gives them: `floor(length / step)` in all.
    pub fn finish(mut self, out: &mut Vec<f32>) {
        if self.filters.is_none() {
            return;
        }
        let total = (self.seen as f64 / self.step) as usize;
        while self.next < total {
            out.push(self.last as f32);
            self.next += 1;
        }
    }
}

/// The loudness envelope of a sound at [`RATE`], in the voice's band (300 to 3400 Hz), at [`ENVELOPE_HZ`]:
/// each frame's RMS, smoothed over 10 ms so that a voice's syllables rather than its pitch are compared. Not
/// normalised: the correlation's coefficient does not need it, and the reference normalises its own.
pub(super) struct Envelope {
    band: [Section; 3],
    smooth: Section,
    squares: f64,
    in_frame: usize,
}

/// Samples of [`RATE`] per envelope frame.
const FRAME: usize = (RATE / ENVELOPE_HZ) as usize;

impl Envelope {
    pub(super) fn new() -> Self {
        let rate = f64::from(RATE);
        Self {
            band: [
                Section::new(Pass::High, 300.0, rate),
                Section::new(Pass::High, 300.0, rate),
                Section::new(Pass::Low, 3400.0, rate),
            ],
            smooth: Section::new(Pass::Low, 40.0, f64::from(ENVELOPE_HZ)),
            squares: 0.0,
            in_frame: 0,
        }
    }

    /// The envelope's values the samples complete, each given to `out`.
    pub(super) fn push(&mut self, signal: &[f32], mut out: impl FnMut(f64)) {
        for &s in signal {
            let mut v = f64::from(s);
            for f in &mut self.band {
                v = f.step(v);
            }
            self.squares += v * v;
            self.in_frame += 1;
            if self.in_frame == FRAME {
                out(self.smooth.step((self.squares / FRAME as f64).sqrt()));
                (self.squares, self.in_frame) = (0.0, 0);
            }
        }
    }

    /// The last value, of a frame cut short by the end (as a frame of its own, the way a whole sound's last
    /// chunk is one).
    pub(super) fn finish(mut self, mut out: impl FnMut(f64)) {
        if self.in_frame > 0 {
            out(self
                .smooth
                .step((self.squares / self.in_frame as f64).sqrt()));
        }
    }
}
