//! Particle radii: a constant or a size distribution (`uniform`, truncated `normal`,
//! `discrete`), drawn from the counter-based generator so that particle `k` of a source gets
//! the same radius whatever else changes.

use crate::rng::CounterRng;
use crate::scene::raw::Field;
use crate::scene::SceneError;

/// Draws per particle reserved for the rejection sampling of the truncated normal.
const NORMAL_TRIES: u64 = 1 << 14;

/// A radius specification (m): the scene model's [`RadiusSpec`].
pub(crate) use crate::scene::model::RadiusSpec as Radius;

impl Radius {
    /// Reads `radius = number` or `radius = { distribution = …, … }`.
    pub(crate) fn parse(f: &Field<'_>) -> Result<Radius, SceneError> {
        if !f.is_table() {
            return Ok(Radius::Const(f.f64_where(|v| v > 0.0, "must be > 0 (m)")?));
        }
        let t = f.table()?;
        t.check_keys(&[
            "distribution",
            "min",
            "max",
            "mean",
            "std",
            "values",
            "weights",
        ])?;
        let kind = t
            .req(
                "distribution",
                ": \"uniform\" (min, max), \"normal\" (mean, std, min, max) or \"discrete\" (values, weights)",
            )?
            .choice(&["uniform", "normal", "discrete"])?;
        match kind {
            "uniform" => {
                t.check_keys(&["distribution", "min", "max"])?;
                let min = t.num("min", None, |v| v > 0.0, "must be > 0 (m)")?;
                let max = t.num("max", None, |v| v >= min, &format!("must be ≥ min = {min}"))?;
                Ok(Radius::Uniform { min, max })
            }
            "normal" => {
                t.check_keys(&["distribution", "mean", "std", "min", "max"])?;
                let mean = t.num("mean", None, |v| v > 0.0, "must be > 0 (m)")?;
                let std = t.num("std", None, |v| v >= 0.0, "must be ≥ 0 (m)")?;
                let min = match t.get("min") {
                    Some(m) => m.f64_where(|v| v > 0.0, "must be > 0 (m)")?,
                    None if mean - 3.0 * std > 0.0 => mean - 3.0 * std,
                    None => {
                        return Err(t.rule(format!(
                        "min defaults to mean − 3 std = {}, which is not a radius: give min > 0",
                        mean - 3.0 * std
                    )))
                    }
                };
                let max = t.num(
                    "max",
                    Some(mean + 3.0 * std),
                    |v| v >= min,
                    &format!("must be ≥ min = {min}"),
                )?;
                let kept = if std > 0.0 {
                    normal_cdf((max - mean) / std) - normal_cdf((min - mean) / std)
                } else if (min..=max).contains(&mean) {
                    1.0
                } else {
                    0.0
                };
                if kept < 0.01 {
                    return Err(t.rule(format!(
                        "the truncation [min, max] = [{min}, {max}] keeps {:.2}% of a normal({mean}, {std}): \
                         widen it around the mean (at least 1% is needed)",
                        kept * 100.0
                    )));
                }
                Ok(Radius::Normal {
                    mean,
                    std,
                    min,
                    max,
                })
            }
            _ => {
                t.check_keys(&["distribution", "values", "weights"])?;
                let vf = t.req("values", ": the possible radii in m")?;
                let values = vf
                    .array()?
                    .iter()
                    .map(|v| v.f64_where(|x| x > 0.0, "must be > 0 (m)"))
                    .collect::<Result<Vec<_>, _>>()?;
                if values.is_empty() {
                    return Err(vf.invalid("must hold at least one radius"));
                }
                let weights = match t.get("weights") {
                    Some(wf) => {
                        let w = wf
                            .array()?
                            .iter()
                            .map(|v| v.f64_where(|x| x >= 0.0, "must be ≥ 0"))
                            .collect::<Result<Vec<_>, _>>()?;
                        if w.len() != values.len() {
                            return Err(wf.invalid(format!(
                                "has {} weights for {} values: give one weight per value",
                                w.len(),
                                values.len()
                            )));
                        }
                        if w.iter().sum::<f64>() <= 0.0 {
                            return Err(wf.invalid("must not all be zero"));
                        }
                        w
                    }
                    None => vec![1.0; values.len()],
                };
                let cum = weights
                    .iter()
                    .scan(0.0, |acc, w| {
                        *acc += w;
                        Some(*acc)
                    })
                    .collect();
                Ok(Radius::Discrete { values, cum })
            }
        }
    }

    /// The largest radius this can produce (m).
    pub(crate) fn max(&self) -> f64 {
        match self {
            Radius::Const(r) => *r,
            Radius::Uniform { max, .. } | Radius::Normal { max, .. } => *max,
            Radius::Discrete { values, .. } => values.iter().copied().fold(0.0, f64::max),
        }
    }

    /// The smallest radius this can produce (m).
    pub(crate) fn min(&self) -> f64 {
        match self {
            Radius::Const(r) => *r,
            Radius::Uniform { min, .. } | Radius::Normal { min, .. } => *min,
            Radius::Discrete { values, .. } => values.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }

    /// The mean cube of the radius, E[r³] (m³): a sphere's mean volume over 4π/3.
    pub(crate) fn mean_cube(&self) -> f64 {
        match self {
            Radius::Const(r) => r * r * r,
            Radius::Uniform { min, max } if max > min => {
                (max.powi(4) - min.powi(4)) / (4.0 * (max - min))
            }
            Radius::Uniform { min, .. } => min * min * min,
            Radius::Normal { mean, std, .. } if *std == 0.0 => mean * mean * mean,
            Radius::Normal {
                mean,
                std,
                min,
                max,
            } => {
                // Simpson's rule on the truncated density, far finer than its curvature.
                let n = 2000;
                let h = (max - min) / n as f64;
                let (mut weight, mut moment) = (0.0, 0.0);
                for i in 0..=n {
                    let r = min + h * i as f64;
                    let c = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    let density = (-0.5 * ((r - mean) / std).powi(2)).exp();
                    weight += c * density;
                    moment += c * density * r * r * r;
                }
                moment / weight
            }
            Radius::Discrete { values, cum } => {
                let mut previous = 0.0;
                let mut moment = 0.0;
                for (v, &c) in values.iter().zip(cum) {
                    moment += (c - previous) * v * v * v;
                    previous = c;
                }
                moment / previous
            }
        }
    }

    /// The radius of particle `k` (m), from `rng`.
    pub(crate) fn draw(&self, rng: &CounterRng, k: u64) -> f64 {
        match self {
            Radius::Const(r) => *r,
            Radius::Uniform { min, max } => (min + (max - min) * rng.f64_at(k)).min(*max),
            Radius::Normal {
                mean,
                std,
                min,
                max,
            } => {
                let base = k.wrapping_mul(2 * NORMAL_TRIES);
                for t in 0..NORMAL_TRIES {
                    let u1 = 1.0 - rng.f64_at(base.wrapping_add(2 * t)); // (0, 1]
                    let u2 = rng.f64_at(base.wrapping_add(2 * t + 1));
                    let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                    let r = mean + std * z;
                    if (*min..=*max).contains(&r) {
                        return r;
                    }
                }
                // Unreachable in practice: parsing ensures ≥ 1% acceptance, so failing
                // 16384 times has probability below 1e-70.
                mean.clamp(*min, *max)
            }
            Radius::Discrete { values, cum } => {
                let total = cum.last().copied().unwrap_or(1.0);
                let u = rng.f64_at(k) * total;
                let i = cum.partition_point(|&c| c <= u).min(values.len() - 1);
                values[i]
            }
        }
    }
}

/// Standard normal CDF via erf (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7), enough to
/// decide whether a truncation keeps a sensible share of the draws.
fn normal_cdf(x: f64) -> f64 {
    let z = x / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    let erf = if z < 0.0 { -erf } else { erf };
    0.5 * (1.0 + erf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdf_is_sane() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-6);
        assert!((normal_cdf(1.96) - 0.975).abs() < 1e-3);
        assert!((normal_cdf(-1.96) - 0.025).abs() < 1e-3);
    }

    #[test]
    fn draws_stay_in_bounds() {
        let rng = CounterRng::new(3, 9);
        let n = Radius::Normal {
            mean: 1e-3,
            std: 5e-4,
            min: 8e-4,
            max: 1.1e-3,
        };
        let d = Radius::Discrete {
            values: vec![1e-3, 2e-3],
            cum: vec![1.0, 4.0],
        };
        let mut big = 0;
        for k in 0..10_000 {
            let r = n.draw(&rng, k);
            assert!((8e-4..=1.1e-3).contains(&r));
            if d.draw(&rng, k) == 2e-3 {
                big += 1;
            }
        }
        assert!((7_300..7_700).contains(&big), "{big}");
    }

    /// E[r³] of every kind against the mean of 2 000 000 of its own draws (the sampler and
    /// the integral are independent code): within 0.5 %, 3.7 standard errors of the most
    /// spread one (the discrete, its r³ varying by 1.9 × its mean).
    #[test]
    fn mean_cube_is_the_draws_mean() {
        let rng = CounterRng::new(5, 11);
        let kinds = [
            Radius::Const(1e-3),
            Radius::Uniform {
                min: 3e-4,
                max: 5e-4,
            },
            Radius::Normal {
                mean: 1e-3,
                std: 3e-4,
                min: 4e-4,
                max: 1.3e-3,
            },
            Radius::Discrete {
                values: vec![1e-3, 2e-3, 5e-4],
                cum: vec![1.0, 1.5, 4.0],
            },
        ];
        let n = 2_000_000;
        for kind in &kinds {
            let drawn = (0..n).map(|k| kind.draw(&rng, k).powi(3)).sum::<f64>() / n as f64;
            let want = kind.mean_cube();
            assert!(
                (drawn / want - 1.0).abs() < 5e-3,
                "{kind:?}: draws {drawn:e}, mean_cube {want:e}"
            );
        }
    }
}
