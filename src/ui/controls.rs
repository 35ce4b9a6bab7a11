//! The researcher's controls during a session: feedback by hand, supervision, notes and Wizard-of-Oz.

use super::*;

impl ConsoleApp {
    pub(super) fn controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
        // while stopped nothing that moves, speaks or counts is offered (what arrives anyway is refused)
        let running = !self.is_stopped();
        ui.add_enabled_ui(running, |ui| self.feedback_controls(ui, s));
        ui.separator();
        ui.heading("Learner");
        ui.horizontal(|ui| {
            if s.finished {
                // the session has ended (said below); its robot rests in the stop behaviour
            } else if self
                .live
                .as_ref()
                .is_some_and(|l| l.stop_state() == crate::stop::StopState::Released)
            {
                ui.colored_label(
                    egui::Color32::RED,
                    "released: Resume on the banner (P) brings Kaspar to rest",
                );
            } else if !running {
                ui.colored_label(egui::Color32::RED, "stopped: release the stop first");
            } else if s.paused {
                if ui.button("Resume").clicked() {
                    self.send(Command::Game(Input::Resume));
                }
                ui.colored_label(egui::Color32::from_rgb(200, 120, 0), "paused: Kaspar waits");
            } else if ui.button("Pause").clicked() {
                self.send(Command::Game(Input::Pause));
            }
        });
        self.supervision_controls(ui, s);
        ui.separator();
        self.notes_controls(ui);
        ui.separator();
        ui.add_enabled_ui(running, |ui| self.wizard_controls(ui, s));
        ui.separator();
        if s.finished {
            ui.label("The session has ended.");
            let timeline = self.live.as_ref().map(LiveHandle::timeline);
            self.questions
                .buttons_ui(ui, true, &self.defaults.sessions_dir, timeline);
        } else if let Some(m) = self.questions.notice() {
            ui.colored_label(egui::Color32::RED, m);
        }
        if s.finished
            && let Some(next) = self
                .study
                .group_after(self.form.group_id.trim())
                .map(str::to_string)
            && ui.button(format!("Next group: {next}")).clicked()
        {
            self.end_session("the operator went on to the next group");
        } else if ui.button("New session").clicked() {
            self.end_session("the operator started a new session");
        }
        if let Some(watch) = self.live.as_ref().and_then(LiveHandle::camera) {
            ui.separator();
            room::preview_ui(ui, watch);
        }
    }

    pub(super) fn feedback_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
        ui.heading("Feedback");
        ui.horizontal(|ui| {
            let big = |text: &str, color: egui::Color32| {
                egui::Button::new(
                    egui::RichText::new(text)
                        .size(24.0)
                        .strong()
                        .color(egui::Color32::WHITE),
                )
                .fill(color)
                .min_size(egui::vec2(140.0, 56.0))
            };
            if ui
                .add(big("Green", egui::Color32::from_rgb(30, 150, 60)))
                .clicked()
            {
                self.feedback(Feedback::Green, FeedbackSource::Window);
            }
            if ui
                .add(big("Red", egui::Color32::from_rgb(190, 40, 40)))
                .clicked()
            {
                self.feedback(Feedback::Red, FeedbackSource::Window);
            }
        });
        if ui
            .add_enabled(s.can_undo, egui::Button::new("Undo last feedback"))
            .clicked()
        {
            self.send(Command::Undo);
        }
    }

    pub(super) fn supervision_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
        ui.label("Override the next guess:");
        ui.horizontal_wrapped(|ui| {
            for (i, toy) in s.toys.iter().enumerate() {
                let chosen = s.pending_override == Some(i)
                    || s.next
                        .as_ref()
                        .is_some_and(|n| n.awaiting_go && n.toy == i && n.overridden);
                if ui
                    .selectable_label(chosen, format!("Next: {toy}"))
                    .clicked()
                {
                    self.send(Command::Override(i));
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("Supervision:");
            let mut choice = match s.supervision {
                Supervision::Off => SupervisionChoice::Off,
                Supervision::WaitForGo => SupervisionChoice::WaitForGo,
                Supervision::Countdown { .. } => SupervisionChoice::Countdown,
            };
            let before = choice;
            ui.selectable_value(&mut choice, SupervisionChoice::Off, "off");
            ui.selectable_value(&mut choice, SupervisionChoice::WaitForGo, "wait");
            ui.selectable_value(&mut choice, SupervisionChoice::Countdown, "countdown");
            if choice != before {
                let seconds = self.form.countdown_s;
                self.send(Command::SetSupervision(match choice {
                    SupervisionChoice::Off => Supervision::Off,
                    SupervisionChoice::WaitForGo => Supervision::WaitForGo,
                    SupervisionChoice::Countdown => Supervision::Countdown { seconds },
                }));
            }
        });
        if s.next.as_ref().is_some_and(|n| n.awaiting_go) {
            ui.horizontal(|ui| {
                if ui.button("Go").clicked() {
                    self.send(Command::Go { token: None });
                }
                if let Some(c) = s.countdown_s {
                    if ui.button("Veto").clicked() {
                        self.send(Command::Veto);
                    }
                    ui.label(format!("goes in {c:.1} s"));
                }
            });
        }
    }

    pub(super) fn notes_controls(&mut self, ui: &mut egui::Ui) {
        let notes = ui.heading("Notes");
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.wizard.note)
                    .hint_text("a note for the timeline")
                    .desired_width(200.0),
            )
            .labelled_by(notes.id);
            if ui.button("Add note").clicked() && !self.wizard.note.trim().is_empty() {
                let text = std::mem::take(&mut self.wizard.note);
                self.send(Command::Note(text.trim().to_string()));
            }
        });
        if ui.button("Bookmark").clicked() {
            self.send(Command::Bookmark("bookmark".into()));
        }
    }

    pub(super) fn wizard_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
        ui.heading("Wizard of Oz");
        let mut said = None;
        ui.horizontal_wrapped(|ui| {
            for (key, text) in self.defaults.config.speech.hand_phrases() {
                if ui
                    .button(format!("say: {key}"))
                    .on_hover_text(text.as_str())
                    .clicked()
                {
                    said = Some(Command::Say(vec![Utterance::new(key, text.clone())]));
                }
            }
        });
        if let Some(c) = said {
            self.send(c);
        }
        ui.horizontal_wrapped(|ui| {
            for toy in &s.toys {
                if ui.button(format!("sound: {toy}")).clicked() {
                    self.send(Command::Sound(format!("sound_{toy}")));
                }
            }
        });
        // a gesture that would move a joint free for a child's hand is off, and says why
        let gestures: Vec<(String, Vec<String>)> = s
            .body
            .gestures
            .iter()
            .map(|g| {
                let held = g
                    .joints
                    .iter()
                    .filter(|j| s.held_by_hand.contains(j))
                    .cloned()
                    .collect();
                (g.name.clone(), held)
            })
            .collect();
        if gestures.iter().any(|(_, held)| !held.is_empty()) {
            ui.label(
                egui::RichText::new(format!(
                    "Gestures that move {} are off while the children move the arm",
                    s.held_by_hand.join(", ")
                ))
                .color(egui::Color32::from_rgb(180, 90, 0)),
            );
        }
        ui.horizontal_wrapped(|ui| {
            for (g, held) in gestures {
                let clicked = ui
                    .add_enabled(held.is_empty(), egui::Button::new(format!("gesture: {g}")))
                    .on_disabled_hover_text(format!(
                        "moves {}, free for a child's hand (teaching a pointing pose)",
                        held.join(", ")
                    ))
                    .clicked();
                if clicked {
                    self.send(Command::Gesture(g));
                }
            }
        });
    }
}
