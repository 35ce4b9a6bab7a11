//! The cross-correlation of the media's envelope with the session's, as the media streams in, in blocks
//! (overlap-save): a block of the media's envelope as long as two of the session's gives, by one FFT each
//! way, the correlation at every lag whose window starts in its first half. What is kept does not grow with
//! the media's length but by a few numbers a second: every lag where the two overlap only in part (the
//! first and the last, as many as the session has envelope values), and of the lags in between (where the
//! whole session lies inside the media) the best and the best of every [`BUCKET`] lags. The coefficient of
//! each lag is worked out as its block passes, from running sums of its window.

use std::collections::VecDeque;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// The width of the groups of lags of which the best is kept for the search of a second match: a second
/// match is sought more than 300 lags from the best, to within this many.
pub(super) const BUCKET: usize = 100;

/// What is known of one lag: the correlation of the media's envelope (as it is, its mean not taken away)
/// with the session's normalised one, the sum of the session's envelope over the overlap (its mean times it
/// is what the media's mean adds to the correlation), and the correlation coefficient over the overlap.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lag {
    pub c: f64,
    pub sx: f32,
    pub coef: f32,
}

impl Lag {
    /// The correlation with the media's envelope less its mean `mu` (up to its scale, the same for all).
    pub(super) fn value(&self, mu: f64) -> f64 {
        self.c - mu * f64::from(self.sx)
    }
}

/// The reference (the session's envelope, normalised) with what every block needs of it.
pub(super) struct Reference {
    pub r: Vec<f64>,
    /// Prefix sums of `r` and of its squares.
    sum: Vec<f64>,
    squares: Vec<f64>,
}

impl Reference {
    pub(super) fn new(r: Vec<f64>) -> Self {
        let mut sum = Vec::with_capacity(r.len() + 1);
        let mut squares = Vec::with_capacity(r.len() + 1);
        let (mut s, mut q) = (0.0, 0.0);
        sum.push(0.0);
        squares.push(0.0);
        for &x in &r {
            s += x;
            q += x * x;
            sum.push(s);
            squares.push(q);
        }
        Self { r, sum, squares }
    }
}

/// The lags between the first and last few, each seen once in order: the best (with its neighbours, for the
/// peak's fraction) and the best of each bucket.
#[derive(Default)]
pub(super) struct Middle {
    pub best: Option<(isize, Lag)>,
    pub before_best: Option<Lag>,
    pub after_best: Option<Lag>,
    pub buckets: Vec<(isize, Lag)>,
    last: Option<Lag>,
    after_pending: bool,
}

impl Middle {
    fn observe(&mut self, lag: isize, l: Lag) {
        if self.after_pending {
            self.after_best = Some(l);
            self.after_pending = false;
        }
        // a lag in the middle has the whole session inside the media: its sum over the overlap is the
        // session's, 0 (normalised), so the media's mean adds nothing to it
        if self.best.is_none_or(|(_, b)| l.c > b.c) {
            self.best = Some((lag, l));
            self.before_best = self.last;
            self.after_pending = true;
            self.after_best = None;
        }
        let bucket = lag.unsigned_abs() / BUCKET;
        match self.buckets.last_mut() {
            Some((at, b)) if at.unsigned_abs() / BUCKET == bucket => {
                if l.c > b.c {
                    *at = lag;
                    *b = l;
                }
            }
            _ => self.buckets.push((lag, l)),
        }
        self.last = Some(l);
    }
}

/// The correlation as the media's envelope streams in.
pub(super) struct Correlator<'r> {
    reference: &'r Reference,
    n: usize,
    spectrum: Vec<Complex<f64>>,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// The padded media envelope not yet passed: `len_r - 1` zeros, then the media, then (at the end) as many
    /// zeros again; `start` is the padded index of its first value.
    pending: Vec<f64>,
    start: usize,
    /// Media envelope values given so far, and their sum.
    pub media: usize,
    pub media_sum: f64,
    /// The lags before 0 (the media starting after the session), all of them, from `1 - len_r`.
    pub head: Vec<Lag>,
    /// The last `len_r - 1` lags from 0 on: those of them still here at the end overlap only in part.
    pub tail: VecDeque<Lag>,
    /// The lag of `tail`'s first.
    pub tail_start: isize,
    pub middle: Middle,
}

impl<'r> Correlator<'r> {
    /// A correlator with blocks of at least `min_block` (a power of two, twice the reference's length by
    /// default: the tests make it small to pass many blocks).
    pub(super) fn new(reference: &'r Reference, min_block: usize) -> Self {
        let len_r = reference.r.len();
        let n = (2 * len_r).max(min_block).max(16).next_power_of_two();
        let mut planner = FftPlanner::<f64>::new();
        let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
        let mut spectrum: Vec<Complex<f64>> =
            reference.r.iter().map(|&x| Complex::new(x, 0.0)).collect();
        spectrum.resize(n, Complex::new(0.0, 0.0));
        fwd.process(&mut spectrum);
        for v in &mut spectrum {
            *v = v.conj();
        }
        Self {
            reference,
            n,
            spectrum,
            fwd,
            inv,
            pending: vec![0.0; len_r.saturating_sub(1)],
            start: 0,
            media: 0,
            media_sum: 0.0,
            head: Vec::with_capacity(len_r.saturating_sub(1)),
            tail: VecDeque::new(),
            tail_start: 0,
            middle: Middle::default(),
        }
    }

    fn len_r(&self) -> usize {
        self.reference.r.len()
    }

    /// One more value of the media's envelope.
    pub(super) fn push(&mut self, y: f64) {
        self.pending.push(y);
        self.media += 1;
        self.media_sum += y;
        if self.pending.len() >= self.n {
            let lags = self.n - self.len_r() + 1;
            self.block(lags);
        }
    }

    /// The end of the media: the lags left, over the trailing zeros.
    pub(super) fn finish(&mut self) {
        let len_r = self.len_r();
        self.pending
            .extend(std::iter::repeat_n(0.0, len_r.saturating_sub(1)));
        // every start from 0 to media + len_r - 2
        let total = self.media + len_r - 1;
        while self.start < total {
            let lags = (total - self.start).min(self.n - len_r + 1);
            self.block(lags);
        }
    }

    /// How many of the padded positions `[a, b)` hold the media's own values.
    fn real(&self, a: usize, b: usize) -> usize {
        let first = self.len_r() - 1;
        let end = first + self.media;
        b.min(end).saturating_sub(a.max(first))
    }

    /// The lags of the block starting at `self.start`, `lags` of them, then the block's first `lags` values
    /// dropped.
    fn block(&mut self, lags: usize) {
        let (n, len_r) = (self.n, self.len_r());
        let mut buf: Vec<Complex<f64>> = self
            .pending
            .iter()
            .take(n)
            .map(|&v| Complex::new(v, 0.0))
            .collect();
        buf.resize(n, Complex::new(0.0, 0.0));
        self.fwd.process(&mut buf);
        for (v, s) in buf.iter_mut().zip(&self.spectrum) {
            *v *= s;
        }
        self.inv.process(&mut buf);
        // the block's values, taken out so that the lags can be kept as they are worked out
        let pending = std::mem::take(&mut self.pending);
        let at = |i: usize| pending.get(i).copied().unwrap_or(0.0);
        // the window's sums, slid from one lag to the next (exact at each block's start)
        let (mut sy, mut syy) = (0.0, 0.0);
        for i in 0..len_r {
            let v = at(i);
            sy += v;
            syy += v * v;
        }
        let first = len_r as isize - 1;
        for (j, v) in buf.iter().take(lags).enumerate() {
            let p = self.start + j;
            let lag = p as isize - first;
            let count = self.real(p, p + len_r);
            let t_lo = usize::try_from(-lag).unwrap_or(0);
            let r = self.reference;
            let sx = r.sum[t_lo + count] - r.sum[t_lo];
            let sxx = r.squares[t_lo + count] - r.squares[t_lo];
            let c = v.re / n as f64;
            let coef = coefficient(c, sx, sxx, sy, syy, count);
            #[allow(clippy::cast_possible_truncation)]
            let l = Lag {
                c,
                sx: sx as f32,
                coef: coef as f32,
            };
            self.take(lag, l);
            let (out, inn) = (at(j), at(j + len_r));
            sy += inn - out;
            syy += inn * inn - out * out;
        }
        self.pending = pending;
        self.pending.drain(..lags.min(self.pending.len()));
        self.start += lags;
    }

    /// Keeps what is needed of a lag: all of it near the ends, the best in the middle.
    fn take(&mut self, lag: isize, l: Lag) {
        if lag < 0 {
            self.head.push(l);
            return;
        }
        if self.tail.is_empty() {
            self.tail_start = lag;
        }
        self.tail.push_back(l);
        // one lag leaves for each that comes once there are `len_r - 1`: with `len_r - 1` lags after it, it
        // has the whole session inside the media
        if self.tail.len() >= self.len_r() {
            if let Some(left) = self.tail.pop_front() {
                self.middle.observe(self.tail_start, left);
            }
            self.tail_start += 1;
        }
    }
}

/// The correlation coefficient over an overlap of `n` values, from its sums (`c` the sum of the products).
fn coefficient(c: f64, sx: f64, sxx: f64, sy: f64, syy: f64, n: usize) -> f64 {
    if n < 2 {
        return 0.0;
    }
    let n = n as f64;
    let cov = c - sx * sy / n;
    let var = (sxx - sx * sx / n) * (syy - sy * sy / n);
    if var <= 0.0 {
        0.0
    } else {
        (cov / var.sqrt()).max(0.0)
    }
}
