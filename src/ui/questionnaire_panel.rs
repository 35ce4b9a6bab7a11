//! The Questionnaire panel's state in the console: the questionnaire asked, the group's children's codes as
//! typed, the panel while it is open, the recording of the last session (for its answers after playing),
//! and what went wrong with the answers outside the panel.

use std::path::{Path, PathBuf};

use eframe::egui;

use super::questionnaire::{Entry, UNSTARTED, entry_ui, move_unstarted};
use crate::questionnaire::{Phase, Questionnaire};
use crate::timeline::answers::Answers;

#[derive(Default)]
pub struct QuestionnairePanel {
    /// The children's questionnaire (default: the paper's items).
    pub questionnaire: Questionnaire,
    /// The group's children's codes, as typed ("C1 C2 C3").
    pub children: String,
    /// The panel, while it is open.
    pub entry: Option<Entry>,
    /// The recording of the last session, for its questionnaire after it ended.
    pub last_session: Option<PathBuf>,
    /// What went wrong with the answers outside the panel (shown in the controls).
    notice: Option<String>,
}

impl QuestionnairePanel {
    pub fn is_open(&self) -> bool {
        self.entry.is_some()
    }

    pub fn notice(&self) -> Option<&str> {
        self.notice.as_deref()
    }

    /// Opens the panel: before playing (the answers wait for the next session's recording, in
    /// `sessions_dir`) or after (beside the recording `timeline` of the running or the last session).
    pub fn open(&mut self, phase: Phase, sessions_dir: &Path, timeline: Option<&Path>) {
        let path = match phase {
            Phase::Pre => sessions_dir.join(UNSTARTED),
            Phase::Post => match timeline.or(self.last_session.as_deref()) {
                Some(t) => Answers::path_for(t),
                None => return,
            },
        };
        let entry = Entry::open(phase, path);
        if self.children.trim().is_empty() {
            // the codes come back from the answers already kept (before playing, for after)
            let mut known = entry.children_answered();
            if known.is_empty()
                && let Some(t) = &self.last_session
                && phase == Phase::Post
            {
                known = Entry::open(phase, Answers::path_for(t)).children_answered();
            }
            self.children = known.join(" ");
        }
        self.entry = Some(entry);
    }

    /// A session started, recorded in `timeline`: the answers given before playing move beside its
    /// recording, and a panel open before playing closes.
    pub fn session_started(&mut self, sessions_dir: &Path, timeline: &Path) {
        if let Err(e) = move_unstarted(sessions_dir, timeline) {
            tracing::error!("the answers before playing stay in {UNSTARTED}: {e}");
            self.notice = Some(format!(
                "the answers given before playing could not be moved beside the recording; they stay in {} ({e})",
                sessions_dir.join(UNSTARTED).display()
            ));
        }
        if self.entry.as_ref().is_some_and(|e| e.phase == Phase::Pre) {
            self.entry = None;
        }
        self.last_session = Some(timeline.to_path_buf());
    }

    /// The open panel; it closes when the researcher closes it.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let Some(e) = self.entry.as_mut() else {
            return;
        };
        let mut close = false;
        egui::ScrollArea::vertical().show(ui, |ui| {
            close = entry_ui(ui, e, &self.questionnaire, &mut self.children);
        });
        if close {
            self.entry = None;
        }
    }

    /// The buttons that open the panel: before playing (before a session), and after playing (once a
    /// session has ended, or was ended for a new one).
    pub fn buttons_ui(
        &mut self,
        ui: &mut egui::Ui,
        ended: bool,
        sessions_dir: &Path,
        timeline: Option<&Path>,
    ) {
        if let Some(m) = &self.notice {
            ui.colored_label(egui::Color32::RED, m);
        }
        ui.horizontal_wrapped(|ui| {
            if !ended && ui.button("Questionnaire before playing").clicked() {
                self.open(Phase::Pre, sessions_dir, timeline);
            }
            if (ended || self.last_session.is_some())
                && ui.button("Questionnaire after playing").clicked()
            {
                self.open(Phase::Post, sessions_dir, timeline);
            }
        });
    }
}
