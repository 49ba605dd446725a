//! Mixing rules: how the coefficients of a contact between two materials are derived from
//! the two materials' own properties.
//!
//! Every rule here is symmetric in its two arguments *bitwise* (swapping `a` and `b` gives
//! the same `f64`), so a pair table built from them is exactly symmetric, and a material in
//! contact with itself keeps its own value exactly. The rules:
//!
//! | quantity                          | rule                                   |
//! |-----------------------------------|----------------------------------------|
//! | `kn`, `kt` (linear springs)        | harmonic mean 2 k_a k_b / (k_a + k_b)  |
//! | E* (Hertz)                         | 1 / ((1−ν_a²)/E_a + (1−ν_b²)/E_b)      |
//! | G* (Mindlin)                       | 1 / (2(2−ν_a)(1+ν_a)/E_a + same for b) |
//! | e, μ, μr, tangential damping ratio | arithmetic mean (a + b) / 2            |
//!
//! The arithmetic mean for restitution and friction is the simplest rule that keeps a
//! one-material scene exact; it is what LIGGGHTS users usually write by hand in their
//! `peratomtypepair` matrices. Scenes needing another rule can give the wall or the second
//! material the pair value directly.

/// Harmonic mean 2ab/(a+b) of two stiffnesses (N/m), the stiffness of the two springs in
/// series doubled, so that one material keeps its own value: `harmonic_mean(k, k) == k`
/// exactly. An infinite (rigid) side gives 2 × the other side.
pub fn harmonic_mean(a: f64, b: f64) -> f64 {
    if a == b {
        a
    } else if a.is_infinite() {
        2.0 * b
    } else if b.is_infinite() {
        2.0 * a
    } else {
        // a*b and a+b are commutative in IEEE arithmetic, so this is symmetric bitwise.
        2.0 * (a * b) / (a + b)
    }
}

/// Arithmetic mean (a+b)/2, used for restitution, friction, rolling friction and the
/// tangential damping ratio (dimensionless). Exact when `a == b`.
pub fn arithmetic_mean(a: f64, b: f64) -> f64 {
    if a == b {
        a
    } else {
        0.5 * (a + b)
    }
}

/// Effective Young's modulus E* = 1/((1−ν_a²)/E_a + (1−ν_b²)/E_b) (Pa) of a Hertz contact.
/// An infinite `young` models a rigid body (its term vanishes); two rigid sides give
/// E* = ∞, which the scene must prevent (a rigid material can only be a wall's).
pub fn effective_young(young_a: f64, poisson_a: f64, young_b: f64, poisson_b: f64) -> f64 {
    let ta = (1.0 - poisson_a * poisson_a) / young_a;
    let tb = (1.0 - poisson_b * poisson_b) / young_b;
    1.0 / (ta + tb)
}

/// Effective shear modulus G* = 1/(2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b) (Pa) of a
/// Mindlin contact (the form used by LIGGGHTS and EDEM). An infinite `young` models a
/// rigid body.
pub fn effective_shear(young_a: f64, poisson_a: f64, young_b: f64, poisson_b: f64) -> f64 {
    let ta = 2.0 * (2.0 - poisson_a) * (1.0 + poisson_a) / young_a;
    let tb = 2.0 * (2.0 - poisson_b) * (1.0 + poisson_b) / young_b;
    1.0 / (ta + tb)
}

/// β = ln e / sqrt(ln²e + π²) (dimensionless, ≤ 0; 0 for e = 1): the damping parameter of a
/// restitution coefficient `e` ∈ (0, 1]. For the linear oscillator, the damping ratio is
/// ζ = −β and gives exactly `e`. Uses [`portable_ln`], so β has the same bits on every
/// platform.
pub fn beta_from_restitution(e: f64) -> f64 {
    let l = portable_ln(e);
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Natural logarithm built from IEEE basic operations only, so that it gives the same bits
/// on every platform and libm (`f64::ln` calls the system libm, whose last bit differs
/// between implementations: that would break the determinism contract across nodes, since
/// β feeds every damped contact). Accurate to ~2 ulp for finite x > 0; 0, negative, NaN
/// and infinite inputs return the IEEE special values of `ln` (exact everywhere).
///
/// Method (fdlibm's): x = m 2^k with m ∈ [√½, √2), s = (m−1)/(m+1),
/// ln m = 2 atanh s = 2(s + s³/3 + … + s²³/23) (|s| ≤ 0.172, truncation < 1e-18),
/// ln x = k ln2_hi + (ln m + k ln2_lo).
pub fn portable_ln(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return x.ln();
    }
    // fdlibm's split of ln 2: the high part has 32 trailing zero bits, so k·LN2_HI is exact.
    let ln2_hi = f64::from_bits(0x3fe6_2e42_fee0_0000);
    let ln2_lo = f64::from_bits(0x3dea_39ef_3579_3c76);
    let mut bits = x.to_bits();
    let mut k: i64 = -1023;
    if bits >> 52 == 0 {
        // Subnormal: scale by 2^54 (exact).
        bits = (x * f64::from_bits((1023 + 54) << 52)).to_bits();
        k -= 54;
    }
    k += (bits >> 52) as i64;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        k += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = 1.0 / 23.0;
    for d in [21.0, 19.0, 17.0, 15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0] {
        p = p * s2 + 1.0 / d;
    }
    let ln_m = 2.0 * s + 2.0 * s * s2 * p;
    let kf = k as f64;
    kf * ln2_hi + (ln_m + kf * ln2_lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_are_symmetric_and_idempotent() {
        let vals = [1.0, 3.0, 7.0e5, 0.1, 2.0e-3, 1.0e10];
        for &a in &vals {
            assert_eq!(harmonic_mean(a, a), a);
            assert_eq!(arithmetic_mean(a, a), a);
            for &b in &vals {
                assert_eq!(harmonic_mean(a, b).to_bits(), harmonic_mean(b, a).to_bits());
                assert_eq!(
                    arithmetic_mean(a, b).to_bits(),
                    arithmetic_mean(b, a).to_bits()
                );
            }
        }
        // 2·1·3/(1+3) = 1.5
        assert_eq!(harmonic_mean(1.0, 3.0), 1.5);
        assert_eq!(harmonic_mean(f64::INFINITY, 5.0), 10.0);
    }

    #[test]
    fn effective_moduli_by_hand() {
        // E = 1e9, ν = 0.25 both: (1-0.0625)/1e9 · 2 = 1.875e-9 → E* = 5.333...e8.
        let e = effective_young(1.0e9, 0.25, 1.0e9, 0.25);
        assert!((e - 1.0e9 / 1.875).abs() < 1e-6 * e);
        // G*: 2·1.75·1.25/1e9 · 2 = 8.75e-9 → G* = 1.142857e8.
        let g = effective_shear(1.0e9, 0.25, 1.0e9, 0.25);
        assert!((g - 1.0e9 / 8.75).abs() < 1e-6 * g);
        // Rigid partner: E* = E/(1-ν²).
        let r = effective_young(7.0e10, 0.33, f64::INFINITY, 0.3);
        assert!((r - 7.0e10 / (1.0 - 0.33 * 0.33)).abs() < 1e-9 * r);
    }

    #[test]
    fn portable_ln_matches_libm() {
        use std::f64::consts::{FRAC_1_SQRT_2, SQRT_2};
        let mut x = 1.0e-310;
        while x < 1.0e300 {
            for f in [1.0, 1.234_567, FRAC_1_SQRT_2, SQRT_2, 1.999_999] {
                let v = x * f;
                let (a, b) = (portable_ln(v), v.ln());
                assert!(
                    (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1e-300),
                    "{v}: {a} vs {b}"
                );
            }
            x *= 3.7;
        }
        for e in [0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 0.999_999] {
            let (a, b) = (portable_ln(e), e.ln());
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs(),
                "{e}: {a} vs {b}"
            );
        }
        assert_eq!(portable_ln(1.0), 0.0);
        assert_eq!(portable_ln(0.0), f64::NEG_INFINITY);
        assert!(portable_ln(-1.0).is_nan());
    }

    #[test]
    fn beta_limits() {
        assert_eq!(beta_from_restitution(1.0), 0.0);
        let b = beta_from_restitution(0.5);
        // ln 0.5 = -0.693147; sqrt(0.480453 + 9.869604) = 3.217151 → β = -0.2154538.
        assert!((b + 0.215_453_8).abs() < 1e-7, "{b}");
    }
}
