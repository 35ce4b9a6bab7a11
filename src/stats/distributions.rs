//! The tail probabilities the report's p-values come from, all from one kept crate (statrs): the normal, F
//! and binomial distributions. The one p-value not from here is the signed-rank test's exact p
//! (`paired::exact_two_sided`): statrs has no distribution of the signed-rank statistic, and with tied ranks
//! the exact distribution is that of the ranks as they are, so it is counted over the sign patterns. A value
//! that a distribution cannot take (a degree of freedom of zero, a statistic that is not finite) gives `None`
//! rather than a made-up p.

use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, FisherSnedecor, Normal};

/// The two-sided p of a standard normal statistic: P(|Z| >= |z|).
pub fn normal_two_sided(z: f64) -> Option<f64> {
    if !z.is_finite() {
        return None;
    }
    let n = Normal::standard();
    Some((2.0 * n.sf(z.abs())).min(1.0))
}

/// P(F >= f) for an F statistic with `d1` and `d2` degrees of freedom.
pub fn f_upper(f: f64, d1: f64, d2: f64) -> Option<f64> {
    if !f.is_finite() || f < 0.0 {
        return None;
    }
    Some(FisherSnedecor::new(d1, d2).ok()?.sf(f))
}

/// The exact two-sided p of `k` successes in `n` trials of probability 1/2 (the sign test, McNemar's exact
/// test): twice the smaller tail, at most 1.
pub fn binomial_half_two_sided(k: u64, n: u64) -> Option<f64> {
    if k > n {
        return None;
    }
    if n == 0 {
        return Some(1.0);
    }
    let b = Binomial::new(0.5, n).ok()?;
    let low = k.min(n - k);
    Some((2.0 * b.cdf(low)).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tails_match_printed_tables() {
        // z = 1.96 is the two-sided 5 % point; z = 2.576 the 1 % point
        assert!((normal_two_sided(1.959_964).unwrap() - 0.05).abs() < 1e-6);
        assert!((normal_two_sided(-2.575_829).unwrap() - 0.01).abs() < 1e-6);
        assert_eq!(normal_two_sided(0.0), Some(1.0));
        assert_eq!(normal_two_sided(f64::NAN), None);
        // F(2, 10) at 4.10: the 5 % point of the tables
        assert!((f_upper(4.102_821, 2.0, 10.0).unwrap() - 0.05).abs() < 1e-5);
        assert_eq!(f_upper(1.0, 0.0, 10.0), None);
        // 1 of 6: 2 * 7/64
        assert!((binomial_half_two_sided(1, 6).unwrap() - 14.0 / 64.0).abs() < 1e-12);
        assert_eq!(binomial_half_two_sided(3, 6), Some(1.0));
        assert_eq!(binomial_half_two_sided(0, 0), Some(1.0));
        assert_eq!(binomial_half_two_sided(7, 6), None);
    }
}
