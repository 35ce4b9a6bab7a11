//! The children's questionnaires of section 6.3 of the paper, as configuration: items with their text, their
//! kind (a 5-point Likert item with its anchor words, or a choice between named options) and when they are
//! asked (before playing, after, or both); and one child's answer to one item. Children are known by a
//! pseudonymous code (`C1`, `C2`, ...), never by name. A child who does not answer is `None`, not a middle value.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// What kind of answer an item takes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    /// 1 to 5, with the words under each of the five faces (five of them).
    Likert5 { anchors: Vec<String> },
    /// One of named options (e.g. friend / toy); the answer is the option's index.
    Choice { options: Vec<String> },
}

/// When an item is asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Asked {
    Before,
    After,
    Both,
}

/// Before or after playing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Phase {
    Pre,
    Post,
}

impl Asked {
    pub fn includes(self, phase: Phase) -> bool {
        matches!(
            (self, phase),
            (Asked::Both, _) | (Asked::Before, Phase::Pre) | (Asked::After, Phase::Post)
        )
    }
}

/// One question.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Item {
    /// A short key the answers refer to.
    pub key: String,
    pub text: String,
    pub kind: Kind,
    pub asked: Asked,
}

impl Item {
    /// Whether `value` is an answer this item can take.
    pub fn takes(&self, value: u8) -> bool {
        match &self.kind {
            Kind::Likert5 { .. } => (1..=5).contains(&value),
            Kind::Choice { options } => (value as usize) < options.len(),
        }
    }
}

/// A questionnaire: its items in the order they are asked.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Questionnaire {
    pub items: Vec<Item>,
}

/// One child's answer to one item, before or after playing; `value` is `None` when the child did not answer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Answer {
    pub child: String,
    pub item: String,
    pub phase: Phase,
    pub value: Option<u8>,
    /// When it was entered (wall clock, RFC 3339), for the record.
    #[serde(default)]
    pub time: String,
}

impl Answer {
    /// An answer entered now (`time` empty: the caller stamps it if it keeps a wall clock).
    pub fn new(child: &str, item: &str, phase: Phase, value: Option<u8>) -> Self {
        Self {
            child: child.into(),
            item: item.into(),
            phase,
            value,
            time: String::new(),
        }
    }
}

/// What is wrong with a questionnaire file.
#[derive(Debug, thiserror::Error)]
pub enum QuestionnaireError {
    #[error("reading {}", path.display())]
    Read {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a questionnaire, or not a valid one (`message` says where and why).
    #[error("in questionnaire {}: {message}", path.display())]
    In {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("item {0:?}: {1}")]
    Invalid(String, String),
}

fn likert(words: [&str; 5]) -> Kind {
    Kind::Likert5 {
        anchors: words.map(String::from).to_vec(),
    }
}

impl Default for Questionnaire {
    /// The paper's items (section 6.3).
    fn default() -> Self {
        let agree = ["not at all", "a little", "maybe", "quite", "very much"];
        Self {
            items: vec![
                Item {
                    key: "recognise".into(),
                    text: "Do you think Kaspar can recognise different animals?".into(),
                    kind: likert(agree),
                    asked: Asked::Both,
                },
                Item {
                    key: "copy_sounds".into(),
                    text: "Do you think Kaspar is able to copy the sound of animals?".into(),
                    kind: likert(agree),
                    asked: Asked::Both,
                },
                Item {
                    key: "fun".into(),
                    text: "How was playing with Kaspar?".into(),
                    kind: likert(["very boring", "boring", "okay", "fun", "very fun"]),
                    asked: Asked::After,
                },
                Item {
                    key: "friend_or_toy".into(),
                    text: "Is Kaspar more like a friend or a toy?".into(),
                    kind: Kind::Choice {
                        options: vec!["friend".into(), "toy".into()],
                    },
                    asked: Asked::Both,
                },
            ],
        }
    }
}

impl Questionnaire {
    /// Reads a questionnaire file (RON), checked.
    pub fn load(path: &Path) -> Result<Self, QuestionnaireError> {
        let text = crate::files::read_text(path).map_err(|source| QuestionnaireError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let q: Self = ron::from_str(&text).map_err(|e| QuestionnaireError::In {
            path: path.to_path_buf(),
            message: crate::files::excerpt(&e.to_string(), 300),
        })?;
        q.validate().map_err(|e| QuestionnaireError::In {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(q)
    }

    /// Keys unique and not empty; anchors and options named; a choice has at least two options.
    pub fn validate(&self) -> Result<(), QuestionnaireError> {
        // a key is quoted as an excerpt: a key of megabytes gives a message of a line
        let bad = |key: &str, why: &str| {
            Err(QuestionnaireError::Invalid(
                crate::files::excerpt(key, 64),
                why.into(),
            ))
        };
        let mut keys = std::collections::HashSet::new();
        for item in &self.items {
            if item.key.trim().is_empty() {
                return bad(&item.key, "has no key");
            }
            if !keys.insert(item.key.as_str()) {
                return bad(&item.key, "is there twice");
            }
            match &item.kind {
                Kind::Likert5 { anchors } if anchors.len() != 5 => {
                    return bad(&item.key, "is a 5-point item: give five anchors");
                }
                Kind::Likert5 { anchors } if anchors.iter().any(|a| a.trim().is_empty()) => {
                    return bad(&item.key, "has an anchor without words");
                }
                Kind::Choice { options } if options.len() < 2 => {
                    return bad(&item.key, "is a choice with fewer than two options");
                }
                Kind::Choice { options } if options.iter().any(|o| o.trim().is_empty()) => {
                    return bad(&item.key, "has an option without a name");
                }
                _ => {}
            }
        }
        Ok(())
    }

    pub fn item(&self, key: &str) -> Option<&Item> {
        self.items.iter().find(|i| i.key == key)
    }
}

/// Whether `code` is a pseudonymous child code: letters and digits with at least one digit, at most 16
/// (`C1`, `G3C2`); a word without a digit (a first name) or with a space (a full name) is not one.
pub fn is_child_code(code: &str) -> bool {
    !code.is_empty()
        && code.len() <= 16
        && code.chars().all(|c| c.is_ascii_alphanumeric())
        && code.chars().any(|c| c.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_items_are_the_default_and_files_are_checked() {
        let q = Questionnaire::default();
        assert!(q.validate().is_ok());
        assert_eq!(q.items.len(), 4);
        let friend = q.item("friend_or_toy").unwrap();
        assert!(friend.takes(1) && !friend.takes(2));
        assert!(q.item("fun").unwrap().takes(5) && !q.item("fun").unwrap().takes(0));
        assert!(!q.item("fun").unwrap().asked.includes(Phase::Pre));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("q.ron");
        std::fs::write(&path, ron::to_string(&q).unwrap()).unwrap();
        assert_eq!(Questionnaire::load(&path).unwrap(), q);
        let mut twice = q.clone();
        twice.items.push(q.items[0].clone());
        std::fs::write(&path, ron::to_string(&twice).unwrap()).unwrap();
        let e = Questionnaire::load(&path).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        std::fs::write(&path, "(items: [(key: 3)])").unwrap();
        assert!(matches!(
            Questionnaire::load(&path),
            Err(QuestionnaireError::In { .. })
        ));
        assert!(is_child_code("C12") && is_child_code("G3C2"));
        assert!(!is_child_code("Anna Smith") && !is_child_code("Anna") && !is_child_code(""));
    }
}
