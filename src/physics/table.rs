//! Per-material-pair coefficient tables, built once per run from the scene's materials.
//!
//! A [`PairTable`] holds, for every ordered pair of materials (mi, mj), the mixed
//! coefficients of each of the five sub-models, at index `mi * n + mj`. Every mixing rule is
//! symmetric bitwise, so entry (mi, mj) equals entry (mj, mi); storing both orders spares the
//! kernel a min/max per contact. Wall materials are ordinary entries of the same list.

use std::fmt;
use std::marker::PhantomData;

use super::cohesion::NoCohesion;
use super::spec::MaterialProps;
use super::submodel::{Cohesion, Damping, Normal, Rolling, Tangential};

/// The mixed coefficients of the five sub-models for one material pair.
pub struct PairCoeffs<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> {
    /// Normal spring coefficients.
    pub normal: N::Coeffs,
    /// Normal damping coefficients.
    pub damping: D::Coeffs,
    /// Tangential coefficients (`()` when absent).
    pub tangential: T::Coeffs,
    /// Rolling coefficients (`()` when absent).
    pub rolling: R::Coeffs,
    /// Cohesion coefficients (`()` when absent).
    pub cohesion: C::Coeffs,
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> PairCoeffs<N, D, T, R, C> {
    /// Mixes the coefficients of materials `a` and `b`.
    pub fn mix(a: &MaterialProps, b: &MaterialProps) -> Self {
        PairCoeffs {
            normal: N::mix(a, b),
            damping: D::mix(a, b),
            tangential: T::mix(a, b),
            rolling: R::mix(a, b),
            cohesion: C::mix(a, b),
        }
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Clone
    for PairCoeffs<N, D, T, R, C>
{
    fn clone(&self) -> Self {
        *self
    }
}
impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Copy
    for PairCoeffs<N, D, T, R, C>
{
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> PartialEq
    for PairCoeffs<N, D, T, R, C>
{
    fn eq(&self, o: &Self) -> bool {
        self.normal == o.normal
            && self.damping == o.damping
            && self.tangential == o.tangential
            && self.rolling == o.rolling
            && self.cohesion == o.cohesion
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> fmt::Debug
    for PairCoeffs<N, D, T, R, C>
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PairCoeffs")
            .field("normal", &self.normal)
            .field("damping", &self.damping)
            .field("tangential", &self.tangential)
            .field("rolling", &self.rolling)
            .field("cohesion", &self.cohesion)
            .finish()
    }
}

/// Zero-sized marker of the five sub-model types (`fn()` so it is `Send + Sync` whatever
/// they are).
pub(super) type Models<N, D, T, R, C> = PhantomData<fn() -> (N, D, T, R, C)>;

/// Mixed coefficients for every ordered material pair, row-major (`mi * n + mj`).
pub struct PairTable<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion = NoCohesion> {
    n: usize,
    entries: Vec<PairCoeffs<N, D, T, R, C>>,
    _models: Models<N, D, T, R, C>,
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> PairTable<N, D, T, R, C> {
    /// Builds the table from the scene's materials (particle and wall materials alike).
    ///
    /// Values are not validated here (the scene parser does that); at most `u16::MAX + 1`
    /// materials are addressable by the kernel's `u16` indices.
    pub fn new(materials: &[MaterialProps]) -> Self {
        let n = materials.len();
        let mut entries = Vec::with_capacity(n * n);
        for a in materials {
            for b in materials {
                entries.push(PairCoeffs::mix(a, b));
            }
        }
        PairTable {
            n,
            entries,
            _models: PhantomData,
        }
    }

    /// Number of materials.
    pub fn materials(&self) -> usize {
        self.n
    }

    /// The coefficients of the pair (`mi`, `mj`). Panics if either index is out of range.
    #[inline(always)]
    pub fn get(&self, mi: u16, mj: u16) -> &PairCoeffs<N, D, T, R, C> {
        let (mi, mj) = (mi as usize, mj as usize);
        assert!(mi < self.n && mj < self.n, "material index out of range");
        &self.entries[mi * self.n + mj]
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Clone
    for PairTable<N, D, T, R, C>
{
    fn clone(&self) -> Self {
        PairTable {
            n: self.n,
            entries: self.entries.clone(),
            _models: PhantomData,
        }
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> fmt::Debug
    for PairTable<N, D, T, R, C>
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PairTable")
            .field("n", &self.n)
            .field("entries", &self.entries)
            .finish()
    }
}
