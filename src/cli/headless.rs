//! `headless`: one whole session through the real session code, with simulated children or a script.

use clap::builder::TypedValueParser as _;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use kaspar_teach::config::Config;
use kaspar_teach::run::driver::Script;
use kaspar_teach::run::headless::{self, HeadlessOptions};

use super::choices::{ChildrenArg, RobotArg};
use kaspar_teach::timeline::SessionMeta;

use super::args::{
    AudioArgs, IristkArgs, LearnerArgs, MediaArgs, RobotArgs, check_body, check_speed, clock_seed,
    invalid,
};

#[derive(Args)]
pub struct HeadlessArgs {
    /// A RON script of trials (see the guide, Running a session).
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// Seed (default: from the clock, and recorded).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The timeline to write (default: a new file in the sessions folder, --sessions).
    #[arg(long, value_name = "FILE", conflicts_with = "study")]
    pub out: Option<PathBuf>,
    /// The folder the recording goes into: `sessions/` here when run from a source tree, the user's data
    /// folder when installed.
    #[arg(long = "sessions", value_name = "DIR", conflicts_with_all = ["study", "out"], default_value_os_t = kaspar_teach::places::Places::of_this_program().sessions)]
    pub sessions: PathBuf,
    /// Run the next group of this study (see `study init`), with its arm's settings, recorded into
    /// DIR/sessions/; the learner's flags given too are recorded as deviations from the arm.
    #[arg(long, value_name = "DIR")]
    pub study: Option<PathBuf>,
    /// With --study: run this group rather than the next (an incomplete group again, say).
    #[arg(long, value_name = "ID", requires = "study")]
    pub group: Option<String>,
    /// Remove every wait: time jumps from event to event.
    #[arg(long)]
    pub fast: bool,
    /// Speed factor of a paced run (2 runs twice as fast as live).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The group's pseudonymous id.
    #[arg(long, default_value = "")]
    pub group_id: String,
    /// The condition, e.g. TD or ASD.
    #[arg(long, default_value = "")]
    pub condition: String,
    /// Print what Kaspar says and what the children press (default on a terminal for paced runs).
    #[arg(long)]
    pub narrate: bool,
    /// Who presses: simulated children, or nobody simulated (the presses come from the IrisTK broker; with
    /// --fast, waiting for a press waits in real time).
    #[arg(long, value_enum, default_value_t = ChildrenArg::Sim)]
    pub children: ChildrenArg,
    /// Debounce of presses from the broker, milliseconds (as the button box's).
    #[arg(long, value_name = "MS", default_value_t = 30, allow_negative_numbers = true, value_parser = clap::value_parser!(i64).range(0 as i64..=1000 as i64).map(|v| v as u64))]
    pub debounce_ms: u64,
    #[command(flatten)]
    pub media: MediaArgs,
    #[command(flatten)]
    pub iristk: IristkArgs,
    #[command(flatten)]
    pub learner: LearnerArgs,
    #[command(flatten)]
    pub robot: RobotArgs,
    #[command(flatten)]
    pub audio: AudioArgs,
    /// Fault injection for the crash-path tests (debug builds only): panic after this many trials.
    #[cfg(debug_assertions)]
    #[arg(long, hide = true, value_name = "N")]
    pub inject_panic_after_trials: Option<u32>,
}

pub fn run(
    mut config: Config,
    config_path: Option<&std::path::Path>,
    args: HeadlessArgs,
) -> anyhow::Result<()> {
    let HeadlessArgs {
        script,
        seed,
        out,
        sessions,
        study,
        group,
        fast,
        speed,
        group_id,
        condition,
        narrate,
        children,
        debounce_ms,
        media,
        iristk,
        learner,
        robot,
        audio,
        #[cfg(debug_assertions)]
        inject_panic_after_trials,
    } = args;
    #[cfg(not(debug_assertions))]
    let inject_panic_after_trials = None;
    let (sessions_dir, study, group_id, condition) = study_or_flags(
        sessions,
        study.as_deref(),
        group.as_deref(),
        (group_id, condition),
        &learner,
        &mut config,
    )?;
    if robot.robot != RobotArg::Sim && robot.robot != RobotArg::None && robot.port.is_none() {
        // the flag's own word (`dynamixel1`), as the researcher typed it
        let name = clap::ValueEnum::to_possible_value(&robot.robot).map_or_else(
            || format!("{:?}", robot.robot),
            |v| v.get_name().to_string(),
        );
        return Err(invalid(anyhow::anyhow!("--robot {name} needs --port")));
    }
    // what the --wav file may never be written over
    let inputs: Vec<PathBuf> = [
        config_path,
        robot.body.as_deref(),
        script.as_deref(),
        out.as_deref(),
    ]
    .into_iter()
    .flatten()
    .map(std::path::Path::to_path_buf)
    .collect();
    let audio = audio.options(kaspar_teach::audio::AudioChoice::None, inputs)?;
    let script = load_script(script.as_deref(), &config)?;
    check_speed(speed)?;
    super::args::check_sessions_dir(&sessions_dir)?;
    let media = media.options(fast)?;
    check_body(&robot, &config)?;
    let iristk = iristk.options()?;
    if children == ChildrenArg::None && iristk.is_none() {
        return Err(invalid(anyhow::anyhow!(
            "--children none waits for presses from an IrisTK broker: give --iristk HOST:PORT"
        )));
    }
    if children == ChildrenArg::None && script.is_some() {
        return Err(invalid(anyhow::anyhow!(
            "--children none and --script both say who presses: give one"
        )));
    }
    let path = headless::run(&HeadlessOptions {
        config,
        seed: seed.unwrap_or_else(clock_seed),
        script,
        out,
        sessions_dir,
        study,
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
        audio,
        children: children.into(),
        iristk,
        debounce: std::time::Duration::from_millis(debounce_ms),
        media,
        inject_panic_after_trials,
    })?;
    writeln!(super::out::stdout(), "{}", path.display())?;
    Ok(())
}

/// Where the run is recorded and under what: with `--study`, the group's arm over the configuration (the
/// learner's flags over it, recorded as deviations), its id and condition, into the study's sessions; without
/// it, the flags over the configuration into `sessions`. Returns the folder, the study's record, the group's
/// id and its condition.
fn study_or_flags(
    sessions: PathBuf,
    study: Option<&std::path::Path>,
    group: Option<&str>,
    (group_id, condition): (String, String),
    learner: &LearnerArgs,
    config: &mut Config,
) -> anyhow::Result<(
    PathBuf,
    Option<kaspar_teach::timeline::StudyInfo>,
    String,
    String,
)> {
    if !group_id.is_empty() && !kaspar_teach::study::is_group_id(&group_id) {
        return Err(invalid(anyhow::anyhow!(
            "--group-id {:?}: a group's id is pseudonymous, letters and digits with at least one digit \
             (G07), never a name",
            kaspar_teach::files::excerpt(&group_id, 40)
        )));
    }
    if !condition.is_empty() && !kaspar_teach::study::is_condition(&condition) {
        return Err(invalid(anyhow::anyhow!(
            "--condition {:?}: {}",
            kaspar_teach::files::excerpt(&condition, 40),
            kaspar_teach::study::CONDITION_RULE
        )));
    }
    let Some(dir) = study else {
        learner.apply(config)?;
        return Ok((sessions, None, group_id, condition));
    };
    let run = super::study::headless_run(dir, group, config, |c| learner.apply(c))?;
    for (flag, given, roster) in [
        ("--group-id", &group_id, &run.group.id),
        ("--condition", &condition, &run.group.condition),
    ] {
        if !given.is_empty() && given != roster {
            return Err(invalid(anyhow::anyhow!(
                "{flag} {:?} is not the study's ({roster:?} for group {}): leave it out with --study",
                kaspar_teach::files::excerpt(given, 40),
                run.group.id
            )));
        }
    }
    *config = run.config;
    Ok((
        run.sessions_dir,
        Some(run.info),
        run.group.id,
        run.group.condition,
    ))
}

/// `--script FILE`, read and checked against the configuration before anything starts.
fn load_script(
    script: Option<&std::path::Path>,
    config: &Config,
) -> anyhow::Result<Option<Script>> {
    Ok(match script {
        Some(path) => {
            let text = kaspar_teach::files::read_text(path)
                .with_context(|| format!("reading the script {}", path.display()))
                .map_err(invalid)?;
            let script = Script::from_ron(&text)
                .with_context(|| format!("in the script {}", path.display()))
                .map_err(invalid)?;
            // its toys and trials against the configuration, before anything starts
            kaspar_teach::run::driver::ScriptAgent::new(config, &script)
                .with_context(|| format!("in the script {}", path.display()))
                .map_err(invalid)?;
            Some(script)
        }
        None => None,
    })
}
