//! `sweep`: every combination of the given parameter values, each cell a Monte Carlo of the same groups (the
//! same seed in every cell: common random numbers, so that a difference between cells is the parameters', not
//! the draw's). A cell is exactly `simulate` with its parameters.

use std::sync::atomic::{AtomicU64, Ordering};

use super::{MAX_CELLS, Param, PlanError, configured};
use crate::config::Config;
use crate::stats::StatsReport;
use crate::svg::Svg;

/// One swept parameter and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub param: Param,
    pub values: Vec<f64>,
}

/// One cell: its parameters' values (in the axes' order) and the Monte Carlo's statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub values: Vec<(Param, f64)>,
    pub report: StatsReport,
}

/// The measures of `sweep.csv`, after the parameters (a contract).
pub const MEASURES: [&str; 9] = [
    "problems",
    "trials_per_problem_mean",
    "trials_per_problem_sd",
    "unsolved_fraction",
    "perseverative_errors_per_100",
    "win_shifts_per_100",
    "final_entropy_mean",
    "final_q_entropy_mean",
    "lucky_first_fraction",
];

/// A measure of a cell's statistics, by its column name (NaN where there is nothing to measure).
pub fn measure(r: &StatsReport, name: &str) -> f64 {
    let per = |n: u64, of: u64| {
        if of == 0 {
            f64::NAN
        } else {
            n as f64 / of as f64
        }
    };
    let or_nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    match name {
        "problems" => r.problems as f64,
        "trials_per_problem_mean" => or_nan(r.trials_per_problem.mean),
        "trials_per_problem_sd" => or_nan(r.trials_per_problem.sd),
        "unsolved_fraction" => per(r.unsolved, r.problems),
        "perseverative_errors_per_100" => 100.0 * per(r.perseverative_errors, r.trials),
        "win_shifts_per_100" => 100.0 * per(r.win_shifts, r.trials),
        "final_entropy_mean" => or_nan(r.final_entropy.mean),
        "final_q_entropy_mean" => or_nan(r.final_q_entropy.mean),
        "lucky_first_fraction" => per(r.lucky_first_guesses, r.problems),
        _ => f64::NAN,
    }
}

/// Every combination of the axes' values, the last axis changing fastest.
pub fn cells(axes: &[Axis]) -> Result<Vec<Vec<(Param, f64)>>, PlanError> {
    let count = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .unwrap_or(usize::MAX);
    if count > MAX_CELLS {
        return Err(PlanError::TooManyCells(count));
    }
    let mut out: Vec<Vec<(Param, f64)>> = vec![Vec::new()];
    for a in axes {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                a.values.iter().map(move |v| {
                    let mut c = prefix.clone();
                    c.push((a.param, *v));
                    c
                })
            })
            .collect();
    }
    Ok(out)
}

/// Runs every cell: `groups` groups of `seed` each, on `threads` threads. Every cell's parameters are checked
/// before the first runs. `progress` counts the groups done, `cells_done` the cells.
pub fn run(
    config: &Config,
    axes: &[Axis],
    groups: u64,
    seed: u64,
    threads: usize,
    progress: &AtomicU64,
    cells_done: &AtomicU64,
) -> Result<Vec<Cell>, PlanError> {
    let cells = cells(axes)?;
    let configs = cells
        .iter()
        .map(|values| configured(config, values))
        .collect::<Result<Vec<Config>, PlanError>>()?;
    Ok(cells
        .into_iter()
        .zip(configs)
        .map(|(values, cfg)| {
            let report =
                crate::montecarlo::simulate(&cfg, groups, seed, threads, progress).report();
            cells_done.fetch_add(1, Ordering::Relaxed);
            Cell { values, report }
        })
        .collect())
}

/// `sweep.csv`: a header of the parameters' names and [`MEASURES`], then one row per cell (numbers in their
/// shortest exact form, empty where there is nothing to measure).
pub fn csv(axes: &[Axis], cells: &[Cell]) -> String {
    let mut out: Vec<String> = vec![
        axes.iter()
            .map(|a| a.param.name())
            .chain(MEASURES)
            .collect::<Vec<_>>()
            .join(","),
    ];
    for c in cells {
        let row: Vec<String> = c
            .values
            .iter()
            .map(|(_, v)| v.to_string())
            .chain(MEASURES.iter().map(|m| {
                let v = measure(&c.report, m);
                if v.is_finite() {
                    v.to_string()
                } else {
                    String::new()
                }
            }))
            .collect();
        out.push(row.join(","));
    }
    out.join("\n") + "\n"
}

/// The colour of a share 0..1 of a measure's range: from a pale yellow to a deep blue.
fn colour(t: f64) -> (String, bool) {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    let (r, g, b) = (lerp(255.0, 20.0), lerp(247.0, 60.0), lerp(188.0, 140.0));
    (format!("#{r:02x}{g:02x}{b:02x}"), t > 0.55)
}

/// A heat map of `measure` over the axes `x` and `y` (indices into `axes`): each cell coloured by the measure
/// and its value written in it; over a third swept parameter the cell is the mean of its cells.
pub fn heatmap(axes: &[Axis], cells: &[Cell], x: usize, y: usize, measure_name: &str) -> String {
    let (xa, ya) = (&axes[x], &axes[y]);
    let (cw, ch) = (
        (560.0 / xa.values.len() as f64).clamp(36.0, 90.0),
        (400.0 / ya.values.len() as f64).clamp(22.0, 60.0),
    );
    let (left, top) = (90.0, 50.0);
    let w = left + cw * xa.values.len() as f64 + 40.0;
    let h = top + ch * ya.values.len() as f64 + 70.0;
    let mut svg = Svg::new(
        w.max(420.0),
        h,
        &format!(
            "{measure_name} by {} and {}",
            xa.param.name(),
            ya.param.name()
        ),
    );
    let value_at = |xv: f64, yv: f64| -> f64 {
        let vals: Vec<f64> = cells
            .iter()
            .filter(|c| c.values[x].1 == xv && c.values[y].1 == yv)
            .map(|c| measure(&c.report, measure_name))
            .filter(|v| v.is_finite())
            .collect();
        if vals.is_empty() {
            f64::NAN
        } else {
            vals.iter().sum::<f64>() / vals.len() as f64
        }
    };
    let grid: Vec<Vec<f64>> = ya
        .values
        .iter()
        .map(|yv| xa.values.iter().map(|xv| value_at(*xv, *yv)).collect())
        .collect();
    let finite = grid.iter().flatten().copied().filter(|v| v.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max);
    for (j, row) in grid.iter().enumerate() {
        // the first y value at the bottom
        let cy = top + ch * (ya.values.len() - 1 - j) as f64;
        for (i, v) in row.iter().enumerate() {
            let cx = left + cw * i as f64;
            let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.0 };
            let (fill, dark) = colour(t);
            svg.rect(cx, cy, cw, ch, &fill, r#"stroke="white""#);
            let label = if v.is_finite() {
                format!("{v:.2}")
            } else {
                "-".into()
            };
            let _ = std::fmt::Write::write_fmt(
                &mut svg.out,
                format_args!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"{}\">{}</text>\n",
                    cx + cw / 2.0,
                    cy + ch / 2.0 + 4.0,
                    if dark { "white" } else { "black" },
                    label
                ),
            );
        }
        svg.text(
            left - 6.0,
            cy + ch / 2.0 + 4.0,
            "end",
            &ya.values[j].to_string(),
        );
    }
    let bottom = top + ch * ya.values.len() as f64;
    for (i, xv) in xa.values.iter().enumerate() {
        svg.text(
            left + cw * (i as f64 + 0.5),
            bottom + 16.0,
            "middle",
            &xv.to_string(),
        );
    }
    svg.text(
        left + cw * xa.values.len() as f64 / 2.0,
        bottom + 38.0,
        "middle",
        xa.param.name(),
    );
    svg.text(14.0, top - 12.0, "start", ya.param.name());
    if axes.len() > 2 {
        svg.text(
            left,
            h - 10.0,
            "start",
            "each cell: the mean over the other swept parameters",
        );
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_every_combination_last_axis_fastest() {
        let axes = [
            Axis {
                param: Param::Alpha,
                values: vec![0.2, 0.4],
            },
            Axis {
                param: Param::Beta,
                values: vec![1.0, 2.0, 3.0],
            },
        ];
        let c = cells(&axes).unwrap();
        assert_eq!(c.len(), 6);
        assert_eq!(c[1], [(Param::Alpha, 0.2), (Param::Beta, 2.0)]);
        assert_eq!(c[3], [(Param::Alpha, 0.4), (Param::Beta, 1.0)]);
        let many = vec![
            Axis {
                param: Param::Alpha,
                values: vec![0.5; 200],
            };
            2
        ];
        assert!(matches!(cells(&many), Err(PlanError::TooManyCells(40_000))));
    }
}
