//! `media`: a session's media: `media align` lines a separate camera's file up with a recorded session by
//! Kaspar's own sound (or takes the offset by hand) and writes the recording's media side file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};

use kaspar_teach::timeline::media::{MAX_OFFSET_S, MediaLink};

use super::args::invalid;

#[derive(Args)]
pub struct MediaArgs {
    #[command(subcommand)]
    command: MediaCmd,
}

#[derive(Subcommand)]
enum MediaCmd {
    /// Finds the offset between a recorded session and a media file (any sound or video GStreamer decodes)
    /// by Kaspar's own sound, and writes it beside the recording as X.media.ron.
    Align(AlignArgs),
}

#[derive(Args)]
struct AlignArgs {
    /// The recorded session (its timeline).
    session: PathBuf,
    /// The media file: a camcorder's video, a sound recorder's file.
    media: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Replace the recording's media side file if it has one.
    #[arg(long)]
    force: bool,
    /// The offset by hand, seconds (media time at the session's start; negative when the media started
    /// after the session): nothing is decoded.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    offset: Option<f64>,
}

pub fn run(args: MediaArgs) -> anyhow::Result<()> {
    match args.command {
        MediaCmd::Align(a) => align(&a),
    }
}

/// The media's path as the side file keeps it: relative to the recording's folder when it is inside it,
/// else absolute.
fn kept_path(session: &Path, media: &Path) -> anyhow::Result<String> {
    let real = std::fs::canonicalize(media).with_context(|| format!("{}", media.display()))?;
    let folder = session
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let folder = std::fs::canonicalize(folder)?;
    Ok(real
        .strip_prefix(&folder)
        .map_or_else(|_| real.display().to_string(), |r| r.display().to_string()))
}

fn align(a: &AlignArgs) -> anyhow::Result<()> {
    let rec = kaspar_teach::timeline::read_timeline(&a.session).map_err(invalid)?;
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", a.session.display());
    }
    if !a.media.exists() {
        return Err(invalid(anyhow::anyhow!(
            "{}: no such media file",
            a.media.display()
        )));
    }
    if !a.media.is_file() {
        return Err(invalid(anyhow::anyhow!(
            "{}: not a regular file",
            a.media.display()
        )));
    }
    if a.media.file_name().and_then(|n| n.to_str()).is_none() {
        return Err(invalid(anyhow::anyhow!(
            "{}: a media file whose name is not UTF-8 text cannot be named in X.media.ron; rename it",
            a.media.display()
        )));
    }
    let real = std::fs::canonicalize(&a.media).ok();
    for suffix in kaspar_teach::files::SIDE_FILE_SUFFIXES {
        let side = kaspar_teach::timeline::side::path_for(&a.session, suffix);
        if suffix != kaspar_teach::timeline::media::VIDEO_SUFFIX
            && std::fs::canonicalize(&side).ok() == real
        {
            return Err(invalid(anyhow::anyhow!(
                "{} is a side file of the recording ({suffix}), not its media",
                a.media.display()
            )));
        }
    }
    if std::fs::canonicalize(&a.media).ok() == std::fs::canonicalize(&a.session).ok() {
        return Err(invalid(anyhow::anyhow!(
            "{} is the recording itself, not its media",
            a.media.display()
        )));
    }
    let side = MediaLink::path_for(&a.session);
    // refused before anything is decoded (a long file takes a while)
    drop(
        kaspar_teach::files::create_side_file(&side, a.force)
            .map_err(|e| if e.is_refusal() { invalid(e) } else { e.into() })?,
    );
    let own_video = kaspar_teach::media::record::video_path_for(&a.session);
    let own = std::fs::canonicalize(&own_video).ok() == real;
    let link = if let Some(s) = a.offset {
        if own
            && rec.events.iter().any(|e| {
                matches!(
                    e.kind,
                    kaspar_teach::timeline::EventKind::MediaStarted { .. }
                )
            })
        {
            return Err(invalid(anyhow::anyhow!(
                "{} is the session's own video, whose mapping the recording holds exactly: leave --offset out",
                a.media.display()
            )));
        }
        by_hand(a, s)?
    } else if own && let Some(link) = recorded(a, &rec)? {
        link
    } else {
        by_sound(a, &rec)?
    };
    let text = ron::to_string(&link)?;
    let mut out = kaspar_teach::files::create_side_file(&side, a.force)?;
    out.write_all(text.as_bytes())?;
    out.write_all(b"\n")?;
    out.commit()?;
    let mut stdout = super::out::stdout();
    if a.json {
        writeln!(
            stdout,
            "{}",
            serde_json::json!({
                "file": link.file,
                "offset_s": link.offset_s,
                "confidence": link.confidence,
                "method": link.method,
                "side_file": side.display().to_string(),
            })
        )?;
    } else {
        writeln!(
            stdout,
            "offset {:.4} s (the session starts at {:.4} s in {}), confidence {:.3}, {}: {}",
            link.offset_s,
            link.offset_s,
            a.media.display(),
            link.confidence,
            link.method,
            side.display()
        )?;
    }
    Ok(())
}

/// The session's own video: the mapping its timeline recorded (`MediaStarted`), exact.
fn recorded(
    a: &AlignArgs,
    rec: &kaspar_teach::timeline::Recording,
) -> anyhow::Result<Option<MediaLink>> {
    let Some((zero, speed)) = rec.events.iter().find_map(|e| match &e.kind {
        kaspar_teach::timeline::EventKind::MediaStarted {
            session_us_at_media_zero,
            speed,
            ..
        } => Some((*session_us_at_media_zero, *speed)),
        _ => None,
    }) else {
        return Ok(None);
    };
    if (speed - 1.0).abs() > 1e-9 {
        return Err(invalid(anyhow::anyhow!(
            "{} was recorded beside a session paced at {speed} times live: its picture runs at another \
             pace than the session's time, which one offset cannot say",
            a.media.display()
        )));
    }
    Ok(Some(MediaLink {
        file: kept_path(&a.session, &a.media)?,
        offset_s: -(zero as f64) / 1e6,
        confidence: 1.0,
        method: "recorded".into(),
    }))
}

/// The offset given by hand.
fn by_hand(a: &AlignArgs, s: f64) -> anyhow::Result<MediaLink> {
    if !s.is_finite() || s.abs() > MAX_OFFSET_S {
        return Err(invalid(anyhow::anyhow!(
            "--offset {s:?}: a finite number of seconds, at most a day either way"
        )));
    }
    // -0 is 0
    let s = if s == 0.0 { 0.0 } else { s };
    Ok(MediaLink {
        file: kept_path(&a.session, &a.media)?,
        offset_s: s,
        confidence: 1.0,
        method: "manual".into(),
    })
}

/// The offset found by Kaspar's sound: what the session played, rendered again, against the media's sound.
fn by_sound(a: &AlignArgs, rec: &kaspar_teach::timeline::Recording) -> anyhow::Result<MediaLink> {
    let (tape, warnings) = kaspar_teach::audio::tape_of(rec);
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let length = kaspar_teach::audio::length_of(rec, &tape);
    // the session's sound and the media's streamed through, never held whole (a day's camcorder file)
    let mut session = kaspar_teach::align::SessionSound::default();
    let mut resampler = kaspar_teach::align::Resampler::new(kaspar_teach::audio::RATE);
    let mut at_rate = Vec::new();
    tape.render_pieces(length, 1 << 16, |piece| {
        at_rate.clear();
        resampler.push(piece, &mut at_rate);
        session.push(&at_rate);
    });
    at_rate.clear();
    resampler.finish(&mut at_rate);
    session.push(&at_rate);
    // before anything is decoded: a session that played nothing has nothing to align by
    let reference = session.finish().map_err(invalid)?;
    let mut media = kaspar_teach::align::MediaSound::new(&reference);
    kaspar_teach::media::stream_audio(&a.media, kaspar_teach::align::RATE, |s| media.push(s))
        .map_err(|e| match e {
            kaspar_teach::media::MediaError::Init(_)
            | kaspar_teach::media::MediaError::MissingPlugin { .. } => e.into(),
            e => invalid(e),
        })?;
    let found = media
        .finish()
        .with_context(|| {
            format!(
                "aligning {} with {}",
                a.media.display(),
                a.session.display()
            )
        })
        .map_err(invalid)?;
    Ok(MediaLink {
        file: kept_path(&a.session, &a.media)?,
        offset_s: (found.offset_s * 1e4).round() / 1e4,
        confidence: (found.confidence * 1e3).round() / 1e3,
        method: "audio".into(),
    })
}
