//! Before a session: the start form (group, condition, learner, supervision) and opening a recording.

use super::*;

/// Which parts of the start form a study's group locks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FormLock {
    /// The group's id and condition (the roster's).
    pub identity: bool,
    /// The arm's settings (until the researcher confirms a change).
    pub settings: bool,
}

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

impl StartForm {
    /// The form's fields; `toys` are the configuration's, for the true toys at the locations. A study's
    /// group locks its id and condition (`lock.identity`) and, until the researcher confirms a change, its
    /// arm's settings (`lock.settings`); the true toys stay the researcher's.
    pub fn ui(&mut self, ui: &mut egui::Ui, toys: &[String], lock: FormLock) {
        let f = self;
        egui::Grid::new("form").num_columns(2).show(ui, |ui| {
            let l = ui.label("Group id");
            ui.add_enabled(!lock.identity, egui::TextEdit::singleline(&mut f.group_id))
                .labelled_by(l.id);
            ui.end_row();
            let l = ui.label("Condition");
            ui.add_enabled_ui(!lock.identity, |ui| {
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut f.condition, "TD".to_string(), "TD");
                    ui.selectable_value(&mut f.condition, "ASD".to_string(), "ASD");
                    ui.text_edit_singleline(&mut f.condition).labelled_by(l.id);
                });
            });
            ui.end_row();
            f.settings_ui(ui, lock.settings);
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
    }

    /// The rows a study's arm fixes: the learner, the protocol and the supervision.
    fn settings_ui(&mut self, ui: &mut egui::Ui, locked: bool) {
        let f = self;
        {
            ui.label("Learner");
            ui.add_enabled_ui(!locked, |ui| {
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut f.preset, Preset::Study, "study");
                    ui.selectable_value(&mut f.preset, Preset::Fast, "fast");
                    ui.selectable_value(&mut f.preset, Preset::Slow, "slow");
                })
            });
            ui.end_row();
            if f.preset == Preset::Study {
                let l = ui.label("alpha");
                ui.add_enabled(!locked, egui::Slider::new(&mut f.alpha, 0.05..=1.0))
                    .labelled_by(l.id);
                ui.end_row();
                let l = ui.label("beta");
                ui.add_enabled(!locked, egui::Slider::new(&mut f.beta, 0.0..=20.0))
                    .labelled_by(l.id);
                ui.end_row();
            }
            ui.label("Protocol");
            ui.add_enabled_ui(!locked, |ui| {
                ui.vertical(|ui| {
                    ui.checkbox(&mut f.express_uncertainty, "say the uncertainty");
                    ui.checkbox(&mut f.deduction, "deduction");
                    ui.checkbox(&mut f.teach_pointing, "teach pointing first (step 2)");
                    let mut swap = f.swap_rounds > 0;
                    ui.checkbox(&mut swap, "swap the toys and relearn (steps 5-6)");
                    if swap != (f.swap_rounds > 0) {
                        f.swap_rounds = u32::from(swap);
                    }
                });
            });
            ui.end_row();
            ui.label("Supervision");
            ui.add_enabled_ui(!locked, |ui| f.supervision_ui(ui));
            ui.end_row();
        }
    }

    fn supervision_ui(&mut self, ui: &mut egui::Ui) {
        ui.vertical(|ui| {
            ui.radio_value(
                &mut self.supervision,
                SupervisionChoice::Off,
                "guesses go at once",
            );
            ui.radio_value(
                &mut self.supervision,
                SupervisionChoice::WaitForGo,
                "each guess waits for Go",
            );
            ui.horizontal(|ui| {
                let l = ui.radio_value(
                    &mut self.supervision,
                    SupervisionChoice::Countdown,
                    "goes after",
                );
                ui.add(
                    egui::DragValue::new(&mut self.countdown_s)
                        .range(0.5..=30.0)
                        .suffix(" s"),
                )
                .labelled_by(l.id);
            });
        });
    }
}

impl ConsoleApp {
    pub(super) fn start_form(&mut self, ui: &mut egui::Ui) {
        ui.heading("New session");
        let locked = self.study.lock_ui(ui, &mut self.form);
        let lock = FormLock {
            identity: self.study.selected.is_some(),
            settings: locked,
        };
        self.form.ui(ui, &self.defaults.config.toys, lock);
        ui.add_space(8.0);
        let defaults = &mut self.defaults;
        if let Some(used) = self.parts.boxes.ui(
            ui,
            defaults.button_box.as_ref(),
            defaults.stop_switch.as_ref(),
        ) {
            if used.mapping.is_stop() {
                defaults.stop_switch = Some(used);
            } else {
                defaults.button_box = Some(used);
            }
        }
        ui.add_space(8.0);
        let timeline = self.live.as_ref().map(LiveHandle::timeline);
        self.questions
            .buttons_ui(ui, false, &self.defaults.sessions_dir, timeline);
        ui.add_space(8.0);
        ui.label(super::desktop::recordings_go_into(
            &self.defaults.sessions_dir,
        ));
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
        if let Some(e) = &self.start.error {
            ui.colored_label(egui::Color32::RED, e);
        }
    }
}
