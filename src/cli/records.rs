//! The commands on recorded sessions: `stats`, `report`, `export`, `review` and `save-poses`.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::builder::TypedValueParser as _;
use clap::{Args, ValueEnum};

use kaspar_teach::timeline::{export, read_timeline};

use super::args::invalid;

#[derive(Args)]
pub struct StatsArgs {
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ReportArgs {
    /// The folder of sessions (or session files).
    #[arg(required = true)]
    pub dir: Vec<PathBuf>,
    /// Where to write (default: DIR/report).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// The questionnaire the children's answers were given to (default: the paper's items).
    #[arg(long, value_name = "FILE")]
    pub questionnaire: Option<PathBuf>,
    /// Replace a report's files already in the folder (never a recording or an input).
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct ReviewArgs {
    /// The recorded session (a timeline), or a folder to analyse.
    pub file: PathBuf,
    /// The questionnaire the children's answers were given to (default: the paper's items).
    #[arg(long, value_name = "FILE")]
    pub questionnaire: Option<PathBuf>,
}

#[derive(Args)]
pub struct ExportArgs {
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Output file (default: standard output); never one of the sessions.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct SavePosesArgs {
    /// The recorded session.
    pub session: PathBuf,
    /// The body file the session used (or the name of a shipped one, as for `headless --body`).
    #[arg(long, value_name = "FILE", value_parser = clap::builder::PathBufValueParser::new().map(super::args::shipped_body))]
    pub body: PathBuf,
    /// Where to write the updated body (never the body itself: its comments would be lost).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ExportFormat {
    /// One row per trial.
    TrialsCsv,
    /// One session's events as tab-delimited tiers for ELAN (tier, begin, end, annotation).
    Elan,
    /// One session as an ELAN document (EAF 3.0), its media linked when it has any (X.media.ron).
    Eaf,
}

pub fn stats(args: &StatsArgs) -> anyhow::Result<()> {
    run_stats(&args.files, args.json)
}

pub fn review(args: &ReviewArgs) -> anyhow::Result<()> {
    let questionnaire = load_questionnaire(args.questionnaire.as_deref())?;
    // a file that is no recording (a device, a config, garbage) is refused before the window opens
    if args.file.is_dir() {
        read_all(std::slice::from_ref(&args.file))?;
    } else {
        read_timeline(&args.file).map_err(invalid)?;
    }
    kaspar_teach::ui::review::run(&args.file, questionnaire)?;
    Ok(())
}

pub fn save_poses(args: SavePosesArgs) -> anyhow::Result<()> {
    let SavePosesArgs {
        session,
        body,
        output,
        force,
    } = args;
    // refused before anything is read or written
    let out = kaspar_teach::files::create(&output, &[&session, &body], force)?;
    let mut b = kaspar_teach::robot::BodyConfig::load(&body).map_err(invalid)?;
    let n = b.take_taught_poses(read_timeline(&session).map_err(invalid)?.taught_poses());
    if n == 0 {
        bail!("{} holds no taught pointing pose", session.display());
    }
    b.validate()?;
    let mut out = out;
    out.write_all(b.to_ron()?.as_bytes())
        .with_context(|| format!("writing {}", output.display()))?;
    out.commit()?;
    writeln!(
        super::out::stdout(),
        "{n} pointing poses saved to {}",
        output.display()
    )?;
    Ok(())
}

pub fn export(args: ExportArgs) -> anyhow::Result<()> {
    let ExportArgs {
        files,
        format,
        output,
        force,
    } = args;
    let recordings = read_all(&files)?;
    // never onto a session it reads, or its notes
    let notes: Vec<PathBuf> = recordings
        .iter()
        .map(|r| kaspar_teach::timeline::notes::SideNotes::path_for(&r.path))
        .collect();
    // nor onto the media a session's side file links (a camcorder's file), whatever its name
    let media: Vec<PathBuf> = recordings
        .iter()
        .filter_map(|r| {
            kaspar_teach::timeline::media::MediaLink::load(&r.path)
                .ok()
                .flatten()
                .map(|link| link.media_path(&r.path))
        })
        .collect();
    // nor onto the room's own video beside a session (a link to it under another name is caught too)
    let videos: Vec<PathBuf> = recordings
        .iter()
        .map(|r| kaspar_teach::media::record::video_path_for(&r.path))
        .collect();
    let inputs: Vec<&std::path::Path> = recordings
        .iter()
        .map(|r| r.path.as_path())
        .chain(files.iter().map(std::path::PathBuf::as_path))
        .chain(notes.iter().map(std::path::PathBuf::as_path))
        .chain(media.iter().map(std::path::PathBuf::as_path))
        .chain(videos.iter().map(std::path::PathBuf::as_path))
        .collect();
    let mut file = match &output {
        Some(path) => Some(kaspar_teach::files::create(path, &inputs, force)?),
        None => None,
    };
    let mut out: Box<dyn Write + '_> = match file.as_mut() {
        Some(f) => Box::new(std::io::BufWriter::new(f)),
        None => Box::new(super::out::stdout()),
    };
    match format {
        ExportFormat::TrialsCsv => export::write_trials_csv(&mut out, &recordings)
            .map_err(|e| export_error(e, output.as_deref()))?,
        ExportFormat::Elan => {
            let [rec] = recordings.as_slice() else {
                bail!(
                    "--format elan exports one session at a time (ELAN lines it up with one video)"
                );
            };
            let warnings = export::write_elan_with_notes(&mut out, rec)
                .map_err(|e| export_error(e, output.as_deref()))?;
            for w in warnings {
                eprintln!("warning: {w}");
            }
        }
        ExportFormat::Eaf => {
            let [rec] = recordings.as_slice() else {
                bail!(
                    "--format eaf exports one session at a time (ELAN lines it up with one video)"
                );
            };
            // the media's relative path is from the document's folder
            let dir = output
                .as_deref()
                .and_then(std::path::Path::parent)
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."));
            let warnings = kaspar_teach::timeline::eaf::write_session_eaf(&mut out, rec, dir)
                .map_err(|e| export_error(e, output.as_deref()))?;
            for w in warnings {
                eprintln!("warning: {w}");
            }
        }
    }
    out.flush()
        .map_err(|e| export_error(export::ExportError::Io(e), output.as_deref()))?;
    drop(out);
    if let Some(f) = file {
        f.commit()?;
    }
    Ok(())
}

/// An export's failure as the researcher needs it: a failed write is the system's error itself (so that a
/// reader gone away stays a broken pipe), said with the file it was writing (standard output names itself)
/// and why in words (a full disk, a file-size limit).
fn export_error(e: export::ExportError, output: Option<&std::path::Path>) -> anyhow::Error {
    let io = match e {
        export::ExportError::Io(io) => io,
        export::ExportError::Csv(c) if c.is_io_error() => match c.into_kind() {
            csv::ErrorKind::Io(io) => io,
            other => return anyhow::anyhow!("writing the CSV failed: {other:?}"),
        },
        other => return other.into(),
    };
    match output {
        Some(path) => std::io::Error::new(
            io.kind(),
            format!(
                "writing {}: {}",
                path.display(),
                kaspar_teach::files::io_reason(&io)
            ),
        )
        .into(),
        None => io.into(),
    }
}

/// `--questionnaire FILE`, checked (exit 2 naming the file), or the paper's items.
pub fn load_questionnaire(
    path: Option<&std::path::Path>,
) -> anyhow::Result<kaspar_teach::questionnaire::Questionnaire> {
    Ok(match path {
        Some(path) => kaspar_teach::questionnaire::Questionnaire::load(path).map_err(invalid)?,
        None => Default::default(),
    })
}

pub fn report(args: ReportArgs) -> anyhow::Result<()> {
    let ReportArgs {
        dir,
        output,
        questionnaire,
        force,
    } = args;
    if let [folder] = dir.as_slice()
        && kaspar_teach::study::StudyDir::is_study(folder)
    {
        return report_study(folder, output, questionnaire.as_deref(), force);
    }
    let questionnaire = load_questionnaire(questionnaire.as_deref())?;
    let (recordings, read_warnings) = read_quiet(&dir)?;
    let out = output.unwrap_or_else(|| {
        if dir[0].is_dir() {
            dir[0].join("report")
        } else {
            PathBuf::from("report")
        }
    });
    let mut analysis = kaspar_teach::review::analysis::Analysis::new(recordings);
    analysis.questionnaire = questionnaire;
    analysis.read_warnings = read_warnings;
    write_report(&analysis, &out, force)
}

/// `report DIR` on a study folder: its sessions (the excluded ones left out, and named in summary.txt) by
/// condition as always, and by arm; into DIR/report unless told otherwise.
fn report_study(
    dir: &std::path::Path,
    output: Option<PathBuf>,
    questionnaire: Option<&std::path::Path>,
    force: bool,
) -> anyhow::Result<()> {
    use kaspar_teach::review::arms::Excluded;
    let study = super::study::load(dir)?;
    let questionnaire = match questionnaire {
        Some(_) => load_questionnaire(questionnaire)?,
        None => study.load_questionnaire(dir).map_err(invalid)?,
    };
    let folder = kaspar_teach::study::StudyDir(dir.to_path_buf());
    let out = output.unwrap_or_else(|| folder.report());
    if out.exists()
        && std::fs::canonicalize(&out)
            .ok()
            .zip(std::fs::canonicalize(folder.sessions()).ok())
            .is_some_and(|(o, s)| o.starts_with(s))
    {
        return Err(invalid(anyhow::anyhow!(
            "{}: the study's sessions folder holds its recordings and their side files only; write the \
             report elsewhere (the default is {})",
            out.display(),
            folder.report().display()
        )));
    }
    // what the status warns of (a session played under another arm than study.ron gives its group, one
    // recorded outside the study, answers that cannot be counted) is said here too
    let (with_answers, _) = kaspar_teach::study::status::recordings(dir);
    for w in study.status(&with_answers, &questionnaire).warnings {
        eprintln!("warning: {w}");
    }
    let (all, read_warnings) = if folder.sessions().is_dir() {
        read_quiet(&[folder.sessions()])?
    } else {
        (Vec::new(), Vec::new())
    };
    let excluded: Vec<Excluded> = study
        .excluded
        .iter()
        .map(|x| Excluded {
            session: x.session.clone(),
            why: x.why.clone(),
            found: all.iter().any(|r| r.session_id() == x.session),
        })
        .collect();
    // the study's own (what else its folder holds is said by the status's warnings above)
    let recordings: Vec<_> = all
        .into_iter()
        .filter(|r| study.exclusion(r.session_id()).is_none())
        .filter(|r| {
            study
                .groups
                .iter()
                .any(|g| kaspar_teach::study::status::belongs(r, &study, &g.id))
        })
        .collect();
    for r in &recordings {
        if let Some(s) = &r.header.study
            && study.arm(&s.arm).is_none()
        {
            eprintln!(
                "warning: {}: played under arm {:?}, which study.ron no longer has: counted by condition, in \
                 no arm",
                r.path.display(),
                kaspar_teach::files::excerpt(&s.arm, 40)
            );
        }
    }
    if recordings.is_empty() {
        bail!(
            "no sessions to report in {} (none recorded yet, or all excluded)",
            folder.sessions().display()
        );
    }
    let mut analysis = kaspar_teach::review::analysis::Analysis::new(recordings);
    analysis.questionnaire = questionnaire;
    analysis.read_warnings = read_warnings;
    let arms: Vec<String> = study.arms.iter().map(|a| a.name.clone()).collect();
    let analysis = analysis.by_arm(
        &study.name,
        &arms,
        |r| {
            r.header
                .study
                .as_ref()
                .map(|s| s.arm.clone())
                .or_else(|| study.group(&r.header.meta.group_id).map(|g| g.arm.clone()))
        },
        excluded,
    );
    write_report(&analysis, &out, force)
}

fn write_report(
    analysis: &kaspar_teach::review::analysis::Analysis,
    out: &std::path::Path,
    force: bool,
) -> anyhow::Result<()> {
    for w in analysis.warnings() {
        eprintln!("warning: {w}");
    }
    let written = kaspar_teach::review::analysis::write_report(analysis, out, force).map_err(
        |e| match e {
            // refused (exit 2) or failed while writing (exit 1): main tells them apart
            kaspar_teach::review::analysis::ReportError::Output(o) => anyhow::Error::new(o),
            e => anyhow::Error::from(e),
        },
    )?;
    for w in &written.warnings {
        eprintln!("warning: {w}");
    }
    for path in written.files {
        writeln!(super::out::stdout(), "{}", path.display())?;
    }
    Ok(())
}

fn read_all(paths: &[PathBuf]) -> anyhow::Result<Vec<kaspar_teach::timeline::Recording>> {
    let (out, warnings) = read_quiet(paths)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(out)
}

/// The recordings of `paths` and the reader's warnings, not yet said (an analysis says and counts them).
fn read_quiet(
    paths: &[PathBuf],
) -> anyhow::Result<(Vec<kaspar_teach::timeline::Recording>, Vec<String>)> {
    let (out, warnings) = kaspar_teach::timeline::read_sessions(paths).map_err(invalid)?;
    if out.is_empty() {
        // what was skipped is why: said here, since nothing else will say it
        let why: String = warnings.iter().take(5).flat_map(|w| ["\n  ", w]).collect();
        let more = match warnings.len() {
            0..=5 => String::new(),
            n => format!("\n  and {} more", n - 5),
        };
        return Err(invalid(anyhow::anyhow!(
            "no timeline found in {}{why}{more}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok((out, warnings))
}

fn run_stats(files: &[PathBuf], json: bool) -> anyhow::Result<()> {
    let (recordings, read_warnings) = read_quiet(files)?;
    let mut analysis = kaspar_teach::review::analysis::Analysis::new(recordings);
    analysis.read_warnings = read_warnings;
    for w in analysis.warnings() {
        eprintln!("warning: {w}");
    }
    if json {
        writeln!(super::out::stdout(), "{}", analysis.to_json()?)?;
    } else {
        let report = &analysis.all.report;
        writeln!(
            super::out::stdout(),
            "sessions            {}",
            analysis.recordings.len()
        )?;
        write!(super::out::stdout(), "{}", report.to_text())?;
        if let Some(l) = kaspar_teach::timeline::stats::reaction_latency(&analysis.recordings) {
            writeln!(
                super::out::stdout(),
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
