//! What Kaspar played in a recorded session, rendered again from its timeline alone: each `Clip` event's clip
//! at its time (from the voice folder it came from, or the built-in voice), each beep, at the volume of the
//! moment, a sentence cut where a stop silenced it; the same track the session's `--wav` wrote, for lining
//! up a separate camera's sound with the session.

use super::*;
use crate::timeline::{Act, EventKind, OperatorAction, Recording};

/// The tape of a recorded session, and what could not be rendered (a clip whose file is gone: it is left
/// silent, and said).
pub fn tape_of(rec: &Recording) -> (Tape, Vec<String>) {
    // a voice folder named as the session ran (relative to where it ran), or beside the recording
    let folder = rec.events.iter().find_map(|e| match &e.kind {
        EventKind::Clip { file, .. } if !file.is_empty() && !file.starts_with("builtin:") => {
            let played = Path::new(file);
            let beside = rec
                .path
                .parent()
                .map(|d| d.join(played))
                .filter(|p| p.is_file());
            let found = if played.is_file() {
                Some(played.to_path_buf())
            } else {
                beside
            };
            Some(found.and_then(|p| p.parent().map(Path::to_path_buf)))
        }
        _ => None,
    });
    let mut warnings = Vec::new();
    if let Some(None) = &folder {
        warnings.push(
            "the session's voice folder is not where it was (nor beside the recording): the built-in voice \
             is rendered instead, which matches the room's sound worse"
                .to_string(),
        );
    }
    let (bank, _) = ClipBank::load(
        &rec.header.config.voice_phrases(),
        folder.flatten().as_deref(),
    );
    let mut tape = Tape::default();
    // a session whose voice was timed from its text (`--audio text`) played nothing, not even its beeps
    let sounded = rec
        .events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Clip { file, .. } if !file.is_empty()));
    if !sounded {
        return (tape, warnings);
    }
    let mut volume = 1.0f32;
    for e in &rec.events {
        let at = Duration::from_micros(e.t_us);
        match &e.kind {
            // a sentence timed from its text (no clip played): nothing sounded
            EventKind::Clip { file, .. } if file.is_empty() => {}
            EventKind::Clip {
                key,
                file,
                begin_us,
                ..
            } => match bank.get(key) {
                Some(clip) => tape.played.push(Played {
                    at: Duration::from_micros(*begin_us),
                    key: key.clone(),
                    silent: false,
                    volume,
                    samples: clip.samples.clone(),
                }),
                None => warnings.push(format!(
                    "the clip {key:?} ({}) is not in the voice: left silent",
                    crate::files::excerpt(file, 80)
                )),
            },
            EventKind::Act(Act::Beep) => tape.played.push(Played {
                at,
                key: "beep".into(),
                silent: false,
                volume,
                samples: beep_samples(),
            }),
            EventKind::Act(Act::Silence) => tape.silenced_at.push(at),
            EventKind::Operator(OperatorAction::Volume { percent }) => {
                volume = (*percent as f32 / 100.0).clamp(0.0, 1.0);
            }
            _ => {}
        }
    }
    (tape, warnings)
}

/// How long the rendered session lasts: to its last event, or the end of its last sound if later.
pub fn length_of(rec: &Recording, tape: &Tape) -> Duration {
    let last = Duration::from_micros(rec.events.last().map_or(0, |e| e.t_us));
    tape.played
        .iter()
        .map(|p| p.at.saturating_add(samples_duration(p.samples.len())))
        .fold(last, Duration::max)
}
