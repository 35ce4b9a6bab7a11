//! The checks of a configuration: every value, and every number within the range a real session needs
//! ([`ranges`]), each error with the path of the field it is about so that a file's error can say where.

use super::{Config, ConfigError};
use crate::bounds::{FieldPath, Range};
use crate::learner::MAX_ACTIONS;

/// The ranges of the configuration's numbers (the guide's Configuration section lists them). The learner's
/// are [`crate::learner::ALPHA`], [`crate::learner::BETA`], [`crate::learner::GAMMA`] and
/// [`crate::learner::Q_INIT`].
pub mod ranges {
    use crate::bounds::Range;

    /// `children.false_positive` and `children.false_negative`.
    pub const PROBABILITY: Range = Range::new(0.0, 1.0, "").named("a probability");
    /// `speech.levels[..].min_entropy_bits`: up to the entropy of the most toys a game can have (64, 6 bits).
    pub const ENTROPY_BITS: Range = Range::new(0.0, 6.0, "bits");
    /// `protocol.max_trials_per_problem`.
    pub const MAX_TRIALS: Range = Range::whole(1.0, 1000.0, "trials");
    /// `protocol.swap_rounds`.
    pub const SWAP_ROUNDS: Range = Range::whole(0.0, 10.0, "rounds");
    /// Every sentence and phrase of `speech`: at most 1 KiB, so that a recording's header (which holds the
    /// configuration) always fits the line the reader accepts.
    pub const MAX_PHRASE_BYTES: usize = 1024;
    /// Each end of `children.think_time_s`: ten minutes before a press.
    pub const THINK_TIME_S: Range = Range::new(0.0, 600.0, "s");
    /// `pacing.point_s`, `pacing.speech_lead_s` and `pacing.sound_s`: a minute each.
    pub const PACING_S: Range = Range::new(0.0, 60.0, "s");
    /// `pacing.speech_s_per_char`: half a second a character (a sentence of 100 characters then takes
    /// 50 s; the default is 0.06).
    pub const SPEECH_S_PER_CHAR: Range = Range::new(0.0, 0.5, "s");
}

/// A refused configuration: the error, and the path of the field it is about (when it is about one).
pub(super) type Refused = Box<(ConfigError, Option<FieldPath>)>;

fn invalid(message: String, at: FieldPath) -> Result<(), Refused> {
    Err(Box::new((ConfigError::Invalid(message), Some(at))))
}

fn bounded(range: &Range, at: FieldPath, v: f64) -> Result<(), Refused> {
    match range.check(&at, v) {
        Ok(_) => Ok(()),
        Err(e) => Err(Box::new((e.into(), Some(at)))),
    }
}

fn root() -> FieldPath {
    FieldPath::root()
}

impl Config {
    pub(super) fn check(&self) -> Result<(), Refused> {
        let toys = || root().field("toys");
        if self.toys.is_empty() || self.toys.len() > MAX_ACTIONS {
            return invalid(
                format!(
                    "toys must name 1 to {MAX_ACTIONS} toys, got {}",
                    self.toys.len()
                ),
                toys(),
            );
        }
        let mut names = self.toys.clone();
        names.sort();
        names.dedup();
        if names.len() != self.toys.len() {
            return invalid("toy names must be distinct".into(), toys());
        }
        if let Some(i) = self.toys.iter().position(|t| {
            t.is_empty() || t.len() > 64 || !t.chars().all(|c| c.is_alphanumeric() || c == '_')
        }) {
            return invalid(
                "toy names must be words of 1 to 64 bytes (letters, digits, _)".into(),
                toys().index(i),
            );
        }
        if self.locations == 0 || self.locations > self.toys.len() {
            return invalid(
                format!(
                    "locations must be between 1 and the number of toys ({}), got {}",
                    self.toys.len(),
                    self.locations
                ),
                root().field("locations"),
            );
        }
        self.learner
            .validate()
            .map_err(|e| Box::new((e.into(), Some(root().field("learner").field(e.field())))))?;
        self.check_speech()?;
        let protocol = || root().field("protocol");
        let p = &self.protocol;
        bounded(
            &ranges::MAX_TRIALS,
            protocol().field("max_trials_per_problem"),
            p.max_trials_per_problem.into(),
        )?;
        bounded(
            &ranges::SWAP_ROUNDS,
            protocol().field("swap_rounds"),
            p.swap_rounds.into(),
        )?;
        let children = || root().field("children");
        let c = &self.children;
        bounded(
            &ranges::PROBABILITY,
            children().field("false_positive"),
            c.false_positive,
        )?;
        bounded(
            &ranges::PROBABILITY,
            children().field("false_negative"),
            c.false_negative,
        )?;
        let (lo, hi) = c.think_time_s;
        let think = || children().field("think_time_s");
        bounded(&ranges::THINK_TIME_S, think().index(0), lo)?;
        bounded(&ranges::THINK_TIME_S, think().index(1), hi)?;
        if lo > hi {
            return invalid(
                "children.think_time_s must be (min, max) with 0 <= min <= max".into(),
                think(),
            );
        }
        let pacing = || root().field("pacing");
        let t = &self.pacing;
        for (name, range, v) in [
            ("point_s", &ranges::PACING_S, t.point_s),
            (
                "speech_s_per_char",
                &ranges::SPEECH_S_PER_CHAR,
                t.speech_s_per_char,
            ),
            ("speech_lead_s", &ranges::PACING_S, t.speech_lead_s),
            ("sound_s", &ranges::PACING_S, t.sound_s),
        ] {
            bounded(range, pacing().field(name), v)?;
        }
        Ok(())
    }

    fn check_speech(&self) -> Result<(), Refused> {
        let s = &self.speech;
        let levels = || root().field("speech").field("levels");
        if s.levels.is_empty() {
            return invalid(
                "speech.levels must name at least one level".into(),
                levels(),
            );
        }
        for (i, l) in s.levels.iter().enumerate() {
            bounded(
                &ranges::ENTROPY_BITS,
                levels().index(i).field("min_entropy_bits"),
                l.min_entropy_bits,
            )?;
        }
        for (i, pair) in s.levels.windows(2).enumerate() {
            if pair[0].min_entropy_bits <= pair[1].min_entropy_bits {
                return invalid(
                    format!(
                        "speech.levels must go from the highest min_entropy_bits down: {} ({}) before {} ({})",
                        pair[0].key,
                        pair[0].min_entropy_bits,
                        pair[1].key,
                        pair[1].min_entropy_bits
                    ),
                    levels().index(i + 1).field("min_entropy_bits"),
                );
            }
        }
        let speech = || root().field("speech");
        for (field, text) in s.texts() {
            if text.len() > ranges::MAX_PHRASE_BYTES {
                return invalid(
                    format!(
                        "speech.{field} is {} bytes: a phrase is at most {} bytes",
                        text.len(),
                        ranges::MAX_PHRASE_BYTES
                    ),
                    speech().field(&field),
                );
            }
        }
        if !s.question.contains("{toy}") {
            return invalid(
                "speech.question must contain {toy}".into(),
                root().field("speech").field("question"),
            );
        }
        Ok(())
    }
}

impl super::SpeechConfig {
    /// Every sentence and phrase, with its field's name (`levels[0].text`, `question`, ...).
    fn texts(&self) -> Vec<(String, &str)> {
        let mut out: Vec<(String, &str)> = self
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| (format!("levels[{i}].text"), l.text.as_str()))
            .collect();
        for (name, text) in [
            ("question", &self.question),
            ("solved", &self.solved),
            ("green_reaction", &self.green_reaction),
            ("red_reaction", &self.red_reaction),
            ("give_up", &self.give_up),
            ("greeting", &self.greeting),
            ("swap_request", &self.swap_request),
            ("farewell", &self.farewell),
            ("teach_pointing", &self.teach_pointing),
            ("pointing_logged", &self.pointing_logged),
        ] {
            out.push((name.to_string(), text.as_str()));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every number of the configuration refuses the values no session needs, naming its field; -0 is taken
    /// where 0 is.
    #[test]
    fn every_number_is_bounded_on_both_sides() {
        type Set = fn(&mut Config, f64);
        let fields: [(&str, Set, bool); 14] = [
            ("learner.alpha", |c, v| c.learner.alpha = v, true),
            ("learner.beta", |c, v| c.learner.beta = v, true),
            ("learner.gamma", |c, v| c.learner.gamma = v, true),
            ("learner.q_init", |c, v| c.learner.q_init = v, true),
            (
                "speech.levels[2].min_entropy_bits",
                |c, v| c.speech.levels[2].min_entropy_bits = v,
                true,
            ),
            (
                "children.false_positive",
                |c, v| c.children.false_positive = v,
                true,
            ),
            (
                "children.false_negative",
                |c, v| c.children.false_negative = v,
                true,
            ),
            (
                "children.think_time_s[0]",
                |c, v| c.children.think_time_s.0 = v,
                true,
            ),
            (
                "children.think_time_s[1]",
                |c, v| c.children.think_time_s.1 = v,
                false,
            ),
            ("pacing.point_s", |c, v| c.pacing.point_s = v, true),
            (
                "pacing.speech_s_per_char",
                |c, v| c.pacing.speech_s_per_char = v,
                true,
            ),
            (
                "pacing.speech_lead_s",
                |c, v| c.pacing.speech_lead_s = v,
                true,
            ),
            ("pacing.sound_s", |c, v| c.pacing.sound_s = v, true),
            (
                "speech.levels[0].min_entropy_bits",
                |c, v| c.speech.levels[0].min_entropy_bits = v,
                false,
            ),
        ];
        for (name, set, zero_ok) in fields {
            for bad in crate::bounds::HOSTILE_NUMBERS {
                let mut c = Config::default();
                set(&mut c, bad);
                let (e, at) = *c.check().unwrap_err();
                // the learner's own errors name the parameter, the others the whole path
                let last = name.rsplit('.').next().unwrap_or(name);
                assert!(e.to_string().contains(last), "{name} = {bad}: {e}");
                assert!(at.is_some_and(|p| name.starts_with(&p.to_string())));
            }
            let mut c = Config::default();
            set(&mut c, -0.0);
            assert_eq!(c.check().is_ok(), zero_ok, "{name} = -0");
        }
        let mut c = Config::default();
        c.protocol.max_trials_per_problem = 0;
        assert!(c.validate().unwrap_err().to_string().contains("max_trials"));
        c.protocol.max_trials_per_problem = 1001;
        assert!(c.validate().is_err());
        c.protocol.max_trials_per_problem = 1000;
        c.protocol.swap_rounds = 101;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("swap_rounds")
        );
    }

    /// The speech lead of 2^64 seconds used to pass and panic the session at its first sentence.
    #[test]
    fn a_file_s_refused_number_says_its_file_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ron");
        let text = super::super::DEFAULT_CONFIG_RON
            .replace("speech_lead_s: 0.2", "speech_lead_s: 18446744073709551616");
        std::fs::write(&path, &text).unwrap();
        let e = Config::load(&path).unwrap_err();
        let line = text
            .lines()
            .position(|l| l.contains("speech_lead_s"))
            .unwrap()
            + 1;
        assert_eq!(
            crate::files::chain(&e),
            format!(
                "in configuration {}:{line}:24: pacing.speech_lead_s must be a finite number from 0 to 60 s, got \
                 1.8446744073709552e19",
                path.display()
            )
        );
        // a number ron refuses names the field it was for
        let text = "(protocol: (max_trials_per_problem: 1e308))";
        std::fs::write(&path, text).unwrap();
        let e = crate::files::chain(&Config::load(&path).unwrap_err());
        assert!(
            e.starts_with(&format!(
                "in configuration {}, field protocol.max_trials_per_problem: 1:",
                path.display()
            )),
            "{e}"
        );
        // a value left out is not in the file: no place
        let text = "(toys: [\"cat\"])";
        std::fs::write(&path, text).unwrap();
        let e = crate::files::chain(&Config::load(&path).unwrap_err());
        assert!(e.contains("c.ron: locations must be"), "{e}");
    }
}
