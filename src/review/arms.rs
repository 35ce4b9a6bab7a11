//! The analysis of a study's sessions by arm: each arm's numbers, each arm within each condition, the two
//! arms compared (Wilcoxon-Mann-Whitney on trials per problem, final entropy and final Q entropy, as the
//! conditions are), and the sessions excluded with their reasons.

use std::collections::BTreeSet;

use serde::Serialize;

use super::analysis::{Analysis, Group, group};
use crate::stats::compare_groups;
use crate::timeline::Recording;

/// A session left out, and why (as study.ron has it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Excluded {
    pub session: String,
    pub why: String,
    /// Whether the study's folder holds that recording.
    pub found: bool,
}

/// The study's side of an analysis.
#[derive(Debug, Clone)]
pub struct ByArm {
    pub study: String,
    /// Each arm (its name in the group's `condition`), in the study's order.
    pub arms: Vec<Group>,
    /// Each arm, then each condition within it (name order).
    pub by_condition: Vec<(String, Vec<Group>)>,
    /// The arms compared, when there are exactly two.
    pub comparison: Option<crate::stats::GroupComparison>,
    pub excluded: Vec<Excluded>,
}

impl Analysis {
    /// The analysis of a study's sessions (the excluded ones already left out): `arms` are the study's arms
    /// in order, `arm_of` gives each recording's arm (its header's, or the roster's).
    pub fn by_arm(
        mut self,
        study: &str,
        arms: &[String],
        arm_of: impl Fn(&Recording) -> Option<String>,
        excluded: Vec<Excluded>,
    ) -> Self {
        let toys = self.toys.len();
        let of: Vec<Option<String>> = self.recordings.iter().map(&arm_of).collect();
        let pick = |arm: &str, condition: Option<&str>| -> Vec<&Recording> {
            self.recordings
                .iter()
                .zip(&of)
                .filter(|(r, a)| {
                    a.as_deref() == Some(arm)
                        && condition.is_none_or(|c| r.header.meta.condition == c)
                })
                .map(|(r, _)| r)
                .collect()
        };
        let groups: Vec<Group> = arms
            .iter()
            .map(|a| group(a, &pick(a, None), toys))
            .collect();
        let by_condition = arms
            .iter()
            .map(|a| {
                let mut conditions: BTreeSet<&str> = BTreeSet::new();
                for r in pick(a, None) {
                    conditions.insert(r.header.meta.condition.as_str());
                }
                let inner = conditions
                    .iter()
                    .map(|c| group(c, &pick(a, Some(c)), toys))
                    .collect();
                (a.clone(), inner)
            })
            .collect();
        let comparison = match groups.as_slice() {
            [a, b] => compare_groups(&a.summary, &b.summary),
            _ => None,
        };
        self.arms = Some(ByArm {
            study: study.into(),
            arms: groups,
            by_condition,
            comparison,
            excluded,
        });
        self
    }
}

impl ByArm {
    /// `by_arm`, `by_arm_and_condition`, `arms_comparison` (two arms), `excluded_sessions` and `study`, for
    /// summary.json.
    pub fn json_into(
        &self,
        obj: &mut serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), serde_json::Error> {
        let mut by = serde_json::Map::new();
        for g in &self.arms {
            by.insert(g.condition.clone(), serde_json::to_value(&g.report)?);
        }
        obj.insert("by_arm".into(), by.into());
        let mut both = serde_json::Map::new();
        for (arm, groups) in &self.by_condition {
            let mut inner = serde_json::Map::new();
            for g in groups {
                inner.insert(g.condition.clone(), serde_json::to_value(&g.report)?);
            }
            both.insert(arm.clone(), inner.into());
        }
        obj.insert("by_arm_and_condition".into(), both.into());
        if let Some(c) = &self.comparison {
            let names: Vec<&String> = self.arms.iter().map(|g| &g.condition).collect();
            obj.insert(
                "arms_comparison".into(),
                serde_json::json!({ "arms": names, "wilcoxon_mann_whitney": c }),
            );
        }
        obj.insert("study".into(), self.study.clone().into());
        obj.insert(
            "excluded_sessions".into(),
            serde_json::to_value(&self.excluded)?,
        );
        Ok(())
    }

    /// summary.txt's part: the exclusions first (what the numbers leave out), then each arm and the
    /// comparison.
    pub fn to_text(&self) -> String {
        let mut out = format!("\n== Study {}\n", self.study);
        if self.excluded.is_empty() {
            out.push_str("excluded sessions   none\n");
        } else {
            out.push_str(&format!(
                "excluded sessions   {} (not counted in any number of this report)\n",
                self.excluded.len()
            ));
            for x in &self.excluded {
                out.push_str(&format!(
                    "  - {}: {}{}\n",
                    x.session,
                    x.why,
                    if x.found {
                        ""
                    } else {
                        " (no such recording in the study's folder)"
                    }
                ));
            }
        }
        for g in &self.arms {
            out.push_str(&format!(
                "\n== Arm {}: {} sessions\n",
                g.condition, g.sessions
            ));
            out.push_str(&g.report.to_text());
        }
        for (arm, groups) in &self.by_condition {
            for g in groups {
                out.push_str(&format!(
                    "\n== Arm {arm}, {}: {} sessions\n",
                    if g.condition.is_empty() {
                        "(no condition)"
                    } else {
                        &g.condition
                    },
                    g.sessions
                ));
                out.push_str(&g.report.to_text());
            }
        }
        if let (Some(c), [a, b]) = (&self.comparison, self.arms.as_slice()) {
            out.push_str(&format!(
                "\n== Wilcoxon-Mann-Whitney, arm {} against arm {}\n",
                a.condition, b.condition
            ));
            for (k, t) in c.measures() {
                out.push_str(&format!("{k:<20}{}\n", t.describe()));
            }
        }
        out
    }
}
