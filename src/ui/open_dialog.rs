//! File > Open: a path to type (a session or a folder of them) and the recorded sessions to pick from,
//! listed once when the dialog opens.

use std::path::{Path, PathBuf};

use eframe::egui;

use super::review::ReviewApp;
use crate::questionnaire::Questionnaire;

/// The open dialog: the path typed in it and the sessions listed when it opened, and why the last try
/// failed.
#[derive(Default)]
pub struct OpenDialog {
    dialog: Option<(String, Vec<PathBuf>)>,
    error: Option<String>,
    /// The recorded session (or folder) opened from it and reviewed in the console window.
    pub reviewing: Option<ReviewApp>,
}

impl OpenDialog {
    /// Opens the dialog on `dir` (listed here, once, never in every frame).
    pub fn open(&mut self, dir: &Path) {
        let files = crate::timeline::timeline_files(dir).unwrap_or_default();
        self.dialog = Some((dir.display().to_string(), files));
    }

    /// File > Open: a path to type (a session or a folder of them) and the recorded sessions to pick from.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        dir: &Path,
        questionnaire: &Questionnaire,
    ) -> Option<ReviewApp> {
        let (mut path, files) = self.dialog.take()?;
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
        if let Some(e) = &self.error {
            ui.colored_label(egui::Color32::RED, e);
        }
        if !files.is_empty()
            && ui
                .link(format!("the whole folder {}", dir.display()))
                .clicked()
        {
            chosen = Some(dir.to_path_buf());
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
            Some(p) if p.as_os_str().is_empty() => self.error = None,
            Some(p) => match super::review::open_with(&p, questionnaire) {
                Ok(o) => {
                    self.error = None;
                    return Some(ReviewApp::new(o).with_questionnaire(questionnaire.clone()));
                }
                Err(e) => {
                    self.error = Some(format!("{e:#}"));
                    self.dialog = Some((path, files));
                }
            },
            None => self.dialog = Some((path, files)),
        }
        None
    }
}
