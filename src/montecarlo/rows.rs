//! The Monte Carlo's table of row states. With no discount (gamma 0, the study's) and every toy allowed, one
//! location's next choice and update depend on its own row only, and a row's state (its Q values, weights,
//! their reference and sums, bit for bit) takes far fewer values than there are trials: every problem starts
//! from the same flat row, and rewards are plus or minus one. So each state met is computed once, by the
//! learner's own update, and kept with what a choice needs (the cumulative weights and the entropy) and the
//! state each (toy, press) leads to. A trial is then a draw, a few comparisons and a lookup: no `exp`, no
//! `ln`, no division, and exactly the numbers the learner gives (the tests compare them).

use std::collections::HashMap;

use crate::learner::{Learner, LearnerParams, RowState};

/// The most toys the table handles (more: the learner is used directly).
pub const MAX_TOYS: usize = 8;
/// The most states kept (their indices fit 16 bits beside the spare's and the unknown's); a state met beyond
/// them is computed each time it is met.
const MAX_STATES: usize = 65_534;
/// Transitions per window of the miss count.
const WINDOW: u64 = 1 << 14;
/// A window in which more than one transition in this many was new: the table does not pay (a learner that
/// explores widely meets new states all the time) and the worker goes back to the learner itself.
const MISSES_TOLERATED: u64 = 8;
/// No transition known yet.
const UNKNOWN: u16 = u16::MAX;
/// A draw's 53 random bits: `rng::uniform_f64` is this many of them times 2^-53.
const DRAW_BITS: u32 = 53;

/// One row state (what a trial reads of it is in [`Hot`]).
#[derive(Debug, Clone)]
pub struct State {
    pub row: RowState,
}

/// What a trial reads of a state, in two adjacent cache lines (fetched together): the choice's thresholds,
/// the entropy it reports, the states each (toy, press) leads to, and the entropies as a problem's final row.
///
/// The choice (`Learner::choose`) names the number of the weights' running sums at or below `u * total`; as
/// `u` is a draw's 53 bits `m` times 2^-53 and the rounded product grows with `m`, "sum k is at or below
/// `u * total`" is exactly "`m` is at least the smallest `m` for which it holds", found once per state. The
/// choice is then integer comparisons of the draw's bits, with no multiplication and no total.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(128))]
struct Hot {
    /// By toy, the smallest 53 bits of a draw that choose past it, as a float (exact: below 2^53; infinite
    /// beyond the toys), compared with the draw's bits as a float (exact too) in one vector comparison.
    thresholds: [f64; MAX_TOYS],
    entropy_bits: f64,
    /// As a problem's final row: its contrast entropy and its policy's entropy (see `Summary::end_problem`).
    final_entropies: (f64, f64),
    /// By toy, then red (0) or green (1): the state the press leads to.
    next: [u16; 2 * MAX_TOYS],
}

/// The smallest `m` below 2^53 for which `m` 2^-53 `total`, rounded, is at least `sum` (2^53: none). The
/// real solution `sum / total` 2^53 is within a few units of it (one rounding of the product moves it by at
/// most about `sum / total`, below one): the few around it are tried and the one found checked (it holds and
/// the one below does not: the product grows with `m`); a search of the whole range where that fails.
fn threshold(sum: f64, total: f64) -> u64 {
    let limit = 1u64 << DRAW_BITS;
    let scale = 1.0 / limit as f64;
    let holds = |m: u64| m as f64 * scale * total >= sum;
    let first = |m: u64| holds(m) && (m == 0 || !holds(m - 1));
    let estimate = sum / total * limit as f64;
    if estimate.is_finite() && estimate >= 0.0 {
        let from = (estimate as u64).min(limit).saturating_sub(8);
        if let Some(m) = (from..(from + 16).min(limit)).find(|m| holds(*m))
            && first(m)
        {
            return m;
        }
    }
    let (mut lo, mut hi) = (0u64, limit);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if holds(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    lo
}

/// The table, one per worker. Each state met has a dense index into a flat vector of what a trial reads
/// ([`Hot`]), apart from the rows (which only a new transition, and a problem's end when its samples are
/// kept, read). One more slot than the states kept holds the spare, the state met when the table is full
/// (overwritten each time, its transitions never kept).
pub struct Rows {
    n: usize,
    max_bits: f64,
    beta: f64,
    states: Vec<State>,
    hot: Vec<Hot>,
    /// The states kept (the vectors may hold the spare beyond them).
    kept: usize,
    index: HashMap<Vec<u64>, u16, rustc_hash::FxBuildHasher>,
    /// A learner of one row, to run the real update on a state.
    scratch: Learner,
    /// Transitions and new ones in the current window; whether a window had too many new ones.
    window: (u64, u64),
    overrun: bool,
    /// The most states kept ([`MAX_STATES`]; fewer in the tests, to fill the table quickly).
    max_states: usize,
}

impl Rows {
    /// A table for the learner's parameters and `n` toys, or `None` when it does not apply (a discount, or
    /// more than [`MAX_TOYS`] toys).
    pub fn new(params: LearnerParams, n: usize) -> Option<Self> {
        if params.gamma != 0.0 || n > MAX_TOYS || n == 0 {
            return None;
        }
        let scratch = Learner::new(params, 1, n);
        let mut rows = Self {
            n,
            max_bits: scratch.max_entropy_bits(),
            beta: params.beta,
            states: Vec::new(),
            hot: Vec::new(),
            kept: 0,
            index: HashMap::default(),
            scratch,
            window: (0, 0),
            overrun: false,
            max_states: MAX_STATES,
        };
        let flat = rows.scratch.row_state(0);
        rows.intern(flat);
        Some(rows)
    }

    /// [`Rows::new`] keeping at most `max_states` states (the flat row among them), so that a test fills it
    /// quickly.
    #[cfg(test)]
    pub(super) fn with_max_states(
        params: LearnerParams,
        n: usize,
        max_states: usize,
    ) -> Option<Self> {
        let mut rows = Self::new(params, n)?;
        rows.max_states = max_states.clamp(1, MAX_STATES);
        Some(rows)
    }

    /// The flat row every problem starts from.
    pub const START: u16 = 0;

    fn key(row: &RowState) -> Vec<u64> {
        row.q
            .iter()
            .chain(&row.w)
            .chain(std::iter::once(&row.reference))
            .map(|v| v.to_bits())
            .collect()
    }

    /// Puts `row` in slot `id` (a new one at the end, or the spare's).
    fn place(&mut self, id: usize, row: RowState) {
        let mut hot = Hot {
            thresholds: [f64::INFINITY; MAX_TOYS],
            entropy_bits: Learner::entropy_of(&row, self.max_bits),
            final_entropies: (
                crate::learner::q_contrast_entropy_bits(&row.q),
                crate::learner::softmax_entropy_bits(&row.q, self.beta),
            ),
            next: [UNKNOWN; 2 * MAX_TOYS],
        };
        // the weights' running sums, as `Learner::choose` adds them
        let mut acc = 0.0;
        for (t, w) in hot.thresholds.iter_mut().zip(&row.w) {
            acc += w;
            // at most 2^53: exact as a float
            *t = threshold(acc, row.total) as f64;
        }
        let state = State { row };
        if id == self.states.len() {
            self.states.push(state);
            self.hot.push(hot);
        } else {
            self.states[id] = state;
            self.hot[id] = hot;
        }
    }

    fn intern(&mut self, row: RowState) -> u16 {
        let key = Self::key(&row);
        if let Some(&id) = self.index.get(&key) {
            return id;
        }
        if self.kept >= self.max_states {
            // the spare, in the slot after the states kept
            self.place(self.kept, row);
            return self.spare();
        }
        let id = self.kept;
        self.place(id, row);
        self.kept += 1;
        // below MAX_STATES, which fits
        let id = u16::try_from(id).unwrap_or(UNKNOWN - 1);
        self.index.insert(key, id);
        id
    }

    /// The spare's id: the slot after the states kept.
    fn spare(&self) -> u16 {
        u16::try_from(self.max_states).unwrap_or(UNKNOWN - 1)
    }

    pub fn state(&self, id: u16) -> &State {
        &self.states[usize::from(id)]
    }

    /// The toy a draw of 53 random bits `m` (the `u = m 2^-53` of `rng::uniform_f64`) chooses from state
    /// `id`, as `Learner::choose` chooses it with `u`, and the entropy that choice reports.
    #[inline]
    pub fn choose(&self, id: u16, m: u64) -> (usize, f64) {
        let hot = &self.hot[usize::from(id)];
        // below 2^53: exact as a float
        let m = m as f64;
        let action = hot
            .thresholds
            .iter()
            .map(|t| usize::from(*t <= m))
            .sum::<usize>();
        (action.min(self.n - 1), hot.entropy_bits)
    }

    /// As a problem's final row: the contrast entropy and its policy's entropy of state `id`.
    #[inline]
    pub fn final_entropies(&self, id: u16) -> (f64, f64) {
        self.hot[usize::from(id)].final_entropies
    }

    /// The entropy a choice from state `id` reports.
    #[cfg(test)]
    pub fn entropy_bits(&self, id: u16) -> f64 {
        self.hot[usize::from(id)].entropy_bits
    }

    /// The state a press after `action` leads to from state `id` (the learner's update, computed once).
    #[inline]
    pub fn next(&mut self, id: u16, action: usize, green: bool) -> u16 {
        self.window.0 += 1;
        if self.window.0 == WINDOW {
            self.overrun |= self.window.1 * MISSES_TOLERATED > WINDOW;
            self.window = (0, 0);
        }
        let known = self.hot[usize::from(id)].next[2 * action + usize::from(green)];
        if known != UNKNOWN {
            return known;
        }
        self.learn(id, action, green)
    }

    /// A transition not met before: the learner's own update on the state, the state it leads to interned,
    /// and the transition kept (unless it is from or to the spare).
    #[cold]
    #[inline(never)]
    fn learn(&mut self, id: u16, action: usize, green: bool) -> u16 {
        self.window.1 += 1;
        let row = self.state(id).row.clone();
        self.scratch.set_row_state(0, &row);
        self.scratch
            .update(0, action, if green { 1.0 } else { -1.0 }, None);
        let spare = self.spare();
        let next = self.intern(self.scratch.row_state(0));
        if id != spare && next != spare {
            self.hot[usize::from(id)].next[2 * action + usize::from(green)] = next;
        }
        next
    }

    /// Whether the table still pays: it is not full and no window met too many new states.
    pub fn pays(&self) -> bool {
        !self.overrun && self.kept < self.max_states
    }

    /// States kept so far.
    pub fn len(&self) -> usize {
        self.kept
    }

    /// Whether a state was met once the table was full (it is then the spare).
    #[cfg(test)]
    pub(super) fn met_a_spare(&self) -> bool {
        self.states.len() > self.kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quick threshold is the whole range's search: the smallest draw whose rounded product reaches
    /// the sum, for sums and totals of every size a row has (and the edges: zero, the total itself, beyond).
    #[test]
    fn a_choices_threshold_is_the_first_draw_that_reaches_its_sum() {
        let limit = 1u64 << DRAW_BITS;
        let scale = 1.0 / limit as f64;
        let search = |sum: f64, total: f64| {
            let (mut lo, mut hi) = (0u64, limit);
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if mid as f64 * scale * total >= sum {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            lo
        };
        let mut rng = stream(5, 0, Stream::Choice);
        for _ in 0..20_000 {
            let total = 1.0 + 7.0 * uniform_f64(&mut rng) * uniform_f64(&mut rng);
            let sum = total * uniform_f64(&mut rng);
            assert_eq!(
                threshold(sum, total),
                search(sum, total),
                "{sum} of {total}"
            );
        }
        for (sum, total) in [
            (0.0, 1.0),
            (1.0, 1.0),
            (6.0, 6.0),
            (7.0, 6.0),
            (1e-300, 3.0),
        ] {
            assert_eq!(
                threshold(sum, total),
                search(sum, total),
                "{sum} of {total}"
            );
        }
    }
    use crate::rng::{Stream, below, stream, uniform_f64};
    use rand::Rng;

    /// Filled to its limit of states, the table keeps no more: every state met after that is the spare,
    /// computed by the learner's own update, and it is exactly the learner's row (Q values, weights and
    /// sums, entropy, choice); the table then says it no longer pays, so the worker hands over.
    #[test]
    fn a_table_filled_to_its_limit_keeps_giving_the_learners_rows() {
        // a learner that explores widely meets a new row at nearly every trial
        let params = LearnerParams {
            alpha: 0.37,
            beta: 2.5,
            gamma: 0.0,
            q_init: 0.0,
        };
        let mut rows = Rows::new(params, 6).unwrap();
        let mut learner = Learner::new(params, 1, 6);
        let mut rng = stream(3, 0, Stream::Choice);
        let (mut id, mut steps, mut spares) = (Rows::START, 0u64, 0u64);
        while spares < 5000 {
            if steps % 40 == 0 {
                // a new problem: the flat row
                id = Rows::START;
                learner.reset();
            }
            steps += 1;
            // the learner draws the same number from a copy of the stream
            let mut same_draw = rng.clone();
            let u = uniform_f64(&mut rng.clone());
            let m = rng.next_u64() >> 11;
            assert_eq!(u, m as f64 * (1.0 / (1u64 << 53) as f64));
            let (action, entropy) = rows.choose(id, m);
            assert_eq!(entropy.to_bits(), rows.entropy_bits(id).to_bits());
            assert_eq!(
                learner
                    .choose(0, learner.all_actions(), &mut same_draw)
                    .action,
                action
            );
            assert_eq!(
                rows.entropy_bits(id).to_bits(),
                learner.entropy_bits(0, learner.all_actions()).to_bits()
            );
            let toy = below(&mut rng, 6);
            let green = below(&mut rng, 2) == 1;
            let was_full = rows.len() == MAX_STATES;
            id = rows.next(id, toy, green);
            learner.update(0, toy, if green { 1.0 } else { -1.0 }, None);
            assert_eq!(rows.state(id).row, learner.row_state(0), "step {steps}");
            assert!(rows.len() <= MAX_STATES);
            if id == rows.spare() {
                assert!(was_full, "a spare state before the table was full");
                spares += 1;
            }
        }
        assert_eq!(rows.len(), MAX_STATES);
        assert!(!rows.pays());
        // full is enough to give the table up, whatever the count of new states says
        rows.overrun = false;
        assert!(!rows.pays());
    }
}
