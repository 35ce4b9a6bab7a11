//! The Body panel: every joint of Kaspar's body with its limits, rest and speed limit, a slider (and a typed
//! value) that moves it through the session's one gate, its present position read back a few times a second
//! by the session's thread; a limb freed for the researcher's hand and a pose captured from it; the poses and
//! gestures of the body file, made and changed here (`body_panel/motions.rs`), previewed on the simulated
//! Kaspar of the same body, played on Kaspar and saved back into the file. The panel reads snapshots and
//! returns commands: it never drives a servo itself.

mod bench;
mod hand;
mod motions;
mod play;
mod saving;
mod timeline;

pub use motions::MAX_KEYFRAME_S;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use eframe::egui;

use crate::robot::body::save::BodyFile;
use crate::robot::body::{BodyConfig, GestureStep};
use crate::robot::{Pose, RESUME_SPEED_SCALE};
use crate::run::preview::Preview;
use crate::session::{BodyRequest, Command};
use crate::view::Snapshot;

/// How often the panel asks for the joints' present positions while it is open.
pub const READBACK: Duration = Duration::from_millis(250);
/// How long a slider the researcher moved keeps its value before it follows its joint again.
const FOLLOW_AFTER: Duration = Duration::from_millis(1500);
/// The shortest time between two goals of a slider being dragged.
const DRAG_SEND: Duration = Duration::from_millis(100);

/// The poses and gestures as edited, with what is selected and whether the selected gesture was previewed
/// as it is now.
#[derive(Debug, Default)]
pub(crate) struct Motions {
    poses: BTreeMap<String, Pose>,
    gestures: BTreeMap<String, Vec<GestureStep>>,
    pose: Option<String>,
    gesture: Option<String>,
    /// The name typed for a new, renamed or duplicated pose or gesture.
    name: String,
    /// The gesture last previewed, as it was then (Play on Kaspar wants a preview of what it plays).
    previewed: Option<(String, Vec<GestureStep>, BTreeMap<String, Pose>)>,
    /// The gesture being previewed, as it was: it counts as previewed once the preview played it to its
    /// end (not stopped, no error).
    previewing: Option<(String, Vec<GestureStep>, BTreeMap<String, Pose>)>,
    /// A play on Kaspar under way until then: Play is off meanwhile (a second click would restart it).
    playing_until: Option<Instant>,
    /// Changed since the last save.
    dirty: bool,
}

/// The sliders: each joint's value, when the last goal went, and a pose being captured.
#[derive(Debug, Default)]
struct Jog {
    values: Vec<f64>,
    /// When each slider was last moved by the researcher: an untouched one follows the joint's position.
    touched: Vec<Option<Instant>>,
    last_read: Option<Instant>,
    last_sent: Option<Instant>,
    /// A dragged slider whose latest value was not sent yet (at most one goal a tenth of a second).
    unsent: Option<usize>,
    /// The limb chosen for torque off (an index into [`limbs`]).
    limb: usize,
    capture_name: String,
    /// A pose's name whose replacement by a capture was asked once: a second Capture replaces it.
    confirm_replace: Option<(String, Instant)>,
    /// A capture asked for: the pose's name, and the body it must differ from.
    capturing: Option<(String, usize)>,
}

/// The Body panel.
#[derive(Default)]
pub struct BodyPanel {
    pub open: bool,
    /// The body file edited (none: the built-in body, which is saved as a new file).
    file: Option<BodyFile>,
    /// The body as opened: its joints, and the base of a save.
    base: Option<BodyConfig>,
    motions: Motions,
    jog: Jog,
    preview: Option<Preview>,
    /// The path typed for Save as.
    save_as: String,
    /// What the last action came to (an error is red).
    message: Option<(bool, String)>,
    /// Connect Kaspar without a session (true) or let it go (false), asked this frame.
    bench_ask: Option<bool>,
    /// The researcher checked that nobody is within Kaspar's reach before releasing the panel's stop.
    clear_to_release: bool,
    /// Open the file again was pressed once with unsaved changes.
    confirm_reopen: bool,
    /// A file the panel saved as: the console's next sessions use it.
    saved_as: Option<PathBuf>,
}

/// Who drives Kaspar for the panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchState {
    /// A session does.
    Session,
    /// Nobody: the panel can connect Kaspar itself.
    Off,
    /// The panel connected it (no session), in this stop state.
    Connected(crate::stop::StopState),
}

/// What the panel sees of the console this frame.
pub struct Seen<'a> {
    pub bench: BenchState,
    /// The gestures the game plays after a press (the configuration's protocol): kept, not renamed.
    pub game_gestures: Vec<String>,
    pub snap: Option<&'a Snapshot>,
    /// The robot is stopped (latched or released, not resumed).
    pub stopped: bool,
    /// The body file the console's sessions use (none: the built-in one).
    pub body_file: Option<&'a std::path::Path>,
}

/// The limbs the panel frees as one (head, arms, eyes, mouth), then each joint on its own.
pub fn limbs(body: &BodyConfig) -> Vec<(String, Vec<String>)> {
    type Of = fn(&str) -> bool;
    let kinds: [(&str, Of); 5] = [
        ("head", |n| n.contains("HEAD") || n.contains("TORSO")),
        ("left arm", |n| {
            n.starts_with("ARM_L") || n.starts_with("L_")
        }),
        ("right arm", |n| {
            n.starts_with("ARM_R") || n.starts_with("R_")
        }),
        ("eyes", |n| n.contains("EYE")),
        ("mouth", |n| n.contains("MOUTH")),
    ];
    let names: Vec<&str> = body.joints.iter().map(|j| j.name.as_str()).collect();
    let mut out: Vec<(String, Vec<String>)> = kinds
        .iter()
        .map(|(label, of)| {
            let joints = names.iter().filter(|n| of(n)).map(|n| (*n).to_string());
            ((*label).to_string(), joints.collect::<Vec<_>>())
        })
        .filter(|(_, j)| !j.is_empty())
        .collect();
    out.extend(
        names
            .iter()
            .map(|n| ((*n).to_string(), vec![(*n).to_string()])),
    );
    out
}

fn is_joint(body: &BodyConfig, name: &str) -> bool {
    body.joint_index(name).is_some()
}

impl BodyPanel {
    /// The poses and gestures as the panel holds them (for the tests and the save).
    pub fn poses(&self) -> &BTreeMap<String, Pose> {
        &self.motions.poses
    }

    pub fn gestures(&self) -> &BTreeMap<String, Vec<GestureStep>> {
        &self.motions.gestures
    }

    /// The preview on the simulated Kaspar, if one was started.
    pub fn preview(&self) -> Option<&Preview> {
        self.preview.as_ref()
    }

    /// Whether the researcher asked to connect Kaspar without a session (true) or to let it go (false).
    pub fn take_bench_ask(&mut self) -> Option<bool> {
        self.bench_ask.take()
    }

    /// A body file saved as, for the console's next sessions.
    pub fn take_saved_as(&mut self) -> Option<PathBuf> {
        self.saved_as.take()
    }

    /// Says what went wrong (connecting Kaspar).
    pub fn say_error(&mut self, message: &str) {
        self.message = Some((false, message.to_string()));
    }

    /// The console's stop reaches a preview as it reaches the robot.
    pub fn stop(&self, by: &str) {
        if let Some(p) = &self.preview {
            p.stop(by);
        }
    }

    pub fn previewing(&self) -> bool {
        self.preview.as_ref().is_some_and(Preview::is_running)
    }

    /// Opens the body file (or the built-in body) when the panel first shows.
    fn load(&mut self, body_file: Option<&std::path::Path>) {
        if self.base.is_some() {
            return;
        }
        let loaded = match body_file {
            Some(p) => BodyFile::open(p).map(|(f, b)| (Some(f), b)),
            None => BodyConfig::kaspar_1c().map(|b| (None, b)),
        };
        match loaded {
            Ok((file, body)) => {
                self.motions.poses.clone_from(&body.poses);
                self.motions.gestures.clone_from(&body.gestures);
                self.jog.values = body.joints.iter().map(|j| j.rest_deg).collect();
                self.save_as = match &file {
                    Some(f) => f.path.with_extension("new.ron").display().to_string(),
                    None => format!("{}.ron", body.name.to_lowercase().replace(' ', "-")),
                };
                self.file = file;
                self.base = Some(body);
            }
            Err(e) => self.message = Some((false, crate::files::chain(&e))),
        }
    }

    /// Draws the panel; returns the commands for the session.
    pub fn ui(&mut self, ui: &mut egui::Ui, seen: &Seen<'_>) -> Vec<Command> {
        let mut out = Vec::new();
        self.load(seen.body_file);
        ui.horizontal(|ui| {
            ui.heading("Body");
            if ui.button("Close the Body panel").clicked() {
                self.open = false;
            }
        });
        let Some(base) = self.base.clone() else {
            if let Some((_, m)) = &self.message {
                ui.colored_label(egui::Color32::RED, m);
            }
            return out;
        };
        let live = seen.snap.and_then(|s| s.body.config.clone());
        let where_ = match &self.file {
            Some(f) => f.path.display().to_string(),
            None => "the built-in body (Save as writes a file of its own)".into(),
        };
        ui.label(format!("{}: {where_}", base.name));
        let drives = live.is_some() && !seen.stopped;
        self.bench_ui(ui, seen, &mut out);
        if live.is_some() && seen.stopped {
            ui.colored_label(
                egui::Color32::RED,
                "Stopped: nothing moves until the stop is released and Kaspar resumed",
            );
        }
        if let Some(s) = seen.snap {
            self.readback(s, &mut out);
            if s.body.config.is_some() {
                // the present positions keep coming while nothing else redraws the window
                ui.ctx().request_repaint_after(READBACK);
            }
        }
        ui.small("G, R and the other keys of the game are off while this panel is open; Esc still stops Kaspar.");
        if let Some((ok, m)) = &self.message {
            let color = if *ok {
                egui::Color32::from_rgb(40, 130, 60)
            } else {
                egui::Color32::RED
            };
            ui.colored_label(color, m);
        }
        egui::ScrollArea::vertical().show(ui, |ui| {
            egui::CollapsingHeader::new("Joints")
                .default_open(true)
                .show(ui, |ui| {
                    self.joints_ui(ui, &base, seen.snap, drives, &mut out);
                });
            self.hand_ui(ui, &base, seen.snap, live.is_some(), seen.stopped, &mut out);
            ui.separator();
            self.motions_ui(ui, &base, seen, drives, &mut out);
        });
        out
    }

    /// The live readback a few times a second (off this thread: the session reads), and a capture's pose
    /// taken into the panel once the session has it.
    fn readback(&mut self, s: &Snapshot, out: &mut Vec<Command>) {
        if s.body.config.is_none() {
            return;
        }
        if self.jog.last_read.is_none_or(|t| t.elapsed() >= READBACK) {
            out.push(Command::Body(BodyRequest::ReadJoints));
            self.jog.last_read = Some(Instant::now());
        }
        // a slider left alone shows where its joint is (moved by a gesture, by a hand, by the game)
        self.jog.touched.resize(self.jog.values.len(), None);
        for ((v, p), t) in self
            .jog
            .values
            .iter_mut()
            .zip(&s.body.present)
            .zip(&self.jog.touched)
        {
            if let Some(p) = p
                && t.is_none_or(|t| t.elapsed() >= FOLLOW_AFTER)
            {
                *v = *p;
            }
        }
        if let Some((name, before)) = self.jog.capturing.clone()
            && let Some(config) = &s.body.config
            && std::sync::Arc::as_ptr(config) as usize != before
            && let Some(pose) = config.poses.get(&name)
        {
            self.motions.poses.insert(name.clone(), pose.clone());
            self.motions.pose = Some(name.clone());
            self.motions.dirty = true;
            self.jog.capturing = None;
            self.message = Some((
                true,
                format!("pose {name} captured ({} joints)", pose.len()),
            ));
        }
    }

    fn joints_ui(
        &mut self,
        ui: &mut egui::Ui,
        base: &BodyConfig,
        snap: Option<&Snapshot>,
        drives: bool,
        out: &mut Vec<Command>,
    ) {
        let held = snap.map(|s| s.held_by_hand.clone()).unwrap_or_default();
        let present = snap.map(|s| s.body.present.clone()).unwrap_or_default();
        ui.small(format!(
            "A slider moves its joint at {:.0} % of its speed limit, within its limits.",
            RESUME_SPEED_SCALE * 100.0
        ));
        egui::Grid::new("body-joints")
            .striped(true)
            .num_columns(6)
            .show(ui, |ui| {
                for h in [
                    "joint",
                    "limits (deg)",
                    "rest",
                    "speed limit",
                    "goal",
                    "present",
                ] {
                    ui.strong(h);
                }
                ui.end_row();
                for (j, joint) in base.joints.iter().enumerate() {
                    ui.label(&joint.name);
                    ui.label(format!("{:.0} to {:.0}", joint.min_deg, joint.max_deg));
                    ui.label(format!("{:.0}", joint.rest_deg));
                    ui.label(format!("{:.0} deg/s", joint.speed_limit_deg_s));
                    let free = held.contains(&joint.name);
                    let Some(value) = self.jog.values.get_mut(j) else {
                        ui.end_row();
                        continue;
                    };
                    let enabled = drives && !free;
                    // a joint read a hair past its limit (90.04 for 90) is shown at the limit: the
                    // slider's own clamp would otherwise count as a move
                    *value = value.clamp(joint.min_deg, joint.max_deg);
                    let before = *value;
                    // shown to a tenth, never rounded: a slider that rounded its value each frame would
                    // take its own rounding for a move and send it
                    let r = ui.add_enabled(
                        enabled,
                        egui::Slider::new(value, joint.min_deg..=joint.max_deg)
                            .custom_formatter(|v, _| format!("{v:.1}"))
                            .clamping(egui::SliderClamping::Always),
                    );
                    let moved = (*value - before).abs() > 1e-9;
                    // named for a screen reader (and the tests) by its joint, shown in the first column
                    let shown = *value;
                    r.widget_info(|| egui::WidgetInfo::slider(enabled, shown, &joint.name));
                    let r = if free {
                        r.on_disabled_hover_text("torque off for the researcher's hand")
                    } else {
                        r.on_disabled_hover_text("no session drives Kaspar, or it is stopped")
                    };
                    let throttle = self.jog.last_sent.is_none_or(|t| t.elapsed() >= DRAG_SEND);
                    let last = (r.drag_stopped() || r.lost_focus()) && self.jog.unsent == Some(j);
                    // a number being typed goes when it is entered (Enter, or a click away), not at
                    // each keystroke ("9" on the way to "90")
                    let typing = r.has_focus() && !r.dragged();
                    if drives && !free && moved && (typing || (r.dragged() && !throttle)) {
                        // the drag's latest value goes when it stops, if not before
                        self.jog.unsent = Some(j);
                    } else if drives && !free && (last || (moved && (!r.dragged() || throttle))) {
                        self.jog.unsent = None;
                        out.push(Command::Body(BodyRequest::MoveJoint {
                            joint: joint.name.clone(),
                            deg: *value,
                        }));
                        self.jog.last_sent = Some(Instant::now());
                    }
                    if (moved || r.dragged())
                        && let Some(t) = self.jog.touched.get_mut(j)
                    {
                        *t = Some(Instant::now());
                    }
                    match present.get(j).copied().flatten() {
                        Some(p) => ui.label(format!("{p:.1}")),
                        None => ui.weak("-"),
                    };
                    ui.end_row();
                }
            });
    }

    /// The body file's path the panel saves to (for the console's title and the tests).
    pub fn file(&self) -> Option<PathBuf> {
        self.file.as_ref().map(|f| f.path.clone())
    }
}
