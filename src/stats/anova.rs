//! The two-way analysis of variance of Fig. 5 (section 6.1 of the paper): one value per observation, two
//! categorical factors (trial number and group), Type II sums of squares so that unequal groups are handled
//! as R's `car::Anova` and statsmodels' `anova_lm(typ=2)` handle them: each main effect adjusted for the
//! other, the interaction for both. The models are fitted by least squares on dummy-coded factors (a small
//! dense system, solved here: it has one unknown per level).

use serde::Serialize;

use super::distributions::f_upper;

/// One effect's line of the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Effect {
    pub ss: f64,
    pub df: f64,
    pub f: f64,
    pub p: f64,
}

/// The table: the two factors, their interaction and the residual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TwoWay {
    pub a: Effect,
    pub b: Effect,
    /// `None` when the interaction cannot be estimated: with empty cells, the cells seen may leave it no
    /// degree of freedom (their count less those of the additive model), and then the cells' means are the
    /// additive model's and say nothing of an interaction.
    pub interaction: Option<Effect>,
    pub residual_ss: f64,
    pub residual_df: f64,
    pub n: usize,
}

/// Observations as (level of A, level of B, value); levels are 0-based. `None` when there are fewer than two
/// levels of a factor, no residual degree of freedom, or a value is not finite.
pub fn two_way_type2(obs: &[(usize, usize, f64)]) -> Option<TwoWay> {
    if obs.iter().any(|o| !o.2.is_finite()) {
        return None;
    }
    let ka = obs.iter().map(|o| o.0).max()? + 1;
    let kb = obs.iter().map(|o| o.1).max()? + 1;
    let seen = |f: &dyn Fn(&(usize, usize, f64)) -> usize, k: usize| {
        (0..k).all(|l| obs.iter().any(|o| f(o) == l))
    };
    if ka < 2 || kb < 2 || !seen(&|o| o.0, ka) || !seen(&|o| o.1, kb) {
        return None;
    }
    let n = obs.len();
    // the interaction model is the cell means: its residual is the spread within each cell
    let cells = group_rss(obs, |o| o.0 * kb + o.1);
    let rss_a = group_rss(obs, |o| o.0).0;
    let rss_b = group_rss(obs, |o| o.1).0;
    let rss_ab = additive_rss(obs, ka, kb)?;
    let (rss_full, n_cells) = cells;
    let residual_df = n as f64 - n_cells as f64;
    if residual_df <= 0.0 {
        return None;
    }
    let mse = rss_full / residual_df;
    let effect = |ss: f64, df: f64| {
        let ss = ss.max(0.0);
        let f = if mse > 0.0 {
            ss / df / mse
        } else {
            f64::INFINITY
        };
        Effect {
            ss,
            df,
            f,
            p: f_upper(f, df, residual_df).unwrap_or(if f.is_infinite() { 0.0 } else { 1.0 }),
        }
    };
    // the cells seen (empty ones have no mean) less the additive model's parameters
    let df_ab = n_cells as f64 - ka as f64 - kb as f64 + 1.0;
    Some(TwoWay {
        a: effect(rss_b - rss_ab, (ka - 1) as f64),
        b: effect(rss_a - rss_ab, (kb - 1) as f64),
        interaction: (df_ab > 0.0).then(|| effect(rss_ab - rss_full, df_ab)),
        residual_ss: rss_full,
        residual_df,
        n,
    })
}

/// The residual sum of squares around the means of the groups `key` makes, and how many groups there are.
fn group_rss(
    obs: &[(usize, usize, f64)],
    key: impl Fn(&(usize, usize, f64)) -> usize,
) -> (f64, usize) {
    let mut sums: std::collections::BTreeMap<usize, (f64, f64)> = Default::default();
    for o in obs {
        let e = sums.entry(key(o)).or_default();
        e.0 += o.2;
        e.1 += 1.0;
    }
    let rss = obs
        .iter()
        .map(|o| {
            let (s, c) = sums[&key(o)];
            (o.2 - s / c).powi(2)
        })
        .sum();
    (rss, sums.len())
}

/// The residual sum of squares of the additive model (intercept, A's levels but the first, B's but the
/// first), by least squares through the normal equations.
fn additive_rss(obs: &[(usize, usize, f64)], ka: usize, kb: usize) -> Option<f64> {
    let p = ka + kb - 1;
    let row = |o: &(usize, usize, f64)| {
        let mut x = vec![0.0; p];
        x[0] = 1.0;
        if o.0 > 0 {
            x[o.0] = 1.0;
        }
        if o.1 > 0 {
            x[ka - 1 + o.1] = 1.0;
        }
        x
    };
    let mut xtx = vec![vec![0.0; p]; p];
    let mut xty = vec![0.0; p];
    for o in obs {
        let x = row(o);
        for i in 0..p {
            xty[i] += x[i] * o.2;
            for j in 0..p {
                xtx[i][j] += x[i] * x[j];
            }
        }
    }
    let beta = solve(xtx, xty)?;
    Some(
        obs.iter()
            .map(|o| {
                let fit: f64 = row(o).iter().zip(&beta).map(|(x, b)| x * b).sum();
                (o.2 - fit).powi(2)
            })
            .sum(),
    )
}

/// Gaussian elimination with partial pivoting; `None` for a singular system.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let (top, rest) = a.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for (i, row) in rest.iter_mut().enumerate() {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[col + 1 + i] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A balanced design, where Type II is the textbook two-way table: the sums of squares from the
    /// marginal and cell means.
    #[test]
    fn balanced_design_gives_the_textbook_sums_of_squares() {
        // 3 levels of A, 2 of B, 2 observations per cell
        let data = [
            [[4.0, 6.0], [5.0, 7.0]],
            [[8.0, 9.0], [6.0, 6.5]],
            [[3.0, 2.0], [9.0, 11.0]],
        ];
        let mut obs = Vec::new();
        for (a, row) in data.iter().enumerate() {
            for (b, cell) in row.iter().enumerate() {
                for v in cell {
                    obs.push((a, b, *v));
                }
            }
        }
        let t = two_way_type2(&obs).unwrap();
        let mean = |f: &dyn Fn(&(usize, usize, f64)) -> bool| {
            let v: Vec<f64> = obs.iter().filter(|o| f(o)).map(|o| o.2).collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let g = mean(&|_| true);
        let ss_a: f64 = (0..3)
            .map(|a| 4.0 * (mean(&|o| o.0 == a) - g).powi(2))
            .sum();
        let ss_b: f64 = (0..2)
            .map(|b| 6.0 * (mean(&|o| o.1 == b) - g).powi(2))
            .sum();
        let ss_cells: f64 = (0..3)
            .flat_map(|a| (0..2).map(move |b| (a, b)))
            .map(|(a, b)| 2.0 * (mean(&|o| o.0 == a && o.1 == b) - g).powi(2))
            .sum();
        let ss_total: f64 = obs.iter().map(|o| (o.2 - g).powi(2)).sum();
        assert!((t.a.ss - ss_a).abs() < 1e-9, "{} {}", t.a.ss, ss_a);
        assert!((t.b.ss - ss_b).abs() < 1e-9);
        let interaction = t.interaction.unwrap();
        assert!((interaction.ss - (ss_cells - ss_a - ss_b)).abs() < 1e-9);
        assert!((t.residual_ss - (ss_total - ss_cells)).abs() < 1e-9);
        assert_eq!(
            (t.a.df, t.b.df, interaction.df, t.residual_df),
            (2.0, 1.0, 2.0, 6.0)
        );
        let f_a = ss_a / 2.0 / (t.residual_ss / 6.0);
        assert!((t.a.f - f_a).abs() < 1e-9);
        // by hand: grand mean 76.5 / 12 = 6.375; A's means 5.5, 7.375, 6.25 give 4 x 1.78125 = 7.125; B's
        // 32 / 6 and 44.5 / 6 lie 25/24 either side, 12 x 625/576 = 13.0208; the cells' means 5, 6, 8.5,
        // 6.25, 2.5 and 10 give 2 x 34.71875 = 69.4375, so the interaction is 69.4375 - 7.125 - 13.0208 =
        // 49.2917; within the cells 2 + 2 + 0.5 + 0.125 + 0.5 + 2 = 7.125 on 6 df (mean square 1.1875), so
        // F = 3.5625 / 1.1875 = 3, 13.0208 / 1.1875 = 10.965 and 24.6458 / 1.1875 = 20.754
        let near = |x: f64, y: f64| assert!((x - y).abs() < 1e-3, "{x} against {y}");
        near(t.a.ss, 7.125);
        near(t.b.ss, 13.0208);
        near(interaction.ss, 49.2917);
        near(t.residual_ss, 7.125);
        near(t.a.f, 3.0);
        near(t.b.f, 10.965);
        near(interaction.f, 20.754);
        // an F on 2 and d degrees of freedom has the tail (1 + 2F / d)^(-d / 2): A's F(2, 6) = 3 gives
        // 2^-3 = 0.125, the interaction's 20.7544 gives 7.91813^-3 = 0.0020143
        near(t.a.p, 0.125);
        assert!(
            (interaction.p - 0.002_014_3).abs() < 1e-7,
            "{interaction:?}"
        );
    }

    /// Unequal cells: each main effect is adjusted for the other. With values that are exactly additive the
    /// additive model fits perfectly, so A's sum of squares is all that B's model leaves, whatever the cells'
    /// sizes; with no effect of B at all, B's adjusted sum of squares is zero.
    #[test]
    fn unbalanced_main_effects_are_adjusted_for_each_other() {
        let effect_a = [0.0, 2.0, 5.0];
        let effect_b = [0.0, 1.5];
        let sizes = [[1, 4], [3, 2], [5, 1]];
        let mut obs = Vec::new();
        for a in 0..3 {
            for b in 0..2 {
                for k in 0..sizes[a][b] {
                    // a little noise that is the same in every cell keeps a residual
                    let noise = if k % 2 == 0 { 0.1 } else { -0.1 };
                    obs.push((a, b, 10.0 + effect_a[a] + effect_b[b] + noise));
                }
            }
        }
        let t = two_way_type2(&obs).unwrap();
        assert!(t.a.p < 1e-6 && t.b.p < 1e-3, "{t:?}");
        let no_b: Vec<_> = obs
            .iter()
            .map(|&(a, b, v)| (a, b, v - effect_b[b]))
            .collect();
        let t = two_way_type2(&no_b).unwrap();
        assert!(t.b.ss < 0.05, "{t:?}");
        assert!(t.b.p > 0.05);
        assert_eq!(two_way_type2(&[(0, 0, 1.0), (1, 0, 2.0)]), None);
    }

    fn near(x: f64, y: f64, tol: f64) {
        assert!((x - y).abs() < tol, "{x} against {y}");
    }

    /// R's warpbreaks data (Tukey's breaks of wool A and B at low, medium and high tension, 9 looms each).
    fn warpbreaks(keep: impl Fn(usize, usize) -> usize) -> Vec<(usize, usize, f64)> {
        let breaks: [[[f64; 9]; 3]; 2] = [
            [
                [26., 30., 54., 25., 70., 52., 51., 26., 67.],
                [18., 21., 29., 17., 12., 18., 35., 30., 36.],
                [36., 21., 24., 18., 10., 43., 28., 15., 26.],
            ],
            [
                [27., 14., 29., 19., 29., 31., 41., 20., 44.],
                [42., 26., 19., 16., 39., 28., 21., 39., 29.],
                [20., 21., 24., 17., 13., 15., 15., 16., 28.],
            ],
        ];
        let mut obs = Vec::new();
        for (wool, by_tension) in breaks.iter().enumerate() {
            for (tension, looms) in by_tension.iter().enumerate() {
                for v in &looms[..keep(wool, tension)] {
                    obs.push((tension, wool, *v));
                }
            }
        }
        obs
    }

    /// The textbook two-way example with its published table (`anova(lm(breaks ~ wool * tension))` in R, and
    /// every statistics text that uses the data): wool F(1, 48) = 3.765, p = 0.0582; tension F(2, 48) =
    /// 8.498, p = 0.000693; their interaction F(2, 48) = 4.189, p = 0.0210; residual SS 5745.1.
    #[test]
    fn warpbreaks_gives_its_published_f_values() {
        let t = two_way_type2(&warpbreaks(|_, _| 9)).unwrap();
        let interaction = t.interaction.unwrap();
        near(t.b.f, 3.765, 5e-4);
        near(t.b.p, 0.0582, 5e-5);
        near(t.a.f, 8.498, 5e-4);
        near(t.a.p, 0.000693, 5e-7);
        near(interaction.f, 4.189, 5e-4);
        near(interaction.p, 0.0210, 5e-5);
        near(t.residual_ss, 5745.1, 0.05);
        assert_eq!(
            (t.a.df, t.b.df, interaction.df, t.residual_df),
            (2.0, 1.0, 2.0, 48.0)
        );
    }

    /// The same data made unbalanced (5 looms of wool A at low tension, 7 of B at medium, 8 of B at high),
    /// against statsmodels' `anova_lm(ols('breaks ~ C(wool) * C(tension)'), typ=2)`: wool SS 290.218, F =
    /// 2.63188, p = 0.112403; tension SS 1172.054, F = 5.31446, p = 0.0088667; interaction SS 480.524, F =
    /// 2.17885, p = 0.126103; residual SS 4521.081 on 41 degrees of freedom.
    #[test]
    fn unbalanced_warpbreaks_gives_statsmodels_type_ii_table() {
        let keep = |wool: usize, tension: usize| match (wool, tension) {
            (0, 0) => 5,
            (1, 1) => 7,
            (1, 2) => 8,
            _ => 9,
        };
        let t = two_way_type2(&warpbreaks(keep)).unwrap();
        near(t.b.ss, 290.2184091, 1e-6);
        near(t.b.f, 2.6318824757, 1e-8);
        near(t.b.p, 0.1124031820, 1e-8);
        near(t.a.ss, 1172.0537748, 1e-6);
        near(t.a.f, 5.3144592029, 1e-8);
        near(t.a.p, 0.0088666999, 1e-9);
        let interaction = t.interaction.unwrap();
        near(interaction.ss, 480.5242963, 1e-6);
        near(interaction.f, 2.1788477829, 1e-8);
        near(interaction.p, 0.1261025697, 1e-8);
        assert_eq!(interaction.df, 2.0);
        near(t.residual_ss, 4521.0813492, 1e-6);
        assert_eq!(t.residual_df, 41.0);
    }

    /// Empty cells. Two levels of each factor with the cell (1, 1) empty: the three cells seen, (0, 0) 1 3,
    /// (0, 1) 4 6 and (1, 0) 7 9, are fitted exactly by the additive model's three parameters, so the
    /// interaction has no degree of freedom left (3 cells - 2 - 2 + 1 = 0) and is not estimable (it was
    /// reported with df 1). The main effects still are: the residual is the spread within the cells, 2 + 2 +
    /// 2 = 6 on 6 - 3 = 3 df (mean square 2); B's model (means 5 for B = 0 and 5 for B = 1) leaves 40 + 2 =
    /// 42, so A's SS is 42 - 6 = 36 and F(1, 3) = 18; A's model (means 3.5 and 8) leaves 13 + 2 = 15, so B's
    /// SS is 15 - 6 = 9 and F(1, 3) = 4.5. An F on 1 and 3 df is the square of Student's t on 3, whose
    /// two-sided tail at t is 1 - (2 / pi) (atan(t / sqrt 3) + (t / sqrt 3) / (1 + t^2 / 3)): t = sqrt 18
    /// gives 1 - (2 / pi) (1.18319 + 0.34993) = 0.023981, t = sqrt 4.5 gives 1 - (2 / pi) (0.88608 +
    /// 0.48990) = 0.124027.
    #[test]
    fn an_interaction_with_an_empty_cell_is_not_estimable() {
        let obs = [
            (0, 0, 1.0),
            (0, 0, 3.0),
            (0, 1, 4.0),
            (0, 1, 6.0),
            (1, 0, 7.0),
            (1, 0, 9.0),
        ];
        let t = two_way_type2(&obs).unwrap();
        assert_eq!(t.interaction, None, "{t:?}");
        near(t.residual_ss, 6.0, 1e-9);
        assert_eq!(t.residual_df, 3.0);
        near(t.a.ss, 36.0, 1e-9);
        near(t.b.ss, 9.0, 1e-9);
        assert_eq!((t.a.df, t.b.df), (1.0, 1.0));
        near(t.a.f, 18.0, 1e-9);
        near(t.b.f, 4.5, 1e-9);
        near(t.a.p, 0.023_981, 1e-6);
        near(t.b.p, 0.124_027, 1e-6);
        // the JSON says so: null, not an F
        let json = serde_json::to_value(t).unwrap();
        assert!(json["interaction"].is_null(), "{json}");
    }

    /// An empty cell that leaves the interaction a degree of freedom: three levels of A, two of B, the cell
    /// (2, 1) empty, two observations a cell (means 2, 5; 3, 10; 6). A = 2 lies in one cell only, which its
    /// own parameter fits exactly, so the interaction is the 2 x 2 block of A = 0, 1: its contrast
    /// 2 - 5 - 3 + 10 = 4 leaves each of its cells 4 / 4 = 1 off the additive fit, so the interaction's SS
    /// is 4 cells times 2 observations times 1^2 = 8, on 5 - 3 - 2 + 1 = 1 df. Within the cells 5 x 2 = 10
    /// on 10 - 5 = 5 df (mean square 2): F(1, 5) = 4, the square of t = 2 on 5 df, whose two-sided tail is
    /// 1 - (2 / pi) (theta + sin theta cos theta (1 + 2/3 cos^2 theta)) with tan theta = 2 / sqrt 5 (sin
    /// 2/3, cos sqrt 5 / 3): 1 - (2 / pi) (0.729728 + 0.680942) = 0.101939.
    #[test]
    fn an_empty_cell_that_leaves_a_degree_of_freedom_estimates_the_interaction() {
        let mut obs = Vec::new();
        for (a, b, x, y) in [
            (0, 0, 1.0, 3.0),
            (0, 1, 4.0, 6.0),
            (1, 0, 2.0, 4.0),
            (1, 1, 9.0, 11.0),
            (2, 0, 5.0, 7.0),
        ] {
            obs.push((a, b, x));
            obs.push((a, b, y));
        }
        let t = two_way_type2(&obs).unwrap();
        let interaction = t.interaction.unwrap();
        assert_eq!(interaction.df, 1.0);
        near(interaction.ss, 8.0, 1e-9);
        near(t.residual_ss, 10.0, 1e-9);
        assert_eq!(t.residual_df, 5.0);
        near(interaction.f, 4.0, 1e-9);
        near(interaction.p, 0.101_939, 1e-6);
    }
}
