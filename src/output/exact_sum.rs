//! Order-independent sums of floating-point numbers, for statistics that must not depend on
//! the decomposition.
//!
//! The kinetic and potential energies of a statistics row are sums over all particles, made
//! of per-block partial sums. Floating-point addition is not associative, so a plain `f64`
//! total changes in its last bits with the number of blocks. [`ExactSum`] adds every number
//! exactly into a fixed-point accumulator (32-bit limbs covering 2^-256 to 2^116, the
//! bits below dropped, the same way wherever the number is added), so partial sums merge in
//! any grouping and any order to the same total, and its `f64` value is a fixed function of
//! that total (after the idea of Kulisch's long accumulator).

use serde::{Deserialize, Serialize};

/// Number of 32-bit limbs.
const LIMBS: usize = 12;
/// Weight of the lowest bit of limb 0: 2^LOW.
const LOW: i32 = -256;
/// Additions (or merged additions) after which limbs are normalised, well before an `i64`
/// limb could overflow (each addition adds less than 2^32 to a limb).
const NORMALISE_AFTER: u32 = 1 << 30;

/// An exact sum of `f64` values (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ExactSum {
    limbs: [i64; LIMBS],
    /// Additions since the last normalisation.
    pending: u32,
    /// A non-finite or out-of-range value was added: the sum is NaN.
    invalid: bool,
}

impl ExactSum {
    /// Adds `x`. Non-finite values, and values of 2^116 or more, make the sum NaN; the bits
    /// of `x` below 2^-256 are dropped.
    pub fn add(&mut self, x: f64) {
        if x == 0.0 {
            return;
        }
        if !x.is_finite() {
            self.invalid = true;
            return;
        }
        let bits = x.to_bits();
        let negative = bits >> 63 == 1;
        let biased = ((bits >> 52) & 0x7ff) as i32;
        let fraction = bits & ((1u64 << 52) - 1);
        // x = ± mantissa × 2^exponent, mantissa an integer below 2^53.
        let (mut mantissa, exponent) = if biased == 0 {
            (fraction, -1074)
        } else {
            (fraction | (1u64 << 52), biased - 1075)
        };
        let mut position = exponent - LOW;
        if position < 0 {
            let drop = position.unsigned_abs();
            if drop >= 64 {
                return;
            }
            mantissa >>= drop;
            position = 0;
            if mantissa == 0 {
                return;
            }
        }
        let limb = (position / 32) as usize;
        if limb + 3 > LIMBS {
            self.invalid = true;
            return;
        }
        let wide = u128::from(mantissa) << (position % 32);
        for k in 0..3 {
            let piece = ((wide >> (32 * k)) & 0xffff_ffff) as i64;
            self.limbs[limb + k] += if negative { -piece } else { piece };
        }
        self.count(1);
    }

    /// Adds another sum.
    pub fn merge(&mut self, other: &ExactSum) {
        for (a, b) in self.limbs.iter_mut().zip(&other.limbs) {
            *a += b;
        }
        self.invalid |= other.invalid;
        self.count(other.pending.saturating_add(1));
    }

    /// The sum as an `f64` (NaN if invalid): the same for the same exact total.
    pub fn value(&self) -> f64 {
        if self.invalid {
            return f64::NAN;
        }
        let mut canonical = *self;
        canonical.normalise();
        canonical
            .limbs
            .iter()
            .enumerate()
            .rev()
            .fold(0.0, |acc, (k, &limb)| {
                acc + limb as f64 * 2f64.powi(LOW + 32 * k as i32)
            })
    }

    fn count(&mut self, additions: u32) {
        self.pending = self.pending.saturating_add(additions);
        if self.pending >= NORMALISE_AFTER {
            self.normalise();
        }
    }

    /// Carries so that every limb but the top one lies in [0, 2^32): a unique form for each
    /// total.
    fn normalise(&mut self) {
        for k in 0..LIMBS - 1 {
            let carry = self.limbs[k] >> 32;
            self.limbs[k] -= carry << 32;
            self.limbs[k + 1] += carry;
        }
        self.pending = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::RngStream;

    fn values(n: usize) -> Vec<f64> {
        let mut rng = RngStream::new(7, 0);
        (0..n)
            .map(|_| {
                let magnitude = 10f64.powf(rng.range(-20.0, 6.0));
                let sign = if rng.uniform() < 0.3 { -1.0 } else { 1.0 };
                sign * magnitude * rng.range(0.5, 1.5)
            })
            .collect()
    }

    #[test]
    fn any_order_and_grouping_gives_the_same_bits() {
        let xs = values(5000);
        let mut whole = ExactSum::default();
        xs.iter().for_each(|&x| whole.add(x));
        let mut reversed = ExactSum::default();
        xs.iter().rev().for_each(|&x| reversed.add(x));
        // Partial sums of uneven groups, merged in another order.
        let mut merged = ExactSum::default();
        for chunk in xs.chunks(37).rev() {
            let mut part = ExactSum::default();
            chunk.iter().for_each(|&x| part.add(x));
            merged.merge(&part);
        }
        let want = whole.value();
        assert_eq!(reversed.value().to_bits(), want.to_bits());
        assert_eq!(merged.value().to_bits(), want.to_bits());
        // And a plain f64 sum does depend on the order (the reason for all this).
        let forward: f64 = xs.iter().sum();
        let backward: f64 = xs.iter().rev().sum();
        assert_ne!(forward.to_bits(), backward.to_bits());
        assert!(
            (want - forward).abs() <= 1e-9 * forward.abs(),
            "{want} vs {forward}"
        );
    }

    #[test]
    fn exact_where_floats_lose_digits() {
        let mut s = ExactSum::default();
        for x in [1e16, 1.0, -1e16, 1.0] {
            s.add(x);
        }
        assert_eq!(s.value(), 2.0);
        let mut t = ExactSum::default();
        t.add(-0.75);
        t.add(0.25);
        assert_eq!(t.value(), -0.5);
        assert_eq!(ExactSum::default().value(), 0.0);
    }

    #[test]
    fn non_finite_and_huge_values_make_it_nan() {
        let mut s = ExactSum::default();
        s.add(1.0);
        s.add(f64::INFINITY);
        assert!(s.value().is_nan());
        let mut t = ExactSum::default();
        t.add(1e40);
        assert!(t.value().is_nan());
        let mut u = ExactSum::default();
        u.add(1e-90);
        assert_eq!(u.value(), 0.0, "below the range: dropped");
    }
}
