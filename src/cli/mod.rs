//! The command line: the commands and their flags, and running the one asked for. One file per command
//! family; `args.rs` holds what they share.

mod args;
mod choices;
mod gui;
mod headless;
mod media;
mod out;
pub mod package;
mod plan;
mod records;
mod sim_robot;
mod simulate;
mod study;

use std::io::Write;
use std::path::PathBuf;

use clap::{Parser, Subcommand};

use kaspar_teach::config::Config;

pub use args::Invalid;
use args::invalid;

#[derive(Parser)]
#[command(
    name = "kaspar-teach",
    version = concat!(env!("CARGO_PKG_VERSION"), " (", env!("KASPAR_TEACH_COMMIT"), ")"),
    about = "Operator console for Kaspar in the children-teach-the-robot game"
)]
pub struct Cli {
    /// Game configuration (RON); the default is built in, the same as the shipped config.ron
    /// (/usr/share/kaspar-teach/config.ron installed, assets/config.ron in the source tree).
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// The operator console window (the default).
    Gui(gui::GuiArgs),
    /// Monte Carlo of many group sessions of the study's game with simulated children.
    Simulate(simulate::SimulateArgs),
    /// One whole session through the real session code, with simulated children or a script.
    Headless(headless::HeadlessArgs),
    /// A simulated Kaspar on a pseudo-terminal, linked at PATH, until killed.
    SimRobot(sim_robot::SimRobotArgs),
    /// Saves the pointing poses taught in a recorded session into a copy of a body file.
    SavePoses(records::SavePosesArgs),
    /// The paper's statistics of recorded sessions (files or folders).
    Stats(records::StatsArgs),
    /// Every phrase and sound of the configuration, one per line: the clip's key, a tab, the text. A voice
    /// folder holds one audio file per key (e.g. no_idea.ogg).
    Phrases,
    /// The numbers and figures of a folder of sessions, grouped by condition: summary.json, summary.txt, the
    /// paper's figures as SVG, the trials CSV and each session's events for ELAN.
    Report(records::ReportArgs),
    /// Review one recorded session in a window: its timeline, and the console's view at any moment.
    Review(records::ReviewArgs),
    /// Export recorded sessions.
    Export(records::ExportArgs),
    /// A session's media: line a camera's file up with a recorded session by Kaspar's own sound.
    Media(media::MediaArgs),
    /// A study: its plan (the arms, the roster and its allocation), its progress and its table.
    Study(study::StudyArgs),
    /// Monte Carlo over every combination of parameter values (common random numbers): sweep.csv and heat maps.
    Sweep(plan::SweepArgs),
    /// The statistical power of a two-condition study by the number of groups, from simulated studies.
    Power(plan::PowerArgs),
}

/// Runs the command asked for (the console window when none is).
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let config = match &cli.config {
        Some(path) => Config::load(path).map_err(invalid)?,
        None => Config::builtin()?,
    };
    match cli
        .command
        .unwrap_or_else(|| Cmd::Gui(gui::GuiArgs::default()))
    {
        Cmd::Phrases => {
            let mut out = out::stdout();
            for u in config.voice_phrases() {
                writeln!(out, "{}\t{}", u.key, u.text)?;
            }
            Ok(())
        }
        Cmd::Gui(args) => gui::run(config, cli.config.as_deref(), args),
        Cmd::Simulate(args) => simulate::run(config, args),
        Cmd::Headless(args) => headless::run(config, cli.config.as_deref(), args),
        Cmd::SimRobot(args) => sim_robot::run(args),
        Cmd::SavePoses(args) => records::save_poses(args),
        Cmd::Stats(args) => records::stats(&args),
        Cmd::Report(args) => records::report(args),
        Cmd::Review(args) => records::review(&args),
        Cmd::Export(args) => records::export(args),
        Cmd::Study(args) => study::run(args),
        Cmd::Media(args) => media::run(args),
        Cmd::Sweep(args) => plan::sweep(&config, &args),
        Cmd::Power(args) => plan::power(&config, &args),
    }
}
