//! Tangential sub-models (slot 4): [`NoTangential`], the linear [`CundallStrack`] history
//! spring and the Hertzian [`Mindlin`] (no-slip) history spring.
//!
//! Both springs share [`history_spring`], a line-by-line transcription of LAMMPS'
//! `pair_gran_hooke_history.cpp` (shear history, projection, damping, Coulomb rescaling),
//! so that a Hooke run compares with LAMMPS to many digits. The history ξ (m) is the
//! accumulated tangential displacement; the force kernel resets it to zero when a contact
//! ends (δ ≤ 0), the law never does.
mod cundall_strack;
mod mindlin;
mod none;

use glam::DVec3;

pub use cundall_strack::{CundallStrack, CundallStrackCoeffs};
pub use mindlin::{Mindlin, MindlinCoeffs};
pub use none::NoTangential;

/// One step of the tangential history spring, LAMMPS `gran/hooke/history` order:
///
/// 1. ξ += v_slip dt;
/// 2. |ξ| is taken (before projection, as LAMMPS' `shrmag`);
/// 3. ξ −= (ξ·n) n (projection onto the current tangent plane);
/// 4. Ft = −(kt ξ + ct v_slip);
/// 5. if |Ft| > `limit` (= μ|Fn|): if |ξ| ≠ 0, ξ = (limit/|Ft|)(ξ + ct v_slip/kt) − ct v_slip/kt
///    and Ft is scaled to `limit`; else Ft = 0.
///
/// `kt` (N/m) is the tangential stiffness, `ct` (kg/s) the tangential damping coefficient
/// (LAMMPS' `meff*gammat`), `limit` (N) the Coulomb limit, `dt` (s) the step; returns the
/// force on `i` (N). A `kt` of 0 (Mindlin at δ = 0) skips the ct/kt correction rather than
/// dividing by zero.
#[inline(always)]
pub fn history_spring(
    xi: &mut DVec3,
    v_slip: DVec3,
    n: DVec3,
    kt: f64,
    ct: f64,
    limit: f64,
    dt: f64,
) -> DVec3 {
    *xi += v_slip * dt;
    // |ξ| is only needed (for a zero test) when sliding: compare squares, no square root.
    let shr2 = xi.length_squared();
    let rsht = xi.dot(n);
    *xi -= n * rsht;
    let ft = -(*xi * kt + v_slip * ct);
    let fs2 = ft.length_squared();
    if fs2 > limit * limit {
        if shr2 != 0.0 {
            let ratio = limit / fs2.sqrt();
            let d = if kt > 0.0 {
                v_slip * ct / kt
            } else {
                DVec3::ZERO
            };
            *xi = (*xi + d) * ratio - d;
            ft * ratio
        } else {
            DVec3::ZERO
        }
    } else {
        ft
    }
}
