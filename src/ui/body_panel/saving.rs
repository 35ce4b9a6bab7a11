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
            let save = ui
                .add_enabled(
                    self.file.is_some() && self.motions.dirty,
                    egui::Button::new(label),
                )
                .on_hover_text(
                    "writes the file whole with these poses and gestures (its comments are not kept); the \
                     previous file is kept as .bak",
                )
                .on_disabled_hover_text(if self.file.is_some() {
                    "nothing changed since the file was opened or saved"
                } else {
                    "the built-in body: save it as a file of its own"
                });
            if save.clicked()
                && let Some(file) = self.file.as_mut()
            {
                let r = file.save(&self.motions.poses, &self.motions.gestures);
                let path = file.path.clone();
                self.saved(r.map(|()| path), false, out);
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
                self.saved(r, true, out);
            }
            if let Some(path) = self.file.as_ref().map(|f| f.path.clone())
                && ui
                    .button("Open the file again")
                    .on_hover_text("reads the body file as it is on disk now; unsaved changes are dropped")
                    .clicked()
            {
                self.reopen(&path, out);
            }
        });
    }

    /// Reads the body file again (a second click when there are unsaved changes).
    fn reopen(&mut self, path: &std::path::Path, out: &mut Vec<Command>) {
        if self.motions.dirty && !self.confirm_reopen {
            self.confirm_reopen = true;
            self.say(Err(
                "there are unsaved changes: press Open the file again once more to drop them"
                    .into(),
            ));
            return;
        }
        self.confirm_reopen = false;
        // read first: a file that cannot be read leaves the panel as it was
        if let Err(e) = BodyFile::open(path) {
            self.say(Err(format!(
                "{}; the panel keeps what it had",
                crate::files::chain(&e)
            )));
            return;
        }
        self.base = None;
        self.file = None;
        self.motions = Motions::default();
        self.load(Some(path));
        if self.base.is_some() {
            // the running session's body becomes the file's again, as the panel shows it
            out.push(Command::Body(BodyRequest::Install {
                poses: self.motions.poses.clone(),
                gestures: self.motions.gestures.clone(),
            }));
            self.say(Ok(format!(
                "{} read again (and put into the running session's body)",
                path.display()
            )));
        }
    }

    /// After a save: said, and the saved poses and gestures put into the running session's body (the
    /// Wizard-of-Oz buttons and the key map have a new gesture at once), and recorded.
    fn saved(
        &mut self,
        r: Result<PathBuf, crate::robot::body::save::SaveError>,
        as_new: bool,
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
                if as_new {
                    self.say(Ok(format!(
                        "saved as {}: the console's next sessions use it",
                        path.display()
                    )));
                    self.saved_as = Some(path);
                } else {
                    self.say(Ok(format!(
                        "saved to {} (the previous file kept as .bak)",
                        path.display()
                    )));
                }
            }
            Err(e) => self.say(Err(crate::files::chain(&e))),
        }
    }
}
