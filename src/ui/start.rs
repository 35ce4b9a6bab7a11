//! Before a session: the start form (group, condition, learner, supervision) and opening a recording.

use super::*;

/// What the researcher fills in before a session.
#[derive(Debug, Clone)]
pub struct StartForm {
    pub group_id: String,
    pub condition: String,
    pub preset: Preset,
    pub alpha: f64,
    pub beta: f64,
    pub express_uncertainty: bool,
    pub deduction: bool,
    pub swap_rounds: u32,
    pub teach_pointing: bool,
    /// The true toy at each location, when known (probable incorrect feedback is then flagged).
    pub true_toys: Vec<Option<usize>>,
    pub supervision: SupervisionChoice,
    pub countdown_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupervisionChoice {
    Off,
    WaitForGo,
    Countdown,
}

impl ConsoleApp {
    /// File > Open: a path to type (a session or a folder of them) and the recorded sessions to pick from.
    pub(super) fn open_panel(&mut self, ui: &mut egui::Ui) {
        let Some((mut path, files)) = self.open_dialog.take() else {
            return;
        };
        ui.separator();
        ui.heading("Review a recorded session");
        let mut chosen = None;
        ui.horizontal(|ui| {
            let label = ui.label("Session or folder");
            ui.add(egui::TextEdit::singleline(&mut path).desired_width(420.0))
                .labelled_by(label.id);
            if ui.button("Open").clicked() {
                chosen = Some(std::path::PathBuf::from(path.trim()));
            }
            if ui.button("Cancel").clicked() {
                chosen = Some(std::path::PathBuf::new());
            }
        });
        if let Some(e) = &self.open_error {
            ui.colored_label(egui::Color32::RED, e);
        }
        let dir = &self.defaults.sessions_dir;
        if !files.is_empty()
            && ui
                .link(format!("the whole folder {}", dir.display()))
                .clicked()
        {
            chosen = Some(dir.clone());
        }
        egui::ScrollArea::vertical()
            .max_height(300.0)
            .show(ui, |ui| {
                for f in files.iter().rev() {
                    let name = f
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    if ui.link(name).clicked() {
                        chosen = Some(f.clone());
                    }
                }
            });
        match chosen {
            Some(p) if p.as_os_str().is_empty() => self.open_error = None,
            Some(p) => match review::open_with(&p, &self.questionnaire) {
                Ok(o) => {
                    self.reviewing = Some(
                        review::ReviewApp::new(o).with_questionnaire(self.questionnaire.clone()),
                    );
                    self.open_error = None;
                }
                Err(e) => {
                    self.open_error = Some(format!("{e:#}"));
                    self.open_dialog = Some((path, files));
                }
            },
            None => self.open_dialog = Some((path, files)),
        }
    }

    /// The buttons that open the Questionnaire panel: before playing (before a session), and after playing
    /// (once a session has ended, or was ended for a new one).
    pub(super) fn questionnaire_buttons(&mut self, ui: &mut egui::Ui, ended: bool) {
        use crate::questionnaire::Phase;
        if let Some(m) = &self.entry_notice {
            ui.colored_label(egui::Color32::RED, m);
        }
        ui.horizontal_wrapped(|ui| {
            if !ended && ui.button("Questionnaire before playing").clicked() {
                self.open_questionnaire(Phase::Pre);
            }
            if (ended || self.last_session.is_some())
                && ui.button("Questionnaire after playing").clicked()
            {
                self.open_questionnaire(Phase::Post);
            }
        });
    }

    pub(super) fn start_form(&mut self, ui: &mut egui::Ui) {
        let toys = self.defaults.config.toys.clone();
        let f = &mut self.form;
        ui.heading("New session");
        egui::Grid::new("form").num_columns(2).show(ui, |ui| {
            let l = ui.label("Group id");
            ui.text_edit_singleline(&mut f.group_id).labelled_by(l.id);
            ui.end_row();
            let l = ui.label("Condition");
            ui.horizontal(|ui| {
                ui.selectable_value(&mut f.condition, "TD".to_string(), "TD");
                ui.selectable_value(&mut f.condition, "ASD".to_string(), "ASD");
                ui.text_edit_singleline(&mut f.condition).labelled_by(l.id);
            });
            ui.end_row();
            ui.label("Learner");
            ui.horizontal(|ui| {
                ui.selectable_value(&mut f.preset, Preset::Study, "study");
                ui.selectable_value(&mut f.preset, Preset::Fast, "fast");
                ui.selectable_value(&mut f.preset, Preset::Slow, "slow");
            });
            ui.end_row();
            if f.preset == Preset::Study {
                let l = ui.label("alpha");
                ui.add(egui::Slider::new(&mut f.alpha, 0.05..=1.0))
                    .labelled_by(l.id);
                ui.end_row();
                let l = ui.label("beta");
                ui.add(egui::Slider::new(&mut f.beta, 0.0..=20.0))
                    .labelled_by(l.id);
                ui.end_row();
            }
            ui.label("Protocol");
            ui.vertical(|ui| {
                ui.checkbox(&mut f.express_uncertainty, "say the uncertainty");
                ui.checkbox(&mut f.deduction, "deduction");
                ui.checkbox(&mut f.teach_pointing, "teach pointing first (step 2)");
                let mut swap = f.swap_rounds > 0;
                ui.checkbox(&mut swap, "swap the toys and relearn (steps 5-6)");
                f.swap_rounds = swap as u32;
            });
            ui.end_row();
            ui.label("Supervision");
            ui.vertical(|ui| {
                ui.radio_value(
                    &mut f.supervision,
                    SupervisionChoice::Off,
                    "guesses go at once",
                );
                ui.radio_value(
                    &mut f.supervision,
                    SupervisionChoice::WaitForGo,
                    "each guess waits for Go",
                );
                ui.horizontal(|ui| {
                    let l = ui.radio_value(
                        &mut f.supervision,
                        SupervisionChoice::Countdown,
                        "goes after",
                    );
                    ui.add(
                        egui::DragValue::new(&mut f.countdown_s)
                            .range(0.5..=30.0)
                            .suffix(" s"),
                    )
                    .labelled_by(l.id);
                });
            });
            ui.end_row();
            for (l, truth) in f.true_toys.iter_mut().enumerate() {
                let label = ui.label(format!("True toy at {}", l + 1));
                egui::ComboBox::from_id_salt(("truth", l))
                    .selected_text(truth.map_or("unknown".to_string(), |t| toys[t].clone()))
                    .show_ui(ui, |ui| {
                        ui.selectable_value(truth, None, "unknown");
                        for (i, t) in toys.iter().enumerate() {
                            ui.selectable_value(truth, Some(i), t);
                        }
                    })
                    .response
                    .labelled_by(label.id);
                ui.end_row();
            }
        });
        ui.add_space(8.0);
        self.box_section(ui);
        ui.add_space(8.0);
        self.questionnaire_buttons(ui, false);
        ui.add_space(8.0);
        if ui
            .add(
                egui::Button::new(egui::RichText::new("Start session").size(18.0))
                    .min_size(egui::vec2(200.0, 36.0)),
            )
            .clicked()
        {
            let ctx = ui.ctx().clone();
            self.start_session(&ctx);
        }
        if let Some(e) = &self.start_error {
            ui.colored_label(egui::Color32::RED, e);
        }
    }
}
