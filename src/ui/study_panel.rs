//! The Study panel: a study's roster as a table (id, condition, arm, state, questionnaires before and
//! after), filterable; selecting a group fills the start form with its id, condition and its arm's settings,
//! locked; changing a setting needs a confirmation and is recorded as a deviation. The progress is read from
//! the study's recordings when the study is opened and after each session, never in a frame.

use std::path::{Path, PathBuf};

use eframe::egui;

use super::{StartForm, SupervisionChoice};
use crate::config::{Config, Preset, SupervisionSetting};
use crate::study::{GroupState, Study, StudyDir, StudyStatus};
use crate::timeline::{StudyInfo, Supervision};

/// An open study: its folder, plan and progress.
#[derive(Debug)]
struct OpenStudy {
    dir: PathBuf,
    plan: Study,
    status: StudyStatus,
}

/// The group the start form is filled from.
#[derive(Debug, Clone)]
pub struct Selection {
    pub group: crate::study::Group,
    /// The configuration its arm gives (over the console's own).
    pub arm_config: Config,
    /// The form as the arm fills it, to tell what the researcher changed.
    pub arm_form: StartForm,
    /// The researcher confirmed changing the arm's settings.
    pub unlocked: bool,
    /// The confirmation is being asked.
    confirming: bool,
}

/// The Study panel's state.
#[derive(Debug, Default)]
pub struct StudyPanel {
    open: Option<OpenStudy>,
    /// File > Open study: the folder typed.
    dialog: Option<String>,
    /// Why the last open or selection failed.
    pub error: Option<String>,
    filter: String,
    pub selected: Option<Selection>,
    /// The questionnaire of a study just opened, for the Questionnaire panel to take.
    questionnaire: Option<crate::questionnaire::Questionnaire>,
    /// The console's own sessions folder, where a session outside the study goes.
    home: Option<PathBuf>,
}

fn supervision_setting(form: &StartForm) -> SupervisionSetting {
    match form.supervision {
        SupervisionChoice::Off => SupervisionSetting::Off,
        SupervisionChoice::WaitForGo => SupervisionSetting::Wait,
        SupervisionChoice::Countdown => SupervisionSetting::Countdown(form.countdown_s),
    }
}

/// The session's supervision as the form has it.
pub fn supervision_of(form: &StartForm) -> Supervision {
    match form.supervision {
        SupervisionChoice::Off => Supervision::Off,
        SupervisionChoice::WaitForGo => Supervision::WaitForGo,
        SupervisionChoice::Countdown => Supervision::Countdown {
            seconds: form.countdown_s,
        },
    }
}

/// The configuration a session starts with: `base`, with the form's learner (its preset's parameters unless
/// `keep_learner`, then the sliders of the study preset) and protocol over it.
pub fn form_config(form: &StartForm, base: &Config, keep_learner: bool) -> Config {
    let mut cfg = base.clone();
    if !keep_learner {
        cfg.learner = form.preset.params();
    }
    if form.preset == Preset::Study {
        cfg.learner.alpha = form.alpha;
        cfg.learner.beta = form.beta;
    }
    cfg.speech.express_uncertainty = form.express_uncertainty;
    cfg.protocol.deduction = form.deduction;
    cfg.protocol.swap_rounds = form.swap_rounds;
    cfg.protocol.teach_pointing = form.teach_pointing;
    cfg
}

impl StudyPanel {
    /// Opens the study in `dir` (its progress read now); `base` is the console's configuration, which the
    /// arms' settings go over.
    pub fn open(&mut self, dir: &Path) -> Result<(), String> {
        let plan = Study::load(dir).map_err(|e| crate::files::chain(&e))?;
        let status = Self::read_status(&plan, dir)?;
        self.questionnaire = Some(
            plan.load_questionnaire(dir)
                .map_err(|e| crate::files::chain(&e))?,
        );
        self.open = Some(OpenStudy {
            dir: dir.to_path_buf(),
            plan,
            status,
        });
        self.selected = None;
        self.dialog = None;
        self.error = None;
        Ok(())
    }

    fn read_status(plan: &Study, dir: &Path) -> Result<StudyStatus, String> {
        let questionnaire = plan
            .load_questionnaire(dir)
            .map_err(|e| crate::files::chain(&e))?;
        let (recordings, warnings) = crate::study::status::recordings(dir);
        let mut status = plan.status(&recordings, &questionnaire);
        status.warnings.splice(0..0, warnings);
        Ok(status)
    }

    /// Where a session outside the study goes: the console's own folder from before the study was opened.
    pub fn home(&self) -> Option<&Path> {
        self.home.as_deref()
    }

    /// Keeps the console's own sessions folder (the first one given: opening another study keeps it).
    pub fn keep_home(&mut self, dir: &Path) {
        if self.home.is_none() {
            self.home = Some(dir.to_path_buf());
        }
    }

    /// The questionnaire of the study opened last, once.
    pub fn take_questionnaire(&mut self) -> Option<crate::questionnaire::Questionnaire> {
        self.questionnaire.take()
    }

    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// The study's name, when one is open.
    pub fn name(&self) -> Option<&str> {
        self.open.as_ref().map(|o| o.plan.name.as_str())
    }

    /// Where the open study's sessions are recorded.
    pub fn sessions_dir(&self) -> Option<PathBuf> {
        self.open
            .as_ref()
            .map(|o| StudyDir(o.dir.clone()).sessions())
    }

    /// The first group still to run.
    pub fn next_group(&self) -> Option<&str> {
        self.open.as_ref()?.status.next.as_deref()
    }

    /// The group the console goes to after the session of group `just_run` (whose recording the last
    /// reading still counts as to run or running): the first group still to run but that one.
    pub fn group_after(&self, just_run: &str) -> Option<&str> {
        self.open
            .as_ref()?
            .status
            .groups
            .iter()
            .find(|g| g.state == GroupState::ToRun && g.id != just_run)
            .map(|g| g.id.as_str())
    }

    /// A group's state as the last reading found it.
    pub fn state_of(&self, id: &str) -> Option<GroupState> {
        let o = self.open.as_ref()?;
        o.status.groups.iter().find(|g| g.id == id).map(|g| g.state)
    }

    /// File > Open study: asks for the folder.
    pub fn ask_folder(&mut self, start: &Path) {
        self.dialog = Some(start.display().to_string());
    }

    pub fn is_asking(&self) -> bool {
        self.dialog.is_some()
    }

    /// Selects group `id`: the form gets its id, condition and its arm's settings, locked.
    pub fn select(&mut self, id: &str, form: &mut StartForm, base: &Config) {
        let Some(o) = &self.open else {
            return;
        };
        let Some(group) = o.plan.group(id).cloned() else {
            self.error = Some(format!("no group {id} in the study"));
            return;
        };
        let arm_config = match o.plan.arm_config(&o.dir, &group.arm, base) {
            Ok(c) => c,
            Err(e) => {
                self.error = Some(format!("arm {}: {e}", group.arm));
                return;
            }
        };
        let settings = o
            .plan
            .arm(&group.arm)
            .map(|a| a.settings.clone())
            .unwrap_or_default();
        form.group_id.clone_from(&group.id);
        form.condition.clone_from(&group.condition);
        form.preset = settings.preset.unwrap_or(Preset::Study);
        form.alpha = arm_config.learner.alpha;
        form.beta = arm_config.learner.beta;
        form.express_uncertainty = arm_config.speech.express_uncertainty;
        form.deduction = arm_config.protocol.deduction;
        form.swap_rounds = arm_config.protocol.swap_rounds;
        form.teach_pointing = arm_config.protocol.teach_pointing;
        match settings.supervision.unwrap_or(SupervisionSetting::Off) {
            SupervisionSetting::Off => form.supervision = SupervisionChoice::Off,
            SupervisionSetting::Wait => form.supervision = SupervisionChoice::WaitForGo,
            SupervisionSetting::Countdown(s) => {
                form.supervision = SupervisionChoice::Countdown;
                form.countdown_s = s;
            }
        }
        self.error = None;
        self.selected = Some(Selection {
            group,
            arm_config,
            arm_form: form.clone(),
            unlocked: false,
            confirming: false,
        });
    }

    /// After a session: the progress read again, and the next group selected.
    pub fn after_session(&mut self, form: &mut StartForm, base: &Config) {
        let Some(o) = &mut self.open else {
            return;
        };
        match Self::read_status(&o.plan, &o.dir) {
            Ok(s) => o.status = s,
            Err(e) => self.error = Some(e),
        }
        self.selected = None;
        // the group the end's button named: never the one just run, whatever its recording says
        let ran = form.group_id.trim().to_string();
        if let Some(next) = self.group_after(&ran).map(str::to_string) {
            self.select(&next, form, base);
        }
    }

    /// What the session of the selected group records and starts from: its configuration (the arm's, with
    /// the form over it), the study's record with the deviations, and its sessions folder. `None` without a
    /// selection.
    pub fn start(&self, form: &StartForm) -> Option<(Config, StudyInfo, PathBuf)> {
        let o = self.open.as_ref()?;
        let sel = self.selected.as_ref()?;
        let settings = o
            .plan
            .arm(&sel.group.arm)
            .map(|a| a.settings.clone())
            .unwrap_or_default();
        let keep = form.preset == sel.arm_form.preset;
        let used = form_config(form, &sel.arm_config, keep);
        // against the arm over the built-in configuration: the console's own --config that changes a
        // setting is a deviation too
        let arm = o
            .plan
            .arm_reference(&o.dir, &sel.group.arm)
            .unwrap_or_else(|_| form_config(&sel.arm_form, &sel.arm_config, true));
        let deviations = settings.deviations(&arm, &used, supervision_setting(form));
        Some((
            used,
            StudyInfo {
                name: o.plan.name.clone(),
                arm: sel.group.arm.clone(),
                settings,
                deviations,
            },
            StudyDir(o.dir.clone()).sessions(),
        ))
    }

    /// Above the start form: the selected group and its arm, and the lock. Returns whether the form's
    /// settings are locked to the arm's (the group's id and condition always are).
    pub fn lock_ui(&mut self, ui: &mut egui::Ui, form: &mut StartForm) -> bool {
        let Some(sel) = self.selected.as_mut() else {
            return false;
        };
        let Some(o) = &self.open else {
            return false;
        };
        // the roster's id and condition, whatever was typed
        form.group_id.clone_from(&sel.group.id);
        form.condition.clone_from(&sel.group.condition);
        let settings = o
            .plan
            .arm(&sel.group.arm)
            .map_or_else(String::new, |a| a.settings.describe());
        let mut leave = false;
        ui.group(|ui| {
            ui.label(
                egui::RichText::new(format!(
                    "Study {}: group {} ({}), arm {}",
                    o.plan.name, sel.group.id, sel.group.condition, sel.group.arm
                ))
                .strong(),
            );
            ui.small(format!("the arm's settings: {settings}"));
            match o
                .status
                .groups
                .iter()
                .find(|g| g.id == sel.group.id)
                .map(|g| g.state)
            {
                Some(GroupState::Done) => {
                    ui.colored_label(
                        egui::Color32::from_rgb(200, 120, 0),
                        format!(
                            "group {} is done already: a new session is recorded beside its first",
                            sel.group.id
                        ),
                    );
                }
                Some(GroupState::Incomplete) => {
                    ui.small(format!(
                        "group {} has a session that did not reach the game's end: this one runs it again",
                        sel.group.id
                    ));
                }
                _ => {}
            }
            if sel.unlocked {
                ui.colored_label(
                    egui::Color32::from_rgb(200, 120, 0),
                    "settings unlocked: a change from the arm's is recorded as a deviation",
                );
            } else if sel.confirming {
                ui.label("Change the arm's settings for this session? Each change is recorded as a deviation.");
                ui.horizontal(|ui| {
                    if ui.button("Change settings").clicked() {
                        sel.unlocked = true;
                        sel.confirming = false;
                    }
                    if ui.button("Keep the arm's").clicked() {
                        sel.confirming = false;
                    }
                });
            } else {
                ui.horizontal(|ui| {
                    ui.label(format!("Locked to arm {}", sel.group.arm));
                    if ui.button("Change a setting...").clicked() {
                        sel.confirming = true;
                    }
                });
            }
            if ui.button("Leave the study (a session outside it)").clicked() {
                leave = true;
            }
        });
        if leave {
            // a session outside the study is nobody's of its roster
            self.selected = None;
            form.group_id.clear();
            form.condition.clear();
        }
        self.selected.as_ref().is_some_and(|s| !s.unlocked)
    }

    /// The roster, or File > Open study's folder; in the central panel before a session.
    pub fn ui(&mut self, ui: &mut egui::Ui, form: &mut StartForm, base: &Config) {
        if let Some(mut path) = self.dialog.take() {
            ui.heading("Open a study");
            let mut chosen = None;
            ui.horizontal(|ui| {
                let l = ui.label("Study folder");
                ui.add(egui::TextEdit::singleline(&mut path).desired_width(420.0))
                    .labelled_by(l.id);
                if ui.button("Open study").clicked() {
                    chosen = Some(true);
                }
                if ui.button("Cancel").clicked() {
                    chosen = Some(false);
                }
            });
            match chosen {
                Some(true) => {
                    if let Err(e) = self.open(Path::new(path.trim())) {
                        self.error = Some(e);
                        self.dialog = Some(path);
                    }
                }
                Some(false) => self.error = None,
                None => self.dialog = Some(path),
            }
            if let Some(e) = &self.error {
                ui.colored_label(egui::Color32::RED, e);
            }
            ui.separator();
        }
        if self.open.is_some() {
            self.roster_ui(ui, form, base);
        }
    }

    fn roster_ui(&mut self, ui: &mut egui::Ui, form: &mut StartForm, base: &Config) {
        let Some(o) = &self.open else {
            return;
        };
        ui.heading(format!("Study {}", o.plan.name));
        ui.small(format!(
            "{}: recordings in {}",
            o.dir.join(crate::study::STUDY_FILE).display(),
            StudyDir(o.dir.clone()).sessions().display()
        ));
        ui.horizontal(|ui| {
            let l = ui.label("Filter");
            ui.text_edit_singleline(&mut self.filter).labelled_by(l.id);
            ui.small("(id, condition, arm or state)");
        });
        let next = o.status.next.clone();
        let filter = self.filter.trim().to_lowercase();
        let selected = self.selected.as_ref().map(|s| s.group.id.clone());
        let mut clicked = None;
        egui::ScrollArea::vertical()
            .max_height(360.0)
            .show(ui, |ui| {
                egui::Grid::new("roster")
                    .striped(true)
                    .num_columns(6)
                    .show(ui, |ui| {
                        for h in ["group", "condition", "arm", "state", "before", "after"] {
                            ui.strong(h);
                        }
                        ui.end_row();
                        for g in &o.status.groups {
                            let words =
                                format!("{} {} {} {}", g.id, g.condition, g.arm, g.state.as_str())
                                    .to_lowercase();
                            if !filter.is_empty() && !words.contains(&filter) {
                                continue;
                            }
                            if ui
                                .selectable_label(selected.as_deref() == Some(g.id.as_str()), &g.id)
                                .clicked()
                            {
                                clicked = Some(g.id.clone());
                            }
                            ui.label(&g.condition);
                            ui.label(&g.arm);
                            let state = if next.as_deref() == Some(g.id.as_str()) {
                                format!("{} (next)", g.state.as_str())
                            } else {
                                g.state.as_str().to_string()
                            };
                            ui.label(state);
                            let tick = |b: bool| if b { "✔" } else { "–" };
                            ui.label(tick(g.questionnaire_before));
                            ui.label(tick(g.questionnaire_after));
                            ui.end_row();
                        }
                    });
            });
        let counts: Vec<String> = o
            .status
            .counts
            .iter()
            .flat_map(|(arm, by)| {
                by.iter()
                    .map(move |(c, n)| format!("{arm} × {c}: {} of {} done", n.done, n.groups))
            })
            .collect();
        ui.small(counts.join("; "));
        ui.label(match &next {
            Some(n) => format!("Next group to run: {n}"),
            None => "Every group has been run.".into(),
        });
        for w in &o.status.warnings {
            ui.colored_label(egui::Color32::from_rgb(200, 120, 0), w);
        }
        if let Some(e) = &self.error {
            ui.colored_label(egui::Color32::RED, e);
        }
        if let Some(id) = clicked {
            self.select(&id, form, base);
        }
    }
}
