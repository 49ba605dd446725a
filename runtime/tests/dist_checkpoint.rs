//! Checkpoints of distributed runs: at every checkpoint boundary the coordinator gathers
//! each actor frozen there, bit for bit what the local executor freezes at that step, with
//! load-balancing windows and migrations around the checkpoints; a run resumed from such a
//! set, on another number of workers, ends as an uncut local run does.

mod dist_common;

use dist_common::{
    assert_same_as_local, bits, grid, local_reference, run_cluster, Cell, Halo, Rng, Setup,
};
use grainflow_runtime::dist::{DistError, Rebalance, SegmentLoads};
use grainflow_runtime::exec::{Frozen, LocalExecutor};
use grainflow_runtime::ActorId;

const W: usize = 7;
const H: usize = 5;
const N: usize = W * H;

/// A frozen cell's state bits, step and inbox, comparable.
type FrozenBits = ((ActorId, u64, u64, u64), u64, Vec<(ActorId, Halo)>);

fn frozen_bits(frozen: &[Frozen<Cell>]) -> Vec<FrozenBits> {
    frozen
        .iter()
        .map(|f| {
            let state = bits(std::slice::from_ref(&f.actor))[0];
            (state, f.step, f.inbox.clone())
        })
        .collect()
}

/// The cells frozen at `at` by the local executor.
fn local_frozen(at: u64) -> Vec<Frozen<Cell>> {
    LocalExecutor::new(2)
        .run_frozen(grid(W, H), 0..at, |_, _| Ok(()))
        .expect("healthy local run")
        .frozen
}

/// A rebalance callback that picks a random placement at every window.
fn random_placements(seed: u64, workers: usize) -> Rebalance {
    let mut rng = Rng(seed);
    Box::new(move |loads: &SegmentLoads| {
        assert_eq!(loads.actors.len(), N);
        Some(
            (0..N)
                .map(|_| (rng.next_u64() % workers as u64) as u32)
                .collect(),
        )
    })
}

#[test]
fn checkpoints_hold_what_the_local_executor_freezes() {
    let initial: Vec<u32> = (0..N).map(|k| (k % 2) as u32).collect();
    let mut setup = Setup::new(2, 2, initial, 40);
    // Windows of 4 steps with random moves, checkpoints every 6: some boundaries are
    // both, and actors leave their workers at checkpoints.
    setup.segment = 4;
    setup.rebalance = Some(random_placements(5, 2));
    setup.checkpoint_every = 6;
    let what = "2 workers, windows of 4, checkpoints every 6";
    let ran = assert_same_as_local(W, H, setup, 40, what);
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    assert!(stats.migrations > 0, "{what}: actors moved");
    let steps: Vec<u64> = ran.checkpoints.iter().map(|(at, _)| *at).collect();
    // Every multiple of 6, and the last step (the checkpoint a finished run keeps).
    assert_eq!(steps, [6, 12, 18, 24, 30, 36, 39], "{what}");
    // Every step before a checkpoint is reduced when it is handed over (its statistics
    // are in the file the checkpoint continues).
    assert_eq!(
        ran.reduced_before_checkpoints,
        [6, 12, 18, 24, 30, 36, 39],
        "{what}"
    );
    for (at, frozen) in &ran.checkpoints {
        let ids: Vec<ActorId> = frozen.iter().map(|f| f.actor.id).collect();
        let mut all: Vec<ActorId> = grid(W, H).iter().map(|c| c.id).collect();
        all.sort_unstable();
        assert_eq!(ids, all, "every actor, in order");
        assert_eq!(
            frozen_bits(frozen),
            frozen_bits(&local_frozen(*at)),
            "{what}: the checkpoint at {at} differs from the local executor's freeze"
        );
    }
}

#[test]
fn a_run_resumed_from_a_checkpoint_on_other_workers_ends_as_an_uncut_one() {
    let (want_cells, want_sums) = local_reference(grid(W, H), 0..40);
    let mut setup = Setup::new(2, 1, (0..N).map(|k| u32::from(k >= N / 2)).collect(), 40);
    setup.checkpoint_every = 18;
    let ran = run_cluster(grid(W, H), setup);
    assert!(ran.outcome.is_ok(), "{:?}", ran.outcome.err());
    let steps: Vec<u64> = ran.checkpoints.iter().map(|(at, _)| *at).collect();
    assert_eq!(steps, [18, 36, 39]);
    // From a checkpoint mid-run, and from the last step's (a one-step run: what resuming a
    // finished run, or recovering a loss in its last step, runs).
    let resumes = [(0, 3usize), (0, 1), (2, 2)];
    for (k, workers) in resumes {
        let (at, frozen) = &ran.checkpoints[k];
        let at = *at;
        let what = format!("resumed at {at} on {workers} workers");
        let placement = (0..N).map(|k| (k % workers) as u32).collect();
        let mut setup = Setup::new(workers, 2, placement, 40);
        setup.steps = at..40;
        setup.resume = Some(
            frozen
                .iter()
                .map(|f| Frozen {
                    actor: f.actor.clone(),
                    step: f.step,
                    inbox: f.inbox.clone(),
                })
                .collect(),
        );
        let ran = run_cluster(Vec::new(), setup);
        let outcome = ran.outcome.unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(bits(&outcome.actors), bits(&want_cells), "{what}");
        let steps: Vec<u64> = ran.reduced.iter().map(|(s, _, _)| *s).collect();
        assert_eq!(steps, (at..40).collect::<Vec<_>>(), "{what}");
        let sums: Vec<u64> = ran.reduced.iter().map(|(_, _, s)| s.to_bits()).collect();
        let want: Vec<u64> = want_sums[at as usize..]
            .iter()
            .map(|s| s.to_bits())
            .collect();
        assert_eq!(sums, want, "{what}: reduced sums differ");
        assert!(
            ran.workers.iter().all(Result::is_ok),
            "{what}: {:?}",
            ran.workers
        );
    }
}

#[test]
fn actors_frozen_at_another_step_are_refused() {
    let mut frozen = local_frozen(12);
    frozen[3].step = 11;
    let id = frozen[3].actor.id;
    let mut setup = Setup::new(1, 1, vec![0; N], 40);
    setup.steps = 12..40;
    setup.resume = Some(frozen);
    let ran = run_cluster(Vec::new(), setup);
    match ran.outcome {
        Err(DistError::Config(detail)) => {
            let want = format!("actor {id} is frozen at step 11, but the run resumes at 12");
            assert_eq!(detail, want);
        }
        Err(other) => panic!("wrong error: {other}"),
        Ok(_) => panic!("a resume from mismatched steps ran"),
    }
}
