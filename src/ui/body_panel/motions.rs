//! The Body panel's poses and gestures: a pose list (new from the sliders, rename, duplicate, delete, apply),
//! a gesture as keyframes (pose, time to reach it, hold) drawn as a small timeline whose edges drag, the
//! keyframes a joint's limit slows down, the joints' curves as planned and as previewed on the simulated
//! Kaspar, Play on Kaspar once what is played was previewed, and the save into the body file.

use super::*;
use crate::robot::body::keyframes::plan;

/// The poses the game itself moves to: they keep their names and cannot be deleted.
fn game_pose(name: &str) -> bool {
    name == "rest" || name.starts_with("point_")
}

/// A row of names to pick one from ("pose rest", "gesture nod").
fn pick_ui<'a>(
    ui: &mut egui::Ui,
    kind: &str,
    names: impl Iterator<Item = &'a String>,
    selected: &mut Option<String>,
) {
    ui.horizontal_wrapped(|ui| {
        for n in names {
            let on = selected.as_deref() == Some(n.as_str());
            if ui.selectable_label(on, format!("{kind} {n}")).clicked() {
                *selected = Some(n.clone());
            }
        }
    });
}

/// The longest time to reach or hold a keyframe that the panel's sliders offer (the body file allows more).
pub const MAX_KEYFRAME_S: f64 = 10.0;

impl BodyPanel {
    pub(super) fn motions_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        seen: &Seen<'_>,
        drives: bool,
        out: &mut Vec<Command>,
    ) {
        ui.horizontal(|ui| {
            let label = ui.label("Name");
            ui.add(
                egui::TextEdit::singleline(&mut self.motions.name)
                    .hint_text("a pose's or gesture's name")
                    .desired_width(160.0),
            )
            .labelled_by(label.id);
        });
        self.poses_ui(ui, base, drives, out);
        ui.separator();
        self.gestures_ui(ui, base, seen, drives, out);
        ui.separator();
        self.save_ui(ui, base, out);
    }

    fn typed_name(&self) -> Result<String, String> {
        let name = self.motions.name.trim().to_string();
        if name.is_empty() {
            return Err("type a name first".into());
        }
        if name.len() > crate::robot::body::MAX_NAME_BYTES {
            return Err(format!(
                "a name has at most {} bytes",
                crate::robot::body::MAX_NAME_BYTES
            ));
        }
        Ok(name)
    }

    pub(super) fn say(&mut self, r: Result<String, String>) {
        self.message = Some(match r {
            Ok(m) => (true, m),
            Err(m) => (false, m),
        });
    }

    fn poses_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        drives: bool,
        out: &mut Vec<Command>,
    ) {
        ui.strong("Poses");
        pick_ui(
            ui,
            "pose",
            self.motions.poses.keys(),
            &mut self.motions.pose,
        );
        let sel = self.motions.pose.clone();
        ui.horizontal_wrapped(|ui| {
            if ui.button("New pose from the sliders").clicked() {
                let r = self.typed_name().and_then(|name| {
                    if self.motions.poses.contains_key(&name) {
                        return Err(format!("there is a pose {name} already"));
                    }
                    let pose: Pose = base
                        .joints
                        .iter()
                        .zip(&self.jog.values)
                        .map(|(j, v)| (j.name.clone(), *v))
                        .collect();
                    self.motions.poses.insert(name.clone(), pose);
                    self.motions.pose = Some(name.clone());
                    self.motions.dirty = true;
                    Ok(format!("pose {name} made from the sliders"))
                });
                self.say(r);
            }
            let Some(sel) = sel else {
                ui.weak("select a pose to rename, duplicate, delete or apply it");
                return;
            };
            if ui.button("Rename pose").clicked() {
                let r = self.typed_name().and_then(|to| self.rename_pose(&sel, &to));
                self.say(r);
            }
            if ui.button("Duplicate pose").clicked() {
                let r = self.typed_name().and_then(|to| {
                    if self.motions.poses.contains_key(&to) {
                        return Err(format!("there is a pose {to} already"));
                    }
                    let p = self.motions.poses.get(&sel).cloned().unwrap_or_default();
                    self.motions.poses.insert(to.clone(), p);
                    self.motions.pose = Some(to.clone());
                    self.motions.dirty = true;
                    Ok(format!("pose {sel} duplicated as {to}"))
                });
                self.say(r);
            }
            if ui.button("Delete pose").clicked() {
                let r = self.delete_pose(&sel);
                self.say(r);
            }
            if ui
                .add_enabled(drives, egui::Button::new("Apply pose on Kaspar"))
                .on_disabled_hover_text("no session drives Kaspar, or it is stopped")
                .clicked()
                && let Some(p) = self.motions.poses.get(&sel)
            {
                out.push(Command::Body(BodyRequest::Install {
                    poses: BTreeMap::from([(sel.clone(), p.clone())]),
                    gestures: BTreeMap::new(),
                }));
                out.push(Command::Pose(sel.clone()));
            }
        });
    }

    fn rename_pose(&mut self, from: &str, to: &str) -> Result<String, String> {
        if game_pose(from) {
            return Err(format!("the game uses pose {from}: it keeps its name"));
        }
        if self.motions.poses.contains_key(to) {
            return Err(format!("there is a pose {to} already"));
        }
        let Some(p) = self.motions.poses.remove(from) else {
            return Err(format!("no pose {from}"));
        };
        self.motions.poses.insert(to.to_string(), p);
        // the gestures follow the new name
        for steps in self.motions.gestures.values_mut() {
            for s in steps.iter_mut().filter(|s| s.pose == from) {
                s.pose = to.to_string();
            }
        }
        self.motions.pose = Some(to.to_string());
        self.motions.dirty = true;
        Ok(format!("pose {from} renamed {to}"))
    }

    fn delete_pose(&mut self, name: &str) -> Result<String, String> {
        if game_pose(name) {
            return Err(format!("the game uses pose {name}: it cannot be deleted"));
        }
        let users: Vec<&String> = self
            .motions
            .gestures
            .iter()
            .filter(|(_, steps)| steps.iter().any(|s| s.pose == name))
            .map(|(g, _)| g)
            .collect();
        if !users.is_empty() {
            return Err(format!(
                "pose {name} is a keyframe of {}: take it out of them first",
                users
                    .iter()
                    .map(|g| format!("gesture {g}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        self.motions.poses.remove(name);
        self.motions.pose = None;
        self.motions.dirty = true;
        Ok(format!("pose {name} deleted"))
    }

    fn gestures_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        seen: &Seen<'_>,
        drives: bool,
        out: &mut Vec<Command>,
    ) {
        ui.strong("Gestures");
        pick_ui(
            ui,
            "gesture",
            self.motions.gestures.keys(),
            &mut self.motions.gesture,
        );
        ui.horizontal_wrapped(|ui| self.gesture_list_buttons(ui, &seen.game_gestures));
        let Some(g) = self.motions.gesture.clone() else {
            return;
        };
        let Some(mut steps) = self.motions.gestures.get(&g).cloned() else {
            return;
        };
        let before = steps.clone();
        let keep_one = seen.game_gestures.contains(&g);
        self.keyframes_ui(ui, &mut steps, keep_one);
        let from: Vec<f64> = match seen.snap {
            Some(s) if s.body.present.iter().any(Option::is_some) => base
                .joints
                .iter()
                .zip(s.body.present.iter().chain(std::iter::repeat(&None)))
                .map(|(j, p)| p.unwrap_or(j.rest_deg))
                .collect(),
            _ => base.joints.iter().map(|j| j.rest_deg).collect(),
        };
        let planned = plan(base, &self.motions.poses, &steps, &from);
        super::timeline::timeline_ui(ui, &mut steps, &planned);
        for (k, kf) in planned.keyframes.iter().enumerate() {
            for s in &kf.slowed {
                ui.colored_label(
                    egui::Color32::from_rgb(180, 90, 0),
                    format!(
                        "keyframe {} slowed down: {} would need {:.0} deg/s, its limit is {:.0}: the move takes {:.2} s",
                        k + 1,
                        s.joint,
                        s.wanted_deg_s,
                        s.limit_deg_s,
                        kf.move_s
                    ),
                );
            }
        }
        if steps != before {
            self.motions.gestures.insert(g.clone(), steps.clone());
            self.motions.dirty = true;
        }
        self.curves_ui(ui, &planned);
        let gesture = super::play::Edited {
            name: &g,
            steps: &steps,
        };
        self.play_ui(ui, base, gesture, seen, drives, out);
    }

    fn gesture_list_buttons(&mut self, ui: &mut egui::Ui, game_gestures: &[String]) {
        if ui.button("New gesture").clicked() {
            let r = self.typed_name().and_then(|name| {
                if self.motions.gestures.contains_key(&name) {
                    return Err(format!("there is a gesture {name} already"));
                }
                self.motions.gestures.insert(name.clone(), Vec::new());
                self.motions.gesture = Some(name.clone());
                self.motions.dirty = true;
                Ok(format!(
                    "gesture {name} made: select a pose and add it as a keyframe"
                ))
            });
            self.say(r);
        }
        let Some(sel) = self.motions.gesture.clone() else {
            return;
        };
        let rename = ui.button("Rename gesture").clicked();
        let duplicate = ui.button("Duplicate gesture").clicked();
        if rename && game_gestures.contains(&sel) {
            self.say(Err(format!(
                "the game plays gesture {sel} after a press: it keeps its name"
            )));
        } else if rename || duplicate {
            let r = self.typed_name().and_then(|to| {
                if self.motions.gestures.contains_key(&to) {
                    return Err(format!("there is a gesture {to} already"));
                }
                let steps = self.motions.gestures.get(&sel).cloned().unwrap_or_default();
                if rename {
                    self.motions.gestures.remove(&sel);
                }
                self.motions.gestures.insert(to.clone(), steps);
                self.motions.gesture = Some(to.clone());
                self.motions.dirty = true;
                Ok(format!(
                    "gesture {sel} {} {to}",
                    if rename { "renamed" } else { "duplicated as" }
                ))
            });
            self.say(r);
        }
        if ui.button("Delete gesture").clicked() {
            if game_gestures.contains(&sel) {
                self.say(Err(format!(
                    "the game plays gesture {sel} after a press (the configuration's protocol): it cannot be \
                     deleted"
                )));
            } else {
                self.motions.gestures.remove(&sel);
                self.motions.gesture = None;
                self.motions.dirty = true;
                self.say(Ok(format!("gesture {sel} deleted")));
            }
        }
    }

    /// The keyframes as rows: the pose, the time to reach it (0: at the joints' limits) and the hold.
    fn keyframes_ui(&mut self, ui: &mut egui::Ui, steps: &mut Vec<GestureStep>, keep_one: bool) {
        let poses: Vec<String> = self.motions.poses.keys().cloned().collect();
        let mut remove = None;
        let mut up = None;
        egui::Grid::new("keyframes").striped(true).show(ui, |ui| {
            for (k, s) in steps.iter_mut().enumerate() {
                ui.label(format!("{}", k + 1));
                egui::ComboBox::from_id_salt(("keyframe-pose", k))
                    .selected_text(s.pose.as_str())
                    .show_ui(ui, |ui| {
                        for p in &poses {
                            ui.selectable_value(&mut s.pose, p.clone(), p);
                        }
                    });
                let mut move_s = s.move_s.filter(|m| m.is_finite()).unwrap_or(0.0);
                let r = ui.add(
                    egui::Slider::new(&mut move_s, 0.0..=MAX_KEYFRAME_S)
                        .text(format!("move {} (s)", k + 1))
                        .custom_formatter(|v, _| format!("{v:.2}")),
                );
                if r.changed() {
                    // a typed "nan" is no time: at the limit
                    s.move_s = (move_s.is_finite() && move_s > 0.0).then_some(move_s);
                }
                ui.add(
                    egui::Slider::new(&mut s.hold_s, 0.0..=MAX_KEYFRAME_S)
                        .text(format!("hold {} (s)", k + 1))
                        .custom_formatter(|v, _| format!("{v:.2}")),
                );
                if !s.hold_s.is_finite() {
                    s.hold_s = 0.0;
                }
                if k > 0 && ui.small_button(format!("up {}", k + 1)).clicked() {
                    up = Some(k);
                }
                if ui.small_button(format!("remove {}", k + 1)).clicked() {
                    remove = Some(k);
                }
                ui.end_row();
            }
        });
        if let Some(k) = up {
            steps.swap(k - 1, k);
        }
        if let Some(k) = remove {
            if keep_one && steps.len() == 1 {
                self.say(Err(
                    "the game plays this gesture after a press: it keeps at least one keyframe"
                        .into(),
                ));
            } else {
                steps.remove(k);
            }
        }
        let pose = self.motions.pose.clone().or_else(|| poses.first().cloned());
        if ui
            .add_enabled(
                pose.is_some(),
                egui::Button::new("Add the selected pose as a keyframe"),
            )
            .clicked()
            && let Some(pose) = pose
        {
            steps.push(GestureStep {
                pose,
                move_s: Some(1.0),
                hold_s: 0.3,
            });
        }
        ui.small("move 0: at each joint's speed limit");
    }
}
