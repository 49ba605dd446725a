//! Counter-based random numbers: every draw is a pure function of a key (seed, stream, ids)
//! and a counter, never of a thread or of the order in which draws are made. That keeps
//! random initial conditions identical whatever the decomposition.

/// SplitMix64 finaliser: a bijective 64-bit mixer with good avalanche.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A counter-based generator: `CounterRng::new(seed, stream).u64_at(i)` is the same number
/// on every machine and in every order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CounterRng {
    key: u64,
}

impl CounterRng {
    /// A generator for one purpose (`stream`) of one run (`seed`).
    pub fn new(seed: u64, stream: u64) -> Self {
        CounterRng {
            key: mix(seed ^ mix(stream.wrapping_add(0x9e37_79b9_7f4a_7c15))),
        }
    }

    /// The 64-bit value at counter `i`.
    #[inline]
    pub fn u64_at(&self, i: u64) -> u64 {
        mix(self.key ^ mix(i.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(1)))
    }

    /// A uniform double in [0, 1) at counter `i` (53 random bits).
    #[inline]
    pub fn f64_at(&self, i: u64) -> f64 {
        (self.u64_at(i) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// A sequential view of a [`CounterRng`]: draws counters 0, 1, 2, … in turn.
#[derive(Debug, Clone)]
pub struct RngStream {
    rng: CounterRng,
    next: u64,
}

impl RngStream {
    /// Starts at counter 0 of `CounterRng::new(seed, stream)`.
    pub fn new(seed: u64, stream: u64) -> Self {
        RngStream {
            rng: CounterRng::new(seed, stream),
            next: 0,
        }
    }

    /// Next uniform double in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        let v = self.rng.f64_at(self.next);
        self.next += 1;
        v
    }

    /// Next uniform double in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_numbers_in_any_order() {
        let a = CounterRng::new(7, 3);
        let forward: Vec<u64> = (0..100).map(|i| a.u64_at(i)).collect();
        let backward: Vec<u64> = (0..100).rev().map(|i| a.u64_at(i)).collect();
        assert_eq!(forward, backward.into_iter().rev().collect::<Vec<_>>());
        assert_ne!(CounterRng::new(7, 4).u64_at(0), a.u64_at(0));
    }

    #[test]
    fn uniform_is_in_unit_interval_and_roughly_flat() {
        let r = CounterRng::new(1, 1);
        let n = 100_000;
        let mut mean = 0.0;
        for i in 0..n {
            let v = r.f64_at(i);
            assert!((0.0..1.0).contains(&v));
            mean += v;
        }
        mean /= n as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    }
}
