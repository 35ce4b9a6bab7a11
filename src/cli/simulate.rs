//! `simulate`: the Monte Carlo of many group sessions, with a progress bar and its speed.

use clap::builder::TypedValueParser as _;
use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clap::Args;

use kaspar_teach::config::Config;
use kaspar_teach::montecarlo;

use super::args::{LearnerArgs, MAX_GROUPS, clock_seed, with_bar};

#[derive(Args)]
pub struct SimulateArgs {
    /// How many group sessions (3 problems each), 1 to 100 million.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=MAX_GROUPS as i64).map(|v| v as u64))]
    pub groups: u64,
    /// Seed (default: from the clock, and reported).
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub learner: LearnerArgs,
    /// Worker threads (default: every core), 1 to 1024.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(1 as i64..=1024 as i64).map(|v| v as u64))]
    pub threads: Option<u64>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn run(mut config: Config, args: SimulateArgs) -> anyhow::Result<()> {
    let SimulateArgs {
        groups,
        seed,
        learner,
        threads,
        json,
    } = args;
    learner.apply(&mut config)?;
    super::args::check_monte_carlo(&config)?;
    run_simulate(
        &config,
        groups,
        seed.unwrap_or_else(clock_seed),
        threads.map(|t| t as usize),
        json,
    )
}

fn run_simulate(
    config: &Config,
    groups: u64,
    seed: u64,
    threads: Option<usize>,
    json: bool,
) -> anyhow::Result<()> {
    let threads = threads
        .or_else(|| {
            std::thread::available_parallelism()
                .ok()
                .map(std::num::NonZero::get)
        })
        .unwrap_or(1);
    let progress = AtomicU64::new(0);
    let started = Instant::now();
    let summary = with_bar(
        groups,
        "{bar:40} {pos}/{len} groups {elapsed_precise}",
        |bar| bar.set_position(progress.load(Ordering::Relaxed)),
        || montecarlo::simulate(config, groups, seed, threads, &progress),
    )?;
    let elapsed = started.elapsed().as_secs_f64();
    let report = summary.report();
    let rate = report.trials as f64 / elapsed.max(1e-9);
    if json {
        let mut value = serde_json::to_value(&report)?;
        if let Some(obj) = value.as_object_mut() {
            obj.insert("groups".into(), groups.into());
            obj.insert("seed".into(), seed.into());
            obj.insert("alpha".into(), config.learner.alpha.into());
            obj.insert("beta".into(), config.learner.beta.into());
            obj.insert("gamma".into(), config.learner.gamma.into());
            obj.insert(
                "false_positive".into(),
                config.children.false_positive.into(),
            );
            obj.insert(
                "false_negative".into(),
                config.children.false_negative.into(),
            );
            obj.insert("threads".into(), threads.into());
            obj.insert("elapsed_s".into(), elapsed.into());
            obj.insert("trials_per_second".into(), rate.into());
        }
        writeln!(super::out::stdout(), "{value}")?;
    } else {
        let mut out = super::out::stdout();
        writeln!(
            out,
            "groups              {groups} (seed {seed}, alpha {}, beta {}, gamma {})",
            config.learner.alpha, config.learner.beta, config.learner.gamma
        )?;
        write!(out, "{}", report.to_text())?;
        writeln!(
            out,
            "speed               {:.1} million trials/s on {threads} threads ({elapsed:.2} s)",
            rate / 1e6
        )?;
    }
    Ok(())
}
