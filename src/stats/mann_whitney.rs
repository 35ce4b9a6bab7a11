//! Two groups compared: the Wilcoxon-Mann-Whitney test with the tie-corrected normal approximation, on the
//! trials per problem of two summaries.

use serde::Serialize;

use crate::stats::Summary;

/// The paper's two-group comparisons (e.g. TD against ASD) of trials per problem, final entropy and final Q
/// entropy. A measure either sample cannot be compared on is absent (and left out of the JSON).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GroupComparison {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_entropy: Option<MannWhitney>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_q_entropy: Option<MannWhitney>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trials_per_problem: Option<MannWhitney>,
}

impl GroupComparison {
    /// The measures compared, each with its name, in the report's order.
    pub fn measures(&self) -> impl Iterator<Item = (&'static str, MannWhitney)> {
        [
            ("final_entropy", self.final_entropy),
            ("final_q_entropy", self.final_q_entropy),
            ("trials_per_problem", self.trials_per_problem),
        ]
        .into_iter()
        .filter_map(|(name, t)| Some((name, t?)))
    }
}

/// The two-group comparison of two summaries that kept their samples (none when either did not).
pub fn compare_groups(a: &Summary, b: &Summary) -> Option<GroupComparison> {
    let (sa, sb) = (a.per_problem.as_ref()?, b.per_problem.as_ref()?);
    let test = |measure: fn(&super::ProblemSample) -> f64| {
        let pick = |s: &[super::ProblemSample]| s.iter().map(measure).collect::<Vec<f64>>();
        mann_whitney(&pick(sa), &pick(sb))
    };
    Some(GroupComparison {
        final_entropy: test(|v| v.final_entropy),
        final_q_entropy: test(|v| v.final_q_entropy),
        trials_per_problem: test(|v| f64::from(v.trials)),
    })
}

/// The two-sided Wilcoxon-Mann-Whitney rank-sum test with the normal approximation, as the paper reports it
/// (z and p), ties given average ranks and the tie-corrected variance, no continuity correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MannWhitney {
    /// U of the first sample.
    pub u: f64,
    pub z: f64,
    pub p: f64,
}

impl MannWhitney {
    /// The test's result as the report and the window show it.
    pub fn describe(&self) -> String {
        format!("z = {:.3}, p = {:.4}", self.z, self.p)
    }
}

pub fn mann_whitney(x: &[f64], y: &[f64]) -> Option<MannWhitney> {
    let (n1, n2) = (x.len(), y.len());
    if n1 == 0 || n2 == 0 {
        return None;
    }
    let mut all: Vec<(f64, bool)> = x
        .iter()
        .map(|v| (*v, true))
        .chain(y.iter().map(|v| (*v, false)))
        .collect();
    if all.iter().any(|(v, _)| !v.is_finite()) {
        return None;
    }
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = all.len();
    let mut rank_sum_x = 0.0;
    let mut tie_term = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        // ranks i+1 ..= j+1 share their average
        let avg = (i + j + 2) as f64 / 2.0;
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        rank_sum_x += all[i..=j].iter().filter(|(_, from_x)| *from_x).count() as f64 * avg;
        i = j + 1;
    }
    let (n1f, n2f, nf) = (n1 as f64, n2 as f64, n as f64);
    let u = rank_sum_x - n1f * (n1f + 1.0) / 2.0;
    let mean = n1f * n2f / 2.0;
    let var = n1f * n2f / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)));
    if var <= 0.0 {
        return Some(MannWhitney { u, z: 0.0, p: 1.0 });
    }
    let z = (u - mean) / var.sqrt();
    Some(MannWhitney {
        u,
        z,
        p: super::distributions::normal_two_sided(z)?,
    })
}

#[cfg(test)]
mod mann_whitney_tests {
    use super::*;

    #[test]
    fn separated_samples() {
        // all of x below all of y: U = 0, z = -12.5 / sqrt(25 * 11 / 12) = -2.611, p = 0.0090
        let r = mann_whitney(&[1.0, 2.0, 3.0, 4.0, 5.0], &[6.0, 7.0, 8.0, 9.0, 10.0]).unwrap();
        assert_eq!(r.u, 0.0);
        assert!((r.z + 2.611_164).abs() < 1e-5, "{r:?}");
        assert!((r.p - 0.009_023).abs() < 1e-5, "{r:?}");
    }

    #[test]
    fn textbook_pulse_rates() {
        // the textbook exercise of the pulse rates of long-distance runners (60, 65, 68, 70, 75) and of other
        // athletes (72, 78, 80, 85, 90): R = 39 for the athletes, U = 25 + 15 - 39 = 1 for the runners,
        // z = (1 - 12.5) / sqrt(25 * 11 / 12) = -2.402, two-sided p = 0.0163
        let runners = [60.0, 65.0, 68.0, 70.0, 75.0];
        let athletes = [72.0, 78.0, 80.0, 85.0, 90.0];
        let r = mann_whitney(&runners, &athletes).unwrap();
        assert_eq!(r.u, 1.0);
        assert!((r.z + 2.402_3).abs() < 1e-4, "{r:?}");
        assert!((r.p - 0.016_3).abs() < 1e-4, "{r:?}");
    }

    #[test]
    fn ties_and_symmetry() {
        // identical samples: each value is tied across the two, so R(x) is half the ranks' sum 36 and U(x) =
        // 18 - 10 = 8 = 4 x 4 / 2, the mean: z = 0, p = 1
        let r = mann_whitney(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 2.0, 3.0]).unwrap();
        assert_eq!(r.u, 8.0);
        assert!(r.z.abs() < 1e-12 && (r.p - 1.0).abs() < 1e-6);
        // x = 3, 4, 4, 7 against y = 1, 2, 4, 5, 6. Pooled and sorted: 1y 2y 3x 4x 4x 4y 5y 6y 7x, ranks 1 2 3
        // (5 5 5: the three 4s share ranks 4-6) 7 8 9, so R(x) = 3 + 5 + 5 + 9 = 22 and U(x) = 22 - 4 x 5 / 2
        // = 12 (the pairs x wins, ties half: 3 beats 2, each 4 beats 2.5, 7 beats 5). The mean of U is
        // 4 x 5 / 2 = 10; the tie term 3^3 - 3 = 24 gives the variance 4 x 5 / 12 x (10 - 24 / (9 x 8)) =
        // 16.1111 (sd 4.01386), so z = 2 / 4.01386 = 0.49827 and the two-sided normal p = 0.61829
        let a = mann_whitney(&[3.0, 4.0, 4.0, 7.0], &[1.0, 2.0, 4.0, 5.0, 6.0]).unwrap();
        assert_eq!(a.u, 12.0, "{a:?}");
        assert!((a.z - 0.498_273).abs() < 1e-6, "{a:?}");
        assert!((a.p - 0.618_292).abs() < 1e-6, "{a:?}");
        // swapping the samples: U(y) = 4 x 5 - 12 = 8, z flips, p stays
        let b = mann_whitney(&[1.0, 2.0, 4.0, 5.0, 6.0], &[3.0, 4.0, 4.0, 7.0]).unwrap();
        assert_eq!(b.u, 8.0, "{b:?}");
        assert!((a.z + b.z).abs() < 1e-12);
        assert!((a.p - b.p).abs() < 1e-12);
        assert!(mann_whitney(&[], &[1.0]).is_none());
        assert!(mann_whitney(&[1.0], &[f64::NAN]).is_none());
        // every value tied: no variance, so no evidence either way
        assert_eq!(
            mann_whitney(&[2.0, 2.0], &[2.0, 2.0, 2.0]),
            Some(MannWhitney {
                u: 3.0,
                z: 0.0,
                p: 1.0
            })
        );
    }
}
