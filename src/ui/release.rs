//! Releasing the stop takes a deliberate act: two clicks of the banner's button within
//! [`RELEASE_CONFIRM`], or the release key held for [`RELEASE_HOLD`]. A brush against either releases
//! nothing; a release restarts nothing (Resume does).

use std::time::{Duration, Instant};

use eframe::egui;

use super::{RELEASE_CONFIRM, RELEASE_HOLD, RELEASE_KEY};

/// The release control's state: the first click, and since when the key has been held.
#[derive(Debug, Default)]
pub(super) struct ReleaseStop {
    /// The button was clicked once: a second click before `RELEASE_CONFIRM` has passed releases.
    armed: Option<Instant>,
    /// Since when the release key has been held (far in the future once it released, until let go).
    key_since: Option<Instant>,
}

impl ReleaseStop {
    /// Forgets a first click (the robot stopped again, or was released).
    pub fn disarm(&mut self) {
        self.armed = None;
    }

    /// Follows the release key; true once when it has been held long enough while `stopped`.
    pub fn key_ui(&mut self, ui: &egui::Ui, stopped: bool) -> bool {
        let held = ui.input(|i| i.key_down(RELEASE_KEY));
        match (held, self.key_since) {
            (true, None) => self.key_since = Some(Instant::now()),
            (true, Some(since)) if since.elapsed() >= RELEASE_HOLD => {
                // one release per hold
                self.key_since = Some(Instant::now() + Duration::from_hours(1));
                return stopped;
            }
            (true, Some(_)) => ui.ctx().request_repaint_after(Duration::from_millis(50)),
            (false, _) => self.key_since = None,
        }
        false
    }

    /// The banner's Release button; true on the confirming second click.
    pub fn button_ui(&mut self, ui: &mut egui::Ui) -> bool {
        let armed = self.armed.is_some_and(|t| t.elapsed() < RELEASE_CONFIRM);
        let text = if armed {
            "Click again to release the stop"
        } else {
            "Release stop"
        };
        let button = egui::Button::new(egui::RichText::new(text).size(16.0).strong());
        let clicked = ui
            .add(button)
            .on_hover_text("two clicks, or hold F8 for a second; nothing moves until Resume")
            .clicked();
        if !clicked {
            return false;
        }
        if armed {
            self.armed = None;
            return true;
        }
        self.armed = Some(Instant::now());
        ui.ctx().request_repaint_after(RELEASE_CONFIRM);
        false
    }
}
