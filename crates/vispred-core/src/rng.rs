//! A small deterministic PRNG (SplitMix64). Task generation, skill samplers and learners draw
//! from it, so the same seed gives the same tasks and the same learned weights on every
//! machine, without a dependency or global state.

/// SplitMix64 (Steele, Lea and Flood 2014): 64 bits of state, passes BigCrush, and any seed,
/// including 0, is fine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// `true` with probability `p`.
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }

    /// Uniform in `0..n`; `n` must be positive.
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        // Multiply-shift: unbiased enough for n far below 2^64, and branch free.
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// An index drawn with probability proportional to `weights` (non-negative, not all 0).
    pub fn weighted(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut x = self.next_f64() * total;
        for (i, w) in weights.iter().enumerate() {
            if x < *w {
                return i;
            }
            x -= w;
        }
        // Rounding can leave x just past the last bucket.
        weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
    }
}

/// Mixes values into a seed, for samplers that must be a pure function of their input state.
#[derive(Clone, Debug, Default)]
pub struct SeedHasher {
    h: u64,
}

impl SeedHasher {
    pub fn new(salt: u64) -> Self {
        SeedHasher { h: salt ^ 0x6A09_E667_F3BC_C909 }
    }

    pub fn add(&mut self, v: u64) {
        self.h = Rng::new(self.h ^ v).next_u64();
    }

    pub fn add_f64(&mut self, v: f64) {
        self.add(v.to_bits());
    }

    pub fn finish(&self) -> u64 {
        self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_unit_interval() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        for _ in 0..1000 {
            let x = a.next_f64();
            assert_eq!(x.to_bits(), b.next_f64().to_bits());
            assert!((0.0..1.0).contains(&x));
        }
        assert_ne!(Rng::new(7).next_u64(), Rng::new(8).next_u64());
    }

    #[test]
    fn weighted_follows_weights() {
        let mut r = Rng::new(1);
        let n = 20_000;
        let ones = (0..n).filter(|_| r.weighted(&[0.3, 0.7]) == 1).count();
        let frac = ones as f64 / n as f64;
        assert!((frac - 0.7).abs() < 0.02, "{frac}");
        assert!((0..1000).all(|_| r.weighted(&[0.0, 1.0, 0.0]) == 1));
    }

    #[test]
    fn below_covers_range() {
        let mut r = Rng::new(3);
        let mut seen = [0usize; 5];
        for _ in 0..5000 {
            seen[r.below(5)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 800), "{seen:?}");
    }
}
