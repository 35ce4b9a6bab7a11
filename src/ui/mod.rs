//! The operator console: an egui window that reads the live session's snapshot and sends it commands. It
//! never drives hardware itself; everything it does is a [`Command`] on the session's channel, collected
//! while the frame is drawn and sent once at its end.

pub mod body_panel;
mod button_box;
mod controls;
mod desktop;
mod frames;
pub mod keys;
pub mod open_dialog;
mod panels;
pub mod questionnaire;
pub mod questionnaire_panel;
mod release;
pub mod review;
mod room;
mod start;
mod status;
pub mod study_panel;

pub use frames::{FrameStats, FrameSummary};
pub use start::{FormLock, StartForm, SupervisionChoice};

use std::time::{Duration, Instant};

use eframe::egui;

use crate::buttons::keymap::{KeyMap, behaviour};
use crate::buttons::{BoxMapping, BoxRegistry, LearnedBox, learn_mapping};
use crate::config::{Preset, Utterance};
use crate::game::{Feedback, FeedbackSource, Input};
use crate::run::live::{LiveHandle, LiveOptions};
use crate::session::Command;
use crate::timeline::{SessionMeta, Supervision};
use crate::view::{BodyView, Snapshot};

/// The console.
pub struct ConsoleApp {
    defaults: LiveOptions,
    pub form: StartForm,
    /// Why the last start failed, and whether to start at the first frame.
    pub start: Starting,
    live: Option<LiveHandle>,
    /// The commands of this frame, sent at its end.
    commands: Vec<Command>,
    pub frames: FrameStats,
    /// The researcher's own inputs: the key map, the note being typed, the voice's loudness.
    pub wizard: Wizard,
    /// The panels of Kaspar's parts: the button box (on the start form) and the Body panel.
    parts: PartPanels,
    /// File > Open: the path typed, the recorded sessions listed when it opened, and the session (or folder)
    /// reviewed in this window while no session runs.
    pub open: open_dialog::OpenDialog,
    /// File > Open study: the study's roster and progress, and the group the start form is filled from.
    pub study: study_panel::StudyPanel,
    release: release::ReleaseStop,
    /// The children's questionnaire, its codes and its panel.
    pub questions: questionnaire_panel::QuestionnairePanel,
}

/// The panels of Kaspar's parts.
#[derive(Default)]
pub struct PartPanels {
    boxes: button_box::BoxPanel,
    /// Kaspar's joints, poses and gestures.
    pub body: body_panel::BodyPanel,
    /// Kaspar connected for the Body panel while no session runs.
    bench: Option<crate::run::bench::Bench>,
}

/// Starting a session from the window.
#[derive(Debug, Default)]
pub struct Starting {
    /// Start a session with the form's defaults at the first frame (`gui --start`).
    pub autostart: bool,
    error: Option<String>,
}

/// What the researcher brings to a session besides the game: Wizard-of-Oz keys, notes and the loudness.
#[derive(Debug)]
pub struct Wizard {
    /// Wizard-of-Oz keys from a key-map file.
    pub keymap: Option<KeyMap>,
    /// The note being typed.
    note: String,
    /// Kaspar's loudness, 0 to 1, kept across sessions.
    volume: f32,
}

impl Default for Wizard {
    fn default() -> Self {
        Self {
            keymap: None,
            note: String::new(),
            volume: 1.0,
        }
    }
}

/// The key that releases the stop when held for [`RELEASE_HOLD`].
pub const RELEASE_KEY: egui::Key = egui::Key::F8;
/// How long the release key must be held.
pub const RELEASE_HOLD: Duration = Duration::from_secs(1);
/// How long the first click of Release stop waits for the confirming second.
pub const RELEASE_CONFIRM: Duration = Duration::from_secs(4);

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
        Self {
            defaults,
            form,
            start: Starting::default(),
            live: None,
            commands: Vec::new(),
            frames: FrameStats::default(),
            wizard: Wizard::default(),
            parts: PartPanels::default(),
            open: open_dialog::OpenDialog::default(),
            study: study_panel::StudyPanel::default(),
            release: release::ReleaseStop::default(),
            questions: Default::default(),
        }
    }

    /// Opens the study in `dir` in the Study panel: its sessions go into its folder.
    pub fn open_study(&mut self, dir: &std::path::Path) -> Result<(), String> {
        self.study.open(dir)?;
        if let Some(d) = self.study.sessions_dir() {
            self.study.keep_home(&self.defaults.sessions_dir);
            self.defaults.sessions_dir = d;
        }
        if let Some(q) = self.study.take_questionnaire() {
            self.questions.questionnaire = q;
        }
        // the form is ready for the next group to run
        self.study
            .after_session(&mut self.form, &self.defaults.config);
        Ok(())
    }

    /// Ends the session shown (its recording ends as `detail` says) and goes back to the start form; in a
    /// study, the progress is read again and the next group selected.
    pub fn end_session(&mut self, detail: &str) {
        if let Some(live) = self.live.take() {
            live.close(crate::timeline::EndReason::Normal, detail);
        }
        self.study
            .after_session(&mut self.form, &self.defaults.config);
    }

    /// Opens the Questionnaire panel: before playing (the answers wait for the next session's recording) or
    /// after (beside the last session's recording).
    pub fn open_questionnaire(&mut self, phase: crate::questionnaire::Phase) {
        let timeline = self.live.as_ref().map(LiveHandle::timeline);
        self.questions
            .open(phase, &self.defaults.sessions_dir, timeline);
    }

    /// The Body panel (its poses, gestures and preview).
    pub fn body_panel(&self) -> &body_panel::BodyPanel {
        &self.parts.body
    }

    /// The running session, if any.
    pub fn live(&self) -> Option<&LiveHandle> {
        self.live.as_ref()
    }

    /// Starts a session from the form (a study's group: its arm's configuration under the form, recorded
    /// with the deviations, into the study's sessions).
    pub fn start_session(&mut self, ctx: &egui::Context) {
        // Kaspar connected for the Body panel: its stop and its freed limbs carry over to no session
        if let Some(why) = self
            .parts
            .bench
            .as_ref()
            .and_then(crate::run::bench::Bench::holds_back)
        {
            self.start.error = Some(why);
            return;
        }
        let f = &self.form;
        let group_id = f.group_id.trim();
        if !group_id.is_empty() && !crate::study::is_group_id(group_id) {
            self.start.error = Some(format!(
                "group id {:?}: a group's id is pseudonymous, letters and digits with at least one digit \
                 (G07), never a name",
                crate::files::excerpt(group_id, 40)
            ));
            return;
        }
        let mut opts = self.defaults.clone();
        if let Some((config, info, dir)) = self.study.start(f) {
            opts.config = config;
            opts.study = Some(info);
            opts.sessions_dir = dir;
        } else {
            opts.config = study_panel::form_config(f, &opts.config, false);
            // a session outside the open study goes where the console's sessions go
            if let Some(home) = self.study.home() {
                opts.sessions_dir = home.to_path_buf();
            }
        }
        opts.meta = SessionMeta {
            group_id: group_id.to_string(),
            condition: f.condition.trim().to_string(),
            notes: String::new(),
            mode: "live".into(),
        };
        opts.placement = f.true_toys.iter().copied().collect::<Option<Vec<usize>>>();
        opts.supervision = study_panel::supervision_of(f);
        let ctx = ctx.clone();
        // the body connected for the Body panel lets the port go (Kaspar goes to its stop behaviour)
        self.parts.bench = None;
        // the old session (if any) ends and records its end
        if let Some(old) = self.live.take() {
            old.close(
                crate::timeline::EndReason::Normal,
                "a new session was started",
            );
        }
        match LiveHandle::start(opts, Box::new(move || ctx.request_repaint())) {
            Ok(h) => {
                if self.wizard.volume < 1.0 {
                    h.send(Command::SetVolume(self.wizard.volume));
                }
                self.questions
                    .session_started(&self.defaults.sessions_dir, h.timeline());
                self.live = Some(h);
                self.start.error = None;
            }
            Err(e) => self.start.error = Some(crate::files::chain(&e)),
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
        self.parts.body.stop(by);
        if let Some(b) = &self.parts.bench {
            b.stop(by);
        }
        self.release.disarm();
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
        if ui.visuals().dark_mode {
            // a light theme reads better in a bright classroom
            ui.ctx().set_visuals(egui::Visuals::light());
        }
        if let Some(r) = self.open.reviewing.as_mut() {
            let mut back = false;
            egui::Panel::top("review-back").show(ui, |ui| {
                back = ui.button("Back to the console").clicked();
            });
            r.draw(ui);
            if back {
                self.open.reviewing = None;
            }
            return;
        }
        if std::mem::take(&mut self.start.autostart) {
            let ctx = ui.ctx().clone();
            self.start_session(&ctx);
        }
        let snap = self
            .live
            .as_ref()
            .map(super::run::live::LiveHandle::snapshot);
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
        if self.questions.is_open() {
            egui::CentralPanel::default().show(ui, |ui| self.questions.ui(ui));
        } else if self.parts.body.open {
            egui::CentralPanel::default().show(ui, |ui| self.body_panel_ui(ui, snap.as_deref()));
        } else {
            self.central(ui, snap.as_deref());
        }
        if let Some(s) = &snap
            && s.countdown_s.is_some()
        {
            ui.ctx().request_repaint_after(Duration::from_millis(100));
        }
        if let Some(live) = &self.live {
            for c in self.commands.drain(..) {
                live.send(c);
            }
        } else if let Some(bench) = &self.parts.bench {
            for c in self.commands.drain(..) {
                bench.send(c);
            }
        } else {
            self.commands.clear();
        }
        self.frames.push(started.elapsed().as_secs_f64() * 1e3);
    }
}

impl ConsoleApp {
    /// The central panel: the learner's view during a session, or what there is to do before one.
    fn central(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        egui::CentralPanel::default().show(ui, |ui| {
            if let Some(s) = snap {
                egui::ScrollArea::vertical().show(ui, |ui| panels::learner_view(ui, s));
            } else {
                ui.heading("No session running");
                ui.label("Fill in the form on the left and press Start session.");
                if let Some(e) = &self.start.error {
                    ui.colored_label(egui::Color32::RED, e);
                }
                if let Some(r) = self.open.ui(
                    ui,
                    &self.defaults.sessions_dir,
                    &self.questions.questionnaire,
                ) {
                    self.open.reviewing = Some(r);
                }
                ui.separator();
                self.study.ui(ui, &mut self.form, &self.defaults.config);
                if let Some(dir) = self.study.sessions_dir()
                    && dir != self.defaults.sessions_dir
                {
                    // a study's answers before playing wait in its own folder
                    self.study.keep_home(&self.defaults.sessions_dir);
                    self.defaults.sessions_dir = dir;
                }
                if let Some(q) = self.study.take_questionnaire() {
                    self.questions.questionnaire = q;
                }
            }
        });
    }
}

impl ConsoleApp {
    /// The Body panel, beside a session or without one.
    fn body_panel_ui(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        // without a session, the body connected for the panel (if it is)
        let bench = match (snap, &self.parts.bench) {
            (None, Some(b)) => Some((b.snapshot(), b.stop_state())),
            _ => None,
        };
        let stopped = match &bench {
            Some((_, state)) => *state != crate::stop::StopState::Running,
            None => self.is_stopped(),
        };
        let seen = body_panel::Seen {
            snap: snap.or(bench.as_ref().map(|(s, _)| s.as_ref())),
            stopped,
            body_file: self.defaults.robot.body.as_deref(),
            game_gestures: [
                &self.defaults.config.protocol.green_gesture,
                &self.defaults.config.protocol.red_gesture,
            ]
            .into_iter()
            .filter(|g| !g.is_empty())
            .cloned()
            .collect(),
            bench: match (&bench, snap) {
                (Some((_, state)), _) => body_panel::BenchState::Connected(*state),
                (None, None) => body_panel::BenchState::Off,
                (None, Some(_)) => body_panel::BenchState::Session,
            },
        };
        let commands = self.parts.body.ui(ui, &seen);
        self.commands.extend(commands);
        if let Some(path) = self.parts.body.take_saved_as() {
            self.defaults.robot.body = Some(path);
        }
        match self.parts.body.take_bench_ask() {
            Some(true) if self.live.is_none() => {
                let ctx = ui.ctx().clone();
                match crate::run::bench::Bench::start(
                    &self.defaults.config,
                    &self.defaults.robot,
                    Box::new(move || ctx.request_repaint()),
                ) {
                    Ok(b) => self.parts.bench = Some(b),
                    Err(e) => self.parts.body.say_error(&crate::files::chain(&e)),
                }
            }
            Some(false) => self.parts.bench = None,
            _ => {}
        }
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
                crate::timeline::EndReason::WindowClosed,
                "the console window was closed",
            );
        }
        if self.frames.report {
            self.frames.print();
        }
    }
}

/// Why a window could not open, or what it was asked to show could not be read.
#[derive(Debug, thiserror::Error)]
pub enum WindowError {
    #[error("the window could not open")]
    Open(#[from] eframe::Error),
    /// The window was destroyed from outside, or its display went away (the windowing library panicked).
    #[error("the window was lost (destroyed from outside, or its display went away): {0}")]
    Lost(String),
    #[error("no sessions in {}", .0.display())]
    NoSessions(std::path::PathBuf),
    #[error(transparent)]
    Read(#[from] crate::timeline::ReadError),
    #[error(transparent)]
    Review(#[from] crate::review::ReviewError),
}

/// Opens the console window.
pub fn run(
    defaults: LiveOptions,
    report_frames: bool,
    keymap: Option<KeyMap>,
    boxes: std::path::PathBuf,
    start: bool,
    questionnaire: crate::questionnaire::Questionnaire,
    study: Option<std::path::PathBuf>,
) -> Result<(), WindowError> {
    desktop::run_window(|| {
        eframe::run_native(
            "kaspar-teach",
            desktop::window_options("kaspar-teach"),
            Box::new(move |_cc| {
                let mut app = ConsoleApp::new(defaults);
                app.frames.report = report_frames;
                app.wizard.keymap = keymap;
                app.parts.boxes.path = boxes;
                app.start.autostart = start;
                app.questions.questionnaire = questionnaire;
                if let Some(dir) = &study {
                    app.open_study(dir)
                        .map_err(|e| format!("study {}: {e}", dir.display()))?;
                }
                Ok(Box::new(app))
            }),
        )
    })
}
