//! Seeded randomness: one seed per session (or per simulated group) split into independent streams, so that
//! what one part draws never shifts what another draws, and a seed reproduces a session exactly.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

/// The generator used everywhere: xoshiro256++, fast and with a documented, stable output.
pub type SessionRng = Xoshiro256PlusPlus;

/// What a stream is for. Each has its own generator so that, for instance, the children's think time in a
/// paced run draws nothing from the learner's stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The learner's softmax choices.
    Choice = 1,
    /// The simulated children's mistakes.
    Children = 2,
    /// Where the simulated children place the toys.
    Placement = 3,
    /// Think times and other pacing draws that do not change the outcome.
    Pacing = 4,
}

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A seed derived from `seed` and some numbers (a study's index, a group count, a condition), so that
/// simulated studies draw independent groups that one seed reproduces.
pub fn derive(seed: u64, parts: &[u64]) -> u64 {
    parts
        .iter()
        .fold(splitmix64(seed), |acc, p| splitmix64(acc ^ splitmix64(*p)))
}

/// The generator of one stream of group `group` under `seed`. Group 0 of a seed is what `headless --seed` uses.
pub fn stream(seed: u64, group: u64, which: Stream) -> SessionRng {
    let key = splitmix64(splitmix64(seed ^ splitmix64(group)) ^ (which as u64));
    SessionRng::seed_from_u64(key)
}

/// Uniform in [0, 1) with 53 random bits.
#[inline]
pub fn uniform_f64<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform integer in `0..n` (n > 0) by the multiply-shift method; the bias is below 2^-58 for small n.
#[inline]
pub fn below<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    ((rng.next_u64() as u128 * n as u128) >> 64) as usize
}

/// `k` distinct indices out of `0..n` in random order (a partial Fisher-Yates shuffle).
pub fn choose_distinct<R: Rng + ?Sized>(rng: &mut R, n: usize, k: usize) -> Vec<usize> {
    let mut pool = Vec::with_capacity(n);
    choose_distinct_into(rng, n, k, &mut pool);
    pool
}

/// [`choose_distinct`] into a reused buffer: `pool[..k]` holds the choice afterwards.
#[inline]
pub fn choose_distinct_into<R: Rng + ?Sized>(
    rng: &mut R,
    n: usize,
    k: usize,
    pool: &mut Vec<usize>,
) {
    pool.clear();
    pool.extend(0..n);
    let k = k.min(n);
    for i in 0..k {
        let j = i + below(rng, n - i);
        pool.swap(i, j);
    }
    pool.truncate(k);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_distinct_and_reproducible() {
        let a = stream(1, 0, Stream::Choice).next_u64();
        assert_eq!(a, stream(1, 0, Stream::Choice).next_u64());
        assert_ne!(a, stream(1, 0, Stream::Children).next_u64());
        assert_ne!(a, stream(1, 1, Stream::Choice).next_u64());
        assert_ne!(a, stream(2, 0, Stream::Choice).next_u64());
    }

    #[test]
    fn uniform_in_range() {
        let mut r = stream(7, 0, Stream::Pacing);
        for _ in 0..10_000 {
            let u = uniform_f64(&mut r);
            assert!((0.0..1.0).contains(&u));
            assert!(below(&mut r, 6) < 6);
        }
    }

    #[test]
    fn distinct_choice() {
        let mut r = stream(3, 0, Stream::Placement);
        for _ in 0..1000 {
            let mut v = choose_distinct(&mut r, 6, 3);
            assert_eq!(v.len(), 3);
            v.sort_unstable();
            v.dedup();
            assert_eq!(v.len(), 3);
            assert!(v.iter().all(|&x| x < 6));
        }
    }
}
