//! A study: a folder with its plan (`DIR/study.ron`: the arms compared, the roster of groups with their
//! condition and arm, the sessions excluded and why), its recordings in `DIR/sessions/` and its report in
//! `DIR/report/`. The plan is written whole or not at all; the progress is never stored, it is read from the
//! recordings themselves ([`status`]), so it cannot disagree with them.
//!
//! Words: a group's *condition* is its population as the researcher gives it (TD, ASD); an *arm* is a set of
//! session settings the study compares ([`crate::config::Settings`]); groups are allocated to arms
//! ([`allocate`]).

pub mod allocate;
pub mod exclude;
pub mod export;
pub mod status;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{Config, Settings, SupervisionSetting};

pub use allocate::{Allocation, CONDITION_RULE, InitError, MAX_CONDITION, allocate, is_condition};
pub use status::{GroupState, GroupStatus, StudyStatus};

/// The plan's file in a study folder.
pub const STUDY_FILE: &str = "study.ron";
/// The recordings' folder in a study folder.
pub const SESSIONS_DIR: &str = "sessions";
/// The report's folder in a study folder.
pub const REPORT_DIR: &str = "report";

/// One arm: a name and the settings it fixes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    pub name: String,
    #[serde(default)]
    pub settings: Settings,
}

/// One group of the roster.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Group {
    /// Pseudonymous: letters and digits with at least one digit (`G07`).
    pub id: String,
    pub condition: String,
    pub arm: String,
    #[serde(default)]
    pub notes: String,
}

/// A session left out of the study's numbers, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Exclusion {
    pub session: String,
    pub why: String,
}

/// The plan of a study (`study.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub name: String,
    pub seed: u64,
    pub allocation: Allocation,
    pub arms: Vec<Arm>,
    pub groups: Vec<Group>,
    #[serde(default)]
    pub excluded: Vec<Exclusion>,
    /// The children's questionnaire, a file beside study.ron (default: the paper's items).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub questionnaire: Option<String>,
}

/// Why a study could not be read, made or written. Each names the file or folder.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("{} is a file, not a study folder", .0.display())]
    NotAFolder(PathBuf),
    #[error("{} has no study.ron: make one with `kaspar-teach study init {}`", .0.display(), .0.display())]
    NoStudy(PathBuf),
    #[error("reading {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a study, or not a valid one (`message` says where and why).
    #[error("in {}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] crate::files::OutputError),
    #[error("writing {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Whether `id` can be a group's id: pseudonymous, letters and digits with at least one digit, at most 16
/// (`G07`, `S2G1`); a word without a digit (a name) or with a space is not one.
pub fn is_group_id(id: &str) -> bool {
    crate::questionnaire::is_child_code(id)
}

/// A study folder's paths.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StudyDir(pub PathBuf);

impl StudyDir {
    pub fn file(&self) -> PathBuf {
        self.0.join(STUDY_FILE)
    }
    pub fn sessions(&self) -> PathBuf {
        self.0.join(SESSIONS_DIR)
    }
    pub fn report(&self) -> PathBuf {
        self.0.join(REPORT_DIR)
    }
    /// Whether `path` is a study folder (it holds a study.ron).
    pub fn is_study(path: &Path) -> bool {
        path.join(STUDY_FILE).is_file()
    }
}

impl Study {
    /// Reads and checks `DIR/study.ron`.
    pub fn load(dir: &Path) -> Result<Self, StudyError> {
        if dir.is_file() {
            return Err(StudyError::NotAFolder(dir.to_path_buf()));
        }
        let path = dir.join(STUDY_FILE);
        let text = match crate::files::read_text(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(StudyError::NoStudy(dir.to_path_buf()));
            }
            Err(source) => return Err(StudyError::Read { path, source }),
        };
        let study: Study = ron::from_str(&text).map_err(|e| StudyError::Invalid {
            path: path.clone(),
            message: crate::files::excerpt(&e.to_string(), 400),
        })?;
        study.check(dir).map_err(|message| StudyError::Invalid {
            path: path.clone(),
            message,
        })?;
        Ok(study)
    }

    /// Everything a plan must be, with the first thing wrong in the researcher's words: a name, arms with
    /// unique names and settings that apply, groups with unique pseudonymous ids whose arm is one of the
    /// study's, exclusions with a reason.
    pub fn check(&self, dir: &Path) -> Result<(), String> {
        if self.name.trim().is_empty() {
            return Err("the study has no name".into());
        }
        if self.arms.is_empty() {
            return Err("the study has no arms".into());
        }
        if self.groups.is_empty() {
            return Err("the study has no groups".into());
        }
        if self.groups.len() > allocate::MAX_GROUPS {
            return Err(format!(
                "{} groups: a study has at most {}",
                self.groups.len(),
                allocate::MAX_GROUPS
            ));
        }
        if self.name.chars().any(char::is_control) {
            return Err("the study's name is one line".into());
        }
        if let Allocation::Balanced { block } = self.allocation {
            allocate::check_block(block, self.arms.len()).map_err(|e| e.to_string())?;
        }
        for (i, arm) in self.arms.iter().enumerate() {
            if !is_arm_name(&arm.name) {
                return Err(format!(
                    "arm {:?}: an arm's name is letters, digits, '-' and '_', at most 40",
                    crate::files::excerpt(&arm.name, 60)
                ));
            }
            if self.arms[..i].iter().any(|a| a.name == arm.name) {
                return Err(format!("arm {:?} is named twice", arm.name));
            }
            self.arm_config(dir, &arm.name, &Config::default())
                .map_err(|e| format!("arm {:?}: {e}", arm.name))?;
        }
        let mut ids = std::collections::HashSet::new();
        for g in &self.groups {
            if !is_group_id(&g.id) {
                return Err(format!(
                    "group {:?}: a group's id is pseudonymous, letters and digits with at least one digit \
                     (G07), at most 16, never a name",
                    crate::files::excerpt(&g.id, 40)
                ));
            }
            if !ids.insert(g.id.as_str()) {
                return Err(format!("group {:?} is listed twice", g.id));
            }
            if !allocate::is_condition(&g.condition) {
                return Err(format!(
                    "group {:?}: condition {:?} is not a short word (TD, ASD): letters, digits, '-' and '_', \
                     at most 20",
                    g.id,
                    crate::files::excerpt(&g.condition, 40)
                ));
            }
            if self.arm(&g.arm).is_none() {
                return Err(format!(
                    "group {:?} is allocated to arm {:?}, which the study does not have (its arms: {})",
                    g.id,
                    crate::files::excerpt(&g.arm, 40),
                    self.arm_names().join(", ")
                ));
            }
        }
        for x in &self.excluded {
            if x.session.trim().is_empty() || x.why.trim().is_empty() {
                return Err("an exclusion needs a session and a reason".into());
            }
        }

        if let Some(q) = &self.questionnaire {
            crate::questionnaire::Questionnaire::load(&beside(dir, q)?)
                .map_err(|e| format!("questionnaire: {}", crate::files::chain(&e)))?;
        }
        Ok(())
    }

    pub fn arm(&self, name: &str) -> Option<&Arm> {
        self.arms.iter().find(|a| a.name == name)
    }

    pub fn group(&self, id: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.id == id)
    }

    pub fn arm_names(&self) -> Vec<&str> {
        self.arms.iter().map(|a| a.name.as_str()).collect()
    }

    /// Whether the session `id` is excluded, and why.
    pub fn exclusion(&self, session: &str) -> Option<&Exclusion> {
        self.excluded.iter().find(|x| x.session == session)
    }

    /// The configuration an arm gives: its `config` file beside study.ron (or `base`), with its settings
    /// over it, checked.
    pub fn arm_config(&self, dir: &Path, arm: &str, base: &Config) -> Result<Config, String> {
        let arm = self
            .arm(arm)
            .ok_or_else(|| format!("no arm {arm:?} in the study"))?;
        let mut cfg = match &arm.settings.config {
            Some(file) => Config::load(&beside(dir, file)?).map_err(|e| crate::files::chain(&e))?,
            None => base.clone(),
        };
        arm.settings
            .apply(&mut cfg)
            .map_err(|e| crate::files::chain(&e))?;
        Ok(cfg)
    }

    /// What an arm's settings are compared with to find the deviations: the arm over the built-in
    /// configuration (or its own `config` file), so that a configuration the operator gave which changes a
    /// setting is a deviation as a flag is.
    pub fn arm_reference(&self, dir: &Path, arm: &str) -> Result<Config, String> {
        let builtin = Config::builtin().map_err(|e| crate::files::chain(&e))?;
        self.arm_config(dir, arm, &builtin)
    }

    /// The files study.ron names (the questionnaire, the arms' configurations), which no output may take.
    pub fn named_files(&self, dir: &Path) -> Vec<PathBuf> {
        self.arms
            .iter()
            .filter_map(|a| a.settings.config.as_deref())
            .chain(self.questionnaire.as_deref())
            .filter_map(|name| beside(dir, name).ok())
            .collect()
    }

    /// The supervision an arm fixes (guesses go at once when it fixes none).
    pub fn arm_supervision(&self, arm: &str) -> SupervisionSetting {
        self.arm(arm)
            .and_then(|a| a.settings.supervision)
            .unwrap_or(SupervisionSetting::Off)
    }

    /// The questionnaire the study's children answer.
    pub fn load_questionnaire(
        &self,
        dir: &Path,
    ) -> Result<crate::questionnaire::Questionnaire, StudyError> {
        match &self.questionnaire {
            Some(q) => {
                let path = beside(dir, q).map_err(|message| StudyError::Invalid {
                    path: dir.join(STUDY_FILE),
                    message,
                })?;
                crate::questionnaire::Questionnaire::load(&path).map_err(|e| StudyError::Invalid {
                    path: dir.join(STUDY_FILE),
                    message: format!("questionnaire: {}", crate::files::chain(&e)),
                })
            }
            None => Ok(Default::default()),
        }
    }

    /// The plan as written to study.ron: one field, arm, group or exclusion per line.
    pub fn to_ron(&self) -> Result<String, ron::Error> {
        // each value on one line, with the spaces a person would type
        fn one<T: Serialize>(v: &T) -> Result<String, ron::Error> {
            ron::ser::to_string_pretty(v, ron::ser::PrettyConfig::new().depth_limit(0))
        }
        fn list<T: Serialize>(out: &mut String, key: &str, items: &[T]) -> Result<(), ron::Error> {
            out.push_str(&format!("  {key}: [\n"));
            for i in items {
                out.push_str(&format!("    {},\n", one(i)?));
            }
            out.push_str("  ],\n");
            Ok(())
        }
        let mut out = String::from("(\n");
        out.push_str(&format!("  name: {},\n", one(&self.name)?));
        out.push_str(&format!("  seed: {},\n", self.seed));
        out.push_str(&format!("  allocation: {},\n", one(&self.allocation)?));
        list(&mut out, "arms", &self.arms)?;
        list(&mut out, "groups", &self.groups)?;
        list(&mut out, "excluded", &self.excluded)?;
        if let Some(q) = &self.questionnaire {
            out.push_str(&format!("  questionnaire: Some({}),\n", one(q)?));
        }
        out.push_str(")\n");
        Ok(out)
    }

    /// Writes study.ron whole or not at all (a temporary file renamed into place); `replace` allows an
    /// existing one to be replaced.
    pub fn save(&self, dir: &Path, replace: bool) -> Result<(), StudyError> {
        let path = dir.join(STUDY_FILE);
        let text = self.to_ron().map_err(|e| StudyError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        })?;
        crate::files::create_dir(dir)?;
        let mut out = crate::files::create(&path, &[], replace)?;
        std::io::Write::write_all(&mut out, text.as_bytes()).map_err(|source| StudyError::Io {
            path: path.clone(),
            source,
        })?;
        out.commit()?;
        Ok(())
    }
}

/// An arm's name: letters, digits, '-' and '_', at most 40.
fn is_arm_name(name: &str) -> bool {
    allocate::is_word(name, 40)
}

/// A file named in study.ron: beside it, a plain name (no folder, no way out of the study's folder).
fn beside(dir: &Path, name: &str) -> Result<PathBuf, String> {
    let p = Path::new(name);
    if name.is_empty()
        || p.components().count() != 1
        || !matches!(p.components().next(), Some(std::path::Component::Normal(_)))
    {
        return Err(format!(
            "{name:?}: a file named in study.ron is a plain file name beside it"
        ));
    }
    Ok(dir.join(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn plan() -> Study {
        let arms = vec![
            Arm {
                name: "spoken".into(),
                settings: Settings {
                    say_uncertainty: Some(true),
                    ..Settings::default()
                },
            },
            Arm {
                name: "silent".into(),
                settings: Settings {
                    say_uncertainty: Some(false),
                    ..Settings::default()
                },
            },
        ];
        Study {
            name: "uncertainty-2027".into(),
            seed: 1,
            allocation: Allocation::Balanced { block: 2 },
            groups: allocate(
                &[("TD".into(), 3), ("ASD".into(), 2)],
                &arms,
                Allocation::Balanced { block: 2 },
                1,
            )
            .unwrap(),
            arms,
            excluded: Vec::new(),
            questionnaire: None,
        }
    }

    #[test]
    fn a_plan_reads_back_as_written_and_each_line_is_one_group() {
        let dir = tempfile::tempdir().unwrap();
        let s = plan();
        s.save(dir.path(), false).unwrap();
        assert_eq!(Study::load(dir.path()).unwrap(), s);
        let text = std::fs::read_to_string(dir.path().join(STUDY_FILE)).unwrap();
        assert!(text.contains("allocation: Balanced(block: 2)"), "{text}");
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with("(id: \"G01\"")),
            "{text}"
        );
        // an existing plan is not replaced unless asked
        assert!(matches!(
            s.save(dir.path(), false),
            Err(StudyError::Write(crate::files::OutputError::Exists(_)))
        ));
    }

    #[test]
    fn a_plan_that_is_wrong_is_refused_naming_what() {
        let dir = tempfile::tempdir().unwrap();
        type Change = Box<dyn Fn(&mut Study)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|s| s.groups[1].id = "G01".into()), "twice"),
            (Box::new(|s| s.groups[0].id = "Anna".into()), "pseudonymous"),
            (
                Box::new(|s| s.groups[0].id = "Anna Smith 1".into()),
                "pseudonymous",
            ),
            (Box::new(|s| s.groups[0].arm = "loud".into()), "\"loud\""),
            (
                Box::new(|s| s.arms[1].name = "spoken".into()),
                "named twice",
            ),
            (Box::new(|s| s.arms[0].settings.alpha = Some(3.0)), "alpha"),
            (
                Box::new(|s| s.arms[0].settings.config = Some("../config.ron".into())),
                "plain file name",
            ),
            (
                Box::new(|s| s.arms[0].settings.config = Some("nothing.ron".into())),
                "nothing.ron",
            ),
            (Box::new(|s| s.name = " ".into()), "no name"),
            (
                Box::new(|s| s.allocation = Allocation::Balanced { block: 3 }),
                "block",
            ),
        ];
        for (change, words) in cases {
            let mut s = plan();
            change(&mut s);
            let e = s.check(dir.path()).unwrap_err();
            assert!(e.contains(words), "{words}: {e}");
        }
        std::fs::write(dir.path().join(STUDY_FILE), "(name: \"x\", seed: 1,").unwrap();
        let e = Study::load(dir.path()).unwrap_err();
        assert!(matches!(e, StudyError::Invalid { .. }), "{e}");
        assert!(e.to_string().contains("study.ron"), "{e}");
        let file = dir.path().join(STUDY_FILE);
        assert!(matches!(Study::load(&file), Err(StudyError::NotAFolder(_))));
        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            Study::load(empty.path()),
            Err(StudyError::NoStudy(_))
        ));
    }

    #[test]
    fn an_exclusion_is_written_into_the_plan_and_a_second_of_the_same_session_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = plan();
        s.save(dir.path(), false).unwrap();
        s.exclude(dir.path(), "20270101T000000Z-s1", "fire alarm")
            .unwrap();
        let back = Study::load(dir.path()).unwrap();
        assert_eq!(
            back.exclusion("20270101T000000Z-s1").unwrap().why,
            "fire alarm"
        );
        assert!(
            s.exclude(dir.path(), "20270101T000000Z-s1", "again")
                .is_err()
        );
        assert!(s.exclude(dir.path(), "other", " ").is_err());
        assert_eq!(Study::load(dir.path()).unwrap().excluded.len(), 1);
    }
}
