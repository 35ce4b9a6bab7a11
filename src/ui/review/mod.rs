//! The review window: one recorded session on a timeline bar with the console's panels at the cursor, or a
//! folder of sessions with the paper's numbers and figures. Reads recordings; writes only review notes (to a
//! side file) and reports.

use std::path::{Path, PathBuf};
use std::time::Instant;

use eframe::egui::{self, Color32, RichText, Sense, Stroke, vec2};
use egui_plot::{Bar, BarChart, Legend, Line, Plot, PlotPoints};

use crate::questionnaire::Questionnaire;
use crate::review::analysis::{Analysis, write_report};
use crate::review::{Mark, Review};
use crate::timeline::EventKind;
use crate::timeline::describe::describe;
use crate::view::Snapshot;

use super::panels;

mod folder;
mod session;
mod video;

use super::WindowError;

pub use folder::FolderReview;
pub use session::SessionReview;
pub use video::VideoPane;

/// What the review window holds.
pub enum Opened {
    Session(Box<SessionReview>),
    Folder(Box<FolderReview>),
}

/// Opens a session file or a folder of sessions, with the paper's questionnaire for their answers.
pub fn open(path: &Path) -> Result<Opened, WindowError> {
    open_with(path, &Questionnaire::default())
}

/// Opens a session file or a folder of sessions; their children's answers are read against `questionnaire`.
pub fn open_with(path: &Path, questionnaire: &Questionnaire) -> Result<Opened, WindowError> {
    if path.is_dir() {
        let (recordings, warnings) =
            crate::timeline::read_sessions(std::slice::from_ref(&path.to_path_buf()))?;
        if recordings.is_empty() {
            return Err(WindowError::NoSessions(path.to_path_buf()));
        }
        let mut analysis = Analysis::new(recordings);
        analysis.questionnaire = questionnaire.clone();
        let warnings: Vec<String> = warnings
            .into_iter()
            .chain(analysis.answer_warnings.iter().cloned())
            .collect();
        Ok(Opened::Folder(Box::new(FolderReview::new(
            path.to_path_buf(),
            analysis,
            (!warnings.is_empty()).then(|| warnings.join("\n")),
        ))))
    } else {
        let mut s = SessionReview::new(Review::open(path)?);
        s.set_questionnaire(questionnaire.clone());
        Ok(Opened::Session(Box::new(s)))
    }
}

/// The review window's state: what is open, and an error to show.
pub struct ReviewApp {
    pub opened: Option<Opened>,
    /// The folder a session was opened from, to go back to.
    back: Option<PathBuf>,
    error: Option<String>,
    styled: bool,
    /// The questionnaire the sessions' answers are read against.
    pub questionnaire: Questionnaire,
}

impl ReviewApp {
    pub fn new(opened: Opened) -> Self {
        Self {
            opened: Some(opened),
            back: None,
            error: None,
            styled: false,
            questionnaire: Questionnaire::default(),
        }
    }

    /// The review reads the children's answers against `questionnaire`.
    pub fn with_questionnaire(mut self, questionnaire: Questionnaire) -> Self {
        self.questionnaire = questionnaire;
        self
    }

    pub fn session(&mut self) -> Option<&mut SessionReview> {
        match &mut self.opened {
            Some(Opened::Session(s)) => Some(s),
            _ => None,
        }
    }

    /// Draws the window (also used by the tests' harness and by the console's File > Open).
    pub fn draw(&mut self, ui: &mut egui::Ui) {
        if !self.styled {
            ui.ctx().set_visuals(egui::Visuals::light());
            self.styled = true;
        }
        if let Some(e) = &self.error {
            ui.colored_label(Color32::RED, e);
        }
        if let Some(dir) = self.back.clone()
            && ui.button("Back to the folder").clicked()
        {
            self.open_path(&dir);
            self.back = None;
            return;
        }
        let mut chosen = None;
        match &mut self.opened {
            Some(Opened::Session(s)) => s.draw(ui),
            Some(Opened::Folder(f)) => chosen = f.draw(ui).map(|p| (p, f.dir.clone())),
            None => {}
        }
        if let Some((path, dir)) = chosen {
            self.open_path(&path);
            self.back = Some(dir);
        }
    }

    fn open_path(&mut self, path: &Path) {
        match open_with(path, &self.questionnaire) {
            Ok(o) => {
                self.opened = Some(o);
                self.error = None;
            }
            Err(e) => self.error = Some(crate::files::chain(&e)),
        }
    }
}

impl eframe::App for ReviewApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.draw(ui);
    }
}

/// `kaspar-teach review FILE|DIR [--questionnaire FILE]`.
pub fn run(path: &Path, questionnaire: Questionnaire) -> Result<(), WindowError> {
    let opened = open_with(path, &questionnaire)?;
    let options =
        super::desktop::window_options(&format!("kaspar-teach review: {}", path.display()));
    super::desktop::run_window(|| {
        eframe::run_native(
            "kaspar-teach-review",
            options,
            Box::new(move |_cc| {
                Ok(Box::new(
                    ReviewApp::new(opened).with_questionnaire(questionnaire),
                ))
            }),
        )
    })
}
