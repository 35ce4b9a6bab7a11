//! The Monte Carlo's table of row states. With no discount (gamma 0, the study's) and every toy allowed, one
//! location's next choice and update depend on its own row only, and a row's state (its Q values, weights,
//! their reference and sums, bit for bit) takes far fewer values than there are trials: every problem starts
//! from the same flat row, and rewards are plus or minus one. So each state met is computed once, by the
//! learner's own update, and kept with what a choice needs (the cumulative weights and the entropy) and the
//! state each (toy, press) leads to. A trial is then a draw, a few comparisons and a lookup: no `exp`, no
//! `ln`, no division, and exactly the numbers the learner gives (the tests compare them).

use rustc_hash::FxHashMap;

use crate::learner::{Learner, LearnerParams, RowState};

/// The most toys the table handles (more: the learner is used directly).
pub const MAX_TOYS: usize = 8;
/// The most states kept; a state met beyond them is computed each time it is met.
const MAX_STATES: usize = 1 << 17;
/// Transitions per window of the miss count.
const WINDOW: u64 = 1 << 14;
/// A window in which more than one transition in this many was new: the table does not pay (a learner that
/// explores widely meets new states all the time) and the worker goes back to the learner itself.
const MISSES_TOLERATED: u64 = 8;
/// No transition known yet.
const UNKNOWN: u32 = u32::MAX;

/// One row state: the row, and its entropies as a problem's final row (computed the first time a problem
/// ends there: most states never end one).
#[derive(Debug, Clone)]
pub struct State {
    pub row: RowState,
    /// As a problem's final row: its contrast entropy and its policy's entropy (see `Summary::end_problem`).
    final_entropies: Option<(f64, f64)>,
}

/// A state's key: its Q values, weights and reference, bit for bit, in a fixed array (no allocation to
/// look one up).
type Key = [u64; 2 * MAX_TOYS + 1];

/// What every trial reads of a state, kept apart and small so that the states a game visits stay in the
/// processor's cache.
#[derive(Debug, Clone)]
struct Hot {
    /// The weights' running sums in the choice's order (the same additions as `Learner::choose`).
    prefix: [f64; MAX_TOYS],
    total: f64,
    entropy_bits: f64,
    /// By toy, then red (0) or green (1): the state the press leads to.
    next: [[u32; 2]; MAX_TOYS],
}

/// The table, one per worker.
pub struct Rows {
    n: usize,
    max_bits: f64,
    beta: f64,
    states: Vec<State>,
    hot: Vec<Hot>,
    index: FxHashMap<Key, u32>,
    /// A learner of one row, to run the real update on a state.
    scratch: Learner,
    /// The state met when the table is full (overwritten each time).
    spare: Option<(State, Hot)>,
    /// Transitions and new ones in the current window; whether a window had too many new ones.
    window: (u64, u64),
    overrun: bool,
    /// The most states kept ([`MAX_STATES`]; fewer in the tests, to fill the table quickly).
    max_states: usize,
}

/// The id of the spare state.
const SPARE: u32 = u32::MAX - 1;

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
            index: FxHashMap::default(),
            scratch,
            spare: None,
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
        rows.max_states = max_states.max(1);
        Some(rows)
    }

    /// The flat row every problem starts from.
    pub const START: u32 = 0;

    fn key(row: &RowState) -> Key {
        let mut key = [0; 2 * MAX_TOYS + 1];
        for (k, v) in key[..MAX_TOYS].iter_mut().zip(&row.q) {
            *k = v.to_bits();
        }
        for (k, v) in key[MAX_TOYS..2 * MAX_TOYS].iter_mut().zip(&row.w) {
            *k = v.to_bits();
        }
        key[2 * MAX_TOYS] = row.reference.to_bits();
        key
    }

    fn make(&self, row: RowState) -> (State, Hot) {
        let mut prefix = [f64::INFINITY; MAX_TOYS];
        let mut acc = 0.0;
        for (p, w) in prefix.iter_mut().zip(&row.w) {
            acc += w;
            *p = acc;
        }
        let hot = Hot {
            prefix,
            total: row.total,
            entropy_bits: Learner::entropy_of(&row, self.max_bits),
            next: [[UNKNOWN; 2]; MAX_TOYS],
        };
        let state = State {
            final_entropies: None,
            row,
        };
        (state, hot)
    }

    fn intern(&mut self, row: RowState) -> u32 {
        let key = Self::key(&row);
        if let Some(&id) = self.index.get(&key) {
            return id;
        }
        let (state, hot) = self.make(row);
        if self.states.len() >= self.max_states {
            self.spare = Some((state, hot));
            return SPARE;
        }
        let id = self.states.len() as u32;
        self.states.push(state);
        self.hot.push(hot);
        self.index.insert(key, id);
        id
    }

    /// State `id`'s entropies as a problem's final row: its contrast entropy and its policy's entropy.
    pub fn final_entropies(&mut self, id: u32) -> (f64, f64) {
        let beta = self.beta;
        let state = match (id, &mut self.spare) {
            (SPARE, Some((s, _))) => s,
            _ => &mut self.states[id as usize],
        };
        *state.final_entropies.get_or_insert_with(|| {
            (
                crate::learner::q_contrast_entropy_bits(&state.row.q),
                crate::learner::softmax_entropy_bits(&state.row.q, beta),
            )
        })
    }

    pub fn state(&self, id: u32) -> &State {
        match (id, &self.spare) {
            (SPARE, Some((s, _))) => s,
            _ => &self.states[id as usize],
        }
    }

    #[inline]
    fn hot(&self, id: u32) -> &Hot {
        match (id, &self.spare) {
            (SPARE, Some((_, h))) => h,
            _ => &self.hot[id as usize],
        }
    }

    /// The entropy a choice from state `id` reports.
    #[inline]
    pub fn entropy_bits(&self, id: u32) -> f64 {
        self.hot(id).entropy_bits
    }

    /// The toy a draw `u` in [0, 1) chooses from state `id`, as `Learner::choose` chooses it.
    #[inline]
    pub fn choose(&self, id: u32, u: f64) -> usize {
        let s = self.hot(id);
        let target = u * s.total;
        let action = s.prefix[..self.n]
            .iter()
            .map(|p| (*p <= target) as usize)
            .sum::<usize>();
        action.min(self.n - 1)
    }

    /// The state a press after `action` leads to from state `id` (the learner's update, computed once).
    #[inline]
    pub fn next(&mut self, id: u32, action: usize, green: bool) -> u32 {
        self.window.0 += 1;
        if self.window.0 == WINDOW {
            self.overrun |= self.window.1 * MISSES_TOLERATED > WINDOW;
            self.window = (0, 0);
        }
        if id != SPARE {
            let known = self.hot[id as usize].next[action][green as usize];
            if known != UNKNOWN {
                return known;
            }
        }
        self.window.1 += 1;
        let row = self.state(id).row.clone();
        self.scratch.set_row_state(0, &row);
        self.scratch
            .update(0, action, if green { 1.0 } else { -1.0 }, None);
        let next = self.intern(self.scratch.row_state(0));
        if id != SPARE && next != SPARE {
            self.hot[id as usize].next[action][green as usize] = next;
        }
        next
    }

    /// Whether the table still pays: it is not full and no window met too many new states.
    pub fn pays(&self) -> bool {
        !self.overrun && self.states.len() < self.max_states
    }

    /// States kept so far.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether a state was met once the table was full (it is then the spare).
    #[cfg(test)]
    pub(super) fn met_a_spare(&self) -> bool {
        self.spare.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, below, stream, uniform_f64};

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
            let u = uniform_f64(&mut rng);
            let action = rows.choose(id, u);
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
            if id == SPARE {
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
