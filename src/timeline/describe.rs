//! The narrator: a short line of plain words for each kind of event, used by the review's event list and
//! timeline bar and by the ELAN export.

use crate::timeline::{Act, EventKind};

/// A short line for an event (the timeline bar's hover, the event list).
pub fn describe(kind: &EventKind) -> String {
    match kind {
        EventKind::Started => "session started".into(),
        EventKind::Placement { round, toys } => format!("round {round}: toys {}", toys.join(", ")),
        EventKind::RoundStarted { round } => format!("round {round} starts"),
        EventKind::ProblemStarted {
            problem, location, ..
        } => {
            format!("problem {problem} starts at location {location}")
        }
        EventKind::Decision(d) => format!(
            "decides: {} at location {} ({:.2} bits{})",
            d.guess,
            d.location,
            d.entropy_bits,
            if d.overridden { ", overridden" } else { "" }
        ),
        EventKind::Act(Act::Say { sentence, .. }) => {
            format!("says \"{}\"", crate::config::sentence_text(sentence))
        }
        EventKind::Act(Act::Sound { key, .. }) => format!("plays {key}"),
        EventKind::Act(Act::Point { location, .. }) => format!("points at location {location}"),
        EventKind::Act(Act::Beep) => "beep".into(),
        EventKind::Act(Act::Silence) => "voice stopped".into(),
        EventKind::Act(Act::Gesture { name }) => format!("gesture {name}"),
        EventKind::Act(Act::Pose { name }) => format!("pose {name}"),
        EventKind::Act(act @ (Act::Joint { .. } | Act::Limp { .. })) => panel_act(act),
        EventKind::Body(edit) => body_edit(edit),
        EventKind::ActDone { .. } => "action done".into(),
        EventKind::Clip { key, .. } => format!("clip {key}"),
        EventKind::AwaitFeedback { guess, .. } => format!("waits for a press on {guess}"),
        EventKind::Feedback {
            value,
            source,
            accepted,
            reason,
        } => {
            let mut s = format!("press {value:?} ({source:?})").to_lowercase();
            if !accepted {
                s.push_str(&format!(", ignored: {reason}"));
            }
            s
        }
        EventKind::Trial(t) => format!(
            "trial {} of problem {}: {} got {}",
            t.trial,
            t.problem,
            t.guess,
            t.feedback.word()
        ),
        EventKind::ProblemEnded(p) => match (&p.toy, p.solved) {
            (Some(toy), true) => {
                format!("problem {} solved: {toy} in {} trials", p.problem, p.trials)
            }
            _ => format!("problem {} unsolved after {} trials", p.problem, p.trials),
        },
        EventKind::Operator(a) => format!("operator: {a:?}"),
        EventKind::Undone { problem, trial } => {
            format!("undone: trial {trial} of problem {problem}")
        }
        EventKind::Deviation { what } => format!("deviation: {what}"),
        EventKind::Paused => "paused".into(),
        EventKind::Resumed => "resumed".into(),
        EventKind::AwaitSwap => "waits for the toys to be swapped".into(),
        EventKind::AwaitPointTeaching { location } => {
            format!("waits to be shown location {location}")
        }
        EventKind::Note { text } => format!("note: {text}"),
        EventKind::Bookmark { label } => format!("bookmark: {label}"),
        EventKind::Warning { part, message } => format!("{part}: {message}"),
        EventKind::MediaStarted {
            file,
            session_us_at_media_zero,
            ..
        } => format!(
            "the room's recording {file} starts (its time 0 at {:.3} s)",
            *session_us_at_media_zero as f64 / 1e6
        ),
        EventKind::MediaEnded { file } => format!("the room's recording {file} ends"),
        EventKind::MediaWarning { message } => format!("camera: {message}"),
        EventKind::PartStatus {
            part,
            connected,
            detail,
        } => {
            format!(
                "{part} {}: {detail}",
                if *connected { "back" } else { "lost" }
            )
        }
        EventKind::PoseTaught { location, .. } => {
            format!("pointing taught for location {location}")
        }
        EventKind::Stopped { cause } => format!("STOPPED: {cause}"),
        EventKind::Refused { what, reason } => format!("refused: {what} ({reason})"),
        EventKind::Ended { reason, detail } if detail.is_empty() => format!("ended: {reason}"),
        EventKind::Ended { reason, detail } => format!("ended: {reason} ({detail})"),
    }
}

/// A Body panel's motion, in a line.
fn panel_act(act: &Act) -> String {
    match act {
        Act::Joint { joint, deg } => format!("joint {joint} to {deg:.1} deg"),
        Act::Limp { joints, free } => format!(
            "{} {}",
            if *free {
                "torque off for"
            } else {
                "torque back on for"
            },
            joints.join(", ")
        ),
        _ => String::new(),
    }
}

/// A Body panel's edit, in a line.
fn body_edit(edit: &super::BodyEdit) -> String {
    use super::BodyEdit;
    match edit {
        BodyEdit::Captured { pose, joints } => {
            format!("pose {pose} captured ({} joints)", joints.len())
        }
        BodyEdit::Previewed { gesture } => format!("gesture {gesture} previewed on the simulator"),
        BodyEdit::Installed { poses, gestures } => format!(
            "body edited: poses {}; gestures {}",
            poses.join(", "),
            gestures.join(", ")
        ),
        BodyEdit::Saved { file, .. } => format!("body saved to {file}"),
    }
}
