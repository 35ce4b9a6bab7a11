//! The entropies (Eq. 3): of a probability vector, of a row from its cached sums, of a Q row's softmax
//! policy, and the paper's contrast measure of a final Q row; and the draw of an action from a policy.

/// Entropy in bits from the sums of weights `Z` and of `w * ln w` over a row: `H = (ln Z - dot / Z) / ln 2`.
#[inline]
pub(super) fn entropy_from_sums(total: f64, dot: f64, max_bits: f64) -> f64 {
    let h = (total.ln() - dot / total) * std::f64::consts::LOG2_E;
    // rounding can leave a hair below 0 (a certain choice) or above log2(n) (a flat one)
    h.clamp(0.0, max_bits)
}

pub(super) fn sample(p: &[f64], u: f64, allowed: u64) -> usize {
    let mut acc = 0.0;
    let mut last = 0;
    for (a, pa) in p.iter().enumerate() {
        if allowed & (1 << a) == 0 {
            continue;
        }
        last = a;
        acc += pa;
        if u < acc {
            return a;
        }
    }
    last
}

/// Entropy in bits of a probability vector (Eq. 3); zero-probability terms count as 0.
pub fn entropy_bits(p: &[f64]) -> f64 {
    -p.iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * x.log2())
        .sum::<f64>()
}

/// The entropy in bits of the softmax policy (Eq. 2) of a Q row at inverse temperature `beta` (Eq. 3): what
/// Kaspar would say at the next trial at that location.
pub fn softmax_entropy_bits(q: &[f64], beta: f64) -> f64 {
    let max = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return (q.len().max(1) as f64).log2();
    }
    let weight = |v: f64| (beta * (v - max)).exp();
    let total: f64 = q.iter().map(|v| weight(*v)).sum();
    // as entropy_bits of the normalised weights, without a vector for them
    -q.iter()
        .map(|v| weight(*v) / total)
        .filter(|&x| x > 0.0)
        .map(|x| x * x.log2())
        .sum::<f64>()
}

/// The paper's contrast measure of a final Q row: shifted by its minimum, normalised to sum 1, entropy in bits.
/// A flat row (no contrast at all) has the maximal entropy `log2(n)`.
pub fn q_contrast_entropy_bits(q: &[f64]) -> f64 {
    let min = q.iter().copied().fold(f64::INFINITY, f64::min);
    let total: f64 = q.iter().map(|v| v - min).sum();
    if !total.is_finite() || total <= 0.0 {
        return (q.len().max(1) as f64).log2();
    }
    // with p = d / T: -sum p log2 p = log2 T - sum d log2 d / T
    let weighted: f64 = q
        .iter()
        .map(|v| v - min)
        .filter(|d| *d > 0.0)
        .map(|d| d * d.log2())
        .sum();
    (total.log2() - weighted / total).max(0.0)
}
