//! Key maps in the original Kaspar software's format: one binding a line, `sequence,key[,key]` (for example
//! `Happy,8` or `well done,ENTER`), so a researcher's existing keypad layout works. A sequence names a
//! behaviour; here it resolves to a gesture of the body, a phrase of the configuration, a toy's sound, or
//! else is said as it is written.

use std::path::Path;

use crate::config::{Config, Utterance};
use crate::session::Command;

/// One binding: the sequence's name and its keys (as written in the file, upper-cased).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binding {
    pub sequence: String,
    pub keys: Vec<String>,
}

/// A key map that could not be read.
#[derive(Debug, thiserror::Error)]
#[error("reading key map {}", path.display())]
pub struct KeyMapError {
    pub path: std::path::PathBuf,
    #[source]
    pub source: std::io::Error,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyMap {
    pub bindings: Vec<Binding>,
}

impl KeyMap {
    /// Parses a key-map file's text; blank lines and `#` comments are skipped, malformed lines reported.
    pub fn parse(text: &str) -> (Self, Vec<String>) {
        let mut bindings = Vec::new();
        let mut warnings = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut parts = line.split(',').map(str::trim);
            let sequence = parts.next().unwrap_or_default().to_string();
            let keys: Vec<String> = parts
                .filter(|k| !k.is_empty())
                .map(str::to_uppercase)
                .collect();
            if sequence.is_empty() || keys.is_empty() {
                warnings.push(format!(
                    "line {}: expected `sequence,key[,key]`, got {line:?}",
                    i + 1
                ));
                continue;
            }
            bindings.push(Binding { sequence, keys });
        }
        (Self { bindings }, warnings)
    }

    /// Reads a key map; lines it cannot read are warnings, not errors (the original tool skipped them too).
    pub fn load(path: &Path) -> Result<(Self, Vec<String>), KeyMapError> {
        let text = crate::files::read_text(path).map_err(|source| KeyMapError {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::parse(&text))
    }

    /// The sequence bound to a key (as the file names it: "8", "ENTER", "A").
    pub fn sequence_for(&self, key: &str) -> Option<&str> {
        let key = key.to_uppercase();
        self.bindings
            .iter()
            .find(|b| b.keys.contains(&key))
            .map(|b| b.sequence.as_str())
    }
}

/// What a sequence does: a gesture of the body, a phrase of the configuration (by key or by its text), a
/// toy's sound (`sound_cat` or `cat`), or else the sequence's name said aloud.
pub fn behaviour<'a>(
    sequence: &str,
    config: &Config,
    mut gestures: impl Iterator<Item = &'a str>,
) -> Command {
    let s = sequence.trim();
    let lower = s.to_lowercase();
    if let Some(g) = gestures.find(|g| g.to_lowercase() == lower) {
        return Command::Gesture(g.to_string());
    }
    for (key, text) in config.speech.hand_phrases() {
        if key == lower || text.to_lowercase() == lower {
            return Command::Say(vec![Utterance::new(key, text.clone())]);
        }
    }
    let toy = lower.strip_prefix("sound_").unwrap_or(&lower);
    if config.toy_index(toy).is_some() {
        return Command::Sound(format!("sound_{toy}"));
    }
    let key: String = lower
        .chars()
        .map(|c| if c.is_alphanumeric() { c } else { '_' })
        .collect();
    Command::Say(vec![Utterance::new(key, s.to_string())])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_original_format() {
        let (map, warnings) =
            KeyMap::parse("Happy,8\nwell done,ENTER\n\n# comment\nwave,5,Num5\nbroken\n");
        assert_eq!(map.bindings.len(), 3);
        assert_eq!(map.sequence_for("8"), Some("Happy"));
        assert_eq!(map.sequence_for("enter"), Some("well done"));
        assert_eq!(map.sequence_for("NUM5"), Some("wave"));
        assert_eq!(map.sequence_for("9"), None);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].starts_with("line 6"));
    }

    #[test]
    fn sequences_resolve_to_behaviours() {
        let cfg = Config::default();
        let body = crate::robot::BodyConfig::kaspar_1c().unwrap();
        let gestures = || body.gestures.keys().map(String::as_str);
        assert_eq!(
            behaviour("Happy", &cfg, gestures()),
            Command::Gesture("happy".into())
        );
        assert_eq!(
            behaviour("cat", &cfg, gestures()),
            Command::Sound("sound_cat".into())
        );
        assert!(
            matches!(behaviour("farewell", &cfg, gestures()), Command::Say(s) if s[0].key == "farewell")
        );
        assert!(
            matches!(behaviour("well done", &cfg, std::iter::empty()), Command::Say(s) if s[0].text == "well done" && s[0].key == "well_done")
        );
    }
}
