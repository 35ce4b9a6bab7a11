//! Exports of recorded sessions. The trials CSV is a contract: header and these columns in this order,
//! `session,round,problem,location,trial,true_toy,guess,overridden,feedback,entropy_bits,p_guess,phrase,` then
//! `q_<toy>` per configured toy (the location's Q values after the trial's update).

use std::io::Write;
use std::path::PathBuf;

use crate::timeline::Recording;
use crate::timeline::notes::{ReviewNote, SideNotes};

/// The fixed columns before the `q_<toy>` ones.
pub const TRIAL_COLUMNS: [&str; 12] = [
    "session",
    "round",
    "problem",
    "location",
    "trial",
    "true_toy",
    "guess",
    "overridden",
    "feedback",
    "entropy_bits",
    "p_guess",
    "phrase",
];

/// Why an export could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("no recording to export")]
    Nothing,
    #[error("{} has other toys than {}: export them separately", other.display(), first.display())]
    OtherToys { other: PathBuf, first: PathBuf },
    #[error(transparent)]
    Csv(#[from] csv::Error),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Notes(#[from] super::notes::NotesError),
}

/// Writes one row per trial of the recordings. All recordings must have the same toys.
pub fn write_trials_csv<W: Write>(out: W, recordings: &[Recording]) -> Result<(), ExportError> {
    let Some(first) = recordings.first() else {
        return Err(ExportError::Nothing);
    };
    let toys = &first.header.config.toys;
    if let Some(other) = recordings.iter().find(|r| &r.header.config.toys != toys) {
        return Err(ExportError::OtherToys {
            other: other.path.clone(),
            first: first.path.clone(),
        });
    }
    let mut w = csv::Writer::from_writer(out);
    let mut header: Vec<String> = TRIAL_COLUMNS
        .iter()
        .map(std::string::ToString::to_string)
        .collect();
    header.extend(toys.iter().map(|t| format!("q_{t}")));
    w.write_record(&header)?;
    for rec in recordings {
        for t in rec.trials() {
            let mut row = vec![
                rec.session_id().to_string(),
                (t.round).to_string(),
                t.problem.to_string(),
                t.location.to_string(),
                t.trial.to_string(),
                t.true_toy.clone().unwrap_or_default(),
                t.guess.clone(),
                t.overridden.to_string(),
                t.feedback.sign().to_string(),
                format!("{:.6}", t.entropy_bits),
                format!("{:.6}", t.p_guess),
                t.phrase.clone(),
            ];
            row.extend(t.q_after.iter().map(|q| format!("{q:.6}")));
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    Ok(())
}

/// The columns of the ELAN export, in order.
pub const ELAN_COLUMNS: [&str; 4] = ["tier", "begin", "end", "annotation"];

/// One annotation of the ELAN export.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    pub tier: &'static str,
    pub begin_us: u64,
    pub end_us: u64,
    pub text: String,
}

/// How long an instant (a press, an operator action, a note) lasts on its tier, so that ELAN shows it.
const INSTANT_US: u64 = 200_000;

/// A session's events as annotations on tiers: what Kaspar says (each clip), where it points, each guess
/// (from the decision to the press), the presses, each problem, operator actions, notes and bookmarks (with
/// the `review` ones of the side file), and warnings. Times are from the session's start.
pub fn annotations(rec: &Recording, review: &[ReviewNote]) -> Vec<Annotation> {
    let end_of_session = rec.events.last().map_or(0, |e| e.t_us);
    let mut tiers = Tiers::default();
    for e in rec.effective_events() {
        if !tiers.kaspar(e.t_us, &e.kind) {
            tiers.game(e.t_us, &e.kind);
        }
    }
    let Tiers {
        mut out, problem, ..
    } = tiers;
    // a problem or an action the session never finished (a crash) lasts to the end of the recording
    if let Some((begin, p, location)) = problem {
        out.push(Annotation {
            tier: "Problem",
            begin_us: begin,
            end_us: end_of_session.max(begin + 1),
            text: format!("problem {p} at location {location}, cut off"),
        });
    }
    for n in review {
        let tier = if n.bookmark {
            "Review bookmarks"
        } else {
            "Review notes"
        };
        out.push(Tiers::instant(tier, n.t_us, n.text.clone()));
    }
    out.sort_by_key(|a| (a.begin_us, a.tier));
    out
}

/// Writes a session's events and the notes of its side file (`X.notes.ron`) for ELAN, as [`write_elan`] does.
/// Returns the warnings for the notes' lines that could not be read (they are not written, and are said).
pub fn write_elan_with_notes<W: Write>(
    out: W,
    rec: &Recording,
) -> Result<Vec<String>, ExportError> {
    let notes = SideNotes::load(&SideNotes::path_for(&rec.path))?;
    write_elan(out, &annotations(rec, &notes.notes))?;
    Ok(notes.warnings)
}

/// Writes a session's annotations as the tab-delimited text ELAN imports (File > Import > CSV / Tab-delimited
/// Text): a header line, then `tier`, `begin` and `end` in seconds with milliseconds, and the annotation.
pub fn write_elan<W: Write>(mut out: W, annotations: &[Annotation]) -> Result<(), ExportError> {
    writeln!(out, "{}", ELAN_COLUMNS.join("\t"))?;
    for a in annotations {
        let clean: String = a
            .text
            .chars()
            .map(|c| {
                if c == '\t' || c == '\n' || c == '\r' {
                    ' '
                } else {
                    c
                }
            })
            .collect();
        writeln!(
            out,
            "{}\t{:.3}\t{:.3}\t{}",
            a.tier,
            a.begin_us as f64 / 1e6,
            a.end_us as f64 / 1e6,
            clean
        )?;
    }
    Ok(())
}

/// The annotations so far, and what is still open: Kaspar's acts by id (begin, tier, text), the phrases'
/// texts by key, the guess waiting for its press, the problem under way.
#[derive(Default)]
struct Tiers {
    out: Vec<Annotation>,
    open_acts: std::collections::HashMap<u64, (u64, &'static str, String)>,
    texts: std::collections::HashMap<String, String>,
    guess: Option<(u64, String)>,
    problem: Option<(u64, u32, u32)>,
}

impl Tiers {
    fn instant(tier: &'static str, t: u64, text: String) -> Annotation {
        Annotation {
            tier,
            begin_us: t,
            end_us: t + INSTANT_US,
            text,
        }
    }

    /// What Kaspar says, points at and does; false for every other event.
    fn kaspar(&mut self, t: u64, kind: &crate::timeline::EventKind) -> bool {
        use crate::timeline::{Act, EventKind};
        match kind {
            EventKind::Act(Act::Say { id, sentence }) => {
                for u in sentence {
                    self.texts.insert(u.key.clone(), u.text.clone());
                }
                self.open_acts.insert(
                    *id,
                    (t, "Kaspar says", crate::config::sentence_text(sentence)),
                );
            }
            EventKind::Act(Act::Sound { id, key }) => {
                self.open_acts
                    .insert(*id, (t, "Kaspar says", format!("({key})")));
            }
            EventKind::Clip {
                id,
                key,
                begin_us,
                end_us,
                ..
            } => {
                // clips replace the whole-sentence span of their act
                self.open_acts.remove(id);
                let text = self
                    .texts
                    .get(key)
                    .cloned()
                    .unwrap_or_else(|| format!("({key})"));
                self.out.push(Annotation {
                    tier: "Kaspar says",
                    begin_us: *begin_us,
                    end_us: *end_us,
                    text,
                });
            }
            EventKind::Act(Act::Point { id, location }) => {
                self.open_acts
                    .insert(*id, (t, "Kaspar points", format!("location {location}")));
            }
            EventKind::Act(Act::Gesture { name }) => {
                self.out
                    .push(Self::instant("Kaspar moves", t, name.clone()));
            }
            EventKind::Act(Act::Beep) => self.out.push(Self::instant("Beep", t, "beep".into())),
            EventKind::ActDone { id } => {
                if let Some((begin, tier, text)) = self.open_acts.remove(id) {
                    self.out.push(Annotation {
                        tier,
                        begin_us: begin,
                        end_us: t.max(begin + 1),
                        text,
                    });
                }
            }
            _ => return false,
        }
        true
    }

    /// The game's events, the operator's and the researcher's.
    fn game(&mut self, t: u64, kind: &crate::timeline::EventKind) {
        use crate::timeline::EventKind;
        match kind {
            EventKind::Decision(d) => {
                self.guess = Some((
                    t,
                    format!(
                        "location {}, trial {}: {} ({:.2} bits{})",
                        d.location,
                        d.trial,
                        d.guess,
                        d.entropy_bits,
                        if d.overridden { ", overridden" } else { "" }
                    ),
                ));
            }
            EventKind::Trial(tr) => {
                if let Some((begin, text)) = self.guess.take() {
                    let fb = tr.feedback.word();
                    self.out.push(Annotation {
                        tier: "Guess",
                        begin_us: begin,
                        end_us: t.max(begin + 1),
                        text: format!("{text}: {fb}"),
                    });
                }
            }
            EventKind::Feedback { .. } => self.out.push(Self::instant(
                "Press",
                t,
                crate::timeline::describe::describe(kind),
            )),
            EventKind::ProblemStarted {
                problem: p,
                location,
                ..
            } => self.problem = Some((t, *p, *location)),
            EventKind::ProblemEnded(p) => {
                if let Some((begin, _, location)) = self.problem.take() {
                    let what = match (&p.toy, p.solved) {
                        (Some(toy), true) => format!("solved: {toy}"),
                        _ => "unsolved".into(),
                    };
                    self.out.push(Annotation {
                        tier: "Problem",
                        begin_us: begin,
                        end_us: t.max(begin + 1),
                        text: format!(
                            "problem {} at location {location}, {what}, {} trials",
                            p.problem, p.trials
                        ),
                    });
                }
            }
            EventKind::Operator(a) => self
                .out
                .push(Self::instant("Operator", t, format!("{a:?}"))),
            EventKind::Note { text } => self.out.push(Self::instant("Notes", t, text.clone())),
            EventKind::Bookmark { label } => {
                self.out.push(Self::instant("Bookmarks", t, label.clone()));
            }
            EventKind::Warning { part, message } => {
                self.out
                    .push(Self::instant("Warnings", t, format!("{part}: {message}")));
            }
            EventKind::Deviation { what } => {
                self.out.push(Self::instant("Warnings", t, what.clone()));
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_to_export_is_said_so_and_nothing_written() {
        let mut out = Vec::new();
        assert!(matches!(
            write_trials_csv(&mut out, &[]),
            Err(ExportError::Nothing)
        ));
        assert!(out.is_empty());
    }
}
