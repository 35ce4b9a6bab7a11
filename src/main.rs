//! The command line: parses arguments and starts the chosen mode.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};

use kaspar_teach::config::{Config, Preset};
use kaspar_teach::headless::{self, HeadlessOptions, RobotChoice, RobotOptions};
use kaspar_teach::run::driver::Script;
use kaspar_teach::simulate;
use kaspar_teach::timeline::{SessionMeta, export, read_timeline};

#[derive(Parser)]
#[command(
    name = "kaspar-teach",
    version,
    about = "Operator console for Kaspar in the children-teach-the-robot game"
)]
struct Cli {
    /// Game configuration (RON); the built-in default is assets/config.ron.
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Args, Clone, Default)]
struct LearnerArgs {
    /// Learner preset (study: alpha 0.6, beta 8); --alpha/--beta/--gamma override it.
    #[arg(long, value_enum)]
    preset: Option<Preset>,
    /// Learning rate.
    #[arg(long, allow_negative_numbers = true)]
    alpha: Option<f64>,
    /// Inverse temperature of the softmax.
    #[arg(long, allow_negative_numbers = true)]
    beta: Option<f64>,
    /// Discount factor.
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// Probability that the children press green after a wrong guess.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    false_positive: Option<f64>,
    /// Probability that the children press red after a right guess.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    false_negative: Option<f64>,
    /// Exclude names already confirmed at other locations.
    #[arg(long)]
    deduction: bool,
}

impl LearnerArgs {
    fn apply(&self, cfg: &mut Config) -> anyhow::Result<()> {
        if let Some(p) = self.preset {
            cfg.learner = p.params();
        }
        if let Some(a) = self.alpha {
            cfg.learner.alpha = a;
        }
        if let Some(b) = self.beta {
            cfg.learner.beta = b;
        }
        if let Some(g) = self.gamma {
            cfg.learner.gamma = g;
        }
        if let Some(p) = self.false_positive {
            cfg.children.false_positive = p;
        }
        if let Some(p) = self.false_negative {
            cfg.children.false_negative = p;
        }
        if self.deduction {
            cfg.protocol.deduction = true;
        }
        cfg.validate()
    }
}

#[derive(Args, Clone, Default)]
struct RobotArgs {
    /// What to drive: the built-in simulated Kaspar, a real bus, or nothing.
    #[arg(long, value_enum, default_value_t = RobotChoice::Sim)]
    robot: RobotChoice,
    /// The body file (default: the built-in Kaspar 1C, assets/robots/kaspar-1c.ron).
    #[arg(long, value_name = "FILE")]
    body: Option<PathBuf>,
    /// The serial port of the first bus.
    #[arg(long, value_name = "PATH")]
    port: Option<String>,
    /// The baud rate of the first bus (1200 to 4500000; 0 would mean "hang up" on a real port).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1200..=4_500_000))]
    baud: Option<u32>,
}

impl RobotArgs {
    fn options(&self) -> RobotOptions {
        RobotOptions {
            choice: self.robot,
            body: self.body.clone(),
            port: self.port.clone(),
            baud: self.baud,
        }
    }
}

#[derive(Args, Clone)]
struct AudioArgs {
    /// Where Kaspar's voice goes: the sound card, nowhere (clip timing kept), or no clips at all (text timing).
    #[arg(long, value_enum)]
    audio: Option<kaspar_teach::audio::AudioChoice>,
    /// A folder of recorded clips named after the phrase keys (see `phrases`); they replace the built-in ones.
    #[arg(long, value_name = "DIR")]
    voice: Option<PathBuf>,
    /// Record what Kaspar plays and write it to this WAV file at the end (instead of the sound card).
    #[arg(long, value_name = "FILE")]
    wav: Option<PathBuf>,
}

impl AudioArgs {
    fn options(
        &self,
        default: kaspar_teach::audio::AudioChoice,
    ) -> anyhow::Result<kaspar_teach::audio::AudioOptions> {
        if let Some(dir) = &self.voice
            && !dir.is_dir()
        {
            bail!("--voice {}: no such folder", dir.display());
        }
        Ok(kaspar_teach::audio::AudioOptions {
            output: self.audio.unwrap_or(default),
            voice: self.voice.clone(),
            wav: self.wav.clone(),
        })
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// The operator console window (the default).
    Gui {
        #[command(flatten)]
        robot: RobotArgs,
        /// Seed of the learner (default: from the clock, and recorded).
        #[arg(long)]
        seed: Option<u64>,
        /// Speed factor of the session's clock (1 = live).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Print the console's frame times when the window closes.
        #[arg(long)]
        frame_report: bool,
        /// A key map in the original Kaspar format (`sequence,key[,key]` lines) for Wizard-of-Oz keys.
        #[arg(long, value_name = "FILE")]
        keymap: Option<PathBuf>,
        /// The children's button box by USB ids, learned before (see --boxes), e.g. 16c0:05df.
        #[arg(long = "box", value_name = "VID:PID")]
        button_box: Option<String>,
        /// A physical stop learned before (a foot switch, a big button, a key of a keyboard-like box), by USB
        /// ids, e.g. 0c45:7403.
        #[arg(long, value_name = "VID:PID")]
        stop_switch: Option<String>,
        /// Start a session at once, with the start form's defaults.
        #[arg(long)]
        start: bool,
        /// Where learned boxes are kept.
        #[arg(long, value_name = "FILE", default_value = "boxes.ron")]
        boxes: PathBuf,
        /// Debounce of the box's buttons, milliseconds.
        #[arg(long, value_name = "MS", default_value_t = 30)]
        debounce_ms: u64,
        #[command(flatten)]
        audio: AudioArgs,
    },
    /// Monte Carlo of many group sessions of the study's game with simulated children.
    Simulate {
        /// How many group sessions (3 problems each), 1 to 100 million.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_GROUPS))]
        groups: u64,
        /// Seed (default: from the clock, and reported).
        #[arg(long)]
        seed: Option<u64>,
        #[command(flatten)]
        learner: LearnerArgs,
        /// Worker threads (default: every core), 1 to 1024.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
        threads: Option<u64>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// One whole session through the real session code, with simulated children or a script.
    Headless {
        /// A RON script of trials (see the README).
        #[arg(long, value_name = "FILE")]
        script: Option<PathBuf>,
        /// Seed (default: from the clock, and recorded).
        #[arg(long)]
        seed: Option<u64>,
        /// The timeline to write (default: a new file under sessions/).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Remove every wait: time jumps from event to event.
        #[arg(long)]
        fast: bool,
        /// Speed factor of a paced run (2 runs twice as fast as live).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// The group's pseudonymous id.
        #[arg(long, default_value = "")]
        group_id: String,
        /// The condition, e.g. TD or ASD.
        #[arg(long, default_value = "")]
        condition: String,
        /// Print what Kaspar says and what the children press (default on a terminal for paced runs).
        #[arg(long)]
        narrate: bool,
        #[command(flatten)]
        learner: LearnerArgs,
        #[command(flatten)]
        robot: RobotArgs,
        #[command(flatten)]
        audio: AudioArgs,
        /// Fault injection for the crash-path tests (debug builds only): panic after this many trials.
        #[cfg(debug_assertions)]
        #[arg(long, hide = true, value_name = "N")]
        inject_panic_after_trials: Option<u32>,
    },
    /// A simulated Kaspar on a pseudo-terminal, linked at PATH, until killed.
    SimRobot {
        /// The body file to simulate.
        #[arg(long, value_name = "FILE")]
        body: PathBuf,
        /// Where to link the first bus's pseudo-terminal (further buses: PATH-<bus name>).
        #[arg(long, value_name = "PATH")]
        link: PathBuf,
        /// Appends what the servos are told (goals with their speeds, torque, answered pings) to this file,
        /// one line each, in the order it arrived.
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
    },
    /// Saves the pointing poses taught in a recorded session into a copy of a body file.
    SavePoses {
        /// The recorded session.
        session: PathBuf,
        /// The body file the session used.
        #[arg(long, value_name = "FILE")]
        body: PathBuf,
        /// Where to write the updated body (never the body itself: its comments would be lost).
        #[arg(short, long)]
        output: PathBuf,
        /// Replace the output file if it exists.
        #[arg(long)]
        force: bool,
    },
    /// The paper's statistics of recorded sessions (files or folders).
    Stats {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Every phrase and sound of the configuration, one per line: the clip's key, a tab, the text. A voice
    /// folder holds one audio file per key (e.g. no_idea.ogg).
    Phrases,
    /// The numbers and figures of a folder of sessions, grouped by condition: summary.json, summary.txt, the
    /// paper's figures as SVG, the trials CSV and each session's events for ELAN.
    Report {
        /// The folder of sessions (or session files).
        #[arg(required = true)]
        dir: Vec<PathBuf>,
        /// Where to write (default: DIR/report).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Review one recorded session in a window: its timeline, and the console's view at any moment.
    Review {
        /// The recorded session (a timeline), or a folder to analyse.
        file: PathBuf,
    },
    /// Export recorded sessions.
    Export {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[arg(long, value_enum)]
        format: ExportFormat,
        /// Output file (default: standard output); never one of the sessions.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Replace the output file if it exists.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ExportFormat {
    /// One row per trial.
    TrialsCsv,
    /// One session's events as tab-delimited tiers for ELAN (tier, begin, end, annotation).
    Elan,
}

/// A file or a value the user gave that is wrong (a bad configuration, body, script or key map): the
/// program exits with status 2, as for a usage error.
#[derive(Debug)]
struct Invalid(anyhow::Error);

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for Invalid {}

fn invalid(e: anyhow::Error) -> anyhow::Error {
    anyhow::Error::new(Invalid(e))
}

/// The body file given, checked against the game before anything starts.
fn check_body(robot: &RobotArgs, config: &Config) -> anyhow::Result<()> {
    if let Some(path) = &robot.body {
        let body = kaspar_teach::robot::BodyConfig::load(path).map_err(invalid)?;
        body.check_against(config)
            .with_context(|| format!("in body {}", path.display()))
            .map_err(invalid)?;
    }
    Ok(())
}

/// The most groups one `simulate` runs: 1.4 billion trials, under a minute on a laptop.
const MAX_GROUPS: u64 = 100_000_000;

/// "16c0:05df" to (0x16c0, 0x05df).
fn parse_usb_ids(flag: &str, text: &str) -> anyhow::Result<(u16, u16)> {
    let (v, p) = text.split_once(':').ok_or_else(|| {
        anyhow::anyhow!("{flag} takes VID:PID in hex, e.g. 16c0:05df, not {text:?}")
    })?;
    let hex = |s: &str| u16::from_str_radix(s.trim().trim_start_matches("0x"), 16);
    Ok((
        hex(v).map_err(|e| anyhow::anyhow!("vendor id {v}: {e}"))?,
        hex(p).map_err(|e| anyhow::anyhow!("product id {p}: {e}"))?,
    ))
}

fn clock_seed() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
        % 1_000_000_000
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    // Ctrl-C, SIGTERM and a panic stop the robot and end the recording before the process goes
    kaspar_teach::exit::install();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // a file or a value the user gave is wrong: like a usage error, exit status 2
        Err(e) if e.downcast_ref::<Invalid>().is_some() => {
            eprintln!("kaspar-teach: {e:#}");
            std::process::ExitCode::from(2)
        }
        // the reader went away (`stats ... | head -1`): nothing more to say, as other tools do
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kaspar-teach: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut config = match &cli.config {
        Some(path) => Config::load(path).map_err(invalid)?,
        None => Config::builtin()?,
    };
    let command = cli.command.unwrap_or(Cmd::Gui {
        robot: RobotArgs::default(),
        seed: None,
        speed: 1.0,
        frame_report: false,
        keymap: None,
        button_box: None,
        stop_switch: None,
        start: false,
        boxes: PathBuf::from("boxes.ron"),
        debounce_ms: 30,
        audio: AudioArgs {
            audio: None,
            voice: None,
            wav: None,
        },
    });
    match command {
        Cmd::Phrases => {
            let mut out = std::io::stdout().lock();
            for u in config.voice_phrases() {
                writeln!(out, "{}\t{}", u.key, u.text)?;
            }
            Ok(())
        }
        Cmd::Gui {
            robot,
            seed,
            speed,
            frame_report,
            keymap,
            button_box,
            stop_switch,
            start,
            boxes,
            debounce_ms,
            audio,
        } => {
            let audio = audio.options(kaspar_teach::audio::AudioChoice::Device)?;
            if !(speed > 0.0 && speed.is_finite()) {
                return Err(invalid(anyhow::anyhow!(
                    "--speed must be a positive number"
                )));
            }
            check_body(&robot, &config)?;
            let keymap = match keymap {
                Some(path) => {
                    let (map, warnings) =
                        kaspar_teach::buttons::keymap::KeyMap::load(&path).map_err(invalid)?;
                    for w in warnings {
                        eprintln!("warning: {}: {w}", path.display());
                    }
                    Some(map)
                }
                None => None,
            };
            // a learned device by its USB ids: the children's box, or the stop
            let learned = |ids: &str,
                           stop: bool|
             -> anyhow::Result<kaspar_teach::live::ButtonBoxOptions> {
                let (vid, pid) = parse_usb_ids(if stop { "--stop-switch" } else { "--box" }, ids)?;
                let registry = kaspar_teach::buttons::BoxRegistry::load(&boxes)?;
                let found = if stop {
                    registry.find_stop(vid, pid)
                } else {
                    registry.find(vid, pid)
                };
                let learned = found.ok_or_else(|| {
                    anyhow::anyhow!(
                        "{} {ids} is not in {}: learn it first in the window's Button box section{}",
                        if stop { "the stop switch" } else { "box" },
                        boxes.display(),
                        if stop { " (Learn as stop)" } else { "" }
                    )
                })?;
                Ok(kaspar_teach::live::ButtonBoxOptions {
                    vendor_id: vid,
                    product_id: pid,
                    mapping: learned.mapping.clone(),
                    debounce: Duration::from_millis(debounce_ms),
                })
            };
            let button_box = button_box.map(|ids| learned(&ids, false)).transpose()?;
            let stop_switch = stop_switch.map(|ids| learned(&ids, true)).transpose()?;
            kaspar_teach::ui::run(
                kaspar_teach::live::LiveOptions {
                    config,
                    seed: seed.unwrap_or(0),
                    meta: SessionMeta::default(),
                    robot: robot.options(),
                    out: None,
                    sessions_dir: PathBuf::from("sessions"),
                    speed,
                    placement: None,
                    supervision: Default::default(),
                    button_box,
                    audio,
                    stop_switch,
                },
                frame_report,
                keymap,
                boxes,
                start,
            )
        }
        Cmd::Simulate {
            groups,
            seed,
            learner,
            threads,
            json,
        } => {
            learner.apply(&mut config)?;
            run_simulate(
                &config,
                groups,
                seed.unwrap_or_else(clock_seed),
                threads.map(|t| t as usize),
                json,
            )
        }
        Cmd::Headless {
            script,
            seed,
            out,
            fast,
            speed,
            group_id,
            condition,
            narrate,
            learner,
            robot,
            audio,
            #[cfg(debug_assertions)]
            inject_panic_after_trials,
        } => {
            #[cfg(not(debug_assertions))]
            let inject_panic_after_trials = None;
            learner.apply(&mut config)?;
            if robot.robot != RobotChoice::Sim
                && robot.robot != RobotChoice::None
                && robot.port.is_none()
            {
                return Err(invalid(anyhow::anyhow!(
                    "--robot {:?} needs --port",
                    robot.robot
                )));
            }
            let script = match script {
                Some(path) => {
                    let text = kaspar_teach::files::read_text(&path)
                        .with_context(|| format!("reading the script {}", path.display()))
                        .map_err(invalid)?;
                    let script = Script::from_ron(&text)
                        .with_context(|| format!("in the script {}", path.display()))
                        .map_err(invalid)?;
                    // its toys and trials against the configuration, before anything starts
                    kaspar_teach::run::driver::ScriptAgent::new(&config, &script)
                        .with_context(|| format!("in the script {}", path.display()))
                        .map_err(invalid)?;
                    Some(script)
                }
                None => None,
            };
            if !(speed > 0.0 && speed.is_finite()) {
                return Err(invalid(anyhow::anyhow!(
                    "--speed must be a positive number"
                )));
            }
            check_body(&robot, &config)?;
            let path = headless::run(HeadlessOptions {
                config,
                seed: seed.unwrap_or_else(clock_seed),
                script,
                out,
                fast,
                speed,
                meta: SessionMeta {
                    group_id,
                    condition,
                    notes: String::new(),
                    mode: String::new(),
                },
                narrate: narrate || (!fast && std::io::stderr().is_terminal()),
                robot: robot.options(),
                audio: audio.options(kaspar_teach::audio::AudioChoice::None)?,
                inject_panic_after_trials,
            })?;
            writeln!(std::io::stdout(), "{}", path.display())?;
            Ok(())
        }
        Cmd::Stats { files, json } => run_stats(&files, json),
        Cmd::SavePoses {
            session,
            body,
            output,
            force,
        } => {
            // refused before anything is read or written
            let out = kaspar_teach::files::create(&output, &[&session, &body], force)?;
            let mut b = kaspar_teach::robot::BodyConfig::load(&body).map_err(invalid)?;
            let n = b.take_taught_poses(read_timeline(&session)?.taught_poses());
            if n == 0 {
                bail!("{} holds no taught pointing pose", session.display());
            }
            b.validate()?;
            let mut out = out;
            out.write_all(b.to_ron()?.as_bytes())
                .with_context(|| format!("writing {}", output.display()))?;
            out.commit()?;
            writeln!(
                std::io::stdout(),
                "{n} pointing poses saved to {}",
                output.display()
            )?;
            Ok(())
        }
        Cmd::SimRobot { body, link, log } => {
            if let Some(l) = &log
                && std::fs::canonicalize(l).ok() == std::fs::canonicalize(&body).ok()
                && l.exists()
            {
                bail!(
                    "--log {} is the body file: the log goes elsewhere",
                    l.display()
                );
            }
            let body = kaspar_teach::robot::BodyConfig::load(&body).map_err(invalid)?;
            let mut log_file = match &log {
                Some(path) => Some(
                    std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(path)
                        .with_context(|| format!("opening the servo log {}", path.display()))?,
                ),
                None => None,
            };
            let sim = kaspar_teach::robot::sim::SimKaspar::start(&body, Some(&link))?;
            // killed with Ctrl-C or SIGTERM, it leaves no dangling link behind
            for l in sim.links() {
                kaspar_teach::exit::remove_on_exit(l);
            }
            let mut out = std::io::stdout().lock();
            writeln!(out, "serving {}", link.display())?;
            for (i, p) in sim.ports.iter().enumerate().skip(1) {
                writeln!(out, "serving {} ({})", p.display(), body.buses[i].name)?;
            }
            out.flush()?;
            drop(out);
            let mut written = 0;
            loop {
                match log_file.as_mut() {
                    Some(file) => {
                        std::thread::sleep(Duration::from_millis(20));
                        let events = sim.log().events;
                        let mut text = String::new();
                        for e in &events[written..] {
                            text.push_str(&format!("{e:?}\n"));
                        }
                        written = events.len();
                        file.write_all(text.as_bytes())?;
                    }
                    None => std::thread::park(),
                }
            }
        }
        Cmd::Export {
            files,
            format,
            output,
            force,
        } => {
            let recordings = read_all(&files)?;
            // never onto a session it reads, or its notes
            let notes: Vec<PathBuf> = recordings
                .iter()
                .map(|r| kaspar_teach::review::SideNotes::path_for(&r.path))
                .collect();
            let inputs: Vec<&std::path::Path> = recordings
                .iter()
                .map(|r| r.path.as_path())
                .chain(files.iter().map(|f| f.as_path()))
                .chain(notes.iter().map(|n| n.as_path()))
                .collect();
            let mut file = match &output {
                Some(path) => Some(kaspar_teach::files::create(path, &inputs, force)?),
                None => None,
            };
            let mut out: Box<dyn Write + '_> = match file.as_mut() {
                Some(f) => Box::new(std::io::BufWriter::new(f)),
                None => Box::new(std::io::stdout().lock()),
            };
            match format {
                ExportFormat::TrialsCsv => export::write_trials_csv(&mut out, &recordings)?,
                ExportFormat::Elan => {
                    let [rec] = recordings.as_slice() else {
                        bail!(
                            "--format elan exports one session at a time (ELAN lines it up with one video)"
                        );
                    };
                    let notes = kaspar_teach::review::SideNotes::load(
                        &kaspar_teach::review::SideNotes::path_for(&rec.path),
                    )?;
                    let extra: Vec<(u64, bool, String)> = notes
                        .notes
                        .iter()
                        .map(|n| (n.t_us, n.bookmark, n.text.clone()))
                        .collect();
                    export::write_elan(&mut out, &export::annotations(rec, &extra))?;
                }
            }
            out.flush()?;
            drop(out);
            if let Some(f) = file {
                f.commit()?;
            }
            Ok(())
        }
        Cmd::Report { dir, output } => {
            let recordings = read_all(&dir)?;
            if recordings.is_empty() {
                bail!("no sessions in {}", dir[0].display());
            }
            let out = output.unwrap_or_else(|| {
                if dir[0].is_dir() {
                    dir[0].join("report")
                } else {
                    PathBuf::from("report")
                }
            });
            let analysis = kaspar_teach::review::analysis::Analysis::new(recordings);
            for path in kaspar_teach::review::analysis::write_report(&analysis, &out)? {
                writeln!(std::io::stdout(), "{}", path.display())?;
            }
            Ok(())
        }
        Cmd::Review { file } => kaspar_teach::ui::review::run(&file),
    }
}

fn read_all(paths: &[PathBuf]) -> anyhow::Result<Vec<kaspar_teach::timeline::Recording>> {
    let (out, warnings) = kaspar_teach::timeline::read_sessions(paths).map_err(invalid)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    if out.is_empty() {
        bail!("no timeline found");
    }
    Ok(out)
}

fn run_stats(files: &[PathBuf], json: bool) -> anyhow::Result<()> {
    let recordings = read_all(files)?;
    let analysis = kaspar_teach::review::analysis::Analysis::new(recordings);
    if json {
        writeln!(std::io::stdout(), "{}", analysis.to_json()?)?;
    } else {
        let report = &analysis.all.report;
        writeln!(
            std::io::stdout(),
            "sessions            {}",
            analysis.recordings.len()
        )?;
        write!(std::io::stdout(), "{}", report.to_text())?;
        if let Some(l) = kaspar_teach::timeline::stats::reaction_latency(&analysis.recordings) {
            writeln!(
                std::io::stdout(),
                "reaction latency    p50 {} us, p99 {} us, max {} us ({} trials)",
                l.p50,
                l.p99,
                l.max,
                l.n
            )?;
        }
    }
    Ok(())
}

fn run_simulate(
    config: &Config,
    groups: u64,
    seed: u64,
    threads: Option<usize>,
    json: bool,
) -> anyhow::Result<()> {
    let threads = threads
        .or_else(|| std::thread::available_parallelism().ok().map(|n| n.get()))
        .unwrap_or(1);
    let progress = AtomicU64::new(0);
    let bar = indicatif::ProgressBar::new(groups);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} groups {elapsed_precise}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let summary = std::thread::scope(|scope| {
        let progress = &progress;
        scope.spawn(move || {
            // the receiver lives until this scope ends, so the send cannot fail
            let _ = done_tx.send(simulate::simulate(config, groups, seed, threads, progress));
        });
        loop {
            match done_rx.recv_timeout(Duration::from_millis(50)) {
                Ok(summary) => return Ok(summary),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    bar.set_position(progress.load(Ordering::Relaxed))
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(anyhow::anyhow!("a simulation thread failed"));
                }
            }
        }
    })?;
    bar.finish_and_clear();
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
        writeln!(std::io::stdout(), "{value}")?;
    } else {
        let mut out = std::io::stdout().lock();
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
