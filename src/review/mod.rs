//! Reviewing a recorded session: the console's view at any moment, reconstructed from the timeline alone.
//!
//! Opening a session replays it once and keeps a checkpoint of the view every [`CHECKPOINT_EVERY`] events;
//! moving the cursor starts from the nearest checkpoint before it and replays at most that many events. No
//! egui here: the review window draws the [`Snapshot`] this gives, with the live console's panels.

pub mod analysis;
pub mod arms;
pub mod figures;
pub mod report;
mod warnings;

use std::path::{Path, PathBuf};

use crate::game::Phase;
use crate::timeline::notes::{NotesError, ReviewNote, SideNotes};
use crate::timeline::{Act, Event, EventKind, OperatorAction, ReadError, Recording, read_timeline};
use crate::view::{NextView, Snapshot, accumulate};

/// Why a session could not be opened for review.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    #[error(transparent)]
    Timeline(#[from] ReadError),
    #[error(transparent)]
    Notes(#[from] NotesError),
}

/// Events between two checkpoints.
pub const CHECKPOINT_EVERY: usize = 128;

/// What an event is, for the timeline bar's colours and the step buttons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Guess,
    Press,
    Speech,
    Motion,
    Operator,
    Deviation,
    Note,
    Problem,
    Other,
}

impl Mark {
    pub fn of(kind: &EventKind) -> Self {
        match kind {
            EventKind::Decision(_) | EventKind::Trial(_) => Mark::Guess,
            EventKind::Feedback { .. } => Mark::Press,
            EventKind::Act(Act::Say { .. } | Act::Sound { .. } | Act::Beep | Act::Silence)
            | EventKind::Clip { .. } => Mark::Speech,
            EventKind::Act(_) => Mark::Motion,
            EventKind::Operator(_) => Mark::Operator,
            EventKind::Deviation { .. }
            | EventKind::Undone { .. }
            | EventKind::Warning { .. }
            | EventKind::Stopped { .. }
            | EventKind::Refused { .. } => Mark::Deviation,
            EventKind::Note { .. } | EventKind::Bookmark { .. } => Mark::Note,
            EventKind::ProblemStarted { .. } | EventKind::ProblemEnded(_) => Mark::Problem,
            _ => Mark::Other,
        }
    }
}

/// What undoing a trial restores: its location, the row before it, and the last update before it.
type TrialUndo = (usize, Vec<f64>, Option<(usize, usize)>);

/// The view being rebuilt while replaying.
#[derive(Debug, Clone)]
struct Replay {
    view: Snapshot,
    /// For each trial applied (and not undone): its location, the row before it, the last update before it.
    undo: Vec<TrialUndo>,
}

/// One session opened for review.
pub struct Review {
    pub recording: Recording,
    /// The time of each event (µs), in order.
    pub times: Vec<u64>,
    pub marks: Vec<Mark>,
    /// Indices of the trial events, in order.
    pub trials: Vec<usize>,
    /// The view after events [..i * CHECKPOINT_EVERY].
    checkpoints: Vec<Replay>,
    pub notes: SideNotes,
    /// Why it is incomplete (no `Ended` event, unreadable lines), or empty.
    pub incomplete: Vec<String>,
}

impl Review {
    pub fn open(path: &Path) -> Result<Self, ReviewError> {
        let recording = read_timeline(path)?;
        let notes = SideNotes::load(&SideNotes::path_for(path))?;
        Ok(Self::new(recording, notes))
    }

    pub fn new(recording: Recording, notes: SideNotes) -> Self {
        let times: Vec<u64> = recording.events.iter().map(|e| e.t_us).collect();
        let marks = recording.events.iter().map(|e| Mark::of(&e.kind)).collect();
        let trials = recording
            .events
            .iter()
            .enumerate()
            .filter(|(_, e)| matches!(e.kind, EventKind::Trial(_)))
            .map(|(i, _)| i)
            .collect();
        let cfg = &recording.header.config;
        let mut replay = Replay {
            view: Snapshot::for_config(cfg, &recording.path.display().to_string()),
            undo: Vec::new(),
        };
        replay.view.q = vec![vec![0.0; cfg.toys.len()]; cfg.locations];
        replay.view.p = vec![1.0 / cfg.toys.len().max(1) as f64; cfg.toys.len()];
        replay.view.entropy_bits = replay.view.max_entropy_bits;
        replay.view.state = Phase::NotStarted;
        replay.view.round = 1;
        let mut checkpoints = Vec::with_capacity(recording.events.len() / CHECKPOINT_EVERY + 1);
        for (i, e) in recording.events.iter().enumerate() {
            if i % CHECKPOINT_EVERY == 0 {
                checkpoints.push(replay.clone());
            }
            apply(&mut replay, e, &recording);
        }
        let mut incomplete = Vec::new();
        if !recording.is_complete() {
            incomplete.push(
                "this session has no end: the program stopped before it finished (a crash, a power cut); \
                 it shows everything recorded up to then"
                    .to_string(),
            );
        }
        incomplete.extend(recording.warnings.iter().cloned());
        Self {
            recording,
            times,
            marks,
            trials,
            checkpoints,
            notes,
            incomplete,
        }
    }

    pub fn path(&self) -> &Path {
        &self.recording.path
    }

    /// The session's length (the last event's time), µs.
    pub fn duration_us(&self) -> u64 {
        self.times.last().copied().unwrap_or(0)
    }

    /// How many events happened at or before `t_us`.
    pub fn events_until(&self, t_us: u64) -> usize {
        self.times.partition_point(|&t| t <= t_us)
    }

    /// The console's view as it was at `t_us` (after every event at or before it).
    pub fn view_at(&self, t_us: u64) -> Snapshot {
        let n = self.events_until(t_us);
        // the last checkpoint at or before event n (a session of exactly k * CHECKPOINT_EVERY events has
        // none at its very end)
        let k = (n / CHECKPOINT_EVERY).min(self.checkpoints.len().saturating_sub(1));
        let Some(start) = self.checkpoints.get(k) else {
            return Snapshot::default();
        };
        let mut replay = start.clone();
        let from = k * CHECKPOINT_EVERY;
        for e in &self.recording.events[from..n] {
            apply(&mut replay, e, &self.recording);
        }
        replay.view.finished = n == self.times.len() && self.recording.is_complete();
        replay.view
    }

    /// The time of the next event after `t_us` (or of the next one of `mark`), if any.
    pub fn next_event(&self, t_us: u64, mark: Option<Mark>) -> Option<u64> {
        let from = self.events_until(t_us);
        (from..self.times.len())
            .find(|&i| mark.is_none_or(|m| self.marks[i] == m))
            .map(|i| self.times[i])
    }

    /// The time of the last event before `t_us` (or of the last one of `mark`), if any.
    pub fn previous_event(&self, t_us: u64, mark: Option<Mark>) -> Option<u64> {
        let before = self.times.partition_point(|&t| t < t_us);
        (0..before)
            .rev()
            .find(|&i| mark.is_none_or(|m| self.marks[i] == m))
            .map(|i| self.times[i])
    }

    /// The time of the next (or previous) trial's end.
    pub fn next_trial(&self, t_us: u64) -> Option<u64> {
        self.trials
            .iter()
            .map(|&i| self.times[i])
            .find(|&t| t > t_us)
    }

    pub fn previous_trial(&self, t_us: u64) -> Option<u64> {
        self.trials
            .iter()
            .rev()
            .map(|&i| self.times[i])
            .find(|&t| t < t_us)
    }

    /// Adds a note (or bookmark) at `t_us` to the side file; the recording itself is never touched.
    pub fn add_note(&mut self, t_us: u64, text: &str, bookmark: bool) -> Result<(), NotesError> {
        let path = SideNotes::path_for(self.path());
        self.notes.add(
            &path,
            ReviewNote {
                t_us,
                bookmark,
                text: text.to_string(),
            },
        )
    }

    /// The side file of this session's review notes.
    pub fn notes_path(&self) -> PathBuf {
        SideNotes::path_for(self.path())
    }
}

fn toy_index(rec: &Recording, name: &str) -> Option<usize> {
    rec.header.config.toy_index(name)
}

fn apply(r: &mut Replay, e: &Event, rec: &Recording) {
    let cfg = &rec.header.config;
    accumulate(&mut r.view, e);
    let v = &mut r.view;
    match &e.kind {
        EventKind::Started => v.state = Phase::Started,
        EventKind::Placement { toys, .. } => {
            v.placement = toys.iter().map(|t| cfg.toy_index(t)).collect();
        }
        EventKind::RoundStarted { round } => v.round = *round,
        EventKind::ProblemStarted {
            round,
            problem,
            location,
        } => {
            v.round = *round;
            v.problem = *problem;
            v.location = (*location as usize).saturating_sub(1);
            v.trial = 0;
        }
        EventKind::Decision(d) => {
            let location = (d.location as usize).saturating_sub(1);
            v.location = location;
            v.round = d.round;
            v.problem = d.problem;
            v.trial = d.trial;
            if let Some(row) = v.q.get_mut(location) {
                row.clone_from(&d.q);
            }
            v.p.clone_from(&d.p);
            v.entropy_bits = d.entropy_bits;
            v.speech.level_index = cfg.speech.level_index(d.entropy_bits);
            let toy = toy_index(rec, &d.guess).unwrap_or(0);
            let sentence =
                crate::config::sentence_text(&cfg.speech.guess_sentence(d.entropy_bits, &d.guess));
            v.next = Some(NextView {
                location,
                toy,
                proposed: toy_index(rec, &d.proposed).unwrap_or(toy),
                overridden: d.overridden,
                sentence,
                awaiting_go: false,
            });
            v.state = Phase::Deciding;
        }
        EventKind::Act(Act::Point { .. }) => v.state = Phase::Pointing,
        EventKind::Act(Act::Say { sentence, .. }) => {
            if sentence.iter().any(|u| u.key.starts_with("question_")) {
                if let Some(n) = v.next.as_mut() {
                    n.sentence = crate::config::sentence_text(sentence);
                }
                v.state = Phase::Asking;
            } else {
                v.state = Phase::Speaking;
            }
        }
        EventKind::AwaitFeedback { .. } => v.state = Phase::AwaitingFeedback,
        EventKind::Trial(t) => {
            let location = (t.location as usize).saturating_sub(1);
            let before = v.q.get(location).cloned().unwrap_or_default();
            r.undo.push((location, before, v.last_update));
            if let Some(row) = v.q.get_mut(location) {
                row.clone_from(&t.q_after);
            }
            v.last_update = toy_index(rec, &t.guess).map(|toy| (location, toy));
            // the choice at this location as it stands after the update, as the live console shows it
            let mut learner = crate::learner::Learner::new(cfg.learner, 1, cfg.toys.len());
            if t.q_after.len() == cfg.toys.len() {
                learner.set_q_row(0, &t.q_after);
                v.p = learner.policy(0, learner.all_actions());
                v.entropy_bits = learner.entropy_bits(0, learner.all_actions());
                v.speech.level_index = cfg.speech.level_index(v.entropy_bits);
            }
            v.total_trials += 1;
            v.state = Phase::Reacting;
        }
        EventKind::Undone { .. } => {
            if let Some((location, before, last)) = r.undo.pop() {
                if let Some(row) = v.q.get_mut(location) {
                    *row = before;
                }
                v.last_update = last;
                v.total_trials = v.total_trials.saturating_sub(1);
            }
        }
        EventKind::Paused => {
            v.paused = true;
            v.state = Phase::Paused;
        }
        EventKind::Resumed => v.paused = false,
        EventKind::Stopped { .. } => {
            v.paused = true;
            v.state = Phase::Stopped;
        }
        EventKind::Operator(OperatorAction::Supervision(s)) => v.supervision = *s,
        EventKind::AwaitSwap => v.state = Phase::AwaitingSwap,
        EventKind::Ended { .. } => {
            v.state = Phase::Finished;
            v.next = None;
        }
        _ => {}
    }
}

/// Sessions played by simulated children in memory, for the tests of the review and the analysis.
#[cfg(test)]
pub(crate) mod testing {
    use std::path::PathBuf;

    use crate::config::Config;
    use crate::run::driver::{self, SimulatedChildren, VirtualClock};
    use crate::session::Session;
    use crate::session::parts::{SilentVoice, TimingOnlyBody};
    use crate::timeline::{
        FORMAT_NAME, FORMAT_VERSION, Header, Recording, SessionMeta, SharedRecorder,
    };

    /// A whole session of the default game with seed `seed`, recorded in the condition `condition`.
    pub fn recorded_in(seed: u64, condition: &str) -> Recording {
        let config = Config::default();
        let recorder = SharedRecorder::default();
        let mut session = Session::new(
            config.clone(),
            seed,
            None,
            Box::new(recorder.clone()),
            Box::new(TimingOnlyBody::new(&config)),
            Box::new(SilentVoice::new(&config)),
        );
        let mut children = SimulatedChildren::new(&config, seed, 0);
        if let Err(e) = driver::run(&mut session, &mut VirtualClock::default(), &mut children) {
            panic!("the simulated session failed: {e}");
        }
        let id = if condition.is_empty() {
            "s".to_string()
        } else {
            format!("{condition}-{seed}")
        };
        Recording {
            path: PathBuf::from(if condition.is_empty() {
                "memory.ron".to_string()
            } else {
                format!("{id}.ron")
            }),
            header: Header {
                format: FORMAT_NAME.into(),
                version: FORMAT_VERSION,
                session_id: id,
                started_wall: String::new(),
                seed,
                software: String::new(),
                meta: SessionMeta {
                    condition: condition.into(),
                    ..Default::default()
                },
                config,
                study: None,
            },
            events: recorder.events(),
            warnings: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorded(seed: u64) -> Recording {
        testing::recorded_in(seed, "")
    }

    #[test]
    fn the_view_at_each_trial_holds_the_q_values_recorded_with_it() {
        let rec = recorded(4);
        let review = Review::new(rec.clone(), SideNotes::default());
        assert!(review.incomplete.is_empty());
        assert!(
            review.trials.len() > CHECKPOINT_EVERY / 20,
            "a session long enough to cross checkpoints"
        );
        for &i in &review.trials {
            let EventKind::Trial(t) = &rec.events[i].kind else {
                unreachable!()
            };
            let v = review.view_at(rec.events[i].t_us);
            assert_eq!(v.q[t.location as usize - 1], t.q_after, "trial {}", t.trial);
            assert_eq!(v.problem, t.problem);
            assert_eq!(v.trial, t.trial);
        }
        let end = review.view_at(u64::MAX);
        assert!(end.finished);
        assert_eq!(end.total_trials as usize, review.trials.len());
        assert_eq!(end.entropy_history.len(), review.trials.len());
        // before anything happened: a flat table
        let start = review.view_at(0);
        assert!(start.q.iter().flatten().all(|q| *q == 0.0));
        assert_eq!(start.total_trials, 0);
    }

    #[test]
    fn a_view_from_a_checkpoint_is_the_view_of_a_full_replay() {
        let rec = recorded(9);
        let review = Review::new(rec.clone(), SideNotes::default());
        for n in [
            0usize,
            1,
            CHECKPOINT_EVERY - 1,
            CHECKPOINT_EVERY,
            CHECKPOINT_EVERY + 7,
            rec.events.len(),
        ] {
            let n = n.min(rec.events.len());
            let t = if n == 0 { 0 } else { rec.events[n - 1].t_us };
            // events sharing a time are shown together
            let together = review.events_until(t);
            let mut shared = rec.clone();
            shared.events.truncate(together);
            let expected = Review::new(shared, SideNotes::default()).view_at(u64::MAX);
            let got = review.view_at(t);
            assert_eq!(got.q, expected.q, "after {n} events");
            assert_eq!(got.entropy_history, expected.entropy_history);
            assert_eq!(got.presses_total, expected.presses_total);
            assert_eq!(got.state, expected.state);
        }
    }

    #[test]
    fn a_session_of_a_whole_number_of_checkpoints_shows_its_end() {
        let mut rec = recorded(6);
        assert!(rec.events.len() > 2 * CHECKPOINT_EVERY);
        rec.events.truncate(2 * CHECKPOINT_EVERY);
        let last = rec.events.iter().rev().find_map(|e| match &e.kind {
            EventKind::Trial(t) => Some(t.clone()),
            _ => None,
        });
        let review = Review::new(rec, SideNotes::default());
        let end = review.view_at(u64::MAX);
        let t = last.unwrap();
        assert_eq!(end.q[t.location as usize - 1], t.q_after);
        assert_eq!(end.total_trials as usize, review.trials.len());
    }

    #[test]
    fn stepping_by_event_and_by_trial() {
        let review = Review::new(recorded(2), SideNotes::default());
        let first = review.next_trial(0).unwrap();
        let second = review.next_trial(first).unwrap();
        assert!(second > first);
        assert_eq!(review.previous_trial(second), Some(first));
        let after = review.next_event(first, None).unwrap();
        assert!(after > first);
        assert_eq!(
            review.previous_event(after, None).map(|t| t <= first),
            Some(true)
        );
        assert_eq!(review.next_trial(review.duration_us()), None);
        let press = review.next_event(0, Some(Mark::Press)).unwrap();
        assert!(press <= first);
    }

    #[test]
    fn an_undone_press_is_undone_in_the_view() {
        let mut rec = recorded(5);
        let i = rec
            .events
            .iter()
            .position(|e| matches!(e.kind, EventKind::Trial(_)))
            .unwrap();
        let EventKind::Trial(t) = rec.events[i].kind.clone() else {
            unreachable!()
        };
        let at = rec.events[i].t_us;
        rec.events.insert(
            i + 1,
            Event {
                t_us: at,
                kind: EventKind::Undone {
                    problem: t.problem,
                    trial: t.trial,
                },
            },
        );
        let review = Review::new(rec, SideNotes::default());
        let v = review.view_at(at);
        assert!(v.q[t.location as usize - 1].iter().all(|q| *q == 0.0));
        assert_eq!(v.total_trials, 0);
        assert!(v.entropy_history.is_empty());
    }

    #[test]
    fn a_cut_off_session_says_it_is_incomplete() {
        let mut rec = recorded(3);
        rec.events.truncate(rec.events.len() / 2);
        let review = Review::new(rec, SideNotes::default());
        assert_eq!(review.incomplete.len(), 1);
        assert!(review.incomplete[0].contains("no end"));
        assert!(!review.view_at(u64::MAX).finished);
    }
}
