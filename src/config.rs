//! The configuration of a game: toys, locations, learner, what Kaspar says, the protocol's options, the simulated
//! children and the pacing estimates. Read from commented RON (`assets/config.ron` is the default, built in).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bounds::{OutOfRange, Place, spans};
use crate::learner::LearnerParams;

mod check;
pub mod settings;

pub use check::ranges;
pub use settings::{Deviation, Settings, SupervisionSetting};

/// The default configuration, as shipped and documented.
pub const DEFAULT_CONFIG_RON: &str = include_str!("../assets/config.ron");

/// Learner presets: the study's parameters and the fast and slow learners the paper names as future work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Preset {
    Study,
    Fast,
    Slow,
}

impl Preset {
    pub fn params(self) -> LearnerParams {
        match self {
            Preset::Study => LearnerParams::study(),
            Preset::Fast => LearnerParams::fast(),
            Preset::Slow => LearnerParams::slow(),
        }
    }
}

/// One level of spoken uncertainty: spoken when the entropy is at least `min_entropy_bits` (and below the
/// level above).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintyLevel {
    /// The phrase key: names the audio clip (`<key>.wav`) and the level in the timeline.
    pub key: String,
    pub min_entropy_bits: f64,
    pub text: String,
}

/// A sentence piece: a phrase key (the audio clip) and its text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Utterance {
    pub key: String,
    pub text: String,
}

/// The text of a sentence of utterances, as Kaspar says it: their texts joined by spaces. The one place a
/// sentence becomes its text (the window, the review, the exports, the narration).
pub fn sentence_text(sentence: &[Utterance]) -> String {
    let texts: Vec<&str> = sentence.iter().map(|u| u.text.as_str()).collect();
    texts.join(" ")
}

impl Utterance {
    pub fn new(key: impl Into<String>, text: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            text: text.into(),
        }
    }
}

/// What Kaspar says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeechConfig {
    /// Say the uncertainty phrase before each guess (the paper's condition); off gives only the question.
    pub express_uncertainty: bool,
    /// Levels from the most uncertain down; the first whose threshold the entropy reaches is spoken.
    pub levels: Vec<UncertaintyLevel>,
    /// The guess; `{toy}` is replaced by the toy's name.
    pub question: String,
    /// After a problem is solved (followed by the toy's animal sound).
    pub solved: String,
    /// After a green that does not yet solve the problem (empty: say nothing).
    pub green_reaction: String,
    /// After a red.
    pub red_reaction: String,
    /// When a problem reaches the trial cap unsolved.
    pub give_up: String,
    pub greeting: String,
    pub swap_request: String,
    pub farewell: String,
    /// Asked in the pointing-teaching step, for each location.
    pub teach_pointing: String,
    /// Said when a pointing pose has been stored.
    pub pointing_logged: String,
}

impl Default for SpeechConfig {
    fn default() -> Self {
        Self {
            express_uncertainty: true,
            levels: vec![
                UncertaintyLevel {
                    key: "no_idea".into(),
                    min_entropy_bits: 2.0,
                    text: "I have no idea.".into(),
                },
                UncertaintyLevel {
                    key: "not_sure".into(),
                    min_entropy_bits: 0.5,
                    text: "I am not entirely sure.".into(),
                },
                UncertaintyLevel {
                    key: "think_i_know".into(),
                    min_entropy_bits: 0.0,
                    text: "I think I know the answer.".into(),
                },
            ],
            question: "Is that the {toy}?".into(),
            solved: "Yes! I got it right.".into(),
            green_reaction: "Good! Let me make sure.".into(),
            red_reaction: "Oh no. Let me try again.".into(),
            give_up: "This one is too hard for me. Let us try another one.".into(),
            greeting: "Hello, I am Kaspar. Can you teach me the names of the animals?".into(),
            swap_request: "Now please swap the toys around.".into(),
            farewell: "Thank you for teaching me. Goodbye!".into(),
            teach_pointing: "Please show me where to point.".into(),
            pointing_logged: "Thank you, I know where that is.".into(),
        }
    }
}

impl SpeechConfig {
    /// The phrases a researcher can trigger by hand (Wizard-of-Oz buttons and key maps): key and text.
    pub fn hand_phrases(&self) -> [(&'static str, &String); 7] {
        [
            ("greeting", &self.greeting),
            ("solved", &self.solved),
            ("green_reaction", &self.green_reaction),
            ("red_reaction", &self.red_reaction),
            ("swap_request", &self.swap_request),
            ("give_up", &self.give_up),
            ("farewell", &self.farewell),
        ]
    }

    /// The index of the level spoken at this entropy.
    pub fn level_index(&self, entropy_bits: f64) -> usize {
        self.levels
            .iter()
            .position(|l| entropy_bits >= l.min_entropy_bits)
            .unwrap_or(self.levels.len().saturating_sub(1))
    }

    /// The question for one toy.
    pub fn question_for(&self, toy: &str) -> Utterance {
        Utterance::new(
            format!("question_{toy}"),
            self.question.replace("{toy}", toy),
        )
    }

    /// The whole sentence before a guess: the uncertainty phrase (if expressed) and the question.
    pub fn guess_sentence(&self, entropy_bits: f64, toy: &str) -> Vec<Utterance> {
        let mut out = Vec::with_capacity(2);
        if self.express_uncertainty
            && let Some(level) = self.levels.get(self.level_index(entropy_bits))
        {
            out.push(Utterance::new(level.key.clone(), level.text.clone()));
        }
        out.push(self.question_for(toy));
        out
    }
}

/// The game protocol's options (the paper's section 2). Its switches are the configuration file's keys, so
/// they stay flat (a file format, not state to fold into enums).
#[allow(clippy::struct_excessive_bools)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProtocolConfig {
    /// After a green, ask the same location once more; solved when two consecutive trials named the same toy
    /// and both got green. Off: solved at the first green.
    pub confirmation_trial: bool,
    /// Trials after which a problem is recorded as unsolved and the game moves on.
    pub max_trials_per_problem: u32,
    /// Steps 5-6: when every toy is named, ask the children to swap the toys and learn again (this many extra
    /// rounds).
    pub swap_rounds: u32,
    /// Step 2: teach Kaspar where to point before the guessing starts.
    pub teach_pointing: bool,
    /// Exclude names already confirmed at other locations in this round (the paper did not; future work).
    pub deduction: bool,
    /// Greet the children at the start and say goodbye at the end.
    pub greet: bool,
    /// The body's gesture right after a green and after a red (empty: none).
    pub green_gesture: String,
    pub red_gesture: String,
    /// Wait for each sentence to end before accepting feedback or going on (off: go on as soon as Kaspar
    /// starts speaking; sentences may then overlap).
    pub wait_for_speech: bool,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            confirmation_trial: true,
            max_trials_per_problem: 30,
            swap_rounds: 0,
            teach_pointing: false,
            deduction: false,
            greet: true,
            green_gesture: "happy".into(),
            red_gesture: "sad".into(),
            wait_for_speech: true,
        }
    }
}

/// The simulated children of `simulate` and `headless`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChildrenConfig {
    /// Probability of pressing green after a wrong guess (the paper: 5 false positives).
    pub false_positive: f64,
    /// Probability of pressing red after a right guess (the paper: 1 false negative).
    pub false_negative: f64,
    /// Think time before a press, drawn uniformly in this range (seconds).
    pub think_time_s: (f64, f64),
}

impl Default for ChildrenConfig {
    fn default() -> Self {
        Self {
            false_positive: 0.03,
            false_negative: 0.007,
            think_time_s: (1.0, 3.0),
        }
    }
}

/// How long things take when no hardware says so (the simulated Kaspar and the silent voice).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PacingConfig {
    /// Time to move to a pointing pose.
    pub point_s: f64,
    /// Speech time per character of text, and a fixed lead per sentence.
    pub speech_s_per_char: f64,
    pub speech_lead_s: f64,
    /// The animal sound.
    pub sound_s: f64,
}

impl Default for PacingConfig {
    fn default() -> Self {
        Self {
            point_s: 1.2,
            speech_s_per_char: 0.06,
            speech_lead_s: 0.2,
            sound_s: 1.5,
        }
    }
}

/// Everything that defines a game.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The toy names Kaspar knows (the actions).
    pub toys: Vec<String>,
    /// How many marked locations (the states).
    pub locations: usize,
    pub learner: LearnerParams,
    pub speech: SpeechConfig,
    pub protocol: ProtocolConfig,
    pub children: ChildrenConfig,
    pub pacing: PacingConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            toys: ["monkey", "tiger", "cat", "elephant", "pig", "dog"]
                .map(String::from)
                .to_vec(),
            locations: 3,
            learner: LearnerParams::study(),
            speech: SpeechConfig::default(),
            protocol: ProtocolConfig::default(),
            children: ChildrenConfig::default(),
            pacing: PacingConfig::default(),
        }
    }
}

/// What is wrong with a configuration. The file's errors say which file; a syntax error gives the line and
/// column.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading configuration {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An error in a file: `place` says where (a line and column, or the field of a number ron refused).
    #[error("in configuration {}{place}", path.display())]
    In {
        path: PathBuf,
        place: Place,
        #[source]
        source: Box<ConfigError>,
    },
    #[error("the built-in assets/config.ron")]
    Builtin(#[source] Box<ConfigError>),
    /// A syntax error, with its line and column (shown in full, so it is no source of its own).
    #[error("{0}")]
    Syntax(ron::error::SpannedError),
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Learner(#[from] crate::learner::ParamError),
    /// A number outside the range [`ranges`] gives it.
    #[error(transparent)]
    Range(#[from] OutOfRange),
}

impl Config {
    /// The built-in default (the shipped `assets/config.ron`).
    pub fn builtin() -> Result<Self, ConfigError> {
        Self::from_ron(DEFAULT_CONFIG_RON).map_err(|e| ConfigError::Builtin(Box::new(e)))
    }

    pub fn from_ron(text: &str) -> Result<Self, ConfigError> {
        Self::parse(text).map_err(|r| r.0)
    }

    /// Reads and checks a configuration; an error comes with its place in `text`.
    fn parse(text: &str) -> Result<Self, Box<(ConfigError, Place)>> {
        let cfg: Config = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(text)
            .map_err(|e| {
                let place = spans::syntax_place(text, &e);
                Box::new((ConfigError::Syntax(e), place))
            })?;
        cfg.check().map_err(|r| {
            let (e, at) = *r;
            Box::new((e, spans::value_place(text, at.as_ref())))
        })?;
        Ok(cfg)
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = crate::files::read_text(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text).map_err(|r| {
            let (e, place) = *r;
            ConfigError::In {
                path: path.to_path_buf(),
                place,
                source: Box::new(e),
            }
        })
    }

    /// Checks every value and every number's range ([`ranges`]); the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check().map_err(|r| r.0)
    }

    /// Every phrase and sound the game can play, in a stable order: the key that names its clip and the text
    /// (for a toy's sound, a description). A voice folder holds one file per key.
    pub fn voice_phrases(&self) -> Vec<Utterance> {
        let sp = &self.speech;
        let mut out: Vec<Utterance> = sp
            .levels
            .iter()
            .map(|l| Utterance::new(l.key.clone(), l.text.clone()))
            .collect();
        out.extend(self.toys.iter().map(|t| sp.question_for(t)));
        for (key, text) in sp.hand_phrases() {
            out.push(Utterance::new(key, text.clone()));
        }
        out.push(Utterance::new("teach_pointing", sp.teach_pointing.clone()));
        out.push(Utterance::new(
            "pointing_logged",
            sp.pointing_logged.clone(),
        ));
        out.extend(
            self.toys
                .iter()
                .map(|t| Utterance::new(format!("sound_{t}"), format!("the {t}'s sound"))),
        );
        out.retain(|u| !u.text.is_empty());
        out
    }

    /// The index of a toy by name.
    pub fn toy_index(&self, name: &str) -> Option<usize> {
        self.toys.iter().position(|t| t == name)
    }

    /// The expected duration of a spoken sentence when no audio says otherwise.
    pub fn speech_duration_s(&self, sentence: &[Utterance]) -> f64 {
        let chars: usize = sentence.iter().map(|u| u.text.chars().count()).sum();
        if chars == 0 {
            return 0.0;
        }
        self.pacing.speech_lead_s + chars as f64 * self.pacing.speech_s_per_char
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_typed_and_say_where() {
        use crate::learner::ParamError;
        assert!(matches!(
            Config::from_ron("(learner: (alpha: 3.0))"),
            Err(ConfigError::Learner(ParamError::Alpha(a))) if a == 3.0
        ));
        let Err(ConfigError::Syntax(e)) = Config::from_ron("(toys: 3)") else {
            panic!("a syntax error");
        };
        assert_eq!((e.span.start.line, e.span.start.col), (1, 7));
        assert!(matches!(
            Config::from_ron("(locations: 9)"),
            Err(ConfigError::Invalid(m)) if m.contains("locations")
        ));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ron");
        std::fs::write(&path, "(toys: 3)").unwrap();
        let e = Config::load(&path).unwrap_err();
        assert!(matches!(&e, ConfigError::In { path: p, .. } if p == &path));
        // the chain reads as one line: where, then what
        assert_eq!(
            crate::files::chain(&e),
            format!(
                "in configuration {}: 1:7-1:8: Expected opening `[`",
                path.display()
            )
        );
    }

    #[test]
    fn shipped_config_is_the_default() {
        let cfg = Config::builtin().unwrap();
        assert_eq!(cfg, Config::default());
    }

    #[test]
    fn the_spoken_uncertainty_changes_at_2_and_0_5_bits() {
        let s = SpeechConfig::default();
        assert_eq!(s.levels[s.level_index(2.585)].text, "I have no idea.");
        assert_eq!(s.levels[s.level_index(2.0)].text, "I have no idea.");
        assert_eq!(
            s.levels[s.level_index(1.99)].text,
            "I am not entirely sure."
        );
        assert_eq!(s.levels[s.level_index(0.5)].text, "I am not entirely sure.");
        assert_eq!(
            s.levels[s.level_index(0.49)].text,
            "I think I know the answer."
        );
        let sentence = s.guess_sentence(0.1, "cat");
        assert_eq!(sentence[1].text, "Is that the cat?");
        assert_eq!(sentence[1].key, "question_cat");
    }

    #[test]
    fn uncertainty_can_be_switched_off() {
        let s = SpeechConfig {
            express_uncertainty: false,
            ..SpeechConfig::default()
        };
        assert_eq!(s.guess_sentence(2.5, "pig").len(), 1);
    }

    #[test]
    fn bad_configs_are_refused_with_a_reason() {
        let e = Config::from_ron("(locations: 9)").unwrap_err();
        assert!(e.to_string().contains("locations"), "{e}");
        let e = Config::from_ron("(toys: [\"cat\", \"cat\"], locations: 1)").unwrap_err();
        assert!(e.to_string().contains("distinct"), "{e}");
        let e = Config::from_ron("(learner: (beta: -1.0))").unwrap_err();
        assert!(e.to_string().contains("beta"), "{e}");
        let e = Config::from_ron("(colour: 3)").unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
        let ok = Config::from_ron("(learner: (alpha: 0.3))").unwrap();
        assert_eq!(ok.learner.alpha, 0.3);
        assert_eq!(ok.learner.beta, 8.0);
    }
}
