//! The window's keys for the key map's key names: the keyboard the researcher uses as a button box.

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
