//! The two entropies of a problem's final Q row (its contrast, and the entropy of its policy), remembered by
//! the row's exact bits: the final rows of many problems repeat a few patterns (a Q value takes few values
//! under a fixed learning rate), so the Monte Carlo computes each pattern's logarithms once. A pure function
//! of the bits, so the numbers are exactly those computed without it.

use crate::learner::{q_contrast_entropy_bits, softmax_entropy_bits};

/// Rows up to this many toys are remembered; longer ones are computed each time.
const WIDTH: usize = 8;
/// Slots of the direct-mapped table.
const SLOTS: usize = 1024;

#[derive(Debug, Clone, Default)]
pub(super) struct RowCache {
    /// Per slot: the row's bits and beta's (index WIDTH), the row's length, and the two entropies.
    slots: Vec<([u64; WIDTH + 1], usize, f64, f64)>,
}

impl RowCache {
    /// (contrast entropy, policy entropy at `beta`) of `row`.
    #[inline]
    pub(super) fn entropies(&mut self, row: &[f64], beta: f64) -> (f64, f64) {
        if row.len() > WIDTH {
            return (
                q_contrast_entropy_bits(row),
                softmax_entropy_bits(row, beta),
            );
        }
        let mut key = [0u64; WIDTH + 1];
        for (k, v) in key.iter_mut().zip(row) {
            *k = v.to_bits();
        }
        key[WIDTH] = beta.to_bits();
        let hash = key.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, k| {
            (h ^ k).wrapping_mul(0x0100_0000_01b3)
        });
        let slot = ((hash ^ (hash >> 29)) as usize) % SLOTS;
        if self.slots.is_empty() {
            self.slots = vec![([u64::MAX; WIDTH + 1], usize::MAX, 0.0, 0.0); SLOTS];
        }
        let entry = &mut self.slots[slot];
        if entry.1 == row.len() && entry.0 == key {
            return (entry.2, entry.3);
        }
        let values = (
            q_contrast_entropy_bits(row),
            softmax_entropy_bits(row, beta),
        );
        *entry = (key, row.len(), values.0, values.1);
        values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remembered_values_are_the_computed_ones() {
        let mut cache = RowCache::default();
        let rows: [&[f64]; 4] = [
            &[0.0, -0.36, 0.84, -0.6, -0.6, -0.6],
            &[0.0; 6],
            &[0.84, 0.0, 0.0],
            &[0.1; 9],
        ];
        for _ in 0..3 {
            for row in rows {
                let (c, p) = cache.entropies(row, 8.0);
                assert_eq!(c.to_bits(), q_contrast_entropy_bits(row).to_bits());
                assert_eq!(p.to_bits(), softmax_entropy_bits(row, 8.0).to_bits());
            }
        }
        // another beta is another key
        let (_, p4) = cache.entropies(rows[0], 4.0);
        assert_eq!(p4, softmax_entropy_bits(rows[0], 4.0));
    }
}
