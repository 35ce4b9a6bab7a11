//! The operator console: an egui window that reads the live session's snapshot and sends it commands. It
//! never drives hardware itself; everything it does is a [`Command`] on the session's channel, collected
//! while the frame is drawn and sent once at its end.

pub mod keys;
mod panels;
pub mod review;

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use eframe::egui;

use crate::buttons::keymap::{KeyMap, behaviour};
use crate::buttons::{BoxMapping, BoxRegistry, LearnedBox, learn_mapping};
use crate::config::{Preset, Utterance};
use crate::game::{Feedback, FeedbackSource, Input};
use crate::live::{LiveHandle, LiveOptions, Snapshot};
use crate::robot::BodyConfig;
use crate::session::{Command, Supervision};
use crate::timeline::SessionMeta;
use keys::egui_key;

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

/// Frame times of the console's own work, for the status line and the README's figure.
#[derive(Debug, Default)]
pub struct FrameStats {
    recent: VecDeque<f64>,
    all: Vec<f64>,
}

impl FrameStats {
    fn push(&mut self, ms: f64) {
        if self.recent.len() == 600 {
            self.recent.pop_front();
        }
        self.recent.push_back(ms);
        if self.all.len() < 1_000_000 {
            self.all.push(ms);
        }
    }

    fn percentile(values: &[f64], q: f64) -> f64 {
        if values.is_empty() {
            return 0.0;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
    }

    /// (frames, p50 ms, p99 ms, max ms) over the whole run.
    pub fn summary(&self) -> (usize, f64, f64, f64) {
        let max = self.all.iter().copied().fold(0.0, f64::max);
        (
            self.all.len(),
            Self::percentile(&self.all, 0.5),
            Self::percentile(&self.all, 0.99),
            max,
        )
    }
}

/// The console.
pub struct ConsoleApp {
    defaults: LiveOptions,
    pub form: StartForm,
    live: Option<LiveHandle>,
    body: Option<BodyConfig>,
    note: String,
    start_error: Option<String>,
    pub frames: FrameStats,
    commands: Vec<Command>,
    /// Print the frame statistics when the window closes (and every 10 s).
    pub report_frames: bool,
    last_report: Option<Instant>,
    styled: bool,
    /// Wizard-of-Oz keys from a key-map file.
    pub keymap: Option<KeyMap>,
    /// Where learned boxes are saved.
    pub boxes_path: std::path::PathBuf,
    devices: Vec<crate::buttons::hid::HidDeviceEntry>,
    registry: BoxRegistry,
    device_error: Option<String>,
    learning: Option<Learning>,
    box_message: Option<String>,
    /// Kaspar's loudness, 0 to 1, kept across sessions.
    volume: f32,
    /// File > Open: a recorded session (or folder) reviewed in this window while no session runs.
    pub reviewing: Option<review::ReviewApp>,
    /// The open dialog: the path typed in it, and the recorded sessions listed when it opened.
    open_dialog: Option<(String, Vec<std::path::PathBuf>)>,
    open_error: Option<String>,
    /// The Release stop button was clicked once: a second click before this time releases.
    release_armed: Option<Instant>,
    /// Since when the release key has been held.
    release_key_since: Option<Instant>,
    /// Start a session with the form's defaults at the first frame (`gui --start`).
    pub autostart: bool,
}

/// The key that releases the stop when held for [`RELEASE_HOLD`].
pub const RELEASE_KEY: egui::Key = egui::Key::F8;
/// How long the release key must be held.
pub const RELEASE_HOLD: Duration = Duration::from_secs(1);
/// How long the first click of Release stop waits for the confirming second.
pub const RELEASE_CONFIRM: Duration = Duration::from_secs(4);

/// The learning step of a new button box.
struct Learning {
    vendor_id: u16,
    product_id: u16,
    name: String,
    /// None for a box that appears as a keyboard.
    tap: Option<crate::buttons::hid::ReportTap>,
    step: LearnStep,
}

enum LearnStep {
    Release,
    Green {
        idle: Vec<u8>,
        seen: u64,
    },
    Red {
        idle: Vec<u8>,
        green: Vec<u8>,
    },
    GreenKey,
    RedKey {
        green: String,
    },
    /// Learning a stop switch: nothing pressed, then the stop held down.
    StopRelease,
    StopPress {
        idle: Vec<u8>,
        seen: u64,
    },
    /// Learning the stop key of a device that types keys.
    StopKey,
}

impl ConsoleApp {
    pub fn new(defaults: LiveOptions) -> Self {
        let cfg = &defaults.config;
        let form = StartForm {
            group_id: String::new(),
            condition: String::new(),
            preset: Preset::Study,
            alpha: cfg.learner.alpha,
            beta: cfg.learner.beta,
            express_uncertainty: cfg.speech.express_uncertainty,
            deduction: cfg.protocol.deduction,
            swap_rounds: cfg.protocol.swap_rounds,
            teach_pointing: cfg.protocol.teach_pointing,
            true_toys: vec![None; cfg.locations],
            supervision: SupervisionChoice::Off,
            countdown_s: 3.0,
        };
        let body = match &defaults.robot.body {
            Some(p) => BodyConfig::load(p).ok(),
            None => BodyConfig::kaspar_1c().ok(),
        };
        Self {
            defaults,
            form,
            live: None,
            body,
            note: String::new(),
            start_error: None,
            frames: FrameStats::default(),
            commands: Vec::new(),
            report_frames: false,
            last_report: None,
            styled: false,
            keymap: None,
            boxes_path: std::path::PathBuf::from("boxes.ron"),
            devices: Vec::new(),
            registry: BoxRegistry::default(),
            device_error: None,
            learning: None,
            box_message: None,
            volume: 1.0,
            reviewing: None,
            open_dialog: None,
            open_error: None,
            release_armed: None,
            release_key_since: None,
            autostart: false,
        }
    }

    /// The running session, if any.
    pub fn live(&self) -> Option<&LiveHandle> {
        self.live.as_ref()
    }

    /// Starts a session from the form.
    pub fn start_session(&mut self, ctx: &egui::Context) {
        let f = &self.form;
        let mut opts = self.defaults.clone();
        let cfg = &mut opts.config;
        cfg.learner = f.preset.params();
        if f.preset == Preset::Study {
            cfg.learner.alpha = f.alpha;
            cfg.learner.beta = f.beta;
        }
        cfg.speech.express_uncertainty = f.express_uncertainty;
        cfg.protocol.deduction = f.deduction;
        cfg.protocol.swap_rounds = f.swap_rounds;
        cfg.protocol.teach_pointing = f.teach_pointing;
        opts.meta = SessionMeta {
            group_id: f.group_id.trim().to_string(),
            condition: f.condition.trim().to_string(),
            notes: String::new(),
            mode: "live".into(),
        };
        opts.placement = f.true_toys.iter().copied().collect::<Option<Vec<usize>>>();
        opts.supervision = match f.supervision {
            SupervisionChoice::Off => Supervision::Off,
            SupervisionChoice::WaitForGo => Supervision::WaitForGo,
            SupervisionChoice::Countdown => Supervision::Countdown {
                seconds: f.countdown_s,
            },
        };
        if self.defaults.seed == 0 {
            opts.seed = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_micros() as u64 % 1_000_000_000)
                .unwrap_or(1);
        }
        let ctx = ctx.clone();
        // the old session (if any) ends and records its end
        if let Some(old) = self.live.take() {
            old.close(crate::timeline::ended::NORMAL, "a new session was started");
        }
        match LiveHandle::start(opts, Box::new(move || ctx.request_repaint())) {
            Ok(h) => {
                if self.volume < 1.0 {
                    h.send(Command::SetVolume(self.volume));
                }
                self.live = Some(h);
                self.start_error = None;
            }
            Err(e) => self.start_error = Some(format!("{e:#}")),
        }
    }

    fn send(&mut self, command: Command) {
        self.commands.push(command);
    }

    /// STOP, at once: the stop path reaches the servos from this frame, whatever the session thread does;
    /// the session is told after.
    pub fn stop_now(&mut self, by: &str) {
        if let Some(live) = &self.live {
            live.stop(by);
        }
        self.release_armed = None;
    }

    /// Whether the robot is stopped, from the latch itself.
    fn is_stopped(&self) -> bool {
        self.live
            .as_ref()
            .is_some_and(|l| l.stop_state() != crate::stop::StopState::Running)
    }

    fn feedback(&mut self, value: Feedback, source: FeedbackSource) {
        self.send(Command::Game(Input::Feedback { value, source }));
    }

    /// Draws the whole window (also used by the tests' harness).
    pub fn draw(&mut self, ui: &mut egui::Ui) {
        let started = Instant::now();
        if !self.styled {
            // a light theme reads better in a bright classroom
            ui.ctx().set_visuals(egui::Visuals::light());
            self.styled = true;
        }
        if let Some(r) = self.reviewing.as_mut() {
            let mut back = false;
            egui::Panel::top("review-back").show(ui, |ui| {
                back = ui.button("Back to the console").clicked();
            });
            r.draw(ui);
            if back {
                self.reviewing = None;
            }
            return;
        }
        if std::mem::take(&mut self.autostart) {
            let ctx = ui.ctx().clone();
            self.start_session(&ctx);
        }
        let snap = self.live.as_ref().map(|l| l.snapshot());
        self.keys(ui, snap.as_deref());
        egui::Panel::top("status").show(ui, |ui| self.status_bar(ui, snap.as_deref()));
        egui::Panel::bottom("footer").show(ui, |ui| self.footer(ui));
        egui::Panel::left("controls")
            .resizable(false)
            .exact_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| match &snap {
                    Some(s) => self.controls(ui, s),
                    None => self.start_form(ui),
                });
            });
        egui::CentralPanel::default().show(ui, |ui| match &snap {
            Some(s) => panels::learner_view(ui, s),
            None => {
                ui.heading("No session running");
                ui.label("Fill in the form on the left and press Start session.");
                if let Some(e) = &self.start_error {
                    ui.colored_label(egui::Color32::RED, e);
                }
                self.open_panel(ui);
            }
        });
        if let Some(s) = &snap
            && s.countdown_s.is_some()
        {
            ui.ctx().request_repaint_after(Duration::from_millis(100));
        }
        if let Some(live) = &self.live {
            for c in self.commands.drain(..) {
                live.send(c);
            }
        } else {
            self.commands.clear();
        }
        let ms = started.elapsed().as_secs_f64() * 1e3;
        if self.report_frames && ms > 2.0 {
            eprintln!("slow frame {}: {ms:.2} ms", self.frames.all.len());
        }
        self.frames.push(ms);
        if self.report_frames
            && self
                .last_report
                .is_none_or(|t| t.elapsed() > Duration::from_secs(10))
        {
            self.last_report = Some(Instant::now());
            let (n, p50, p99, max) = self.frames.summary();
            eprintln!("console frames: {n}, p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms");
        }
    }

    fn keys(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        let typing = ui.ctx().egui_wants_keyboard_input();
        let pressed = |k: egui::Key| ui.input(|i| i.key_pressed(k));
        if snap.is_none() {
            return;
        }
        // the stop works even while typing
        if pressed(egui::Key::Escape) {
            self.stop_now("Esc");
        }
        if let Some(BoxMapping::StopKey { key }) =
            self.defaults.stop_switch.as_ref().map(|b| &b.mapping)
            && egui_key(key).is_some_and(pressed)
        {
            self.stop_now("the stop key");
        }
        // the release key must be held: a brush against it releases nothing
        let held = ui.input(|i| i.key_down(RELEASE_KEY));
        match (held, self.release_key_since) {
            (true, None) => self.release_key_since = Some(Instant::now()),
            (true, Some(since)) if since.elapsed() >= RELEASE_HOLD => {
                if self
                    .live
                    .as_ref()
                    .is_some_and(|l| l.stop_state() == crate::stop::StopState::Stopped)
                {
                    self.send(Command::ReleaseStop);
                }
                self.release_key_since = Some(Instant::now() + Duration::from_secs(3600));
            }
            (true, Some(_)) => ui.ctx().request_repaint_after(Duration::from_millis(50)),
            (false, _) => self.release_key_since = None,
        }
        if typing {
            return;
        }
        if pressed(egui::Key::G) {
            self.feedback(Feedback::Green, FeedbackSource::Keyboard);
        }
        if pressed(egui::Key::R) {
            self.feedback(Feedback::Red, FeedbackSource::Keyboard);
        }
        if pressed(egui::Key::U) {
            self.send(Command::Undo);
        }
        if pressed(egui::Key::P) {
            let paused = snap.is_some_and(|s| s.paused);
            self.send(Command::Game(if paused {
                Input::Resume
            } else {
                Input::Pause
            }));
        }
        if pressed(egui::Key::Enter) {
            self.send(Command::Go { token: None });
        }
        if pressed(egui::Key::V) {
            self.send(Command::Veto);
        }
        if pressed(egui::Key::B) {
            self.send(Command::Bookmark("bookmark".into()));
        }
        if let Some(BoxMapping::Keyboard { green, red }) =
            self.defaults.button_box.as_ref().map(|b| b.mapping.clone())
        {
            if egui_key(&green).is_some_and(pressed) {
                self.feedback(Feedback::Green, FeedbackSource::ButtonBox);
            }
            if egui_key(&red).is_some_and(pressed) {
                self.feedback(Feedback::Red, FeedbackSource::ButtonBox);
            }
        }
        if let Some(map) = &self.keymap {
            let mut fired = Vec::new();
            for b in &map.bindings {
                if b.keys.iter().filter_map(|k| egui_key(k)).any(pressed) {
                    fired.push(behaviour(
                        &b.sequence,
                        &self.defaults.config,
                        self.body.as_ref(),
                    ));
                }
            }
            for c in fired {
                self.send(c);
            }
        }
    }

    /// File > Open: a path to type (a session or a folder of them) and the recorded sessions to pick from.
    fn open_panel(&mut self, ui: &mut egui::Ui) {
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
            Some(p) => match review::open(&p) {
                Ok(o) => {
                    self.reviewing = Some(review::ReviewApp::new(o));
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

    fn status_bar(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        ui.horizontal(|ui| {
            ui.menu_button("File", |ui| {
                let idle = self.live.is_none();
                if ui
                    .add_enabled(idle, egui::Button::new("Open for review..."))
                    .on_disabled_hover_text("end the running session first")
                    .clicked()
                {
                    // listed once, when the dialog opens, never in every frame
                    let dir = &self.defaults.sessions_dir;
                    let files = crate::timeline::timeline_files(dir).unwrap_or_default();
                    self.open_dialog = Some((dir.display().to_string(), files));
                    ui.close();
                }
            });
            ui.heading("kaspar-teach");
            ui.separator();
            if let Some(s) = snap {
                for p in &s.parts {
                    let (color, word) = if p.ok {
                        (egui::Color32::from_rgb(40, 160, 60), "ok")
                    } else if p.name == "robot" {
                        (egui::Color32::RED, "LOST")
                    } else {
                        (egui::Color32::from_rgb(200, 120, 0), "missing")
                    };
                    ui.colored_label(color, format!("{}: {word}", p.name))
                        .on_hover_text(&p.detail);
                }
                if let Some(state) = self.live.as_ref().and_then(|l| l.stop_switch_state()) {
                    match state {
                        crate::buttons::hid::BoxState::Connected => ui
                            .colored_label(egui::Color32::from_rgb(40, 160, 60), "stop switch: ok"),
                        crate::buttons::hid::BoxState::Lost(why) => ui
                            .colored_label(egui::Color32::RED, "stop switch: LOST")
                            .on_hover_text(why),
                    };
                }
            } else {
                ui.label("robot, audio, button box: connected when a session starts");
            }
            ui.separator();
            let volume = ui
                .add(
                    egui::Slider::new(&mut self.volume, 0.0..=1.0)
                        .text("Volume")
                        .custom_formatter(|v, _| format!("{:.0} %", v * 100.0)),
                )
                .on_hover_text("Kaspar's loudness");
            // one command when the researcher lets go (or steps it by key), not one per frame of a drag
            if volume.drag_stopped() || (volume.changed() && !volume.dragged()) {
                self.send(Command::SetVolume(self.volume));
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
                    .add_enabled(snap.is_some(), stop)
                    .on_hover_text("Esc: torque off on every servo; latched until released")
                    .clicked()
                {
                    self.stop_now("the STOP button");
                }
            });
        });
        if let Some(died) = self.live.as_ref().and_then(|l| l.died()) {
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
            for p in s.parts.iter().filter(|p| p.name == "robot" && !p.ok) {
                ui.colored_label(
                    egui::Color32::RED,
                    format!("Robot lost, Kaspar waits: {}", p.detail),
                );
            }
            for p in s.parts.iter().filter(|p| p.name == "audio" && !p.ok) {
                ui.colored_label(
                    egui::Color32::from_rgb(200, 120, 0),
                    format!(
                        "Audio: {}. Kaspar's sentences are shown here only.",
                        p.detail
                    ),
                );
            }
            if let Some(e) = &s.error {
                ui.colored_label(egui::Color32::RED, format!("Recording failed: {e}"));
            }
        }
    }

    /// The stopped state, unmistakable: a full-width red banner and the Release control, until released; then
    /// what Resume will do.
    fn stop_banner(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        let Some(live) = &self.live else {
            return;
        };
        let state = live.stop_state();
        if state == crate::stop::StopState::Running || snap.is_some_and(|s| s.finished) {
            return;
        }
        let holding = self
            .body
            .as_ref()
            .is_some_and(|b| b.stop == crate::robot::StopMode::HoldRest);
        let cause = snap.and_then(|s| s.stopped.clone()).unwrap_or_default();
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
                        let armed = self
                            .release_armed
                            .is_some_and(|t| t.elapsed() < RELEASE_CONFIRM);
                        let text = if armed {
                            "Click again to release the stop"
                        } else {
                            "Release stop"
                        };
                        let button = egui::Button::new(egui::RichText::new(text).size(16.0).strong());
                        if ui
                            .add(button)
                            .on_hover_text("two clicks, or hold F8 for a second; nothing moves until Resume")
                            .clicked()
                        {
                            if armed {
                                release = true;
                            } else {
                                self.release_armed = Some(Instant::now());
                                ui.ctx().request_repaint_after(RELEASE_CONFIRM);
                            }
                        }
                    } else if ui.button(egui::RichText::new("Resume").size(16.0).strong()).clicked() {
                        self.commands.push(Command::Game(Input::Resume));
                    }
                });
            });
        if release {
            self.release_armed = None;
            self.send(Command::ReleaseStop);
        }
    }

    fn footer(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.small(
                "Keys: G green, R red, U undo, P pause/resume, Enter go, V veto, B bookmark, Esc STOP, \
                 F8 (hold 1 s) release the stop",
            );
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let recent: Vec<f64> = self.frames.recent.iter().copied().collect();
                ui.small(format!(
                    "frame {:.2} ms (p99 {:.2} ms)",
                    FrameStats::percentile(&recent, 0.5),
                    FrameStats::percentile(&recent, 0.99)
                ));
                if let Some(l) = &self.live {
                    ui.small(format!("recording to {}", l.timeline().display()));
                }
            });
        });
    }

    fn start_form(&mut self, ui: &mut egui::Ui) {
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

    /// Choosing and learning the children's button box.
    fn box_section(&mut self, ui: &mut egui::Ui) {
        ui.collapsing("Button box", |ui| {
            match &self.defaults.button_box {
                Some(b) => ui.label(format!("using {:04x}:{:04x}", b.vendor_id, b.product_id)),
                None => ui.label("none: the window's buttons and keys give the feedback"),
            };
            match &self.defaults.stop_switch {
                Some(b) => ui.label(format!(
                    "stop switch {:04x}:{:04x}",
                    b.vendor_id, b.product_id
                )),
                None => ui.label("no stop switch: Esc and STOP ROBOT stop Kaspar"),
            };
            if let Some(m) = &self.box_message {
                ui.label(m);
            }
            if self.learning.is_some() {
                self.learning_ui(ui);
                return;
            }
            if ui.button("Find boxes").clicked() {
                match crate::buttons::hid::list_devices() {
                    Ok(d) => {
                        // read from disk here, once, not in every frame the list is shown
                        self.box_message = d.is_empty().then(|| {
                            "No HID device found: is the box plugged in, and readable (see the udev rule in the README)?"
                                .to_string()
                        });
                        self.registry = match BoxRegistry::load(&self.boxes_path) {
                            Ok(r) => r,
                            Err(e) => {
                                self.box_message = Some(format!("{e:#}"));
                                BoxRegistry::default()
                            }
                        };
                        self.devices = d;
                        self.device_error = None;
                    }
                    Err(e) => self.device_error = Some(e),
                }
            }
            if let Some(e) = &self.device_error {
                ui.colored_label(egui::Color32::RED, e);
            }
            let registry = &self.registry;
            let mut chosen = None;
            for d in &self.devices {
                ui.horizontal(|ui| {
                    ui.label(format!(
                        "{:04x}:{:04x} {}",
                        d.vendor_id, d.product_id, d.name
                    ));
                    if let Some(known) = registry.find(d.vendor_id, d.product_id)
                        && ui.button("Use").clicked()
                    {
                        chosen = Some((d.clone(), Some(known.mapping.clone()), None));
                    }
                    if let Some(known) = registry.find_stop(d.vendor_id, d.product_id)
                        && ui.button("Use as stop").clicked()
                    {
                        chosen = Some((d.clone(), Some(known.mapping.clone()), None));
                    }
                    if ui.button("Learn").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::Release)));
                    }
                    if ui.button("Learn as keyboard").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::GreenKey)));
                    }
                    if ui
                        .button("Learn as stop")
                        .on_hover_text("a foot switch, a big button, or a third button of the box")
                        .clicked()
                    {
                        chosen = Some((d.clone(), None, Some(LearnStep::StopRelease)));
                    }
                    if ui.button("Learn stop key").clicked() {
                        chosen = Some((d.clone(), None, Some(LearnStep::StopKey)));
                    }
                });
            }
            if let Some((d, known, step)) = chosen {
                match (known, step) {
                    (Some(mapping), _) => self.use_box(d.vendor_id, d.product_id, mapping),
                    (None, Some(step)) => {
                        let keys = matches!(step, LearnStep::GreenKey | LearnStep::StopKey);
                        self.learning = Some(Learning {
                            vendor_id: d.vendor_id,
                            product_id: d.product_id,
                            name: d.name.clone(),
                            tap: (!keys).then(|| {
                                crate::buttons::hid::ReportTap::open(d.vendor_id, d.product_id)
                            }),
                            step,
                        })
                    }
                    (None, None) => {}
                }
            }
        });
    }

    /// Uses a learned device: as the children's box, or as the stop.
    fn use_box(&mut self, vendor_id: u16, product_id: u16, mapping: BoxMapping) {
        let options = crate::live::ButtonBoxOptions {
            vendor_id,
            product_id,
            debounce: Duration::from_millis(30),
            mapping,
        };
        if options.mapping.is_stop() {
            self.defaults.stop_switch = Some(options);
        } else {
            self.defaults.button_box = Some(options);
        }
    }

    fn learning_ui(&mut self, ui: &mut egui::Ui) {
        let Some(l) = self.learning.as_mut() else {
            return;
        };
        let (seen, latest, error) = l.tap.as_ref().map(|t| t.latest()).unwrap_or_default();
        if let Some(e) = error {
            ui.colored_label(egui::Color32::RED, format!("the box cannot be read: {e}"));
        }
        let key_pressed = ui.input(|i| {
            i.events.iter().find_map(|e| match e {
                egui::Event::Key {
                    key, pressed: true, ..
                } => Some(key.name().to_string()),
                _ => None,
            })
        });
        let mut done: Option<BoxMapping> = None;
        let next = match &l.step {
            LearnStep::Release => {
                ui.label(egui::RichText::new("Release both buttons, then press Next.").size(16.0));
                ui.button("Next").clicked().then(|| LearnStep::Green {
                    idle: latest.clone(),
                    seen,
                })
            }
            LearnStep::Green { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the green button")
                        .size(18.0)
                        .strong(),
                );
                (seen > *before && !latest.is_empty() && latest != *idle).then(|| LearnStep::Red {
                    idle: idle.clone(),
                    green: latest.clone(),
                })
            }
            LearnStep::Red { idle, green } => {
                ui.label(
                    egui::RichText::new("Press the red button")
                        .size(18.0)
                        .strong(),
                );
                if !latest.is_empty() && latest != *idle && latest != *green {
                    let idle_ref = (!idle.is_empty()).then_some(idle.as_slice());
                    match learn_mapping(idle_ref, green, &latest) {
                        Ok(m) => done = Some(m),
                        Err(e) => {
                            ui.colored_label(egui::Color32::RED, e.to_string());
                        }
                    }
                }
                None
            }
            LearnStep::GreenKey => {
                ui.label(
                    egui::RichText::new("Press the green button (the box types a key)")
                        .size(16.0)
                        .strong(),
                );
                key_pressed.clone().map(|k| LearnStep::RedKey { green: k })
            }
            LearnStep::RedKey { green } => {
                ui.label(
                    egui::RichText::new("Press the red button")
                        .size(16.0)
                        .strong(),
                );
                if let Some(k) = key_pressed.filter(|k| k != green) {
                    done = Some(BoxMapping::Keyboard {
                        green: green.clone(),
                        red: k,
                    });
                }
                None
            }
            LearnStep::StopRelease => {
                ui.label(
                    egui::RichText::new("Leave the stop button up, then press Next.").size(16.0),
                );
                ui.button("Next").clicked().then(|| LearnStep::StopPress {
                    idle: latest.clone(),
                    seen,
                })
            }
            LearnStep::StopPress { idle, seen: before } => {
                ui.label(
                    egui::RichText::new("Press the stop button")
                        .size(18.0)
                        .strong(),
                );
                if seen > *before && !latest.is_empty() && latest != *idle {
                    match crate::buttons::learn_stop_switch(idle, &latest) {
                        Ok(m) => done = Some(m),
                        Err(e) => {
                            ui.colored_label(egui::Color32::RED, e.to_string());
                        }
                    }
                }
                None
            }
            LearnStep::StopKey => {
                ui.label(
                    egui::RichText::new("Press the stop button (the device types a key)")
                        .size(16.0)
                        .strong(),
                );
                if let Some(key) = key_pressed.filter(|k| k != "Escape") {
                    done = Some(BoxMapping::StopKey { key });
                }
                None
            }
        };
        if let Some(n) = next {
            l.step = n;
        }
        if ui.button("Cancel").clicked() {
            self.learning = None;
            return;
        }
        if let Some(mapping) = done {
            let (vid, pid, name) = (l.vendor_id, l.product_id, l.name.clone());
            self.learning = None;
            let learned = LearnedBox {
                vendor_id: vid,
                product_id: pid,
                name,
                mapping: mapping.clone(),
            };
            self.box_message = Some(match BoxRegistry::add_to_file(&self.boxes_path, learned) {
                Ok(registry) => {
                    self.registry = registry;
                    format!(
                        "learned {vid:04x}:{pid:04x}, saved to {}",
                        self.boxes_path.display()
                    )
                }
                Err(e) => format!("learned for this session, but not saved: {e:#}"),
            });
            self.use_box(vid, pid, mapping);
        }
        ui.ctx().request_repaint_after(Duration::from_millis(50));
    }

    fn controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
        // while stopped nothing that moves, speaks or counts is offered (what arrives anyway is refused)
        let running = !self.is_stopped();
        ui.add_enabled_ui(running, |ui| self.feedback_controls(ui, s));
        ui.separator();
        ui.heading("Learner");
        ui.horizontal(|ui| {
            if self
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
        }
        if ui.button("New session").clicked()
            && let Some(live) = self.live.take()
        {
            live.close(
                crate::timeline::ended::NORMAL,
                "the operator started a new session",
            );
        }
    }

    fn feedback_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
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

    fn supervision_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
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

    fn notes_controls(&mut self, ui: &mut egui::Ui) {
        let notes = ui.heading("Notes");
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.note)
                    .hint_text("a note for the timeline")
                    .desired_width(200.0),
            )
            .labelled_by(notes.id);
            if ui.button("Add note").clicked() && !self.note.trim().is_empty() {
                let text = std::mem::take(&mut self.note);
                self.send(Command::Note(text.trim().to_string()));
            }
        });
        if ui.button("Bookmark").clicked() {
            self.send(Command::Bookmark("bookmark".into()));
        }
    }

    fn wizard_controls(&mut self, ui: &mut egui::Ui, s: &Snapshot) {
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
        let gestures: Vec<String> = self
            .body
            .as_ref()
            .map(|b| b.gestures.keys().cloned().collect())
            .unwrap_or_default();
        ui.horizontal_wrapped(|ui| {
            for g in gestures {
                if ui.button(format!("gesture: {g}")).clicked() {
                    self.send(Command::Gesture(g));
                }
            }
        });
    }
}

impl eframe::App for ConsoleApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.draw(ui);
    }

    fn on_exit(&mut self) {
        // the robot goes to its stop behaviour and the recording ends as "window closed"
        if let Some(live) = self.live.take() {
            live.close(
                crate::timeline::ended::WINDOW_CLOSED,
                "the console window was closed",
            );
        }
        if self.report_frames {
            let (n, p50, p99, max) = self.frames.summary();
            eprintln!("console frames: {n}, p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms");
        }
    }
}

/// Opens the console window.
pub fn run(
    defaults: LiveOptions,
    report_frames: bool,
    keymap: Option<KeyMap>,
    boxes: std::path::PathBuf,
    start: bool,
) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("kaspar-teach")
            .with_inner_size([1280.0, 820.0]),
        ..Default::default()
    };
    eframe::run_native(
        "kaspar-teach",
        options,
        Box::new(move |_cc| {
            let mut app = ConsoleApp::new(defaults);
            app.report_frames = report_frames;
            app.keymap = keymap;
            app.boxes_path = boxes;
            app.autostart = start;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not open: {e}"))
}
