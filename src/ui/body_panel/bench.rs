//! Kaspar connected for the Body panel without a session: connect and let go, and the stop's release and
//! resume, which a session would otherwise give (the console's stop reaches it as it reaches a session's).

use super::*;
use crate::stop::StopState;

impl BodyPanel {
    pub(super) fn bench_ui(&mut self, ui: &mut egui::Ui, seen: &Seen<'_>, out: &mut Vec<Command>) {
        let orange = egui::Color32::from_rgb(180, 90, 0);
        match seen.bench {
            BenchState::Session => {}
            BenchState::Off => {
                ui.colored_label(
                    orange,
                    "No session drives Kaspar: connect it to move its joints here, or make, preview and save \
                     poses and gestures without it.",
                );
                if ui
                    .button("Connect Kaspar")
                    .on_hover_text(
                        "the robot of the console's settings, without a session (nothing is recorded); \
                         starting a session lets it go",
                    )
                    .clicked()
                {
                    self.bench_ask = Some(true);
                }
            }
            BenchState::Connected(state) => {
                ui.horizontal(|ui| {
                    ui.label(
                        "Kaspar is connected for the Body panel (no session: nothing is recorded)",
                    );
                    if ui.button("Disconnect Kaspar").clicked() {
                        self.bench_ask = Some(false);
                    }
                });
                if let Some(w) = seen.snap.and_then(|s| s.warnings.last()) {
                    ui.colored_label(orange, w);
                }
                match state {
                    StopState::Running => {}
                    StopState::Stopped => {
                        ui.colored_label(
                            egui::Color32::RED,
                            "STOPPED: nothing moves until a person releases the stop and resumes",
                        );
                        ui.horizontal(|ui| {
                            ui.checkbox(
                                &mut self.clear_to_release,
                                "Nobody is within Kaspar's reach",
                            );
                            if ui
                                .add_enabled(
                                    self.clear_to_release,
                                    egui::Button::new("Release the stop"),
                                )
                                .clicked()
                            {
                                out.push(Command::ReleaseStop);
                                self.clear_to_release = false;
                            }
                        });
                    }
                    StopState::Released => {
                        ui.colored_label(
                            orange,
                            "Stop released, torque still off: Resume brings Kaspar back to rest at a quarter of \
                             each joint's speed limit",
                        );
                        if ui.button("Resume: back to rest gently").clicked() {
                            out.push(Command::Game(crate::game::Input::Resume));
                        }
                    }
                }
            }
        }
    }
}
