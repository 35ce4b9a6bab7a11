//! The questionnaires' numbers (section 6.3 of the paper): per item and phase the answers' count, mean, SD,
//! median and distribution; for an item asked before and after, the Wilcoxon signed-rank test of each child's
//! two answers (a Likert item) or McNemar's test (a two-option item). A missing answer counts as missing: it
//! is in `missing`, never in a mean, and a child missing either answer is left out of the paired test.

use serde::Serialize;

use super::paired::{McNemar, SignedRank, signed_rank};
use crate::questionnaire::{Answer, Asked, Item, Kind, Phase, Questionnaire};

/// One item in one phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseStats {
    pub phase: Phase,
    pub n: usize,
    pub missing: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    pub median: Option<f64>,
    /// How many gave each value: 1..=5 for a Likert item, each option for a choice.
    pub counts: Vec<u64>,
}

/// One item's numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ItemStats {
    pub item: String,
    pub text: String,
    pub phases: Vec<PhaseStats>,
    /// Children with both answers (before and after).
    pub paired: usize,
    pub signed_rank: Option<SignedRank>,
    pub mcnemar: Option<McNemar>,
}

/// An answer's value if the item can take it (a value a file holds that the item cannot take counts as
/// missing, never in a mean).
fn valid(item: &Item, a: &Answer) -> Option<u8> {
    a.value.filter(|v| item.takes(*v))
}

fn phase_stats(item: &Item, phase: Phase, answers: &[&Answer]) -> PhaseStats {
    let mine: Vec<&&Answer> = answers
        .iter()
        .filter(|a| a.item == item.key && a.phase == phase)
        .collect();
    let mut values: Vec<f64> = mine
        .iter()
        .filter_map(|a| valid(item, a))
        .map(f64::from)
        .collect();
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let mean = (n > 0).then(|| values.iter().sum::<f64>() / n as f64);
    let sd = mean
        .filter(|_| n > 1)
        .map(|m| (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    let median = (n > 0).then(|| {
        if n % 2 == 1 {
            values[n / 2]
        } else {
            f64::midpoint(values[n / 2 - 1], values[n / 2])
        }
    });
    let (first, slots) = match &item.kind {
        Kind::Likert5 { .. } => (1u8, 5),
        Kind::Choice { options } => (0u8, options.len()),
    };
    let mut counts = vec![0u64; slots];
    for a in &mine {
        if let Some(v) = valid(item, a)
            && let Some(c) = (v.checked_sub(first)).and_then(|i| counts.get_mut(i as usize))
        {
            *c += 1;
        }
    }
    PhaseStats {
        phase,
        n,
        missing: mine.len() - n,
        mean,
        sd,
        median,
        counts,
    }
}

/// The numbers of every item of `q` from these answers (each child's latest per item and phase).
pub fn item_stats(q: &Questionnaire, answers: &[&Answer]) -> Vec<ItemStats> {
    q.items
        .iter()
        .map(|item| {
            let phases: Vec<PhaseStats> = [Phase::Pre, Phase::Post]
                .into_iter()
                .filter(|p| item.asked.includes(*p))
                .map(|p| phase_stats(item, p, answers))
                .collect();
            let mut pairs = Vec::new();
            if item.asked == Asked::Both {
                let of = |child: &str, phase| {
                    answers
                        .iter()
                        .find(|a| a.child == child && a.item == item.key && a.phase == phase)
                        .and_then(|a| valid(item, a))
                };
                let mut children: Vec<&str> = answers
                    .iter()
                    .filter(|a| a.item == item.key)
                    .map(|a| a.child.as_str())
                    .collect();
                children.sort_unstable();
                children.dedup();
                for c in children {
                    if let (Some(pre), Some(post)) = (of(c, Phase::Pre), of(c, Phase::Post)) {
                        pairs.push((pre, post));
                    }
                }
            }
            let (signed_rank, mcnemar) = match &item.kind {
                Kind::Likert5 { .. } if !pairs.is_empty() => {
                    let p: Vec<(f64, f64)> = pairs
                        .iter()
                        .map(|(a, b)| (f64::from(*a), f64::from(*b)))
                        .collect();
                    (signed_rank(&p), None)
                }
                Kind::Choice { options } if options.len() == 2 && !pairs.is_empty() => {
                    let b = pairs.iter().filter(|p| **p == (0, 1)).count() as u64;
                    let c = pairs.iter().filter(|p| **p == (1, 0)).count() as u64;
                    (None, McNemar::new(b, c))
                }
                _ => (None, None),
            };
            ItemStats {
                item: item.key.clone(),
                text: item.text.clone(),
                phases,
                paired: pairs.len(),
                signed_rank,
                mcnemar,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a(child: &str, item: &str, phase: Phase, value: Option<u8>) -> Answer {
        Answer::new(child, item, phase, value)
    }

    /// Three children worked out by hand: the fun item after (5, 4, missing), the friend item before and
    /// after (C1 toy -> friend, C2 friend -> friend, C3 toy -> friend), the recognise item (1 -> 3, 2 -> 2,
    /// 4 -> 5).
    #[test]
    fn three_children_by_hand() {
        let answers = vec![
            a("C1", "fun", Phase::Post, Some(5)),
            a("C2", "fun", Phase::Post, Some(4)),
            a("C3", "fun", Phase::Post, None),
            // a value the item cannot take (a damaged file) is missing, not a 9
            a("C4", "fun", Phase::Post, Some(9)),
            a("C1", "friend_or_toy", Phase::Pre, Some(1)),
            a("C1", "friend_or_toy", Phase::Post, Some(0)),
            a("C2", "friend_or_toy", Phase::Pre, Some(0)),
            a("C2", "friend_or_toy", Phase::Post, Some(0)),
            a("C3", "friend_or_toy", Phase::Pre, Some(1)),
            a("C3", "friend_or_toy", Phase::Post, Some(0)),
            a("C1", "recognise", Phase::Pre, Some(1)),
            a("C1", "recognise", Phase::Post, Some(3)),
            a("C2", "recognise", Phase::Pre, Some(2)),
            a("C2", "recognise", Phase::Post, Some(2)),
            a("C3", "recognise", Phase::Pre, Some(4)),
            a("C3", "recognise", Phase::Post, Some(5)),
        ];
        let refs: Vec<&Answer> = answers.iter().collect();
        let s = item_stats(&Questionnaire::default(), &refs);
        let fun = s.iter().find(|i| i.item == "fun").unwrap();
        assert_eq!(fun.phases.len(), 1);
        let post = &fun.phases[0];
        assert_eq!((post.n, post.missing), (2, 2));
        assert_eq!(post.mean, Some(4.5));
        assert_eq!(post.median, Some(4.5));
        assert!((post.sd.unwrap() - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(post.counts, vec![0, 0, 0, 1, 1]);
        assert!(fun.signed_rank.is_none() && fun.mcnemar.is_none());
        let friend = s.iter().find(|i| i.item == "friend_or_toy").unwrap();
        let m = friend.mcnemar.unwrap();
        // toy (1) -> friend (0) twice, friend -> toy never
        assert_eq!((m.b, m.c), (0, 2));
        assert!((m.p - 0.5).abs() < 1e-12);
        assert_eq!(friend.phases[0].counts, vec![1, 2]);
        let rec = s.iter().find(|i| i.item == "recognise").unwrap();
        let w = rec.signed_rank.unwrap();
        // differences +2, 0, +1: one zero dropped, ranks 2 and 1, both positive
        assert_eq!((w.n, w.zeros, w.w_plus, w.w_minus), (2, 1, 3.0, 0.0));
        assert_eq!(rec.paired, 3);
        assert!((w.p_exact.unwrap() - 0.5).abs() < 1e-12);
    }
}
