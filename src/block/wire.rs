//! The wire format of halo messages between blocks on different workers.
//!
//! The hot part — ghost velocities and angular velocities every step — is laid out
//! as contiguous little-endian arrays (a byte copy of the in-memory arrays on little-endian
//! hosts), never through a general serialiser. The rare part — hand-offs and their contact
//! histories — goes through bincode. Decoding untrusted bytes never panics: every count is
//! checked against the bytes left before anything is allocated.
//!
//! Layout: `u32 blob_len, blob (bincode: arrivals, pair and wall histories)`, then
//! `u8 tag` (0 = update, 1 = full set), then for a full set `u32 n, id[n] u64, radius[n] f64,
//! inv_mass[n] f64, material[n] u16, x[n] f64×3` and for both `u32 n, v[n] f64×3,
//! u32 m, omega[m] f64×3` (m is 0 or n; an update carries no positions, see
//! [`GhostPayload::Update`]), then the probe, `f64 speed, f64 overlap_ratio`.

use glam::DVec3;
use serde::{de::DeserializeOwned, Serialize};

use super::clock::Probe;
use super::{GhostPayload, GhostSet, HaloMsg, PairHistory, WallHistory};
use crate::particles::ParticleState;

#[cfg(target_endian = "big")]
compile_error!("the halo wire format is little-endian; big-endian hosts are not supported");

/// Why bytes are not a halo message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The bytes end before the message does.
    #[error("halo message truncated: needed {needed} more bytes at offset {at}")]
    Truncated {
        /// Offset where reading stopped.
        at: usize,
        /// Bytes missing.
        needed: usize,
    },
    /// An unknown payload tag.
    #[error("halo message: unknown ghost payload tag {0}")]
    BadTag(u8),
    /// The angular velocities are neither absent nor one per ghost.
    #[error("halo message: {omega} angular velocities for {n} ghosts")]
    BadOmega {
        /// Ghost count.
        n: usize,
        /// Angular velocity count.
        omega: usize,
    },
    /// The hand-off part does not decode.
    #[error("halo message: bad hand-off data: {0}")]
    HandOff(String),
    /// Bytes are left after the message.
    #[error("halo message: {0} trailing bytes")]
    Trailing(usize),
}

/// The hand-off part, serialised with bincode.
type HandOff<H> = (Vec<ParticleState>, Vec<PairHistory<H>>, Vec<WallHistory<H>>);

fn put_u32(out: &mut Vec<u8>, v: usize) {
    out.extend_from_slice(&(v as u32).to_le_bytes());
}

fn put<T: bytemuck::Pod>(out: &mut Vec<u8>, values: &[T]) {
    out.extend_from_slice(bytemuck::cast_slice(values));
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], WireError> {
        let left = self.bytes.len() - self.at;
        if n > left {
            return Err(WireError::Truncated {
                at: self.at,
                needed: n - left,
            });
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, WireError> {
        Ok(self.take(1)?[0])
    }

    fn u32(&mut self) -> Result<usize, WireError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    }

    /// `n` values of `T`, copied out (the bytes need not be aligned). The length is checked
    /// against the bytes left before allocating.
    fn array<T: bytemuck::Pod>(&mut self, n: usize) -> Result<Vec<T>, WireError> {
        let size = std::mem::size_of::<T>();
        let len = n.checked_mul(size).ok_or(WireError::Truncated {
            at: self.at,
            needed: usize::MAX,
        })?;
        let bytes = self.take(len)?;
        Ok(bytemuck::pod_collect_to_vec(bytes))
    }
}

impl<H: Serialize + DeserializeOwned> HaloMsg<H> {
    /// Appends the message's wire form to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        if self.arrivals.is_empty() && self.pair_history.is_empty() && self.wall_history.is_empty()
        {
            put_u32(out, 0);
        } else {
            let handoff = (&self.arrivals, &self.pair_history, &self.wall_history);
            // Encoding plain data into a Vec cannot fail.
            let blob = bincode::serde::encode_to_vec(handoff, bincode::config::standard())
                .unwrap_or_default();
            put_u32(out, blob.len());
            out.extend_from_slice(&blob);
        }
        let (v, omega) = match &self.ghosts {
            GhostPayload::Full(set) => {
                out.push(1);
                put_u32(out, set.id.len());
                put(out, &set.id);
                put(out, &set.radius);
                put(out, &set.inv_mass);
                put(out, &set.material);
                put(out, &set.x);
                (&set.v, &set.omega)
            }
            GhostPayload::Update { v, omega } => {
                out.push(0);
                (v, omega)
            }
        };
        put_u32(out, v.len());
        put(out, v);
        put_u32(out, omega.len());
        put(out, omega);
        put(out, &[self.probe.speed, self.probe.overlap_ratio]);
    }

    /// Decodes a message written by [`HaloMsg::encode`]; malformed bytes give an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader { bytes, at: 0 };
        let blob_len = r.u32()?;
        let (arrivals, pair_history, wall_history) = if blob_len == 0 {
            (Vec::new(), Vec::new(), Vec::new())
        } else {
            let blob = r.take(blob_len)?;
            let config = bincode::config::standard().with_limit::<{ 1 << 30 }>();
            let (h, used): (HandOff<H>, usize) = bincode::serde::decode_from_slice(blob, config)
                .map_err(|e| WireError::HandOff(e.to_string()))?;
            if used != blob.len() {
                return Err(WireError::HandOff(format!(
                    "{} bytes unused",
                    blob.len() - used
                )));
            }
            h
        };
        let tag = r.u8()?;
        let full = match tag {
            0 => None,
            1 => {
                let n = r.u32()?;
                let id = r.array::<u64>(n)?;
                let radius = r.array::<f64>(n)?;
                let inv_mass = r.array::<f64>(n)?;
                let material = r.array::<u16>(n)?;
                let x = r.array::<DVec3>(n)?;
                Some((id, radius, inv_mass, material, x))
            }
            t => return Err(WireError::BadTag(t)),
        };
        let n = r.u32()?;
        let v = r.array::<DVec3>(n)?;
        let m = r.u32()?;
        if m != 0 && m != n {
            return Err(WireError::BadOmega { n, omega: m });
        }
        let omega = r.array::<DVec3>(m)?;
        let probe = r.array::<f64>(2)?;
        let probe = Probe {
            speed: probe[0],
            overlap_ratio: probe[1],
        };
        if r.at != bytes.len() {
            return Err(WireError::Trailing(bytes.len() - r.at));
        }
        let ghosts = match full {
            None => GhostPayload::Update { v, omega },
            Some((id, radius, inv_mass, material, x)) => {
                if id.len() != n {
                    return Err(WireError::BadOmega { n, omega: id.len() });
                }
                GhostPayload::Full(GhostSet {
                    id,
                    radius,
                    inv_mass,
                    material,
                    x,
                    v,
                    omega,
                })
            }
        };
        Ok(HaloMsg {
            arrivals,
            pair_history,
            wall_history,
            ghosts,
            probe,
        })
    }
}

/// Blocks on different workers exchange halos through the runtime's halo frames.
impl<H> grainflow_runtime::dist::WireMessage for HaloMsg<H>
where
    H: Serialize + DeserializeOwned + Send + 'static,
{
    fn encode(&self, out: &mut Vec<u8>) {
        HaloMsg::encode(self, out);
    }

    fn decode(bytes: &[u8]) -> Result<Self, grainflow_runtime::dist::WireError> {
        HaloMsg::decode(bytes)
            .map_err(|e| grainflow_runtime::dist::WireError::Invalid(format!("halo message: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = DVec3> {
        (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(a, b, c)| DVec3::new(a, b, c))
    }

    fn message() -> impl Strategy<Value = HaloMsg<[f64; 3]>> {
        (
            prop::collection::vec(
                (any::<u64>(), vec3(), vec3(), any::<f64>(), any::<u16>()),
                0..4,
            ),
            prop::collection::vec((any::<u64>(), any::<u64>(), any::<[f64; 3]>()), 0..4),
            0usize..40,
            any::<bool>(),
            any::<bool>(),
        )
            .prop_map(|(arr, hist, n, full, rot)| {
                let x: Vec<DVec3> = (0..n).map(|i| DVec3::splat(i as f64 * 0.1)).collect();
                let v: Vec<DVec3> = (0..n).map(|i| DVec3::new(-(i as f64), 1.0, 2.0)).collect();
                let omega = if rot { x.clone() } else { Vec::new() };
                let ghosts = if full {
                    GhostPayload::Full(GhostSet {
                        id: (0..n as u64).collect(),
                        radius: vec![1e-3; n],
                        inv_mass: vec![3.0; n],
                        material: vec![2; n],
                        x,
                        v,
                        omega,
                    })
                } else {
                    GhostPayload::Update { v, omega }
                };
                HaloMsg {
                    arrivals: arr
                        .into_iter()
                        .map(|(id, x, v, r, m)| ParticleState {
                            id,
                            x,
                            v,
                            omega: v,
                            radius: r,
                            inv_mass: r,
                            inv_inertia: r,
                            material: m,
                            x_exch: x,
                        })
                        .collect(),
                    pair_history: hist
                        .into_iter()
                        .map(|(lo, hi, history)| PairHistory { lo, hi, history })
                        .collect(),
                    wall_history: Vec::new(),
                    ghosts,
                    probe: Probe {
                        speed: n as f64 * 0.25,
                        overlap_ratio: 1e-3,
                    },
                }
            })
    }

    fn same_bits(a: &HaloMsg<[f64; 3]>, b: &HaloMsg<[f64; 3]>) -> bool {
        // Compare through the encoding (NaN != NaN, but bits must match).
        let (mut ea, mut eb) = (Vec::new(), Vec::new());
        a.encode(&mut ea);
        b.encode(&mut eb);
        ea == eb
    }

    proptest! {
        #[test]
        fn round_trip_keeps_every_bit(m in message()) {
            let mut bytes = Vec::new();
            m.encode(&mut bytes);
            let back = HaloMsg::<[f64; 3]>::decode(&bytes).expect("decodes");
            prop_assert!(same_bits(&m, &back));
            prop_assert_eq!(back.arrivals.len(), m.arrivals.len());
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = HaloMsg::<[f64; 3]>::decode(&bytes);
        }

        #[test]
        fn truncated_messages_are_errors(m in message(), cut in 0usize..1000) {
            let mut bytes = Vec::new();
            m.encode(&mut bytes);
            let cut = cut % bytes.len().max(1);
            prop_assert!(HaloMsg::<[f64; 3]>::decode(&bytes[..cut]).is_err());
        }
    }

    #[test]
    fn huge_counts_fail_before_allocating() {
        let mut bytes = vec![0, 0, 0, 0, 0];
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            HaloMsg::<[f64; 3]>::decode(&bytes),
            Err(WireError::Truncated { .. })
        ));
    }
}
