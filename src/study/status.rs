//! A study's progress, read from its recordings (never stored, so it cannot disagree with them): each
//! group's sessions and how they ended, whether its questionnaires before and after are complete, its
//! state, the counts per arm and condition, and the next group to run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{Study, StudyDir};
use crate::questionnaire::{Phase, Questionnaire};
use crate::timeline::answers::Answers;
use crate::timeline::{EventKind, Recording};

/// Where a group is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum GroupState {
    /// No session yet.
    #[serde(rename = "to run")]
    ToRun,
    /// A session of it is being recorded now.
    #[serde(rename = "running")]
    Running,
    /// A session that ended normally and is not excluded.
    #[serde(rename = "done")]
    Done,
    /// Its only sessions (not excluded) ended abnormally (killed, crashed, interrupted) or before the game's
    /// end.
    #[serde(rename = "incomplete")]
    Incomplete,
    /// Every session it has is excluded.
    #[serde(rename = "excluded")]
    Excluded,
}

impl GroupState {
    pub fn as_str(self) -> &'static str {
        match self {
            GroupState::ToRun => "to run",
            GroupState::Running => "running",
            GroupState::Done => "done",
            GroupState::Incomplete => "incomplete",
            GroupState::Excluded => "excluded",
        }
    }
}

/// One session of a group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionStatus {
    pub id: String,
    /// When it started (RFC 3339, UTC).
    pub date: String,
    /// How it ended: the recorded reason (`normal`, `interrupted`, ...), or `no end recorded` when the
    /// program was killed or lost its power.
    pub ended: String,
    /// Whether every problem of the game ended (a session the operator closed early did not).
    pub game_finished: bool,
    /// Whether it is being recorded now (its writer still holds the file).
    pub running: bool,
    /// Why it is excluded, when it is.
    pub excluded: Option<String>,
    #[serde(skip)]
    pub path: PathBuf,
}

impl SessionStatus {
    /// Whether it played the whole game and ended normally.
    pub fn is_done(&self) -> bool {
        self.game_finished && self.ended == crate::timeline::EndReason::Normal.as_str()
    }
}

/// Whether a recording played its whole game: every location's problem ended, in every round (the first and
/// each swap round), an undone press's problem end not counted.
pub fn game_finished(rec: &Recording) -> bool {
    let cfg = &rec.header.config;
    let expected = cfg.locations as u64 * (u64::from(cfg.protocol.swap_rounds) + 1);
    let ended = rec
        .effective_events()
        .iter()
        .filter(|e| matches!(e.kind, EventKind::ProblemEnded(_)))
        .count() as u64;
    expected > 0 && ended >= expected
}

/// One group's progress.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupStatus {
    pub id: String,
    pub condition: String,
    pub arm: String,
    pub state: GroupState,
    pub sessions: Vec<SessionStatus>,
    pub questionnaire_before: bool,
    pub questionnaire_after: bool,
}

/// The groups of one arm and condition, by state.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub groups: usize,
    pub done: usize,
    pub incomplete: usize,
    pub excluded: usize,
    pub to_run: usize,
    pub running: usize,
}

/// A study's progress.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyStatus {
    pub name: String,
    pub groups: Vec<GroupStatus>,
    /// The first group of the roster still to run.
    pub next: Option<String>,
    /// Arm, then condition.
    pub counts: BTreeMap<String, BTreeMap<String, Counts>>,
    /// Recordings in the study's folder that belong to no group of it, and files that could not be read.
    pub warnings: Vec<String>,
}

/// How a recording ended: its `Ended` reason, or that none was recorded.
pub fn ending(rec: &Recording) -> String {
    rec.events
        .iter()
        .rev()
        .find_map(|e| match &e.kind {
            EventKind::Ended { reason, .. } => Some(reason.clone()),
            _ => None,
        })
        .unwrap_or_else(|| "no end recorded".into())
}

/// Whether the answers hold a whole questionnaire for `phase`: at least one child, and every child who
/// answered anything then has an entry (an answer, or "did not answer") for every item asked then.
pub fn questionnaire_complete(q: &Questionnaire, answers: &[&Answers], phase: Phase) -> bool {
    let latest: Vec<&crate::questionnaire::Answer> = answers
        .iter()
        .flat_map(|a| a.latest())
        .filter(|a| a.phase == phase && countable(q, a))
        .collect();
    let mut children: Vec<&str> = latest.iter().map(|a| a.child.as_str()).collect();
    children.sort_unstable();
    children.dedup();
    let items: Vec<&str> = q
        .items
        .iter()
        .filter(|i| i.asked.includes(phase))
        .map(|i| i.key.as_str())
        .collect();
    !children.is_empty()
        && !items.is_empty()
        && children.iter().all(|c| {
            items
                .iter()
                .all(|i| latest.iter().any(|a| a.child == *c && a.item == *i))
        })
}

/// The recordings of a study's folder, each with its answers; and the warnings of reading them.
pub fn recordings(dir: &Path) -> (Vec<(Recording, Answers)>, Vec<String>) {
    let sessions = StudyDir(dir.to_path_buf()).sessions();
    if !sessions.is_dir() {
        return (Vec::new(), Vec::new());
    }
    let (recs, mut warnings) = match crate::timeline::read_sessions(&[sessions]) {
        Ok(r) => r,
        Err(e) => return (Vec::new(), vec![crate::files::chain(&e)]),
    };
    let out = recs
        .into_iter()
        .map(|r| {
            let answers = match Answers::load(&Answers::path_for(&r.path)) {
                Ok(a) => {
                    warnings.extend(a.warnings.iter().cloned());
                    a
                }
                Err(e) => {
                    warnings.push(crate::files::chain(&e));
                    Answers::default()
                }
            };
            (r, answers)
        })
        .collect();
    (out, warnings)
}

/// Whether a recording belongs to `group` of `study`: its header names the study, and its group id is the
/// group's. A session recorded outside the study (no study in its header: a free session, a file copied in)
/// belongs to none of its groups, whatever its group id.
pub fn belongs(rec: &Recording, study: &Study, group: &str) -> bool {
    rec.header.meta.group_id == group
        && rec
            .header
            .study
            .as_ref()
            .is_some_and(|s| s.name == study.name)
}

/// Why a recording in the study's folder belongs to none of its groups, when it does not.
fn stranger(rec: &Recording, study: &Study) -> Option<String> {
    let group = crate::files::excerpt(&rec.header.meta.group_id, 40);
    match &rec.header.study {
        None => Some(format!(
            "recorded outside the study (group {group:?}, no study in its header): not counted"
        )),
        Some(s) if s.name != study.name => Some(format!(
            "a session of study {:?}, not of {:?}: not counted",
            crate::files::excerpt(&s.name, 60),
            study.name
        )),
        Some(_) if study.group(&rec.header.meta.group_id).is_none() => Some(format!(
            "group {group:?} is not in study.ron's roster: not counted"
        )),
        Some(_) => None,
    }
}

/// Whether an answer can be counted against `q`: a pseudonymous child, an item of the questionnaire asked
/// in its phase, and a value the item takes (or no answer).
pub fn countable(q: &Questionnaire, a: &crate::questionnaire::Answer) -> bool {
    crate::questionnaire::is_child_code(&a.child)
        && q.item(&a.item)
            .is_some_and(|i| i.asked.includes(a.phase) && a.value.is_none_or(|v| i.takes(v)))
}

impl Study {
    /// The progress of every group, from the recordings in `dir/sessions` (as [`recordings`] reads them).
    pub fn status(
        &self,
        recordings: &[(Recording, Answers)],
        questionnaire: &Questionnaire,
    ) -> StudyStatus {
        let mut warnings = Vec::new();
        for (r, answers) in recordings {
            let planned = self.group(&r.header.meta.group_id).map(|g| g.arm.as_str());
            if let (Some(s), Some(plan)) = (&r.header.study, planned)
                && s.name == self.name
                && s.arm != plan
            {
                warnings.push(format!(
                    "{}: session {} was played under arm {:?}, but study.ron allocates group {} to {:?}: \
                     the report counts it under the arm it was played under",
                    r.path.display(),
                    r.session_id(),
                    s.arm,
                    r.header.meta.group_id,
                    plan
                ));
            }
            if let Some(why) = stranger(r, self) {
                warnings.push(format!("{}: {why}", r.path.display()));
            }
            warnings.extend(bad_answers(r, answers, questionnaire));
        }
        let groups: Vec<GroupStatus> = self
            .groups
            .iter()
            .map(|g| self.group_status(g, recordings, questionnaire))
            .collect();
        let mut counts: BTreeMap<String, BTreeMap<String, Counts>> = BTreeMap::new();
        // every arm and condition, also those the roster leaves empty
        for arm in &self.arms {
            for g in &self.groups {
                counts
                    .entry(arm.name.clone())
                    .or_default()
                    .entry(g.condition.clone())
                    .or_default();
            }
        }
        for g in &groups {
            let c = counts
                .entry(g.arm.clone())
                .or_default()
                .entry(g.condition.clone())
                .or_default();
            c.groups += 1;
            match g.state {
                GroupState::Done => c.done += 1,
                GroupState::Incomplete => c.incomplete += 1,
                GroupState::Excluded => c.excluded += 1,
                GroupState::ToRun => c.to_run += 1,
                GroupState::Running => c.running += 1,
            }
        }
        StudyStatus {
            name: self.name.clone(),
            next: groups
                .iter()
                .find(|g| g.state == GroupState::ToRun)
                .map(|g| g.id.clone()),
            groups,
            counts,
            warnings,
        }
    }

    fn group_status(
        &self,
        g: &super::Group,
        recordings: &[(Recording, Answers)],
        questionnaire: &Questionnaire,
    ) -> GroupStatus {
        let mine: Vec<&(Recording, Answers)> = recordings
            .iter()
            .filter(|(r, _)| belongs(r, self, &g.id))
            .collect();
        let sessions: Vec<SessionStatus> = mine
            .iter()
            .map(|(r, _)| SessionStatus {
                id: r.session_id().to_string(),
                date: r.header.started_wall.clone(),
                ended: ending(r),
                game_finished: game_finished(r),
                running: crate::timeline::is_being_recorded(&r.path),
                excluded: self.exclusion(r.session_id()).map(|x| x.why.clone()),
                path: r.path.clone(),
            })
            .collect();
        let kept: Vec<&SessionStatus> = sessions.iter().filter(|s| s.excluded.is_none()).collect();
        let state = if kept.iter().any(|s| s.is_done()) {
            GroupState::Done
        } else if kept.iter().any(|s| s.running) {
            GroupState::Running
        } else if !kept.is_empty() {
            GroupState::Incomplete
        } else if !sessions.is_empty() {
            GroupState::Excluded
        } else {
            GroupState::ToRun
        };
        let answers: Vec<&Answers> = mine
            .iter()
            .filter(|(r, _)| self.exclusion(r.session_id()).is_none())
            .map(|(_, a)| a)
            .collect();
        GroupStatus {
            id: g.id.clone(),
            condition: g.condition.clone(),
            arm: g.arm.clone(),
            state,
            sessions,
            questionnaire_before: questionnaire_complete(questionnaire, &answers, Phase::Pre),
            questionnaire_after: questionnaire_complete(questionnaire, &answers, Phase::Post),
        }
    }
}

impl StudyStatus {
    /// The table a terminal shows.
    pub fn to_text(&self) -> String {
        let tick = |b: bool| if b { "yes" } else { "-" };
        let mut out = format!(
            "study {}: {} groups\n\n{:<6} {:<10} {:<12} {:<11} {:<6} {:<6} sessions\n",
            self.name,
            self.groups.len(),
            "group",
            "condition",
            "arm",
            "state",
            "before",
            "after"
        );
        for g in &self.groups {
            let sessions: Vec<String> = g
                .sessions
                .iter()
                .map(|s| {
                    let mut t = if s.running {
                        format!("{} (running now)", s.id)
                    } else if s.game_finished
                        || s.ended != crate::timeline::EndReason::Normal.as_str()
                    {
                        format!("{} ({})", s.id, s.ended)
                    } else {
                        format!("{} (ended before the game's end)", s.id)
                    };
                    if let Some(why) = &s.excluded {
                        t.push_str(&format!(" excluded: {why}"));
                    }
                    t
                })
                .collect();
            out.push_str(&format!(
                "{:<6} {:<10} {:<12} {:<11} {:<6} {:<6} {}\n",
                g.id,
                g.condition,
                g.arm,
                g.state.as_str(),
                tick(g.questionnaire_before),
                tick(g.questionnaire_after),
                sessions.join(", ")
            ));
        }
        out.push_str("\narm          condition  groups done running incomplete excluded to run\n");
        for (arm, by) in &self.counts {
            for (condition, c) in by {
                out.push_str(&format!(
                    "{arm:<12} {condition:<10} {:>6} {:>4} {:>7} {:>10} {:>8} {:>6}\n",
                    c.groups, c.done, c.running, c.incomplete, c.excluded, c.to_run
                ));
            }
        }
        out.push_str(&match &self.next {
            Some(n) => format!("\nnext group: {n}\n"),
            None => "\nnext group: none, every group has been run\n".into(),
        });
        for w in &self.warnings {
            out.push_str(&format!("warning: {w}\n"));
        }
        out
    }
}

/// The answers beside `rec` that cannot be counted (a child code that is not one, an item the questionnaire
/// does not ask then, a value the item does not take), one warning each.
fn bad_answers(rec: &Recording, answers: &Answers, q: &Questionnaire) -> Vec<String> {
    answers
        .latest()
        .into_iter()
        .filter(|a| !countable(q, a))
        .map(|a| {
            format!(
                "{}: the answer of {:?} to {:?} ({:?}, {:?}) is not one the questionnaire takes: not counted",
                Answers::path_for(&rec.path).display(),
                crate::files::excerpt(&a.child, 20),
                crate::files::excerpt(&a.item, 40),
                a.phase,
                a.value
            )
        })
        .collect()
}
