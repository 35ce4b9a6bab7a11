//! Saving the panel's poses and gestures: into the body file opened (whole, with a .bak, never over a file
//! changed on disk) or as a new file; what was saved goes into the running session's body and its recording.

use super::*;

impl BodyPanel {
    pub(super) fn save_ui(&mut self, ui: &mut egui::Ui, base: &BodyConfig, out: &mut Vec<Command>) {
        ui.horizontal_wrapped(|ui| {
            let label = if self.motions.dirty {
                "Save (changed)"
            } else {
                "Save"
            };
            if ui
                .add_enabled(self.file.is_some(), egui::Button::new(label))
                .on_disabled_hover_text("the built-in body: save it as a file of its own")
                .clicked()
                && let Some(file) = self.file.as_mut()
            {
                let r = file.save(&self.motions.poses, &self.motions.gestures);
                let path = file.path.clone();
                self.saved(r.map(|()| path), out);
            }
            let label = ui.label("file");
            ui.add(egui::TextEdit::singleline(&mut self.save_as).desired_width(260.0))
                .labelled_by(label.id);
            if ui.button("Save as").clicked() {
                let path = PathBuf::from(self.save_as.trim());
                let r = BodyFile::save_as(&path, base, &self.motions.poses, &self.motions.gestures)
                    .map(|f| {
                        self.file = Some(f);
                        path
                    });
                self.saved(r, out);
            }
        });
    }

    /// After a save: said, and the saved poses and gestures put into the running session's body (the
    /// Wizard-of-Oz buttons and the key map have a new gesture at once), and recorded.
    fn saved(
        &mut self,
        r: Result<PathBuf, crate::robot::body::save::SaveError>,
        out: &mut Vec<Command>,
    ) {
        match r {
            Ok(path) => {
                self.motions.dirty = false;
                out.push(Command::Body(BodyRequest::Install {
                    poses: self.motions.poses.clone(),
                    gestures: self.motions.gestures.clone(),
                }));
                out.push(Command::Body(BodyRequest::Saved {
                    file: path.display().to_string(),
                    poses: self.motions.poses.keys().cloned().collect(),
                    gestures: self.motions.gestures.keys().cloned().collect(),
                }));
                self.say(Ok(format!(
                    "saved to {} (the previous file kept as .bak)",
                    path.display()
                )));
            }
            Err(e) => self.say(Err(crate::files::chain(&e))),
        }
    }
}
