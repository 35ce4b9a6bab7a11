//! Allocating a study's groups to its arms, reproducibly from the study's seed.
//!
//! - `Balanced(block: K)`: permuted blocks within each condition (stratified): each block of K groups holds
//!   every arm K / arms times in a random order; the last, shorter block holds every arm equally often and
//!   the rest on distinct arms, so within every condition the arms' sizes differ by at most one.
//! - `Alternate`: within each condition the arms in turn, in the order the study lists them.
//! - `Random`: each group's arm drawn on its own (sizes may differ by more than one).
//!
//! Group ids are `G01`, `G02`, ... in the order the conditions are given (two digits, more when there are
//! more than 99 groups). Each condition draws from its own stream of the seed.

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::{Arm, Group};
use crate::rng::{SessionRng, below, choose_distinct, derive};

/// How groups are allocated to arms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Allocation {
    /// Permuted blocks of `block` groups within each condition.
    Balanced { block: u32 },
    /// The arms in turn within each condition.
    Alternate,
    /// Each group's arm drawn on its own.
    Random,
}

/// Why a study cannot be allocated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InitError {
    #[error("a study needs at least one arm")]
    NoArms,
    #[error(
        "{} cannot be allocated to {arms} arms: give at least as many groups as arms",
        plural(*groups, "group")
    )]
    FewerGroupsThanArms { groups: usize, arms: usize },
    #[error(
        "a block of {block} cannot hold each of {arms} arms equally often: give a multiple of {arms}"
    )]
    Block { block: u32, arms: usize },
    #[error("condition {0:?} is given twice")]
    ConditionTwice(String),
    #[error("condition {:?}: {CONDITION_RULE}", crate::files::excerpt(.0, 40))]
    BadCondition(String),
    #[error("at most 9999 groups")]
    TooMany,
    #[error("condition {0:?} has no groups: give it at least one, or leave it out")]
    NoGroups(String),
}

fn plural(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// The most groups a study holds.
pub const MAX_GROUPS: usize = 9999;

/// The most characters of a condition's name.
pub const MAX_CONDITION: usize = 20;

/// What a condition's name is, as the refusals say it.
pub const CONDITION_RULE: &str =
    "a condition is a short word (TD, ASD) of 1 to 20 letters, digits, '-' and '_'";

/// Whether `condition` can be a condition's name: a short word (TD, ASD), letters, digits, '-' and '_', at
/// most [`MAX_CONDITION`].
pub fn is_condition(condition: &str) -> bool {
    is_word(condition, MAX_CONDITION)
}

/// A short name of the plan (a condition, an arm): letters, digits, '-' and '_', 1 to `max` of them.
pub fn is_word(name: &str, max: usize) -> bool {
    !name.is_empty()
        && name.len() <= max
        && name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_')
}

/// Whether a block of `block` groups fits `arms` arms (a positive multiple of their number).
pub fn check_block(block: u32, arms: usize) -> Result<(), InitError> {
    if arms == 0 {
        return Err(InitError::NoArms);
    }
    if block == 0 || !(block as usize).is_multiple_of(arms) {
        return Err(InitError::Block { block, arms });
    }
    Ok(())
}

/// In place, a Fisher-Yates shuffle drawing from `rng`.
fn shuffle<T>(items: &mut [T], rng: &mut SessionRng) {
    for i in (1..items.len()).rev() {
        let j = below(rng, i + 1);
        items.swap(i, j);
    }
}

/// The arms (as indices) of `n` groups of one condition.
fn arms_of(n: usize, arms: usize, allocation: Allocation, rng: &mut SessionRng) -> Vec<usize> {
    match allocation {
        Allocation::Alternate => (0..n).map(|i| i % arms).collect(),
        Allocation::Random => (0..n).map(|_| below(rng, arms)).collect(),
        Allocation::Balanced { block } => {
            let block = block as usize;
            let mut out = Vec::with_capacity(n);
            for _ in 0..n / block {
                let mut b: Vec<usize> = (0..block).map(|i| i % arms).collect();
                shuffle(&mut b, rng);
                out.extend(b);
            }
            let rest = n % block;
            let mut b: Vec<usize> = (0..rest / arms * arms).map(|i| i % arms).collect();
            b.extend(choose_distinct(rng, arms, rest % arms));
            shuffle(&mut b, rng);
            out.extend(b);
            out
        }
    }
}

/// The roster of a study: `conditions` with their number of groups, in order, allocated to `arms`.
pub fn allocate(
    conditions: &[(String, usize)],
    arms: &[Arm],
    allocation: Allocation,
    seed: u64,
) -> Result<Vec<Group>, InitError> {
    if arms.is_empty() {
        return Err(InitError::NoArms);
    }
    if let Allocation::Balanced { block } = allocation {
        check_block(block, arms.len())?;
    }
    let total: usize = conditions.iter().map(|(_, n)| n).sum();
    if total < arms.len() {
        return Err(InitError::FewerGroupsThanArms {
            groups: total,
            arms: arms.len(),
        });
    }
    if total > MAX_GROUPS {
        return Err(InitError::TooMany);
    }
    let width = total.to_string().len().max(2);
    let mut groups = Vec::with_capacity(total);
    for (c, (condition, n)) in conditions.iter().enumerate() {
        if !is_condition(condition) {
            return Err(InitError::BadCondition(condition.clone()));
        }
        if *n == 0 {
            return Err(InitError::NoGroups(condition.clone()));
        }
        if conditions[..c].iter().any(|(o, _)| o == condition) {
            return Err(InitError::ConditionTwice(condition.clone()));
        }
        let mut rng = SessionRng::seed_from_u64(derive(seed, &[0x5747_5544, c as u64]));
        for a in arms_of(*n, arms.len(), allocation, &mut rng) {
            groups.push(Group {
                id: format!("G{:0width$}", groups.len() + 1),
                condition: condition.clone(),
                arm: arms[a].name.clone(),
                notes: String::new(),
            });
        }
    }
    Ok(groups)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arms(n: usize) -> Vec<Arm> {
        (0..n)
            .map(|i| Arm {
                name: format!("arm{i}"),
                settings: Default::default(),
            })
            .collect()
    }

    fn sizes(groups: &[Group], condition: &str, arms: usize) -> Vec<usize> {
        (0..arms)
            .map(|a| {
                groups
                    .iter()
                    .filter(|g| g.condition == condition && g.arm == format!("arm{a}"))
                    .count()
            })
            .collect()
    }

    /// Within every condition the arms' sizes differ by at most one, for every size, block and seed.
    #[test]
    fn balanced_blocks_keep_every_condition_within_one_for_any_size_block_and_seed() {
        for n_arms in 1..=4 {
            for k in 1..=3 {
                let block = (n_arms * k) as u32;
                for n in 1..=23 {
                    for seed in 0..5 {
                        let g = allocate(
                            &[("A".into(), n), ("B".into(), n / 2 + n_arms)],
                            &arms(n_arms),
                            Allocation::Balanced { block },
                            seed,
                        )
                        .unwrap();
                        for c in ["A", "B"] {
                            let s = sizes(&g, c, n_arms);
                            let (lo, hi) = (s.iter().min().unwrap(), s.iter().max().unwrap());
                            assert!(hi - lo <= 1, "{n_arms} arms, block {block}, {n}: {s:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn ids_are_numbered_in_the_conditions_order_and_bad_plans_are_refused() {
        let g = allocate(
            &[("TD".into(), 2), ("ASD".into(), 1)],
            &arms(2),
            Allocation::Alternate,
            1,
        )
        .unwrap();
        let ids: Vec<&str> = g.iter().map(|g| g.id.as_str()).collect();
        assert_eq!(ids, ["G01", "G02", "G03"]);
        assert_eq!(g[0].arm, "arm0");
        assert_eq!(g[1].arm, "arm1");
        assert_eq!(g[2].arm, "arm0");
        let many = allocate(&[("TD".into(), 120)], &arms(2), Allocation::Random, 1).unwrap();
        assert_eq!(many[0].id, "G001");
        assert_eq!(
            allocate(&[("TD".into(), 1)], &arms(2), Allocation::Random, 1),
            Err(InitError::FewerGroupsThanArms { groups: 1, arms: 2 })
        );
        assert!(matches!(
            allocate(
                &[("TD".into(), 4)],
                &arms(2),
                Allocation::Balanced { block: 3 },
                1
            ),
            Err(InitError::Block { .. })
        ));
        assert!(matches!(
            allocate(
                &[("TD".into(), 4), ("TD".into(), 2)],
                &arms(2),
                Allocation::Random,
                1
            ),
            Err(InitError::ConditionTwice(_))
        ));
        assert!(matches!(
            allocate(&[("T D".into(), 4)], &arms(2), Allocation::Random, 1),
            Err(InitError::BadCondition(_))
        ));
    }
}
