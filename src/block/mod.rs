//! The block actor: one box of the fixed block grid, owning the particles whose centres it
//! holds and exchanging ghosts and hand-offs with its up-to-26 neighbours every step.
//!
//! One step `n` of a block, in a fixed order (the order of operations is part of the
//! determinism contract):
//! 1. [`layout`]: apply the neighbours' messages (arrivals, ghost sets or ghost updates),
//!    then [`inlet`]: let in the inlets' spheres due at this step;
//! 2. [`rebuild`]: rebuild the Verlet lists if the layout changed or some particle moved more
//!    than skin/2 since the last build, carrying contact histories over by global ids;
//! 3. [`contacts`]: compute every pair force once, canonically oriented, and add it into both
//!    particles in id order (so each particle's forces are summed in ascending partner-id
//!    order), then the wall forces in face order;
//! 4. [`integrate`]: finish v(n), report, then kick and drift to x(n+1), v(n+½);
//! 5. [`exchange`]: remove the particles that entered a sink, hand off those that left,
//!    select ghosts, and produce the messages for step n+1.
//!
//! Nothing here reads a clock or knows which thread or process runs it.

pub mod clock;
pub mod contacts;
pub mod error;
pub mod exchange;
pub mod grid;
pub mod halo;
pub mod inlet;
pub mod integrate;
pub mod kernel;
pub mod layout;
pub mod rebuild;
pub mod report;
pub mod wire;

use std::path::PathBuf;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use grainflow_runtime::{Actor, ActorId, Inbox, Outbox, StepOutput};

use crate::neighbour::PairList;
use crate::particles::{ParticleState, Particles};
use crate::physics::ContactLaw;
use crate::walls::WallFace;

pub use clock::{AdaptiveRule, Clock, Probe, StepRule};
pub use error::BlockError;
pub use grid::{BlockGrid, Region};
pub use halo::{GhostPayload, GhostSet, HaloMsg, PairHistory, WallHistory};
use report::Observation;
pub use report::{BlockFrame, BlockReport, BlockStats, EnergySums, RegionSums};

/// Settings shared by every block of a run (identical in all of them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockParams {
    /// The block grid.
    pub grid: BlockGrid,
    /// Time step (s); an adaptive run's first step.
    pub dt: f64,
    /// Fixed or adaptive steps.
    pub step_rule: StepRule,
    /// Time integration scheme.
    pub integrator: crate::scene::Integrator,
    /// Critical time step (s), for messages.
    pub dt_critical: f64,
    /// Gravity (m/s²).
    pub gravity: DVec3,
    /// Verlet skin (m).
    pub skin: f64,
    /// Largest particle radius of the scene (m).
    pub max_radius: f64,
    /// Halo width: 2 × largest radius + skin (m).
    pub halo: f64,
    /// Index of the last actor step (fixed steps; an upper bound with adaptive ones): it
    /// only completes v(N), without drifting.
    pub last_step: u64,
    /// Report statistics every this many time steps (0 = never; the last step always
    /// reports).
    pub stats_every: u64,
    /// Write a VTK piece every this many time steps, and at the last step (0 = never).
    pub frame_every: u64,
    /// Output directory the pieces go to (`frames/` inside it); `None` writes none.
    pub frame_dir: Option<PathBuf>,
    /// Stop when an overlap exceeds this fraction of the smaller radius.
    pub max_overlap_ratio: f64,
    /// Check neighbour lists against brute force every step.
    pub check_lists: bool,
    /// Wall faces.
    pub walls: Vec<WallFace>,
    /// The fastest any point of a face's geometry moves (m/s; see [`WallFace::travel`]):
    /// how fast the walls can outdate a neighbour list.
    pub wall_speed: f64,
    /// Reference point of the gravitational potential energy (the domain corner lowest
    /// along gravity), m.
    pub potential_origin: DVec3,
    /// The regions whose owned particles each statistics report counts and weighs
    /// (`[[output.regions]]`, in file order).
    pub regions: Vec<crate::scene::RegionSpec>,
    /// The sinks (`[[sinks]]`, in file order): an owned particle whose centre lies in one
    /// after the drift of a step leaves the run at that step's exchange.
    pub sinks: Vec<crate::scene::RegionSpec>,
    /// The inlets (`[[inlets]]`, in file order): each block lets in the spheres of their
    /// batches whose centres it owns (see [`inlet`]).
    pub inlets: Vec<crate::scene::InletSpec>,
    /// The run's seed, from which every block draws the same batches.
    pub seed: u64,
    /// Id of the first sphere an inlet may add (the initial spheres have the ids below);
    /// sphere j of batch b of inlet i gets `first_inserted_id + (b · inlets + i) · stride
    /// + j`, `stride` being the largest batch ([`BlockParams::inlet_id_stride`]).
    pub first_inserted_id: u64,
    /// The largest batch of any inlet.
    pub inlet_id_stride: u64,
}

impl BlockParams {
    /// Whether time step `n` reports statistics (`last`: it is the run's last).
    fn wants_stats(&self, n: u64, last: bool) -> bool {
        last || (self.stats_every > 0 && n % self.stats_every == 0)
    }

    /// Whether time step `n` writes a VTK piece.
    fn wants_frame(&self, n: u64, last: bool) -> bool {
        self.frame_every > 0 && self.frame_dir.is_some() && (n % self.frame_every == 0 || last)
    }
}

/// A ghost section: the ghosts received from one neighbour, at `start..start + len` of the
/// ghost part of the particle arrays (offsets relative to `n_owned`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GhostSection {
    /// Sending neighbour.
    pub from: u32,
    /// First ghost (relative to the first ghost).
    pub start: u32,
    /// Number of ghosts.
    pub len: u32,
}

/// The owned particles a block sends as ghosts to one neighbour.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SendList {
    /// Receiving neighbour.
    pub to: u32,
    /// Owned indices, in send order.
    pub index: Vec<u32>,
    /// Global ids of the set last sent as full (to tell whether it changed).
    pub ids: Vec<u64>,
}

/// Contact histories waiting for the next list rebuild, keyed by global ids.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct CarriedHistory<L: ContactLaw> {
    /// Pair histories.
    pub pairs: Vec<PairHistory<L::History>>,
    /// Wall histories.
    pub walls: Vec<WallHistory<L::History>>,
}

impl<L: ContactLaw> Default for CarriedHistory<L> {
    fn default() -> Self {
        CarriedHistory {
            pairs: Vec::new(),
            walls: Vec::new(),
        }
    }
}

/// Per-step force accumulators, not part of the block's state: one entry per local particle
/// (owned and ghosts; the ghosts' entries are written and ignored, which is cheaper than a
/// branch).
#[derive(Debug, Clone, Default)]
pub struct ForceScratch {
    /// Total contact force (N).
    pub force: Vec<DVec3>,
    /// Total contact torque (N·m).
    pub torque: Vec<DVec3>,
}

/// Wall contact candidates of the owned particles: `particle[k]` near face `face[k]`,
/// grouped by particle (`offsets[i]..offsets[i+1]`), faces ascending within a particle.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WallList {
    /// Owned particle index.
    pub particle: Vec<u32>,
    /// Face index.
    pub face: Vec<u16>,
    /// Per owned particle, the range of its wall contacts.
    pub offsets: Vec<u32>,
}

/// A block actor.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Block<L: ContactLaw> {
    id: u32,
    neighbours: Vec<u32>,
    region: Region,
    neighbour_regions: Vec<Region>,
    params: BlockParams,
    law: L,
    /// Owned particles then ghosts.
    p: Particles,
    /// No step has run yet: `v` holds v(0), not v(−½).
    first: bool,
    /// Step sizes and time.
    clock: Clock,
    ghost_sections: Vec<GhostSection>,
    send: Vec<SendList>,
    /// The owned set changed since the send lists were computed.
    owned_changed: bool,
    /// The lists must be rebuilt before the next force computation.
    needs_rebuild: bool,
    /// `carried` holds the histories of the current contacts (extracted before the layout
    /// changed) and must be used by the next rebuild.
    carried_valid: bool,
    carried: CarriedHistory<L>,
    /// Particles handed off at the last exchange. Their new owners only start sending them
    /// as ghosts one step later, so for one step this block keeps them as its own ghost
    /// section.
    departed: GhostSet,
    pairs: PairList,
    pair_history: Vec<L::History>,
    wall_list: WallList,
    wall_history: Vec<L::History>,
    #[serde(skip)]
    scratch: ForceScratch,
    /// Steps run so far.
    steps_done: u64,
    /// Owned particles summed over the actor steps run so far, the last one excepted (it
    /// only completes the velocities): the work done, which sinks make less than the
    /// particle count times the steps.
    particle_steps: u64,
    /// Time (s) of the last list build.
    list_time: f64,
    rebuilds: u64,
    handoffs: u64,
    /// Particle count (owned + ghosts) the current lists index into.
    lists_built_for: usize,
    /// Some owned particle moved more than skin/2 since the last list build (set by the
    /// drift, so no separate pass over the particles is needed).
    owned_moved_since_list: bool,
    /// Some owned particle moved more than skin/2 since its last exchange (set by the
    /// drift).
    owned_moved_since_exchange: bool,
    /// Some ghost moved more than skin/2 since the last list build (set by the updates).
    ghost_moved_since_list: bool,
    /// Some owned particle's centre entered a sink at the last drift: the exchange must run
    /// to remove it (set by the drift).
    owned_in_sink: bool,
    /// Per sink, the particles this block removed so far (reported on statistics steps).
    removed: Vec<RegionSums>,
    /// Per inlet, the particles it added to this block so far.
    inserted: Vec<RegionSums>,
    /// Per inlet, the next batch to consider.
    next_batch: Vec<u64>,
}

impl<L: ContactLaw> Block<L> {
    /// Creates block `id` owning the particles of `p` (which must lie in its region and
    /// have no ghosts).
    pub fn new(id: u32, params: BlockParams, law: L, p: Particles) -> Self {
        let grid = params.grid;
        let neighbours = grid.neighbours(id);
        let neighbour_regions = neighbours.iter().map(|&n| grid.region(n)).collect();
        let clock = Clock::new(&params);
        let removed = vec![RegionSums::default(); params.sinks.len()];
        let inserted = vec![RegionSums::default(); params.inlets.len()];
        let next_batch = vec![0; params.inlets.len()];
        Block {
            id,
            region: grid.region(id),
            neighbours,
            neighbour_regions,
            params,
            law,
            p,
            first: true,
            clock,
            ghost_sections: Vec::new(),
            send: Vec::new(),
            owned_changed: true,
            needs_rebuild: true,
            carried_valid: true,
            carried: CarriedHistory::default(),
            departed: GhostSet::default(),
            pairs: PairList::default(),
            pair_history: Vec::new(),
            wall_list: WallList::default(),
            wall_history: Vec::new(),
            scratch: ForceScratch::default(),
            steps_done: 0,
            particle_steps: 0,
            list_time: 0.0,
            rebuilds: 0,
            handoffs: 0,
            lists_built_for: usize::MAX,
            owned_moved_since_list: false,
            owned_moved_since_exchange: false,
            ghost_moved_since_list: false,
            owned_in_sink: false,
            removed,
            inserted,
            next_batch,
        }
    }

    /// The particles (owned first, then ghosts).
    pub fn particles(&self) -> &Particles {
        &self.p
    }

    /// Consumes the block, returning its particles (owned first, then ghosts).
    pub fn into_particles(self) -> Particles {
        self.p
    }

    /// The owned particles' states.
    pub fn owned_states(&self) -> Vec<ParticleState> {
        (0..self.p.n_owned).map(|i| self.p.state(i)).collect()
    }

    /// Makes the block write its VTK pieces into `dir` from now on (`None`: none), as a run
    /// resumed from a checkpoint in another output directory, or without output, must.
    pub fn set_frame_dir(&mut self, dir: Option<PathBuf>) {
        self.params.frame_dir = dir;
    }

    /// Makes actor step `step` the block's last, as a run continued past the end its
    /// checkpoint's run was given must (with fixed steps the state frozen before any
    /// earlier step does not depend on where the run ends; with adaptive ones, whose end
    /// cannot change, it is the same budget).
    pub fn set_last_step(&mut self, step: u64) {
        self.params.last_step = step;
    }

    /// Actor steps run so far (time steps × the integrator's substeps, the last one
    /// included).
    pub fn steps_run(&self) -> u64 {
        self.steps_done
    }

    /// Owned particles summed over the actor steps run so far, the last one excepted.
    pub fn particle_steps(&self) -> u64 {
        self.particle_steps
    }

    /// Number of neighbour-list rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// Number of particles this block has handed off to neighbours so far.
    pub fn handoffs(&self) -> u64 {
        self.handoffs
    }

    /// Per sink (in the scene's order), the particles this block removed so far.
    pub fn removed(&self) -> &[RegionSums] {
        &self.removed
    }

    /// Per inlet (in the scene's order), the particles it added to this block so far.
    pub fn inserted(&self) -> &[RegionSums] {
        &self.inserted
    }

    /// Number of candidate pairs in the current Verlet list.
    pub fn pair_count(&self) -> usize {
        self.pair_history.len()
    }

    /// The shared run settings.
    pub fn params(&self) -> &BlockParams {
        &self.params
    }

    /// The block's clock.
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// Writes the frame of an observation, if any, and turns it into the step's report.
    fn file_observation(&self, seen: Observation) -> Result<BlockReport, BlockError> {
        let n = seen.time_step;
        let wrote_piece = match (&seen.frame, &self.params.frame_dir) {
            (Some(frame), Some(dir)) => {
                let path = dir.join(crate::output::vtk::piece_file(n, self.id));
                // On another host than the coordinator, the directory may not exist yet.
                let written = path
                    .parent()
                    .map_or(Ok(()), std::fs::create_dir_all)
                    .and_then(|()| crate::output::vtk::write_piece(&path, self.id, frame));
                written.map_err(|e| BlockError::Output {
                    block: self.id,
                    step: n,
                    path: path.display().to_string(),
                    message: e.to_string(),
                })?;
                true
            }
            _ => false,
        };
        Ok(BlockReport {
            stats: seen.stats,
            wrote_piece,
            time_step: n,
            time: seen.time,
        })
    }
}

impl<L: ContactLaw> Actor for Block<L> {
    type Message = HaloMsg<L::History>;
    type Report = BlockReport;
    type Error = BlockError;

    fn id(&self) -> ActorId {
        self.id
    }

    fn neighbours(&self) -> &[ActorId] {
        &self.neighbours
    }

    fn start(&mut self) -> Result<Outbox<Self::Message>, BlockError> {
        self.owned_changed = true;
        Ok(self.produce_messages(None))
    }

    fn step(
        &mut self,
        step: u64,
        inbox: Inbox<Self::Message>,
    ) -> Result<StepOutput<Self::Message, BlockReport>, BlockError> {
        // Spans per phase (`--log-level trace`); disabled, each costs one relaxed load.
        let _step = tracing::trace_span!("block_step", block = self.id, step).entered();
        {
            let _phase = tracing::trace_span!("apply_inbox").entered();
            self.apply_inbox(step, inbox)?;
        }
        if !self.params.inlets.is_empty() {
            let _phase = tracing::trace_span!("inlets").entered();
            self.admit_inlets(step);
        }
        self.clock.begin_step(&self.params, step)?;
        if !self.needs_rebuild && self.moved_beyond_half_skin(step) {
            self.needs_rebuild = true;
        }
        if self.needs_rebuild {
            let _phase = tracing::trace_span!("rebuild_lists").entered();
            self.rebuild_lists(step);
        }
        if self.params.check_lists {
            self.check_lists_against_brute_force(step)?;
        }
        let report = {
            let _phase = tracing::trace_span!("forces_and_integrate").entered();
            kernel::forces_and_integrate(self, step)?
        };
        let report = report.map(|seen| self.file_observation(seen)).transpose()?;
        self.steps_done += 1;
        let _phase = tracing::trace_span!("exchange").entered();
        let last = self.clock.is_last(&self.params, step);
        let mut outbox = if last {
            self.produce_empty_messages()
        } else {
            self.particle_steps += self.p.n_owned as u64;
            let leavers = self.exchange_if_needed(step)?;
            self.produce_messages(leavers)
        };
        let probe = self.clock.spreading();
        for (_, m) in &mut outbox {
            m.probe = probe;
        }
        // A fixed-step run ends with the executor's range; an adaptive one tells it.
        let finished = last && matches!(self.params.step_rule, StepRule::Adaptive(_));
        Ok(StepOutput {
            outbox,
            report,
            finished,
        })
    }

    fn load(&self) -> f64 {
        // Work estimate: particles plus candidate pairs (the force loop dominates).
        (self.p.len() + 2 * self.pair_history.len()) as f64
    }
}

#[cfg(test)]
mod tests;
