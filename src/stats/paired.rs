//! Paired answers before and after (section 6.3 of the paper): the Wilcoxon signed-rank test for ordered
//! answers and McNemar's test for two-option answers.

use serde::Serialize;

use super::distributions::{binomial_half_two_sided, normal_two_sided};

/// The Wilcoxon signed-rank test of paired values: zero differences dropped, tied absolute differences given
/// their average rank, the tie-corrected normal approximation without continuity correction (z, p), and the
/// exact two-sided p of the signed ranks as they are (ties included) when there are at most
/// [`EXACT_UP_TO`] non-zero differences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SignedRank {
    /// Pairs with a non-zero difference.
    pub n: usize,
    /// Pairs whose difference is zero (dropped).
    pub zeros: usize,
    /// The sum of the ranks of the positive differences (after minus before).
    pub w_plus: f64,
    pub w_minus: f64,
    pub z: f64,
    pub p: f64,
    pub p_exact: Option<f64>,
}

/// The most non-zero differences the exact p is computed for (2^n sign patterns, counted by their sums).
pub const EXACT_UP_TO: usize = 50;

/// `pairs` are (before, after). `None` when no difference is non-zero or a value is not finite.
pub fn signed_rank(pairs: &[(f64, f64)]) -> Option<SignedRank> {
    if pairs.iter().any(|(a, b)| !a.is_finite() || !b.is_finite()) {
        return None;
    }
    let mut d: Vec<f64> = pairs.iter().map(|(a, b)| b - a).collect();
    let zeros = d.iter().filter(|x| **x == 0.0).count();
    d.retain(|x| *x != 0.0);
    let n = d.len();
    if n == 0 {
        return None;
    }
    d.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    // average ranks, kept doubled so that they stay integers for the exact distribution
    let mut doubled = vec![0u64; n];
    let mut tie_term = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[j + 1].abs() == d[i].abs() {
            j += 1;
        }
        let r2 = (i + j + 2) as u64; // twice the average of ranks i+1 ..= j+1
        for r in &mut doubled[i..=j] {
            *r = r2;
        }
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        i = j + 1;
    }
    let w_plus2: u64 = d
        .iter()
        .zip(&doubled)
        .filter(|(x, _)| **x > 0.0)
        .map(|(_, r)| r)
        .sum();
    let total2: u64 = doubled.iter().sum();
    let w_plus = w_plus2 as f64 / 2.0;
    let w_minus = (total2 - w_plus2) as f64 / 2.0;
    let nf = n as f64;
    let mean = nf * (nf + 1.0) / 4.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
    let (z, p) = if var > 0.0 {
        let z = (w_plus - mean) / var.sqrt();
        (z, normal_two_sided(z)?)
    } else {
        (0.0, 1.0)
    };
    let p_exact = (n <= EXACT_UP_TO).then(|| exact_two_sided(&doubled, w_plus2));
    Some(SignedRank {
        n,
        zeros,
        w_plus,
        w_minus,
        z,
        p,
        p_exact,
    })
}

/// P(|W+ - mean| >= |observed - mean|) over the 2^n equally likely sign patterns of these (doubled) ranks,
/// counted here: statrs has no signed-rank distribution, and tied ranks make the exact one depend on the
/// ranks themselves.
fn exact_two_sided(doubled: &[u64], observed2: u64) -> f64 {
    let total: u64 = doubled.iter().sum();
    // counts[s]: the share of sign patterns whose positive ranks sum to s (doubled), built rank by rank
    let mut counts = vec![0f64; total as usize + 1];
    counts[0] = 1.0;
    let mut reach = 0usize;
    for &r in doubled {
        let r = r as usize;
        for s in (0..=reach).rev() {
            let c = counts[s] * 0.5;
            counts[s] = c;
            counts[s + r] += c;
        }
        reach += r;
    }
    // |2 W+ - total| is the distance from the mean, doubled twice
    let far = (2 * observed2).abs_diff(total);
    let p: f64 = counts
        .iter()
        .enumerate()
        .filter(|(s, _)| (2 * *s as u64).abs_diff(total) >= far)
        .map(|(_, c)| c)
        .sum();
    p.min(1.0)
}

/// McNemar's test of a two-option answer before and after: `b` pairs changed from the first option to the
/// second, `c` from the second to the first; the exact binomial two-sided p (pairs that did not change do
/// not count).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct McNemar {
    pub b: u64,
    pub c: u64,
    /// The exact two-sided p.
    pub p: f64,
}

impl McNemar {
    pub fn new(b: u64, c: u64) -> Option<Self> {
        let p = binomial_half_two_sided(b.min(c), b + c)?;
        Some(Self { b, c, p })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of the signed-rank test in Wikipedia's article (ten pairs, one zero difference,
    /// two tied absolute differences): W = W+ - W- = 9 as published, W+ = 27, W- = 18; the normal
    /// approximation worked out by hand from n = 9 and one pair of ties.
    #[test]
    fn signed_rank_of_the_textbook_example() {
        let pairs = [
            (125.0, 110.0),
            (115.0, 122.0),
            (130.0, 125.0),
            (140.0, 120.0),
            (140.0, 140.0),
            (115.0, 124.0),
            (140.0, 123.0),
            (125.0, 137.0),
            (140.0, 135.0),
            (135.0, 145.0),
        ];
        // the example takes the differences as before minus after
        let flipped: Vec<(f64, f64)> = pairs.iter().map(|(a, b)| (*b, *a)).collect();
        let t = signed_rank(&flipped).unwrap();
        assert_eq!((t.n, t.zeros), (9, 1));
        assert_eq!((t.w_plus, t.w_minus), (27.0, 18.0));
        assert_eq!(t.w_plus - t.w_minus, 9.0);
        // mean 22.5; variance 9*10*19/24 - (2^3 - 2)/48 = 71.125
        let z = (27.0 - 22.5) / 71.125f64.sqrt();
        assert!((t.z - z).abs() < 1e-12);
        assert!((t.p - 0.5936).abs() < 1e-3, "{}", t.p);
        // the exact p against a count of all 512 sign patterns
        let ranks = [7.0, 3.0, 1.5, 9.0, 4.0, 8.0, 6.0, 1.5, 5.0];
        let mut far = 0;
        for mask in 0u32..512 {
            let w: f64 = (0..9)
                .filter(|i| mask >> i & 1 == 1)
                .map(|i| ranks[i])
                .sum();
            if (w - 22.5).abs() >= 4.5 - 1e-9 {
                far += 1;
            }
        }
        assert!((t.p_exact.unwrap() - far as f64 / 512.0).abs() < 1e-12);
        // the other direction gives the same p with the signs swapped
        let back = signed_rank(&pairs).unwrap();
        assert_eq!((back.w_plus, back.w_minus), (18.0, 27.0));
        assert!((back.p - t.p).abs() < 1e-12 && (back.z + t.z).abs() < 1e-12);
    }

    #[test]
    fn signed_rank_edges() {
        assert_eq!(signed_rank(&[]), None);
        assert_eq!(signed_rank(&[(3.0, 3.0), (2.0, 2.0)]), None);
        assert_eq!(signed_rank(&[(f64::NAN, 1.0)]), None);
        // all five up by one: the most extreme pattern, exact p = 2/32
        let t = signed_rank(&[(1.0, 2.0); 5]).unwrap();
        assert_eq!(t.w_plus, 15.0);
        assert!((t.p_exact.unwrap() - 2.0 / 32.0).abs() < 1e-12);
    }

    /// The paper's friend/toy item (section 6.3) prints shares and a p, not the counts of changes: of 21
    /// children, 57.14 % said "friend" before (12) and 76 % after (16 of 21 is 76.19 %), with McNemar's
    /// p = 0.22. So b - c = 4 (b changed to friend, c away), and the exact two-sided p of each split is
    /// twice the binomial tail of c in b + c: 4/0 gives 2 / 2^4 = 0.125, 5/1 gives 2 x 7 / 2^6 = 0.21875,
    /// 6/2 gives 2 x 37 / 2^8 = 0.2890625 and 7/3 gives 2 x 176 / 2^10 = 0.34375. Only 5/1 is the paper's
    /// 0.22: b = 5 and c = 1 are inferred from it, not printed.
    #[test]
    fn mcnemar_on_the_papers_friend_or_toy_answers() {
        let (children, before_friend, after_friend) = (21.0f64, 12u64, 16u64);
        assert_eq!((0.5714 * children).round() as u64, before_friend);
        assert_eq!((0.76 * children).round() as u64, after_friend);
        let splits: Vec<(u64, u64, f64)> = (0..=6)
            .map(|c| {
                let b = c + after_friend - before_friend;
                (b, c, McNemar::new(b, c).unwrap().p)
            })
            .collect();
        for (got, want) in splits.iter().zip([
            (4, 0, 0.125),
            (5, 1, 0.21875),
            (6, 2, 0.2890625),
            (7, 3, 0.34375),
        ]) {
            assert_eq!((got.0, got.1), (want.0, want.1));
            assert!((got.2 - want.2).abs() < 1e-12, "{got:?} against {want:?}");
        }
        // the further splits only grow: the paper's p fits one split alone
        assert!(splits.windows(2).all(|w| w[0].2 < w[1].2), "{splits:?}");
        let fits: Vec<(u64, u64)> = splits
            .iter()
            .filter(|s| (s.2 - 0.22).abs() < 0.005)
            .map(|s| (s.0, s.1))
            .collect();
        assert_eq!(fits, [(5, 1)]);
        assert_eq!(McNemar::new(0, 0).unwrap().p, 1.0);
    }
}
