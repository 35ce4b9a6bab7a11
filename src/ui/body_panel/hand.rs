//! Capture by hand: torque off for a limb (or one joint), the researcher moves it, Capture reads every joint
//! into a pose (a pose of that name replaced only by a second Capture); torque comes back only through the
//! gentle path.

use super::*;

/// How long a first Capture over an existing pose waits for the second that replaces it.
const CONFIRM_CAPTURE: Duration = Duration::from_secs(5);

impl BodyPanel {
    /// Torque off for a limb, the researcher moves it, Capture reads every joint into a pose; torque comes
    /// back only through the gentle path.
    pub(super) fn hand_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        snap: Option<&Snapshot>,
        live: bool,
        stopped: bool,
        out: &mut Vec<Command>,
    ) {
        ui.strong("Capture by hand");
        let limbs = limbs(base);
        let held = snap.map(|s| s.held_by_hand.clone()).unwrap_or_default();
        self.jog.limb = self.jog.limb.min(limbs.len().saturating_sub(1));
        ui.add_enabled_ui(live, |ui| {
            ui.horizontal(|ui| {
                // the limbs at a click, and every joint on its own in a list
                let groups = limbs.iter().take_while(|l| l.1.len() > 1 || !is_joint(base, &l.0));
                for (i, (label, _)) in groups.enumerate() {
                    ui.selectable_value(&mut self.jog.limb, i, label);
                }
                let shown = limbs
                    .get(self.jog.limb)
                    .filter(|l| is_joint(base, &l.0))
                    .map_or("one joint", |l| l.0.as_str());
                egui::ComboBox::from_id_salt("one-joint")
                    .selected_text(shown)
                    .show_ui(ui, |ui| {
                        for (i, (label, _)) in limbs.iter().enumerate() {
                            if is_joint(base, label) {
                                ui.selectable_value(&mut self.jog.limb, i, label);
                            }
                        }
                    });
                let joints = limbs.get(self.jog.limb).map(|l| l.1.clone()).unwrap_or_default();
                if ui.button("Torque off").clicked() {
                    out.push(Command::Body(BodyRequest::Free {
                        joints: joints.clone(),
                        free: true,
                    }));
                }
                let back = ui
                    .add_enabled(!stopped, egui::Button::new("Torque back on (gently)"))
                    .on_hover_text(
                        "each joint is read back, held where it is, then its torque goes on; the next move \
                         is at a quarter of its speed limit",
                    )
                    .on_disabled_hover_text("the robot is stopped");
                if back.clicked() {
                    out.push(Command::Body(BodyRequest::Free {
                        joints,
                        free: false,
                    }));
                }
            });
            if !held.is_empty() {
                ui.colored_label(
                    egui::Color32::from_rgb(180, 90, 0),
                    format!("torque off: {}", held.join(", ")),
                );
            }
            ui.horizontal(|ui| {
                let label = ui.label("Capture as");
                ui.add(
                    egui::TextEdit::singleline(&mut self.jog.capture_name)
                        .hint_text("name of the pose")
                        .desired_width(140.0),
                )
                .labelled_by(label.id);
                let name = self.jog.capture_name.trim().to_string();
                if ui
                    .add_enabled(!name.is_empty(), egui::Button::new("Capture"))
                    .on_hover_text("reads every joint into a pose of this name")
                    .clicked()
                    && self.capture_allowed(&name)
                {
                    let before = snap
                        .and_then(|s| s.body.config.as_ref())
                        .map_or(0, |c| std::sync::Arc::as_ptr(c) as usize);
                    self.jog.capturing = Some((name.clone(), before));
                    out.push(Command::Body(BodyRequest::Capture { pose: name }));
                }
            });
        });
        if !live {
            ui.weak("Capture needs a session driving Kaspar.");
        }
    }

    /// Whether a capture into `name` may go: a name that fits, and a pose of that name replaced only when
    /// Capture is pressed a second time (the game's own poses said as such).
    fn capture_allowed(&mut self, name: &str) -> bool {
        if name.len() > crate::body::MAX_NAME_BYTES {
            self.message = Some((
                false,
                format!(
                    "a pose's name has at most {} bytes",
                    crate::body::MAX_NAME_BYTES
                ),
            ));
            return false;
        }
        if self.motions.poses.contains_key(name)
            && !self
                .jog
                .confirm_replace
                .as_ref()
                .is_some_and(|(n, at)| n == name && at.elapsed() < CONFIRM_CAPTURE)
        {
            let game = if name == "rest" || name.starts_with("point_") {
                " (the game moves to it)"
            } else {
                ""
            };
            self.message = Some((
                false,
                format!("there is a pose {name}{game}: press Capture again to replace it"),
            ));
            self.jog.confirm_replace = Some((name.to_string(), Instant::now()));
            return false;
        }
        self.jog.confirm_replace = None;
        true
    }
}
