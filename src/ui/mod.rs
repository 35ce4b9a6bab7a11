//! The operator console: an egui window that reads the live session's snapshot and sends it commands. It
//! never drives hardware itself; everything it does is a [`Command`] on the session's channel, collected
//! while the frame is drawn and sent once at its end.

mod button_box;
mod controls;
pub mod keys;
mod panels;
pub mod questionnaire;
pub mod review;
mod start;
mod status;

pub use start::{StartForm, SupervisionChoice};

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use eframe::egui;

use crate::buttons::keymap::{KeyMap, behaviour};
use crate::buttons::{BoxMapping, BoxRegistry, LearnedBox, learn_mapping};
use crate::config::{Preset, Utterance};
use crate::game::{Feedback, FeedbackSource, Input};
use crate::robot::BodyConfig;
use crate::run::live::{LiveHandle, LiveOptions};
use crate::session::Command;
use crate::timeline::{SessionMeta, Supervision};
use crate::view::Snapshot;
use button_box::Learning;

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
    /// The children's questionnaire (default: the paper's items).
    pub questionnaire: crate::questionnaire::Questionnaire,
    /// The group's children's codes, as typed ("C1 C2 C3").
    pub children: String,
    /// The Questionnaire panel, while it is open.
    pub entry: Option<questionnaire::Entry>,
    /// The recording of the last session, for its questionnaire after it ended.
    pub last_session: Option<std::path::PathBuf>,
    /// What went wrong with the questionnaire's answers outside the panel (shown in the controls).
    entry_notice: Option<String>,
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
            questionnaire: Default::default(),
            children: String::new(),
            entry: None,
            last_session: None,
            entry_notice: None,
        }
    }

    /// Opens the Questionnaire panel: before playing (the answers wait for the next session's recording) or
    /// after (beside the last session's recording).
    pub fn open_questionnaire(&mut self, phase: crate::questionnaire::Phase) {
        let path = match phase {
            crate::questionnaire::Phase::Pre => {
                self.defaults.sessions_dir.join(questionnaire::UNSTARTED)
            }
            crate::questionnaire::Phase::Post => {
                match self
                    .live
                    .as_ref()
                    .map(|l| l.timeline().to_path_buf())
                    .or(self.last_session.clone())
                {
                    Some(t) => crate::timeline::answers::Answers::path_for(&t),
                    None => return,
                }
            }
        };
        let entry = questionnaire::Entry::open(phase, path);
        if self.children.trim().is_empty() {
            // the codes come back from the answers already kept (before playing, for after)
            let mut known = entry.children_answered();
            if known.is_empty()
                && let Some(t) = &self.last_session
                && phase == crate::questionnaire::Phase::Post
            {
                known = questionnaire::Entry::open(
                    phase,
                    crate::timeline::answers::Answers::path_for(t),
                )
                .children_answered();
            }
            self.children = known.join(" ");
        }
        self.entry = Some(entry);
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
        let ctx = ctx.clone();
        // the old session (if any) ends and records its end
        if let Some(old) = self.live.take() {
            old.close(
                crate::timeline::EndReason::Normal,
                "a new session was started",
            );
        }
        match LiveHandle::start(opts, Box::new(move || ctx.request_repaint())) {
            Ok(h) => {
                if self.volume < 1.0 {
                    h.send(Command::SetVolume(self.volume));
                }
                if let Err(e) =
                    questionnaire::move_unstarted(&self.defaults.sessions_dir, h.timeline())
                {
                    tracing::error!(
                        "the answers before playing stay in {}: {e}",
                        questionnaire::UNSTARTED
                    );
                    self.entry_notice = Some(format!(
                        "the answers given before playing could not be moved beside the recording; they stay in {} ({e})",
                        self.defaults
                            .sessions_dir
                            .join(questionnaire::UNSTARTED)
                            .display()
                    ));
                }
                if self
                    .entry
                    .as_ref()
                    .is_some_and(|e| e.phase == crate::questionnaire::Phase::Pre)
                {
                    self.entry = None;
                }
                self.last_session = Some(h.timeline().to_path_buf());
                self.live = Some(h);
                self.start_error = None;
            }
            Err(e) => self.start_error = Some(crate::files::chain(&e)),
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
        if let Some(e) = self.entry.as_mut() {
            let mut close = false;
            egui::CentralPanel::default().show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    close = questionnaire::draw(ui, e, &self.questionnaire, &mut self.children);
                });
            });
            if close {
                self.entry = None;
            }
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
}

impl ConsoleApp {
    /// The central panel: the learner's view during a session, or what there is to do before one.
    fn central(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        egui::CentralPanel::default().show(ui, |ui| match snap {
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
        if self.report_frames {
            let (n, p50, p99, max) = self.frames.summary();
            eprintln!("console frames: {n}, p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms");
        }
    }
}

/// Why a window could not open, or what it was asked to show could not be read.
#[derive(Debug, thiserror::Error)]
pub enum WindowError {
    #[error("the window could not open")]
    Open(#[from] eframe::Error),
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
) -> Result<(), WindowError> {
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
            app.questionnaire = questionnaire;
            Ok(Box::new(app))
        }),
    )?;
    Ok(())
}
