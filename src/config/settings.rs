//! The session settings a study's arm fixes (each optional: what an arm leaves out stays as the configuration
//! has it), applied to a configuration, parsed from the command line's `key=value`, and compared with what a
//! session really used: a setting the operator changed away from the arm's is a [`Deviation`], recorded with
//! both values.

use serde::{Deserialize, Serialize};

use super::{Config, ConfigError, Preset};

/// How the researcher supervises the learner's guesses, as an arm fixes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SupervisionSetting {
    /// Each guess goes at once.
    Off,
    /// Each guess waits for the researcher's go.
    Wait,
    /// Each guess goes by itself after this many seconds unless vetoed.
    Countdown(f64),
}

impl std::fmt::Display for SupervisionSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SupervisionSetting::Off => write!(f, "Off"),
            SupervisionSetting::Wait => write!(f, "Wait"),
            SupervisionSetting::Countdown(s) => write!(f, "Countdown({s})"),
        }
    }
}

/// The settings of an arm: each key optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_init: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub say_uncertainty: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deduction: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub teach_pointing: Option<bool>,
    /// Swap rounds (steps 5-6 of the protocol); 0 plays none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub swap: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supervision: Option<SupervisionSetting>,
    /// A configuration file beside study.ron that the arm starts from (its other settings then apply).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub config: Option<String>,
    /// Headless runs: the simulated children's false positives.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub false_positive: Option<f64>,
    /// Headless runs: the simulated children's false negatives.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub false_negative: Option<f64>,
}

/// The keys an arm may set, in the order they are listed and compared.
pub const SETTING_KEYS: [&str; 13] = [
    "preset",
    "alpha",
    "beta",
    "gamma",
    "q_init",
    "say_uncertainty",
    "deduction",
    "teach_pointing",
    "swap",
    "supervision",
    "config",
    "false_positive",
    "false_negative",
];

/// A setting a session used that is not the one its arm fixes: the setting's key and both values, as text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Deviation {
    pub setting: String,
    /// What the arm fixes.
    pub arm: String,
    /// What the session used.
    pub used: String,
}

/// A `key=value` that is not a setting.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingError {
    #[error("{0:?} is not key=value (e.g. say_uncertainty=true)")]
    NotAnAssignment(String),
    #[error("{key:?} is not a setting an arm can fix; the settings are: {}", SETTING_KEYS.join(", "))]
    UnknownKey { key: String },
    #[error("{key}={value:?}: {why}")]
    BadValue {
        key: String,
        value: String,
        why: String,
    },
}

fn bool_of(key: &str, value: &str) -> Result<bool, SettingError> {
    match value.to_ascii_lowercase().as_str() {
        "true" | "yes" | "on" => Ok(true),
        "false" | "no" | "off" => Ok(false),
        _ => Err(bad(key, value, "takes true or false")),
    }
}

fn bad(key: &str, value: &str, why: &str) -> SettingError {
    SettingError::BadValue {
        key: key.into(),
        value: value.into(),
        why: why.into(),
    }
}

fn number_of(key: &str, value: &str) -> Result<f64, SettingError> {
    value
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| bad(key, value, "takes a number"))
}

/// The value a configuration holds for each setting an arm can fix that is a configuration value (all but
/// `preset`, which is its learner's values, `supervision`, a session option, and `config`, a file), as text.
fn values(cfg: &Config) -> [(&'static str, String); 10] {
    let (l, p, c) = (&cfg.learner, &cfg.protocol, &cfg.children);
    [
        ("alpha", l.alpha.to_string()),
        ("beta", l.beta.to_string()),
        ("gamma", l.gamma.to_string()),
        ("q_init", l.q_init.to_string()),
        (
            "say_uncertainty",
            cfg.speech.express_uncertainty.to_string(),
        ),
        ("deduction", p.deduction.to_string()),
        ("teach_pointing", p.teach_pointing.to_string()),
        ("swap", p.swap_rounds.to_string()),
        ("false_positive", c.false_positive.to_string()),
        ("false_negative", c.false_negative.to_string()),
    ]
}

impl Settings {
    /// Sets one key from the command line's `key=value` (`swap` takes a number of rounds, or true for one;
    /// `supervision` takes off, wait or countdown:SECONDS).
    pub fn set(&mut self, assignment: &str) -> Result<(), SettingError> {
        let (key, value) = assignment
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .filter(|(k, v)| !k.is_empty() && !v.is_empty())
            .ok_or_else(|| SettingError::NotAnAssignment(assignment.into()))?;
        match key {
            "preset" => {
                self.preset = Some(match value.to_ascii_lowercase().as_str() {
                    "study" => Preset::Study,
                    "fast" => Preset::Fast,
                    "slow" => Preset::Slow,
                    _ => return Err(bad(key, value, "takes study, fast or slow")),
                });
            }
            "alpha" => self.alpha = Some(number_of(key, value)?),
            "beta" => self.beta = Some(number_of(key, value)?),
            "gamma" => self.gamma = Some(number_of(key, value)?),
            "q_init" => self.q_init = Some(number_of(key, value)?),
            "false_positive" => self.false_positive = Some(number_of(key, value)?),
            "false_negative" => self.false_negative = Some(number_of(key, value)?),
            "say_uncertainty" => self.say_uncertainty = Some(bool_of(key, value)?),
            "deduction" => self.deduction = Some(bool_of(key, value)?),
            "teach_pointing" => self.teach_pointing = Some(bool_of(key, value)?),
            "swap" => {
                self.swap = Some(match value.parse::<u32>() {
                    Ok(n) => n,
                    Err(_) => u32::from(
                        bool_of(key, value)
                            .map_err(|_| bad(key, value, "takes a number of rounds, or true"))?,
                    ),
                });
            }
            "supervision" => {
                let lower = value.to_ascii_lowercase();
                self.supervision = Some(match lower.as_str() {
                    "off" => SupervisionSetting::Off,
                    "wait" => SupervisionSetting::Wait,
                    _ => match lower.strip_prefix("countdown:") {
                        Some(s) => SupervisionSetting::Countdown(number_of(key, s)?),
                        None => {
                            return Err(bad(key, value, "takes off, wait or countdown:SECONDS"));
                        }
                    },
                });
            }
            "config" => self.config = Some(value.into()),
            _ => return Err(SettingError::UnknownKey { key: key.into() }),
        }
        Ok(())
    }

    /// Applies the settings to `cfg` (the preset first, then the numbers and switches over it) and checks the
    /// result; the `config` file and the supervision are the caller's (a file to read, a session option).
    pub fn apply(&self, cfg: &mut Config) -> Result<(), ConfigError> {
        if let Some(p) = self.preset {
            cfg.learner = p.params();
        }
        let l = &mut cfg.learner;
        for (value, field) in [
            (self.alpha, &mut l.alpha),
            (self.beta, &mut l.beta),
            (self.gamma, &mut l.gamma),
            (self.q_init, &mut l.q_init),
            (self.false_positive, &mut cfg.children.false_positive),
            (self.false_negative, &mut cfg.children.false_negative),
        ] {
            if let Some(v) = value {
                *field = v;
            }
        }
        for (value, field) in [
            (self.say_uncertainty, &mut cfg.speech.express_uncertainty),
            (self.deduction, &mut cfg.protocol.deduction),
            (self.teach_pointing, &mut cfg.protocol.teach_pointing),
        ] {
            if let Some(v) = value {
                *field = v;
            }
        }
        if let Some(n) = self.swap {
            cfg.protocol.swap_rounds = n;
        }
        if let Some(SupervisionSetting::Countdown(s)) = self.supervision
            && !(0.5..=30.0).contains(&s)
        {
            return Err(ConfigError::Invalid(format!(
                "supervision Countdown({s}): the countdown is 0.5 to 30 seconds"
            )));
        }
        cfg.validate()
    }

    /// The settings a session used that differ from its arm's: `arm` is the configuration the arm gives,
    /// `used` the one the session ran with; the supervision likewise (only when the arm fixes it).
    pub fn deviations(
        &self,
        arm: &Config,
        used: &Config,
        supervision_used: SupervisionSetting,
    ) -> Vec<Deviation> {
        let mut out: Vec<Deviation> = values(arm)
            .into_iter()
            .zip(values(used))
            .filter(|((_, a), (_, u))| a != u)
            .map(|((setting, a), (_, u))| Deviation {
                setting: setting.into(),
                arm: a,
                used: u,
            })
            .collect();
        if let Some(s) = self.supervision
            && s != supervision_used
        {
            out.push(Deviation {
                setting: "supervision".into(),
                arm: s.to_string(),
                used: supervision_used.to_string(),
            });
        }
        out
    }

    /// The keys the arm fixes and their values, in [`SETTING_KEYS`]' order.
    pub fn pairs(&self) -> Vec<(&'static str, String)> {
        let text = |v: Option<String>, k: &'static str| v.map(|v| (k, v));
        [
            text(
                self.preset.map(|p| format!("{p:?}").to_lowercase()),
                "preset",
            ),
            text(self.alpha.map(|v| v.to_string()), "alpha"),
            text(self.beta.map(|v| v.to_string()), "beta"),
            text(self.gamma.map(|v| v.to_string()), "gamma"),
            text(self.q_init.map(|v| v.to_string()), "q_init"),
            text(
                self.say_uncertainty.map(|v| v.to_string()),
                "say_uncertainty",
            ),
            text(self.deduction.map(|v| v.to_string()), "deduction"),
            text(self.teach_pointing.map(|v| v.to_string()), "teach_pointing"),
            text(self.swap.map(|v| v.to_string()), "swap"),
            text(self.supervision.map(|v| v.to_string()), "supervision"),
            text(self.config.clone(), "config"),
            text(self.false_positive.map(|v| v.to_string()), "false_positive"),
            text(self.false_negative.map(|v| v.to_string()), "false_negative"),
        ]
        .into_iter()
        .flatten()
        .collect()
    }

    /// The keys the arm fixes, as `key=value, ...` (for a table or a locked form's caption).
    pub fn describe(&self) -> String {
        let pairs: Vec<String> = self
            .pairs()
            .into_iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        if pairs.is_empty() {
            "the configuration as it is".into()
        } else {
            pairs.join(", ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_value_sets_its_setting_and_a_wrong_one_is_named() {
        let mut s = Settings::default();
        s.set("say_uncertainty=false").unwrap();
        s.set("alpha = 0.3").unwrap();
        s.set("swap=true").unwrap();
        s.set("supervision=countdown:3").unwrap();
        s.set("preset=fast").unwrap();
        assert_eq!(s.say_uncertainty, Some(false));
        assert_eq!(s.alpha, Some(0.3));
        assert_eq!(s.swap, Some(1));
        assert_eq!(s.supervision, Some(SupervisionSetting::Countdown(3.0)));
        assert_eq!(s.preset, Some(Preset::Fast));
        let e = s.set("say_uncertanty=true").unwrap_err();
        assert!(e.to_string().contains("say_uncertanty"), "{e}");
        let e = s.set("alpha=lots").unwrap_err();
        assert!(e.to_string().contains("alpha") && e.to_string().contains("number"));
        assert!(s.set("alpha=NaN").is_err() && s.set("alpha=inf").is_err());
        assert!(matches!(
            s.set("say_uncertainty"),
            Err(SettingError::NotAnAssignment(_))
        ));
        assert!(s.set("deduction=maybe").is_err());
        assert!(s.set("supervision=sometimes").is_err());
    }

    #[test]
    fn settings_apply_over_the_configuration_and_out_of_range_is_refused() {
        let mut cfg = Config::default();
        let s = Settings {
            preset: Some(Preset::Fast),
            beta: Some(3.0),
            say_uncertainty: Some(false),
            swap: Some(2),
            ..Settings::default()
        };
        s.apply(&mut cfg).unwrap();
        assert_eq!(cfg.learner.alpha, Preset::Fast.params().alpha);
        assert_eq!(cfg.learner.beta, 3.0);
        assert!(!cfg.speech.express_uncertainty);
        assert_eq!(cfg.protocol.swap_rounds, 2);
        let mut cfg = Config::default();
        let e = Settings {
            alpha: Some(7.0),
            ..Settings::default()
        }
        .apply(&mut cfg)
        .unwrap_err();
        assert!(e.to_string().contains("alpha"), "{e}");
        let e = Settings {
            supervision: Some(SupervisionSetting::Countdown(100.0)),
            ..Settings::default()
        }
        .apply(&mut Config::default())
        .unwrap_err();
        assert!(e.to_string().contains("Countdown"), "{e}");
    }

    #[test]
    fn a_changed_setting_is_a_deviation_with_both_values() {
        let s = Settings {
            say_uncertainty: Some(true),
            supervision: Some(SupervisionSetting::Wait),
            ..Settings::default()
        };
        let mut arm = Config::default();
        s.apply(&mut arm).unwrap();
        assert!(
            s.deviations(&arm, &arm, SupervisionSetting::Wait)
                .is_empty()
        );
        let mut used = arm.clone();
        used.speech.express_uncertainty = false;
        used.learner.alpha = 0.25;
        let d = s.deviations(&arm, &used, SupervisionSetting::Off);
        let names: Vec<&str> = d.iter().map(|d| d.setting.as_str()).collect();
        assert_eq!(names, ["alpha", "say_uncertainty", "supervision"]);
        assert_eq!(d[1].arm, "true");
        assert_eq!(d[1].used, "false");
        assert_eq!(d[2].used, "Off");
    }

    #[test]
    fn settings_read_and_write_as_the_study_file_writes_them() {
        let s: Settings =
            ron::from_str("(say_uncertainty: Some(true), supervision: Some(Countdown(3.0)))")
                .unwrap();
        assert_eq!(s.say_uncertainty, Some(true));
        assert_eq!(
            ron::to_string(&s).unwrap(),
            "(say_uncertainty:Some(true),supervision:Some(Countdown(3.0)))"
        );
        let e = ron::from_str::<Settings>("(say_uncertanty: Some(true))").unwrap_err();
        assert!(e.to_string().contains("say_uncertanty"), "{e}");
        assert_eq!(
            s.describe(),
            "say_uncertainty=true, supervision=Countdown(3)"
        );
    }
}
