//! CPU-feature dispatch of the step's hot part (contact forces and integration).
//!
//! The same source is compiled twice: for the baseline x86-64 instruction set and with AVX2
//! enabled, and the widest one the CPU supports is picked at run time, so a portable binary
//! still uses the machine's vector units. Neither path lets the compiler fuse `a*b+c` into
//! FMA or reassociate (Rust never does either on its own, and FMA is not enabled), so both
//! give the same bits — which keeps the determinism contract across nodes with different
//! CPUs. `GRAINFLOW_KERNEL=generic` forces the baseline path (tests compare the two).

use std::sync::OnceLock;

use super::contacts::ContactSummary;
use super::report::Observation;
use super::{Block, BlockError};
use crate::physics::ContactLaw;

/// The instruction-set variant the kernel runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelPath {
    /// Baseline instructions.
    Generic,
    /// AVX2 enabled (x86-64 only).
    Avx2,
}

/// The variant chosen for this process (once: the CPU and `GRAINFLOW_KERNEL`).
pub fn kernel_path() -> KernelPath {
    static PATH: OnceLock<KernelPath> = OnceLock::new();
    *PATH.get_or_init(|| {
        if std::env::var("GRAINFLOW_KERNEL").is_ok_and(|v| v == "generic") {
            return KernelPath::Generic;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return KernelPath::Avx2;
        }
        KernelPath::Generic
    })
}

#[inline(always)]
fn body<L: ContactLaw>(
    block: &mut Block<L>,
    step: u64,
) -> Result<(ContactSummary, Option<Observation>), BlockError> {
    let contact = block.compute_forces(step)?;
    let report = block.integrate(step, contact)?;
    Ok((contact, report))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn body_avx2<L: ContactLaw>(
    block: &mut Block<L>,
    step: u64,
) -> Result<(ContactSummary, Option<Observation>), BlockError> {
    body(block, step)
}

/// Computes the contact forces of step `step` and integrates, with the chosen variant.
pub(crate) fn forces_and_integrate<L: ContactLaw>(
    block: &mut Block<L>,
    step: u64,
) -> Result<Option<Observation>, BlockError> {
    #[cfg(target_arch = "x86_64")]
    if kernel_path() == KernelPath::Avx2 {
        // SAFETY: AVX2 support was detected at run time.
        return unsafe { body_avx2(block, step) }.map(|r| r.1);
    }
    body(block, step).map(|r| r.1)
}
