//! A gesture previewed on the simulated Kaspar (standing where Kaspar is) and played on Kaspar: Play only
//! once the gesture as it is now was previewed to its end, never twice at once, never onto a joint whose
//! torque is off.

use super::*;
use crate::body::keyframes::plan;

/// A gesture as the panel edits it: its name and its steps now.
#[derive(Clone, Copy)]
pub(super) struct Edited<'a> {
    pub name: &'a str,
    pub steps: &'a [GestureStep],
}

impl BodyPanel {
    pub(super) fn play_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        gesture: Edited<'_>,
        seen: &Seen<'_>,
        drives: bool,
        out: &mut Vec<Command>,
    ) {
        let Edited { name: g, steps } = gesture;
        let used: BTreeMap<String, Pose> = steps
            .iter()
            .filter_map(|s| {
                self.motions
                    .poses
                    .get(&s.pose)
                    .map(|p| (s.pose.clone(), p.clone()))
            })
            .collect();
        let running = self.previewing();
        self.preview_ended();
        let previewed = self
            .motions
            .previewed
            .as_ref()
            .is_some_and(|(n, s, p)| n == g && s == steps && *p == used);
        let held = seen
            .snap
            .map(|s| s.held_by_hand.clone())
            .unwrap_or_default();
        let free: Vec<&String> = used
            .values()
            .flat_map(|p| p.keys())
            .filter(|j| held.contains(j))
            .collect();
        let playing = self
            .motions
            .playing_until
            .is_some_and(|t| Instant::now() < t);
        if playing {
            ui.ctx().request_repaint_after(Duration::from_millis(200));
        }
        ui.horizontal_wrapped(|ui| {
            if ui
                .add_enabled(
                    !steps.is_empty() && !running,
                    egui::Button::new("Preview on the simulated Kaspar"),
                )
                .clicked()
            {
                self.start_preview(ui.ctx(), base, gesture, &used, seen, out);
            }
            if running && ui.button("Stop the preview").clicked() {
                self.stop("the panel's Stop the preview");
            }
            let why = if !drives {
                "no session drives Kaspar, or it is stopped".to_string()
            } else if !free.is_empty() {
                format!(
                    "it moves {}, whose torque is off",
                    free.iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            } else if playing {
                "it is playing".to_string()
            } else {
                "preview the gesture as it is now, to its end, first".to_string()
            };
            let play = ui
                .add_enabled(
                    drives && previewed && !running && !playing && free.is_empty(),
                    egui::Button::new("Play on Kaspar"),
                )
                .on_disabled_hover_text(why);
            if play.clicked() {
                let from: Vec<f64> = base.joints.iter().map(|j| j.rest_deg).collect();
                let mut all = self.motions.poses.clone();
                all.extend(used.clone());
                let total = plan(base, &all, steps, &from).total_s;
                // as long as it takes from the farthest start, and a moment more
                self.motions.playing_until =
                    Some(Instant::now() + crate::bounds::seconds(total.max(0.0) * 2.0 + 0.5));
                out.push(Command::Body(BodyRequest::Install {
                    poses: used.clone(),
                    gestures: BTreeMap::from([(g.to_string(), steps.to_vec())]),
                }));
                out.push(Command::Gesture(g.to_string()));
            }
        });
        self.preview_status_ui(ui);
    }

    /// Starts the preview of gesture `g` as it is now, on a simulator that stands where Kaspar is.
    fn start_preview(
        &mut self,
        ctx: &egui::Context,
        base: &BodyConfig,
        gesture: Edited<'_>,
        used: &BTreeMap<String, Pose>,
        seen: &Seen<'_>,
        out: &mut Vec<Command>,
    ) {
        let Edited { name: g, steps } = gesture;
        // the simulator stands where Kaspar is, so the preview starts where a play would
        let stand: Vec<(String, f64)> = seen
            .snap
            .map(|s| {
                base.joints
                    .iter()
                    .zip(&s.body.present)
                    .filter_map(|(j, p)| p.map(|d| (j.name.clone(), d)))
                    .collect()
            })
            .unwrap_or_default();
        let mut body = base.clone();
        body.poses.extend(used.clone());
        body.gestures.insert(g.to_string(), steps.to_vec());
        let ctx = ctx.clone();
        let started = body.validate().map_err(|e| e.to_string()).and_then(|()| {
            Preview::start(body, g, stand, Box::new(move || ctx.request_repaint()))
                .map_err(|e| e.to_string())
        });
        match started {
            Ok(p) => {
                self.preview = Some(p);
                self.motions.previewing = Some((g.to_string(), steps.to_vec(), used.clone()));
                if seen.snap.is_some() {
                    out.push(Command::Body(BodyRequest::Previewed {
                        gesture: g.to_string(),
                    }));
                }
            }
            Err(e) => self.say(Err(format!("the preview could not start: {e}"))),
        }
    }

    /// A preview that played its gesture to its end (not stopped, no error) makes it previewed.
    fn preview_ended(&mut self) {
        if !self.previewing()
            && let Some(p) = &self.preview
            && let Some(candidate) = self.motions.previewing.take()
        {
            let s = p.state();
            if s.error.is_none() && !s.stopped {
                self.motions.previewed = Some(candidate);
            }
        }
    }

    /// How the preview went, and the robot's warnings in it (a keyframe slowed down).
    fn preview_status_ui(&self, ui: &mut egui::Ui) {
        if let Some(p) = &self.preview {
            let s = p.state();
            let line = match (&s.error, s.done, s.stopped) {
                (Some(e), _, _) => format!("preview of {}: {e}", s.gesture),
                (None, _, true) => format!("preview of {} stopped", s.gesture),
                (None, true, _) => format!("preview of {} played", s.gesture),
                (None, false, _) => format!("previewing {} on the simulated Kaspar", s.gesture),
            };
            ui.label(line);
            for w in &s.warnings {
                ui.small(w);
            }
        }
    }
}
