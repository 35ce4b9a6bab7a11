//! The learner: Q-learning over (location, toy) with a Boltzmann softmax choice and its entropy (the paper's
//! Eq. 1-3, Algorithm 1). Pure and seeded: no I/O, no clock; randomness comes in as a generator.
//!
//! Each row keeps its softmax weights `w[a] = exp(beta * (Q[a] - m))` relative to a reference `m` that is never
//! below the row's maximum, so no weight exceeds 1 and nothing overflows whatever Q and beta are. An update
//! changes one cell, so it costs one `exp`; the reference is moved (the whole row recomputed) only when a value
//! rises above it or the weights would underflow. That keeps the choose-and-update step at one `exp` and one
//! `ln`, which is what lets `simulate` run tens of millions of trials a second.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::bounds::{Range, show};
use crate::rng::uniform_f64;

mod entropy;

pub use entropy::{entropy_bits, q_contrast_entropy_bits, softmax_entropy_bits};
use entropy::{entropy_from_sums, sample};

/// The most toys (actions) a learner can have: exclusion masks are one `u64`.
pub const MAX_ACTIONS: usize = 64;

/// Below this total weight the row is recomputed against its true maximum (underflow guard).
const MIN_ROW_WEIGHT: f64 = 1e-200;

/// The learner's parameters (the paper: alpha = 0.6, beta = 8, gamma = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerParams {
    /// Learning rate alpha in [0, 1].
    pub alpha: f64,
    /// Inverse temperature beta >= 0 of the softmax (higher: more exploitation).
    pub beta: f64,
    /// Discount gamma in [0, 1). 0 makes each guess a one-step episode.
    pub gamma: f64,
    /// The value every Q cell starts at.
    pub q_init: f64,
}

impl Default for LearnerParams {
    fn default() -> Self {
        Self::study()
    }
}

impl LearnerParams {
    /// The parameters the study used with all children.
    pub fn study() -> Self {
        Self {
            alpha: 0.6,
            beta: 8.0,
            gamma: 0.0,
            q_init: 0.0,
        }
    }

    /// A learner that looks clever: learns in one step and rarely explores.
    pub fn fast() -> Self {
        Self {
            alpha: 0.9,
            beta: 12.0,
            ..Self::study()
        }
    }

    /// A learner that needs repetitions: small steps and more exploration.
    pub fn slow() -> Self {
        Self {
            alpha: 0.25,
            beta: 4.0,
            ..Self::study()
        }
    }

    /// Checks the ranges; the error names the parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !ALPHA.contains(self.alpha) {
            return Err(ParamError::Alpha(self.alpha));
        }
        if !BETA.contains(self.beta) {
            return Err(ParamError::Beta(self.beta));
        }
        if !GAMMA.contains(self.gamma) {
            return Err(ParamError::Gamma(self.gamma));
        }
        if !Q_INIT.contains(self.q_init) {
            return Err(ParamError::QInit(self.q_init));
        }
        Ok(())
    }
}

/// The learning rate's range.
pub const ALPHA: Range = Range::new(0.0, 1.0, "");
/// The inverse temperature's range: far above any learner worth studying (the paper's 8; a sweep's 2 to 12),
/// and low enough that `beta` times any difference of Q values the other bounds allow stays finite.
pub const BETA: Range = Range::new(0.0, 1000.0, "");
/// The discount's range.
pub const GAMMA: Range = Range::below(0.0, 1.0, "");
/// The initial Q value's range: rewards are plus or minus 1, so a start beyond a thousand is no setting.
pub const Q_INIT: Range = Range::new(-10.0, 10.0, "");

/// A learner parameter out of its range (finite, not subnormal, within [`ALPHA`], [`BETA`], [`GAMMA`],
/// [`Q_INIT`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("alpha must be in [0, 1], got {}", show(*.0))]
    Alpha(f64),
    #[error("beta must be in [0, 1000], got {}", show(*.0))]
    Beta(f64),
    #[error("gamma must be in [0, 1), got {}", show(*.0))]
    Gamma(f64),
    #[error("q_init must be in [-10, 10], got {}", show(*.0))]
    QInit(f64),
}

impl ParamError {
    /// The parameter's name, as the configuration's `learner` section spells it.
    pub fn field(&self) -> &'static str {
        match self {
            ParamError::Alpha(_) => "alpha",
            ParamError::Beta(_) => "beta",
            ParamError::Gamma(_) => "gamma",
            ParamError::QInit(_) => "q_init",
        }
    }
}

/// A row's exact state: see [`Learner::row_state`].
#[derive(Debug, Clone, PartialEq)]
pub struct RowState {
    pub q: Vec<f64>,
    pub w: Vec<f64>,
    pub reference: f64,
    pub total: f64,
    pub dot: f64,
}

/// One choice: the toy, its probability and the entropy of the distribution it was drawn from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    pub action: usize,
    pub p_action: f64,
    pub entropy_bits: f64,
}

/// Q-table with cached softmax weights per row.
#[derive(Debug, Clone, PartialEq)]
pub struct Learner {
    params: LearnerParams,
    n_states: usize,
    n_actions: usize,
    q: Vec<f64>,
    w: Vec<f64>,
    reference: Vec<f64>,
    row_weight: Vec<f64>,
    /// Per row: sum of `w * beta * (Q - reference)`, i.e. of `w * ln w` (for the entropy).
    row_dot: Vec<f64>,
    /// log2 of the number of actions: the largest entropy.
    max_entropy_bits: f64,
}

impl Learner {
    /// A learner with every Q cell at `params.q_init`. `n_actions` is at most [`MAX_ACTIONS`].
    pub fn new(params: LearnerParams, n_states: usize, n_actions: usize) -> Self {
        let n_actions = n_actions.clamp(1, MAX_ACTIONS);
        let n_states = n_states.max(1);
        let mut learner = Self {
            params,
            n_states,
            n_actions,
            q: vec![params.q_init; n_states * n_actions],
            w: vec![1.0; n_states * n_actions],
            reference: vec![params.q_init; n_states],
            row_weight: vec![n_actions as f64; n_states],
            row_dot: vec![0.0; n_states],
            max_entropy_bits: (n_actions as f64).log2(),
        };
        for s in 0..n_states {
            learner.refresh_row(s);
        }
        learner
    }

    /// Back to the initial table, keeping the allocation.
    pub fn reset(&mut self) {
        // a flat row has every weight exp(0) = 1 against its own value as reference
        self.q.fill(self.params.q_init);
        self.w.fill(1.0);
        self.reference.fill(self.params.q_init);
        self.row_weight.fill(self.n_actions as f64);
        self.row_dot.fill(0.0);
    }

    pub fn params(&self) -> LearnerParams {
        self.params
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The mask that allows every action.
    pub fn all_actions(&self) -> u64 {
        if self.n_actions == MAX_ACTIONS {
            u64::MAX
        } else {
            (1u64 << self.n_actions) - 1
        }
    }

    /// Q values of one location.
    pub fn q_row(&self, state: usize) -> &[f64] {
        let s = state.min(self.n_states - 1);
        &self.q[s * self.n_actions..(s + 1) * self.n_actions]
    }

    /// Everything a row's next choice and update depend on: its Q values, its weights, their reference and
    /// the cached sums (for the Monte Carlo's table of row states).
    pub fn row_state(&self, state: usize) -> RowState {
        let s = state.min(self.n_states - 1);
        let n = self.n_actions;
        RowState {
            q: self.q[s * n..(s + 1) * n].to_vec(),
            w: self.w[s * n..(s + 1) * n].to_vec(),
            reference: self.reference[s],
            total: self.row_weight[s],
            dot: self.row_dot[s],
        }
    }

    /// Puts a row back in a state [`Learner::row_state`] gave, exactly.
    pub fn set_row_state(&mut self, state: usize, row: &RowState) {
        let s = state.min(self.n_states - 1);
        let n = self.n_actions;
        self.q[s * n..(s + 1) * n].copy_from_slice(&row.q[..n]);
        self.w[s * n..(s + 1) * n].copy_from_slice(&row.w[..n]);
        self.reference[s] = row.reference;
        self.row_weight[s] = row.total;
        self.row_dot[s] = row.dot;
    }

    /// The entropy a choice over every action reports from a row in state `row` (Eq. 3), exactly as
    /// [`Learner::choose`] gives it.
    pub fn entropy_of(row: &RowState, max_bits: f64) -> f64 {
        entropy_from_sums(row.total, row.dot, max_bits)
    }

    /// log2 of the number of actions.
    pub fn max_entropy_bits(&self) -> f64 {
        self.max_entropy_bits
    }

    /// Sets a whole row (for restoring a recorded table); the cache follows.
    pub fn set_q_row(&mut self, state: usize, values: &[f64]) {
        let s = state.min(self.n_states - 1);
        let n = self.n_actions;
        for (cell, v) in self.q[s * n..(s + 1) * n].iter_mut().zip(values) {
            *cell = *v;
        }
        self.refresh_row(s);
    }

    fn refresh_row(&mut self, s: usize) {
        let n = self.n_actions;
        let beta = self.params.beta;
        let row = &self.q[s * n..(s + 1) * n];
        let m = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (wa, qa) in self.w[s * n..(s + 1) * n].iter_mut().zip(row) {
            *wa = (beta * (qa - m)).exp();
        }
        self.reference[s] = m;
        self.resum_row(s);
    }

    /// Recomputes a row's cached sums from its weights.
    #[inline]
    fn resum_row(&mut self, s: usize) {
        let n = self.n_actions;
        let beta = self.params.beta;
        let m = self.reference[s];
        let mut total = 0.0;
        let mut dot = 0.0;
        for (wa, qa) in self.w[s * n..(s + 1) * n]
            .iter()
            .zip(&self.q[s * n..(s + 1) * n])
        {
            total += wa;
            dot += wa * beta * (qa - m);
        }
        self.row_weight[s] = total;
        self.row_dot[s] = dot;
    }

    /// Sum of the allowed weights, and of weight times log-weight, of a row.
    #[inline]
    fn masked_sums(&self, s: usize, allowed: u64) -> (f64, f64) {
        let n = self.n_actions;
        let beta = self.params.beta;
        let m = self.reference[s];
        let q = &self.q[s * n..(s + 1) * n];
        let w = &self.w[s * n..(s + 1) * n];
        if allowed & self.all_actions() == self.all_actions() {
            return (self.row_weight[s], self.row_dot[s]);
        }
        let mut total = 0.0;
        let mut dot = 0.0;
        for a in 0..n {
            if allowed & (1 << a) != 0 {
                total += w[a];
                dot += w[a] * beta * (q[a] - m);
            }
        }
        (total, dot)
    }

    /// The softmax over the allowed actions (Eq. 2), computed from scratch against the subset's own maximum.
    /// Used when the cached weights of the allowed subset have all underflowed.
    fn stable_policy_into(&self, s: usize, allowed: u64, out: &mut [f64]) {
        let n = self.n_actions;
        let beta = self.params.beta;
        let q = self.q_row(s);
        let is_allowed = |a: usize| allowed & (1 << a) != 0;
        let m = (0..n)
            .filter(|&a| is_allowed(a))
            .map(|a| q[a])
            .fold(f64::NEG_INFINITY, f64::max);
        let mut total = 0.0;
        for a in 0..n {
            out[a] = if is_allowed(a) {
                (beta * (q[a] - m)).exp()
            } else {
                0.0
            };
            total += out[a];
        }
        for p in out.iter_mut().take(n) {
            *p /= total;
        }
    }

    #[inline]
    fn max_bits(&self, allowed: u64) -> f64 {
        if allowed == self.all_actions() {
            self.max_entropy_bits
        } else {
            (allowed.count_ones().max(1) as f64).log2()
        }
    }

    #[inline]
    fn effective_mask(&self, allowed: u64) -> u64 {
        let m = allowed & self.all_actions();
        if m == 0 { self.all_actions() } else { m }
    }

    /// The action probabilities at a location (Eq. 2), over the allowed actions (an empty mask allows all).
    pub fn policy(&self, state: usize, allowed: u64) -> Vec<f64> {
        let s = state.min(self.n_states - 1);
        let allowed = self.effective_mask(allowed);
        let mut out = vec![0.0; self.n_actions];
        let (total, _) = self.masked_sums(s, allowed);
        if total < MIN_ROW_WEIGHT {
            self.stable_policy_into(s, allowed, &mut out);
            return out;
        }
        let w = &self.w[s * self.n_actions..(s + 1) * self.n_actions];
        for (a, p) in out.iter_mut().enumerate() {
            if allowed & (1 << a) != 0 {
                *p = w[a] / total;
            }
        }
        out
    }

    /// The choice uncertainty at a location: entropy of the policy in bits (Eq. 3).
    pub fn entropy_bits(&self, state: usize, allowed: u64) -> f64 {
        let s = state.min(self.n_states - 1);
        let allowed = self.effective_mask(allowed);
        let (total, dot) = self.masked_sums(s, allowed);
        if total < MIN_ROW_WEIGHT {
            return entropy_bits(&self.policy(s, allowed));
        }
        entropy_from_sums(total, dot, self.max_bits(allowed))
    }

    /// Draws an action from the softmax (Eq. 2) and reports the entropy it was drawn from (Eq. 3).
    #[inline]
    pub fn choose<R: Rng + ?Sized>(&self, state: usize, allowed: u64, rng: &mut R) -> Choice {
        let s = state.min(self.n_states - 1);
        let allowed = self.effective_mask(allowed);
        let u = uniform_f64(rng);
        let (total, dot) = self.masked_sums(s, allowed);
        if total < MIN_ROW_WEIGHT {
            let p = self.policy(s, allowed);
            let action = sample(&p, u, allowed);
            return Choice {
                action,
                p_action: p[action],
                entropy_bits: entropy_bits(&p),
            };
        }
        let n = self.n_actions;
        let w = &self.w[s * n..(s + 1) * n];
        let target = u * total;
        // the first action whose cumulative weight exceeds the target, counted without branches:
        // cumulative sums never decrease, so it is the number of them at or below the target
        let full = allowed == self.all_actions();
        let mut acc = 0.0;
        let mut action = 0;
        for (a, wa) in w.iter().enumerate() {
            let wa = if full || allowed & (1 << a) != 0 {
                *wa
            } else {
                0.0
            };
            acc += wa;
            action += (acc <= target) as usize;
        }
        if action >= n || allowed & (1 << action) == 0 {
            // rounding put the target past the end: take the last allowed action
            action = 63 - allowed.leading_zeros() as usize;
        }
        Choice {
            action,
            p_action: w[action] / total,
            entropy_bits: entropy_from_sums(total, dot, self.max_bits(allowed)),
        }
    }

    /// The Q-learning update (Eq. 1): `Q(s,a) += alpha * (r + gamma * max_a' Q(s',a') - Q(s,a))`.
    /// `next_state` is the location of the next trial, or `None` at the end of the session.
    #[inline]
    pub fn update(&mut self, state: usize, action: usize, reward: f64, next_state: Option<usize>) {
        let n = self.n_actions;
        let s = state.min(self.n_states - 1);
        let a = action.min(n - 1);
        let p = self.params;
        let future = match next_state {
            Some(next) if p.gamma != 0.0 => {
                let row = self.q_row(next);
                p.gamma * row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            }
            _ => 0.0,
        };
        let i = s * n + a;
        let q_new = self.q[i] + p.alpha * (reward + future - self.q[i]);
        self.q[i] = q_new;
        if !q_new.is_finite() {
            self.refresh_row(s);
            return;
        }
        if q_new > self.reference[s] {
            // move the reference up to the new maximum: every other weight scales by one factor
            let scale = (p.beta * (self.reference[s] - q_new)).exp();
            for wa in &mut self.w[s * n..(s + 1) * n] {
                *wa *= scale;
            }
            self.reference[s] = q_new;
            self.w[i] = 1.0;
        } else {
            self.w[i] = (p.beta * (q_new - self.reference[s])).exp();
        }
        self.resum_row(s);
        if self.row_weight[s] < MIN_ROW_WEIGHT {
            self.refresh_row(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    fn six() -> Learner {
        Learner::new(LearnerParams::study(), 3, 6)
    }

    #[test]
    fn uniform_choice_over_six_toys_has_2_585_bits() {
        let l = six();
        let h = l.entropy_bits(0, 0);
        assert!((h - 6f64.log2()).abs() < 1e-12, "{h}");
        assert!((h - 2.585).abs() < 5e-4);
        let p = l.policy(0, 0);
        for x in p {
            assert!((x - 1.0 / 6.0).abs() < 1e-12);
        }
    }

    #[test]
    fn red_from_zero_gives_minus_0_6() {
        let mut l = six();
        l.update(1, 4, -1.0, None);
        assert!((l.q_row(1)[4] + 0.6).abs() < 1e-12);
        // nothing else moved
        assert!(
            l.q_row(1)
                .iter()
                .enumerate()
                .all(|(a, v)| a == 4 || *v == 0.0)
        );
        assert!(l.q_row(0).iter().all(|v| *v == 0.0));
    }

    #[test]
    fn green_then_red_follows_eq_1() {
        let mut l = six();
        l.update(0, 1, 1.0, None);
        assert!((l.q_row(0)[1] - 0.6).abs() < 1e-12);
        l.update(0, 1, -1.0, None);
        assert!((l.q_row(0)[1] - (0.6 + 0.6 * (-1.0 - 0.6))).abs() < 1e-12);
    }

    #[test]
    fn gamma_bootstraps_from_next_location() {
        let params = LearnerParams {
            gamma: 0.5,
            ..LearnerParams::study()
        };
        let mut l = Learner::new(params, 2, 3);
        l.update(1, 2, 1.0, None); // Q(1,2) = 0.6
        l.update(0, 0, 1.0, Some(1)); // 0.6 * (1 + 0.5 * 0.6)
        assert!((l.q_row(0)[0] - 0.6 * 1.3).abs() < 1e-12);
    }

    #[test]
    fn softmax_sums_to_one_for_extreme_values() {
        for beta in [0.0, 8.0, 1e3, 1e6] {
            let params = LearnerParams {
                beta,
                ..LearnerParams::study()
            };
            let mut l = Learner::new(params, 1, 6);
            l.set_q_row(0, &[1e6, -1e6, 0.0, 1e-9, -3.0, 1e6 - 1.0]);
            for mask in [0, 0b111111, 0b000110, 0b010000] {
                let p = l.policy(0, mask);
                let s: f64 = p.iter().sum();
                assert!((s - 1.0).abs() < 1e-12, "beta {beta} mask {mask:b}: {p:?}");
                assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0));
                let h = l.entropy_bits(0, mask);
                assert!(h.is_finite() && h >= 0.0);
            }
            // and the cache stays sound through updates to extreme values
            l.update(0, 1, 1.0, None);
            let s: f64 = l.policy(0, 0).iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn cached_entropy_matches_direct_formula() {
        let mut l = six();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for t in 0..500 {
            let c = l.choose(t % 3, 0, &mut rng);
            let direct = entropy_bits(&l.policy(t % 3, 0));
            assert!((c.entropy_bits - direct).abs() < 1e-9);
            assert!((c.p_action - l.policy(t % 3, 0)[c.action]).abs() < 1e-12);
            let r = if c.action == t % 6 { 1.0 } else { -1.0 };
            l.update(t % 3, c.action, r, Some((t + 1) % 3));
        }
    }

    #[test]
    fn mask_excludes_actions() {
        let l = six();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for _ in 0..200 {
            let c = l.choose(0, 0b001100, &mut rng);
            assert!(c.action == 2 || c.action == 3);
            assert!((c.p_action - 0.5).abs() < 1e-12);
            assert!((c.entropy_bits - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn choice_frequencies_follow_softmax() {
        let mut l = six();
        l.set_q_row(0, &[0.3, -0.2, 0.0, 0.1, 0.05, -0.4]);
        let p = l.policy(0, 0);
        let mut counts = [0u32; 6];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let n = 200_000;
        for _ in 0..n {
            counts[l.choose(0, 0, &mut rng).action] += 1;
        }
        for a in 0..6 {
            let f = counts[a] as f64 / n as f64;
            assert!((f - p[a]).abs() < 0.005, "action {a}: {f} vs {}", p[a]);
        }
    }

    #[test]
    fn same_seed_same_choices() {
        let run = |seed| {
            let mut l = six();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            (0..100)
                .map(|t| {
                    let c = l.choose(t % 3, 0, &mut rng);
                    l.update(t % 3, c.action, -1.0, None);
                    c.action
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42), run(43));
    }

    #[test]
    fn q_contrast_entropy() {
        assert!((q_contrast_entropy_bits(&[0.0; 6]) - 6f64.log2()).abs() < 1e-12);
        assert!(q_contrast_entropy_bits(&[1.0, -1.0, -1.0]).abs() < 1e-12);
        // two equal peaks above the floor: one bit
        assert!((q_contrast_entropy_bits(&[0.5, 0.5, -0.1]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn params_validate() {
        assert!(LearnerParams::study().validate().is_ok());
        assert!(LearnerParams::fast().validate().is_ok());
        assert!(LearnerParams::slow().validate().is_ok());
        let bad = LearnerParams {
            alpha: 1.5,
            ..LearnerParams::study()
        };
        assert!(matches!(bad.validate(), Err(ParamError::Alpha(_))));
        assert!(bad.validate().unwrap_err().to_string().contains("alpha"));
    }

    /// Every parameter refuses the numbers no study sets (tiny, huge, not a number) and takes -0 as 0.
    #[test]
    fn params_are_bounded_on_both_sides() {
        type Set = fn(&mut LearnerParams, f64);
        let fields: [(&str, Set); 4] = [
            ("alpha", |p, v| p.alpha = v),
            ("beta", |p, v| p.beta = v),
            ("gamma", |p, v| p.gamma = v),
            ("q_init", |p, v| p.q_init = v),
        ];
        for (name, set) in fields {
            for bad in crate::bounds::HOSTILE_NUMBERS {
                let mut p = LearnerParams::study();
                set(&mut p, bad);
                let e = p.validate().unwrap_err();
                assert_eq!(e.field(), name);
                assert!(e.to_string().starts_with(name), "{e}");
            }
            let mut p = LearnerParams::study();
            set(&mut p, -0.0);
            assert!(p.validate().is_ok(), "{name} = -0");
        }
        assert!(
            ParamError::Alpha(1e-320)
                .to_string()
                .ends_with("got 1e-320")
        );
    }

    /// At the edges of the bounds the softmax and its entropy stay finite.
    #[test]
    fn the_bounds_keep_the_softmax_finite() {
        for (beta, q_init, gamma) in [
            (1000.0, Q_INIT.max, 0.999_999),
            (1000.0, Q_INIT.min, 0.0),
            (0.0, Q_INIT.max, 0.5),
        ] {
            let params = LearnerParams {
                alpha: 1.0,
                beta,
                gamma,
                q_init,
            };
            params.validate().unwrap();
            let mut l = Learner::new(params, 3, 6);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
            for t in 0..300 {
                let c = l.choose(t % 3, 0, &mut rng);
                assert!(
                    c.entropy_bits.is_finite() && c.p_action.is_finite(),
                    "{params:?} {c:?}"
                );
                let reward = if t % 2 == 0 { 1.0 } else { -1.0 };
                l.update(t % 3, c.action, reward, Some((t + 1) % 3));
            }
        }
    }
}
