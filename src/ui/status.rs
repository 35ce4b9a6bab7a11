//! The lines around the console: the status bar (parts, frame times), the stop banner and the footer.

use super::*;
use crate::view::Part;

impl ConsoleApp {
    /// Each part's state (and the stop switch's), green when it works.
    fn parts_ui(&self, ui: &mut egui::Ui, s: &Snapshot) {
        for p in &s.parts {
            let (color, word) = if p.ok {
                (egui::Color32::from_rgb(40, 160, 60), "ok")
            } else if p.part == Part::Robot {
                (egui::Color32::RED, "LOST")
            } else {
                (egui::Color32::from_rgb(200, 120, 0), "missing")
            };
            ui.colored_label(color, format!("{}: {word}", p.part.label()))
                .on_hover_text(&p.detail);
        }
        if let Some(state) = self
            .live
            .as_ref()
            .and_then(super::super::run::live::LiveHandle::stop_switch_state)
        {
            match state {
                crate::buttons::hid::BoxState::Connected => {
                    ui.colored_label(egui::Color32::from_rgb(40, 160, 60), "stop switch: ok")
                }
                crate::buttons::hid::BoxState::Lost(why) => ui
                    .colored_label(egui::Color32::RED, "stop switch: LOST")
                    .on_hover_text(why),
            };
        }
        if let Some(watch) = self.live.as_ref().and_then(LiveHandle::camera) {
            room::status_ui(ui, watch);
        }
    }

    /// Something moves without a session: a preview, or Kaspar connected for the Body panel.
    fn stoppable_without_session(&self) -> bool {
        self.parts.body.previewing() || self.parts.bench.is_some()
    }

    fn panel_toggles(&mut self, ui: &mut egui::Ui) {
        ui.toggle_value(&mut self.parts.body.open, "Body panel")
            .on_hover_text("Kaspar's joints, poses and gestures");
    }

    fn file_menu(&mut self, ui: &mut egui::Ui) {
        let idle = self.live.is_none();
        if ui
            .add_enabled(idle, egui::Button::new("Open for review..."))
            .on_disabled_hover_text("end the running session first")
            .clicked()
        {
            self.open.open(&self.defaults.sessions_dir);
            ui.close();
        }
        if ui
            .add_enabled(idle, egui::Button::new("Open study..."))
            .on_disabled_hover_text("end the running session first")
            .clicked()
        {
            self.study.ask_folder(std::path::Path::new("."));
            ui.close();
        }
    }

    pub(super) fn status_bar(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        ui.horizontal(|ui| {
            ui.menu_button("File", |ui| self.file_menu(ui));
            ui.menu_button("Help", |ui| self.help_menu(ui));
            self.panel_toggles(ui);
            ui.heading("kaspar-teach");
            ui.separator();
            if let Some(s) = snap {
                self.parts_ui(ui, s);
            } else {
                ui.label("robot, audio, button box: connected when a session starts");
            }
            ui.separator();
            let volume = ui
                .add(
                    egui::Slider::new(&mut self.wizard.volume, 0.0..=1.0)
                        .text("Volume")
                        .custom_formatter(|v, _| format!("{:.0} %", v * 100.0)),
                )
                .on_hover_text("Kaspar's loudness");
            // one command when the researcher lets go (or steps it by key), not one per frame of a drag
            if volume.drag_stopped() || (volume.changed() && !volume.dragged()) {
                self.send(Command::SetVolume(self.wizard.volume));
            }
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let stop = egui::Button::new(
                    egui::RichText::new("STOP ROBOT")
                        .size(22.0)
                        .strong()
                        .color(egui::Color32::WHITE),
                )
                .fill(egui::Color32::from_rgb(200, 30, 30))
                .min_size(egui::vec2(170.0, 40.0));
                if ui
                    .add_enabled(snap.is_some() || self.stoppable_without_session(), stop)
                    .on_hover_text("Esc: torque off on every servo; latched until released")
                    .clicked()
                {
                    self.stop_now("the STOP button");
                }
            });
        });
        if let Some(died) = self
            .live
            .as_ref()
            .and_then(super::super::run::live::LiveHandle::died)
        {
            let path = self
                .live
                .as_ref()
                .map(|l| l.timeline().display().to_string())
                .unwrap_or_default();
            ui.colored_label(
                egui::Color32::RED,
                egui::RichText::new(format!(
                    "THE SESSION DIED: {died}. The robot was stopped; what was recorded is kept in {path}. \
                     Start a new session to go on."
                ))
                .strong(),
            );
        }
        self.stop_banner(ui, snap);
        if let Some(s) = snap {
            for p in s.parts.iter().filter(|p| p.part == Part::Robot && !p.ok) {
                ui.colored_label(
                    egui::Color32::RED,
                    format!("Robot lost, Kaspar waits: {}", p.detail),
                );
            }
            for p in s.parts.iter().filter(|p| p.part == Part::Audio && !p.ok) {
                ui.colored_label(
                    egui::Color32::from_rgb(200, 120, 0),
                    format!(
                        "Audio: {}. Kaspar's sentences are shown here only.",
                        p.detail
                    ),
                );
            }
            if let Some(watch) = self.live.as_ref().and_then(LiveHandle::camera) {
                room::warning_ui(ui, watch);
            }
            if let Some(e) = &s.error {
                ui.colored_label(egui::Color32::RED, format!("Recording failed: {e}"));
            }
        }
    }

    /// The stopped state, unmistakable: a full-width red banner and the Release control, until released; then
    /// what Resume will do.
    pub(super) fn stop_banner(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        let Some(live) = &self.live else {
            return;
        };
        let state = live.stop_state();
        if state == crate::stop::StopState::Running || snap.is_some_and(|s| s.finished) {
            return;
        }
        let holding = snap.is_some_and(|s| s.body.holds_rest);
        let cause = snap
            .and_then(|s| s.stopped.as_ref().map(|s| s.cause.clone()))
            .unwrap_or_default();
        let mut release = false;
        let released = state == crate::stop::StopState::Released;
        egui::Frame::new()
            // red while stopped; amber once released (still nothing moves until Resume)
            .fill(if released {
                egui::Color32::from_rgb(210, 110, 0)
            } else {
                egui::Color32::from_rgb(200, 20, 20)
            })
            .inner_margin(10.0)
            .show(ui, |ui| {
                ui.set_min_width(ui.available_width());
                let title = if state == crate::stop::StopState::Released {
                    "STOP RELEASED — torque still off: Resume (P) brings Kaspar gently to rest and goes on"
                } else if holding {
                    "STOPPED — holding rest"
                } else {
                    "STOPPED — torque off"
                };
                ui.label(
                    egui::RichText::new(title)
                        .size(26.0)
                        .strong()
                        .color(egui::Color32::WHITE),
                );
                ui.horizontal(|ui| {
                    if !cause.is_empty() {
                        ui.label(egui::RichText::new(&cause).color(egui::Color32::WHITE));
                    }
                    if state == crate::stop::StopState::Stopped {
                        release = self.release.button_ui(ui);
                    } else if ui.button(egui::RichText::new("Resume").size(16.0).strong()).clicked() {
                        self.commands.push(Command::Game(Input::Resume));
                    }
                });
            });
        if release {
            self.send(Command::ReleaseStop);
        }
    }

    pub(super) fn footer(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.small(
                "Keys: G green, R red, U undo, P pause/resume, Enter go, V veto, B bookmark, Esc STOP, \
                 F8 (hold 1 s) release the stop",
            );
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let recent = self.frames.recent();
                ui.small(format!(
                    "frame {:.2} ms (p99 {:.2} ms)",
                    recent.p50_ms, recent.p99_ms
                ));
                if let Some(l) = &self.live {
                    ui.small(format!("recording to {}", l.timeline().display()));
                }
            });
        });
    }
}
