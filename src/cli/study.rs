//! `study`: a study's plan and progress (`init`, `status`, `exclude`, `export`), and choosing the group a
//! headless run plays.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};

use kaspar_teach::config::{Config, Settings, SupervisionSetting};
use kaspar_teach::study::{self, Allocation, GroupState, Study, StudyDir};
use kaspar_teach::timeline::StudyInfo;

use super::args::{clock_seed, invalid};

#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCmd,
}

#[derive(Subcommand)]
enum StudyCmd {
    /// Makes a study folder: DIR/study.ron with the roster allocated to the arms.
    Init(InitArgs),
    /// Each group's sessions, questionnaires and state, the counts per arm and condition, the next group.
    Status(StatusArgs),
    /// Leaves a session out of the study's numbers, with the reason (recorded in study.ron).
    Exclude(ExcludeArgs),
    /// One row per group (wide, for R, SPSS or JASP).
    Export(StudyExportArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum AllocationArg {
    /// Permuted blocks within each condition: the arms' sizes differ by at most one in every condition.
    Balanced,
    /// The arms in turn within each condition.
    Alternate,
    /// Each group's arm drawn on its own.
    Random,
}

#[derive(Args)]
struct InitArgs {
    /// The study's folder (made if needed).
    dir: PathBuf,
    /// The conditions and their numbers of groups, e.g. TD=16,ASD=9.
    #[arg(long, required = true, value_name = "C=N,...")]
    conditions: String,
    /// An arm: its name and the settings it fixes, e.g. "spoken:say_uncertainty=true" (several settings
    /// separated by commas; the keys are those of study.ron's settings).
    #[arg(long = "arm", required = true, value_name = "NAME:KEY=VALUE,...")]
    arms: Vec<String>,
    #[arg(long, value_enum, default_value_t = AllocationArg::Balanced)]
    allocation: AllocationArg,
    /// The size of a balanced block (a multiple of the number of arms; default: the number of arms).
    #[arg(long, value_name = "K")]
    block: Option<u32>,
    /// The allocation's seed (default: from the clock, and written into study.ron).
    #[arg(long)]
    seed: Option<u64>,
    /// The study's name (default: the folder's name).
    #[arg(long)]
    name: Option<String>,
    /// Replace an existing study.ron (refused while the folder holds recordings).
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct StatusArgs {
    dir: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ExcludeArgs {
    dir: PathBuf,
    /// The session's id, as `study status` lists it (its recording's file name without .ron, unless renamed).
    session: String,
    /// Why it is left out.
    #[arg(long, required = true)]
    why: String,
}

#[derive(Args)]
struct StudyExportArgs {
    dir: PathBuf,
    /// The table to write (default: standard output).
    #[arg(short, long, value_name = "FILE.csv")]
    output: Option<PathBuf>,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
}

pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    match args.command {
        StudyCmd::Init(a) => init(a),
        StudyCmd::Status(a) => status(&a),
        StudyCmd::Exclude(a) => exclude(&a),
        StudyCmd::Export(a) => export(&a),
    }
}

/// "TD=16,ASD=9" to its pairs.
fn conditions(text: &str) -> anyhow::Result<Vec<(String, usize)>> {
    text.split(',')
        .map(|part| {
            let (c, n) = part.split_once('=').ok_or_else(|| {
                anyhow::anyhow!(
                    "--conditions takes CONDITION=N,..., e.g. TD=16,ASD=9, not {part:?}"
                )
            })?;
            let n: usize = n.trim().parse().map_err(|_| {
                anyhow::anyhow!("--conditions: {:?} is not a number of groups", n.trim())
            })?;
            Ok((c.trim().to_string(), n))
        })
        .collect()
}

/// "spoken:say_uncertainty=true,alpha=0.3" to an arm.
fn arm(text: &str) -> anyhow::Result<study::Arm> {
    let (name, settings) = text.split_once(':').unwrap_or((text, ""));
    let mut s = Settings::default();
    let mut given: Vec<&str> = Vec::new();
    for assignment in settings.split(',').filter(|a| !a.trim().is_empty()) {
        let setting = assignment
            .split_once('=')
            .map_or(assignment, |(k, _)| k)
            .trim();
        if given.contains(&setting) {
            return Err(invalid(anyhow::anyhow!(
                "--arm {:?}: {setting} is given twice (each setting once: which one would the arm play?)",
                kaspar_teach::files::excerpt(text, 200)
            )));
        }
        given.push(setting);
        s.set(assignment)
            .with_context(|| format!("--arm {text:?}"))?;
    }
    Ok(study::Arm {
        name: name.trim().to_string(),
        settings: s,
    })
}

fn init(a: InitArgs) -> anyhow::Result<()> {
    let InitArgs {
        dir,
        conditions: conditions_text,
        arms,
        allocation,
        block,
        seed,
        name,
        force,
    } = a;
    if dir.is_file() {
        return Err(invalid(study::StudyError::NotAFolder(dir)));
    }
    let file = StudyDir(dir.clone()).file();
    if file.exists() && !force {
        return Err(invalid(anyhow::anyhow!(
            "{} exists: add --force to replace the plan",
            file.display()
        )));
    }
    // any file there (readable or not) may be a session already run: a new plan would allocate it again
    let sessions = StudyDir(dir.clone()).sessions();
    let held = match std::fs::read_dir(&sessions) {
        Ok(entries) => entries.count(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
        Err(e) => {
            return Err(invalid(anyhow::anyhow!(
                "{} cannot be listed ({e}): a new plan is never made over sessions it cannot see",
                sessions.display()
            )));
        }
    };
    if held > 0 {
        return Err(invalid(anyhow::anyhow!(
            "{} holds {held} files (recordings and their side files): a new plan would allocate groups \
             already run again; make the new study in another folder",
            sessions.display()
        )));
    }
    if let Some(n) = &name
        && (n.trim().is_empty() || n.chars().any(char::is_control))
    {
        return Err(invalid(anyhow::anyhow!("--name takes one line of text")));
    }
    let arms: Vec<study::Arm> = arms
        .iter()
        .map(|t| arm(t))
        .collect::<anyhow::Result<_>>()
        .map_err(invalid)?;
    let allocation = match allocation {
        AllocationArg::Balanced => Allocation::Balanced {
            block: block.unwrap_or(u32::try_from(arms.len()).unwrap_or(u32::MAX)),
        },
        AllocationArg::Alternate | AllocationArg::Random if block.is_some() => {
            return Err(invalid(anyhow::anyhow!(
                "--block is for --allocation balanced"
            )));
        }
        AllocationArg::Alternate => Allocation::Alternate,
        AllocationArg::Random => Allocation::Random,
    };
    let seed = seed.unwrap_or_else(clock_seed);
    let conditions = conditions(&conditions_text).map_err(invalid)?;
    let groups = study::allocate(&conditions, &arms, allocation, seed).map_err(invalid)?;
    let name = name.unwrap_or_else(|| {
        std::fs::canonicalize(&dir)
            .unwrap_or_else(|_| dir.clone())
            .file_name()
            .map_or_else(|| "study".into(), |n| n.to_string_lossy().into_owned())
    });
    let plan = Study {
        name,
        seed,
        allocation,
        arms,
        groups,
        excluded: Vec::new(),
        questionnaire: None,
    };
    // the whole plan is checked (the arms' settings, the names) before anything is written
    plan.check(&dir)
        .map_err(|m| invalid(anyhow::anyhow!("{m}")))?;
    plan.save(&dir, force).map_err(|e| match e {
        study::StudyError::Write(o) if o.is_refusal() => invalid(o),
        e => e.into(),
    })?;
    let mut out = super::out::stdout();
    writeln!(
        out,
        "{}: {} groups, seed {seed}",
        file.display(),
        plan.groups.len()
    )?;
    for (arm, by) in plan.status(&[], &Default::default()).counts {
        let sizes: Vec<String> = by
            .iter()
            .map(|(c, n)| format!("{c} {}", n.groups))
            .collect();
        writeln!(out, "  {arm}: {}", sizes.join(", "))?;
    }
    Ok(())
}

/// The study in `dir`, or the usage error naming the file.
pub fn load(dir: &Path) -> anyhow::Result<Study> {
    Study::load(dir).map_err(invalid)
}

fn status(a: &StatusArgs) -> anyhow::Result<()> {
    let plan = load(&a.dir)?;
    let questionnaire = plan.load_questionnaire(&a.dir).map_err(invalid)?;
    let (recordings, warnings) = study::status::recordings(&a.dir);
    let mut status = plan.status(&recordings, &questionnaire);
    status.warnings.splice(0..0, warnings);
    let mut out = super::out::stdout();
    if a.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&status)?)?;
    } else {
        write!(out, "{}", status.to_text())?;
    }
    Ok(())
}

fn exclude(a: &ExcludeArgs) -> anyhow::Result<()> {
    let mut plan = load(&a.dir)?;
    let (recordings, _) = study::status::recordings(&a.dir);
    if !recordings.iter().any(|(r, _)| r.session_id() == a.session) {
        return Err(invalid(anyhow::anyhow!(
            "no session {:?} in {}: `kaspar-teach study status {}` lists them",
            kaspar_teach::files::excerpt(&a.session, 60),
            StudyDir(a.dir.clone()).sessions().display(),
            a.dir.display()
        )));
    }
    plan.exclude(&a.dir, &a.session, &a.why)
        .map_err(|e| match e {
            study::StudyError::Invalid { .. } => invalid(e),
            study::StudyError::Write(o) if o.is_refusal() => invalid(o),
            e => e.into(),
        })?;
    writeln!(
        super::out::stdout(),
        "{} excluded from {} ({})",
        a.session,
        plan.name,
        a.why.trim()
    )?;
    Ok(())
}

fn export(a: &StudyExportArgs) -> anyhow::Result<()> {
    let plan = load(&a.dir)?;
    let questionnaire = plan.load_questionnaire(&a.dir).map_err(invalid)?;
    let (recordings, warnings) = study::status::recordings(&a.dir);
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let status = plan.status(&recordings, &questionnaire);
    for w in &status.warnings {
        eprintln!("warning: {w}");
    }
    let study_file = StudyDir(a.dir.clone()).file();
    let named = plan.named_files(&a.dir);
    let inputs: Vec<&Path> = recordings
        .iter()
        .map(|(r, _)| r.path.as_path())
        .chain(Some(study_file.as_path()))
        .chain(named.iter().map(PathBuf::as_path))
        .collect();
    let mut table = Vec::new();
    study::export::write_groups_csv(&mut table, &plan, &status, &recordings, &questionnaire)?;
    match &a.output {
        Some(path) if inside(path, &StudyDir(a.dir.clone()).sessions()) => {
            return Err(invalid(anyhow::anyhow!(
                "{}: the study's sessions folder holds its recordings and their side files only; write \
                 the table elsewhere (e.g. {})",
                path.display(),
                a.dir.join("groups.csv").display()
            )));
        }
        Some(path) => {
            let mut f = kaspar_teach::files::create(path, &inputs, a.force)
                .map_err(|e| if e.is_refusal() { invalid(e) } else { e.into() })?;
            f.write_all(&table)
                .with_context(|| format!("writing {}", path.display()))?;
            f.commit()?;
        }
        None => super::out::stdout().write_all(&table)?,
    }
    Ok(())
}

/// Whether `path` would be written inside `folder` (compared by where they really are).
fn inside(path: &Path, folder: &Path) -> bool {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (std::fs::canonicalize(parent), std::fs::canonicalize(folder)) {
        (Ok(p), Ok(f)) => p.starts_with(f),
        _ => false,
    }
}

/// The group a headless run plays, and what it records: its configuration (the arm's, then the flags the
/// operator gave over it, each change a deviation), its id and condition, and the study's record.
pub struct StudyRun {
    pub config: Config,
    pub group: study::Group,
    pub info: StudyInfo,
    pub sessions_dir: PathBuf,
}

/// Chooses the group (`group`, or the next to run) and builds its run; `base` is the configuration before
/// the arm, `flags` applies the operator's own flags over the arm's.
pub fn headless_run(
    dir: &Path,
    group: Option<&str>,
    base: &Config,
    flags: impl FnOnce(&mut Config) -> anyhow::Result<()>,
) -> anyhow::Result<StudyRun> {
    let plan = load(dir)?;
    let questionnaire = plan.load_questionnaire(dir).map_err(invalid)?;
    let (recordings, _) = study::status::recordings(dir);
    let status = plan.status(&recordings, &questionnaire);
    let id = match group {
        Some(id) => id.to_string(),
        None => status.next.clone().ok_or_else(|| {
            invalid(anyhow::anyhow!(
                "no group of {} is still to run: `kaspar-teach study status {}` shows them; --group ID runs \
                 an incomplete or excluded one again",
                plan.name,
                dir.display()
            ))
        })?,
    };
    let Some(g) = status.groups.iter().find(|g| g.id == id) else {
        return Err(invalid(anyhow::anyhow!(
            "no group {:?} in {}",
            kaspar_teach::files::excerpt(&id, 40),
            StudyDir(dir.to_path_buf()).file().display()
        )));
    };
    if g.state == GroupState::Done {
        let done: Vec<&str> = g
            .sessions
            .iter()
            .filter(|s| s.is_done() && s.excluded.is_none())
            .map(|s| s.id.as_str())
            .collect();
        return Err(invalid(anyhow::anyhow!(
            "group {id} is done ({}): exclude that session first (`kaspar-teach study exclude`) to run the group again",
            done.join(", ")
        )));
    }
    let group = plan
        .group(&id)
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("no group {id}"))?;
    let sessions = StudyDir(dir.to_path_buf()).sessions();
    if sessions.exists() && !sessions.is_dir() {
        return Err(invalid(anyhow::anyhow!(
            "{} is not a folder: a study's recordings go into its sessions folder",
            sessions.display()
        )));
    }
    let arm_config = plan
        .arm_config(dir, &group.arm, base)
        .map_err(|m| invalid(anyhow::anyhow!("arm {}: {m}", group.arm)))?;
    let supervision = plan.arm_supervision(&group.arm);
    if supervision != SupervisionSetting::Off {
        bail!(invalid(anyhow::anyhow!(
            "arm {} supervises every guess ({supervision}): a headless run has no researcher to press Go; \
             run its groups in the console (kaspar-teach gui --study {})",
            group.arm,
            dir.display()
        )));
    }
    let mut config = arm_config.clone();
    flags(&mut config)?;
    let settings = plan
        .arm(&group.arm)
        .map(|a| a.settings.clone())
        .unwrap_or_default();
    // against the arm over the built-in configuration: a --config that changes a setting is a deviation too
    let reference = plan
        .arm_reference(dir, &group.arm)
        .map_err(|m| invalid(anyhow::anyhow!("arm {}: {m}", group.arm)))?;
    let deviations = settings.deviations(&reference, &config, SupervisionSetting::Off);
    Ok(StudyRun {
        config,
        info: StudyInfo {
            name: plan.name.clone(),
            arm: group.arm.clone(),
            settings,
            deviations,
        },
        group,
        sessions_dir: StudyDir(dir.to_path_buf()).sessions(),
    })
}
