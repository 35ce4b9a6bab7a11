//! `sweep` and `power`: planning a study by simulation (see `kaspar_teach::planning`).

use clap::builder::TypedValueParser as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Args;

use kaspar_teach::config::Config;
use kaspar_teach::planning::power::{
    Measure, Plan, curve_svg, parse_condition, parse_counts, smallest_reaching,
};
use kaspar_teach::planning::sweep::{self, Axis, MEASURES};
use kaspar_teach::planning::{Param, parse_values};

use super::args::{MAX_GROUPS, clock_seed, invalid, with_bar};

#[derive(Args)]
pub struct SweepArgs {
    /// Groups per cell, 1 to 100 million.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=MAX_GROUPS as i64).map(|v| v as u64))]
    pub groups: u64,
    /// Seed, the same for every cell (default: from the clock, and printed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Learning rates: a list (0.2,0.4,0.6) or a range A:B:STEP.
    #[arg(long, value_name = "LIST|A:B:STEP", allow_hyphen_values = true)]
    pub alpha: Option<String>,
    /// Inverse temperatures.
    #[arg(long, value_name = "LIST|A:B:STEP", allow_hyphen_values = true)]
    pub beta: Option<String>,
    /// Discount factors.
    #[arg(long, value_name = "LIST|A:B:STEP", allow_hyphen_values = true)]
    pub gamma: Option<String>,
    /// Probabilities of a green after a wrong guess.
    #[arg(long, value_name = "LIST|A:B:STEP", allow_hyphen_values = true)]
    pub false_positive: Option<String>,
    /// Probabilities of a red after a right guess.
    #[arg(long, value_name = "LIST|A:B:STEP", allow_hyphen_values = true)]
    pub false_negative: Option<String>,
    /// Worker threads (default: every core), 1 to 1024.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=1024 as i64).map(|v| v as u64))]
    pub threads: Option<u64>,
    /// Where to write sweep.csv and the heat maps.
    #[arg(short, long, value_name = "DIR", default_value = "sweep")]
    pub output: PathBuf,
    /// Replace files already there.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct PowerArgs {
    /// The group counts per condition: A:B or A:B:STEP.
    #[arg(long, value_name = "A:B[:STEP]")]
    pub groups_range: String,
    /// Condition a: KEY=VALUE,... over the defaults (keys: alpha, beta, gamma, false-positive,
    /// false-negative); empty: the defaults.
    #[arg(long = "a", value_name = "KEY=V,...", default_value = "")]
    pub a: String,
    /// Condition b, as --a.
    #[arg(long = "b", value_name = "KEY=V,...", default_value = "")]
    pub b: String,
    /// Simulated studies per group count, 1 to 1 million.
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=1_000_000 as i64).map(|v| v as u64))]
    pub studies: u64,
    /// What the studies compare per problem: trials_per_problem, final_entropy, final_q_entropy, or
    /// wrong_toy (the highest final Q value on a toy that is not the one there).
    #[arg(long, default_value = "trials_per_problem")]
    pub measure: String,
    /// The significance level.
    #[arg(long, default_value_t = 0.05)]
    pub level: f64,
    /// Seed (default: from the clock, and printed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: every core), 1 to 1024.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=1024 as i64).map(|v| v as u64))]
    pub threads: Option<u64>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Where to write power.csv and power.svg.
    #[arg(short, long, value_name = "DIR", default_value = "power")]
    pub output: PathBuf,
    /// Replace files already there.
    #[arg(long)]
    pub force: bool,
}

fn threads(t: Option<u64>) -> usize {
    t.map(|t| t as usize)
        .or_else(|| {
            std::thread::available_parallelism()
                .ok()
                .map(std::num::NonZero::get)
        })
        .unwrap_or(1)
}

/// Refuses, before a long run, outputs that are already there (unless `force`).
/// Before the run: the folder can be made and written into, and every file of the output already there is
/// checked as the output guard will write it (not a side file's name, not a link, not a recording, an
/// existing one only with `--force`), so a long run never finds out at its end that its output cannot be
/// written. Nothing is created yet.
fn check_free(dir: &Path, names: &[String], force: bool) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(invalid(anyhow::anyhow!(
            "{} is not a folder: -o takes the folder to write into",
            dir.display()
        )));
    }
    kaspar_teach::files::check_dir(dir).map_err(invalid)?;
    if dir.is_dir() {
        for name in names {
            kaspar_teach::files::check(&dir.join(name), &[], force).map_err(invalid)?;
        }
    }
    Ok(())
}

/// The heat maps' file names: one per measure for a two-parameter sweep, one per measure and pair beyond.
fn heatmap_names(axes: &[Axis]) -> Vec<(usize, usize, &'static str, String)> {
    let mut out = Vec::new();
    for x in 0..axes.len() {
        for y in x + 1..axes.len() {
            for m in MEASURES.iter().filter(|m| **m != "problems") {
                let name = if axes.len() == 2 {
                    format!("heatmap-{m}.svg")
                } else {
                    format!(
                        "heatmap-{}-{}-{m}.svg",
                        axes[x].param.name(),
                        axes[y].param.name()
                    )
                };
                out.push((x, y, *m, name));
            }
        }
    }
    out
}

/// Writes each (name, text) into `dir` through the output guard, every file checked before the first is
/// written; returns the paths written.
fn write_all(dir: &Path, files: &[(String, String)], force: bool) -> anyhow::Result<Vec<PathBuf>> {
    let files: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|(n, t)| (n.clone(), t.clone().into_bytes()))
        .collect();
    kaspar_teach::files::create_all(dir, &files, &[], force).map_err(invalid)
}

pub fn sweep(config: &Config, args: &SweepArgs) -> anyhow::Result<()> {
    super::args::check_monte_carlo(config)?;
    let given = [
        (Param::Alpha, &args.alpha),
        (Param::Beta, &args.beta),
        (Param::Gamma, &args.gamma),
        (Param::FalsePositive, &args.false_positive),
        (Param::FalseNegative, &args.false_negative),
    ];
    let mut axes = Vec::new();
    for (param, text) in given {
        if let Some(text) = text {
            axes.push(Axis {
                param,
                values: parse_values(&format!("--{}", param.name().replace('_', "-")), text)
                    .map_err(invalid)?,
            });
        }
    }
    if axes.is_empty() {
        return Err(invalid(anyhow::anyhow!(
            "nothing to sweep: give at least one of --alpha, --beta, --gamma, --false-positive, --false-negative"
        )));
    }
    let cells = sweep::cells(&axes).map_err(invalid)?;
    let maps = heatmap_names(&axes);
    let names: Vec<String> = std::iter::once("sweep.csv".to_string())
        .chain(maps.iter().map(|m| m.3.clone()))
        .collect();
    check_free(&args.output, &names, args.force)?;
    let seed = args.seed.unwrap_or_else(clock_seed);
    let threads = threads(args.threads);
    eprintln!(
        "seed {seed}: {} cells of {} groups",
        cells.len(),
        args.groups
    );
    let progress = AtomicU64::new(0);
    let done = AtomicU64::new(0);
    let total = cells.len() as u64;
    let result = with_bar(
        total * args.groups,
        "{bar:40} {msg} {elapsed_precise}, {eta} left",
        |bar| {
            bar.set_position(progress.load(Ordering::Relaxed));
            bar.set_message(format!("cell {}/{total}", done.load(Ordering::Relaxed)));
        },
        || sweep::run(config, &axes, args.groups, seed, threads, &progress, &done),
    )?;
    let cells = result.map_err(invalid)?;
    let mut files = vec![("sweep.csv".to_string(), sweep::csv(&axes, &cells))];
    for (x, y, m, name) in maps {
        files.push((name, sweep::heatmap(&axes, &cells, x, y, m)));
    }
    for path in write_all(&args.output, &files, args.force)? {
        writeln!(super::out::stdout(), "{}", path.display())?;
    }
    Ok(())
}

pub fn power(config: &Config, args: &PowerArgs) -> anyhow::Result<()> {
    super::args::check_monte_carlo(config)?;
    let counts = parse_counts(&args.groups_range).map_err(invalid)?;
    let a = parse_condition(&args.a).map_err(invalid)?;
    let b = parse_condition(&args.b).map_err(invalid)?;
    let measure = Measure::from_name(&args.measure).ok_or_else(|| {
        invalid(anyhow::anyhow!(
            "--measure {:?}: one of trials_per_problem, final_entropy, final_q_entropy, wrong_toy",
            args.measure
        ))
    })?;
    if !(args.level > 0.0 && args.level < 1.0) {
        return Err(invalid(anyhow::anyhow!(
            "--level {}: between 0 and 1",
            args.level
        )));
    }
    let seed = args.seed.unwrap_or_else(clock_seed);
    let plan =
        Plan::new(config, &a, &b, measure, args.level, args.studies, seed).map_err(invalid)?;
    check_free(
        &args.output,
        &["power.csv".into(), "power.svg".into()],
        args.force,
    )?;
    let progress = AtomicU64::new(0);
    let total = counts.len() as u64 * args.studies;
    let rows = with_bar(
        total,
        "{bar:40} {pos}/{len} studies {elapsed_precise}, {eta} left",
        |bar| bar.set_position(progress.load(Ordering::Relaxed)),
        || plan.power(&counts, threads(args.threads), &progress),
    )?;
    let smallest = smallest_reaching(&rows, 0.8);
    if args.json {
        let value = serde_json::json!({
            "measure": measure.name(),
            "level": args.level,
            "studies": args.studies,
            "seed": seed,
            "a": args.a,
            "b": args.b,
            "rows": rows,
            "smallest_groups_reaching_0_8": smallest,
        });
        writeln!(super::out::stdout(), "{value}")?;
    } else {
        print_power(args, measure, seed, &rows, smallest)?;
    }
    {
        let dir = &args.output;
        let mut csv = String::from("groups,studies,significant,power\n");
        for r in &rows {
            csv.push_str(&format!(
                "{},{},{},{}\n",
                r.groups, r.studies, r.significant, r.power
            ));
        }
        let title = format!(
            "Power to find a difference in {} (a: {}; b: {})",
            measure.name(),
            if args.a.is_empty() {
                "defaults"
            } else {
                &args.a
            },
            if args.b.is_empty() {
                "defaults"
            } else {
                &args.b
            }
        );
        let files = [
            ("power.csv".to_string(), csv),
            (
                "power.svg".to_string(),
                curve_svg(&rows, args.level, &title),
            ),
        ];
        // on stderr, so that --json's stdout stays one object
        for path in write_all(dir, &files, args.force)? {
            eprintln!("{}", path.display());
        }
    }
    Ok(())
}

/// The power table as text on standard output.
fn print_power(
    args: &PowerArgs,
    measure: Measure,
    seed: u64,
    rows: &[kaspar_teach::planning::power::PowerRow],
    smallest: Option<u64>,
) -> std::io::Result<()> {
    let mut out = super::out::stdout();
    writeln!(
        out,
        "power of {} studies per group count to find a difference in {} at p < {} (seed {seed})",
        args.studies,
        measure.name(),
        args.level
    )?;
    writeln!(out, "groups  power  significant")?;
    for r in rows {
        writeln!(
            out,
            "{:>6}  {:.3}  {}/{}",
            r.groups, r.power, r.significant, r.studies
        )?;
    }
    match smallest {
        Some(n) => writeln!(out, "the smallest group count reaching 0.8: {n}")?,
        None => writeln!(out, "none of these group counts reaches 0.8")?,
    }
    Ok(())
}
