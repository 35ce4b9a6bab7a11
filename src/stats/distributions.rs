//! The tail probabilities every p-value of the report comes from, all from one kept crate (statrs): the
//! normal, F, chi-squared and binomial distributions. A value that a distribution cannot take (a degree of
//! freedom of zero, a statistic that is not finite) gives `None` rather than a made-up p.

use statrs::distribution::{
    Binomial, ChiSquared, ContinuousCDF, DiscreteCDF, FisherSnedecor, Normal,
};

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

/// P(X >= x) for a chi-squared statistic with `k` degrees of freedom.
pub fn chi_squared_upper(x: f64, k: f64) -> Option<f64> {
    if !x.is_finite() || x < 0.0 {
        return None;
    }
    Some(ChiSquared::new(k).ok()?.sf(x))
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
        // F(2, 10) at 4.10 and chi-squared(1) at 3.841: the 5 % points of the tables
        assert!((f_upper(4.102_821, 2.0, 10.0).unwrap() - 0.05).abs() < 1e-5);
        assert!((chi_squared_upper(3.841_459, 1.0).unwrap() - 0.05).abs() < 1e-6);
        assert_eq!(f_upper(1.0, 0.0, 10.0), None);
        // 1 of 6: 2 * 7/64
        assert!((binomial_half_two_sided(1, 6).unwrap() - 14.0 / 64.0).abs() < 1e-12);
        assert_eq!(binomial_half_two_sided(3, 6), Some(1.0));
        assert_eq!(binomial_half_two_sided(0, 0), Some(1.0));
        assert_eq!(binomial_half_two_sided(7, 6), None);
    }
}
