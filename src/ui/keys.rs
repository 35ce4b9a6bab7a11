//! The keyboard: the stop keys, the release key held down, the key map's behaviours and a box that types keys;
//! and the window's key names for the key map's.

use super::*;
use eframe::egui::Key;

/// The egui key of a key-map key name ("8", "ENTER", "A", "NUM8", "SPACE", "F1"...).
pub fn egui_key(name: &str) -> Option<Key> {
    let n = name.trim().to_uppercase();
    let n = n
        .strip_prefix("KP_")
        .or_else(|| n.strip_prefix("NUM"))
        .unwrap_or(&n);
    match n {
        "ENTER" | "RETURN" => Some(Key::Enter),
        "SPACE" => Some(Key::Space),
        "TAB" => Some(Key::Tab),
        "BACKSPACE" => Some(Key::Backspace),
        "ESC" | "ESCAPE" => None, // reserved for the stop
        "PLUS" | "+" => Some(Key::Plus),
        "MINUS" | "-" => Some(Key::Minus),
        "ASTERISK" | "*" | "DIVIDE" | "/" => Some(Key::Slash),
        "." | "PERIOD" | "DECIMAL" => Some(Key::Period),
        "0" => Some(Key::Num0),
        "1" => Some(Key::Num1),
        "2" => Some(Key::Num2),
        "3" => Some(Key::Num3),
        "4" => Some(Key::Num4),
        "5" => Some(Key::Num5),
        "6" => Some(Key::Num6),
        "7" => Some(Key::Num7),
        "8" => Some(Key::Num8),
        "9" => Some(Key::Num9),
        other => Key::from_name(&(other[..1].to_string() + &other[1..].to_lowercase())),
    }
}

impl ConsoleApp {
    pub(super) fn keys(&mut self, ui: &mut egui::Ui, snap: Option<&Snapshot>) {
        let typing = ui.ctx().egui_wants_keyboard_input();
        let pressed = |k: egui::Key| ui.input(|i| i.key_pressed(k));
        // the stop works even while typing, and without a session (a preview on the simulated Kaspar)
        if pressed(egui::Key::Escape) {
            self.stop_now("Esc");
        }
        if snap.is_none() {
            return;
        }
        if let Some(BoxMapping::StopKey { key }) =
            self.defaults.stop_switch.as_ref().map(|b| &b.mapping)
            && egui_key(key).is_some_and(pressed)
        {
            self.stop_now("the stop key");
        }
        // the release key must be held: a brush against it releases nothing
        let stopped = self
            .live
            .as_ref()
            .is_some_and(|l| l.stop_state() == crate::stop::StopState::Stopped);
        if self.release.key_ui(ui, stopped) {
            self.send(Command::ReleaseStop);
        }
        // the questionnaire's panel takes the digits and the arrows: no Wizard-of-Oz key fires under it
        // nor under the Body panel: a letter that misses a text box must not press for the children
        if typing || self.questions.is_open() || self.parts.body.open {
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
        if let Some(map) = &self.wizard.keymap {
            let mut fired = Vec::new();
            for b in &map.bindings {
                if b.keys.iter().filter_map(|k| egui_key(k)).any(pressed) {
                    let gestures = snap.map(|s| &s.body);
                    fired.push(behaviour(
                        &b.sequence,
                        &self.defaults.config,
                        gestures.into_iter().flat_map(BodyView::gesture_names),
                    ));
                }
            }
            for c in fired {
                self.send(c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_names() {
        assert_eq!(egui_key("8"), Some(Key::Num8));
        assert_eq!(egui_key("ENTER"), Some(Key::Enter));
        assert_eq!(egui_key("a"), Some(Key::A));
        assert_eq!(egui_key("F2"), Some(Key::F2));
        assert_eq!(egui_key("ESC"), None);
    }
}
