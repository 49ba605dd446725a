//! Frozen actors: a run cut into segments — the actors frozen with their pending inboxes,
//! packed, unpacked and resumed on another executor — gives bitwise the run that never
//! stopped. Migration and checkpoints rest on this.

mod common;

use common::{grid, reference, within_timeout, Cell, Report};
use grainflow_runtime::exec::{ExecError, Frozen, LocalExecutor};
use grainflow_runtime::ActorId;

const W: usize = 6;
const H: usize = 4;

fn sums_into(
    sums: &mut Vec<u64>,
) -> impl FnMut(u64, Vec<(ActorId, Report)>) -> Result<(), common::Diverged> + '_ {
    move |_, reports| {
        sums.push(
            reports
                .iter()
                .fold(0.0, |acc, (_, (_, v))| acc + v)
                .to_bits(),
        );
        Ok(())
    }
}

#[test]
fn segments_resumed_after_packing_match_an_uninterrupted_run() {
    let steps = 50;
    let (want_values, want_sums) = reference(W, H, steps);
    let want: Vec<u64> = want_values.iter().map(|v| v.to_bits()).collect();
    let want_sums: Vec<u64> = want_sums.iter().map(|v| v.to_bits()).collect();
    for (cuts, threads) in [
        (vec![17], [1, 2]),
        (vec![1, 2, 30, 49], [3, 1]),
        (vec![25], [2, 8]),
    ] {
        let label = format!("{cuts:?}");
        let got = within_timeout(move || {
            let mut sums = Vec::new();
            let mut seg = LocalExecutor::new(threads[0])
                .run_frozen(grid(W, H), 0..cuts[0], sums_into(&mut sums))
                .expect("first segment");
            let mut bounds = cuts.clone();
            bounds.push(steps);
            for (k, w) in bounds.windows(2).enumerate() {
                // As if the actors moved to another node: through bytes.
                let bytes = grainflow_runtime::pack(&seg.frozen).expect("pack");
                let frozen: Vec<Frozen<Cell>> = grainflow_runtime::unpack(&bytes).expect("unpack");
                assert!(frozen.iter().all(|f| f.step == w[0]));
                seg = LocalExecutor::new(threads[(k + 1) % 2])
                    .resume(frozen, w[0]..w[1], sums_into(&mut sums))
                    .expect("resumed segment");
            }
            (seg, sums)
        });
        let (seg, sums) = got;
        let values: Vec<u64> = seg.frozen.iter().map(|f| f.actor.value.to_bits()).collect();
        assert_eq!(values, want, "cuts {label}: final values differ");
        assert_eq!(sums, want_sums, "cuts {label}: reduced sums differ");
        assert!(seg
            .frozen
            .iter()
            .all(|f| f.actor.anomalies == 0 && f.actor.starts == 1));
        assert!(seg.frozen.iter().all(|f| f.step == steps));
    }
}

#[test]
fn bad_frozen_inputs_are_refused() {
    let exec = LocalExecutor::new(2);
    let seg = exec
        .run_frozen(grid(W, H), 0..5, |_, _| Ok(()))
        .expect("segment");
    let at_wrong_step = exec.resume(
        grainflow_runtime::unpack::<Vec<Frozen<Cell>>>(
            &grainflow_runtime::pack(&seg.frozen).expect("pack"),
        )
        .expect("unpack"),
        6..9,
        |_, _| Ok(()),
    );
    assert!(
        matches!(&at_wrong_step, Err(ExecError::Topology(d)) if d.contains("frozen at step 5")),
        "{at_wrong_step:?}"
    );
    let mut missing: Vec<Frozen<Cell>> =
        grainflow_runtime::unpack(&grainflow_runtime::pack(&seg.frozen).expect("pack"))
            .expect("unpack");
    missing[3].inbox.pop();
    let r = exec.resume(missing, 5..9, |_, _| Ok(()));
    assert!(
        matches!(&r, Err(ExecError::Topology(d)) if d.contains("lacks")),
        "{r:?}"
    );
    let mut stranger: Vec<Frozen<Cell>> =
        grainflow_runtime::unpack(&grainflow_runtime::pack(&seg.frozen).expect("pack"))
            .expect("unpack");
    let msg = stranger[0].inbox[0].1;
    stranger[0].inbox.push((999, msg));
    let r = exec.resume(stranger, 5..9, |_, _| Ok(()));
    assert!(
        matches!(&r, Err(ExecError::Topology(d)) if d.contains("not a neighbour")),
        "{r:?}"
    );
    let empty = exec.run_frozen(grid(W, H), 3..3, |_, _| Ok(()));
    assert!(matches!(empty, Err(ExecError::Topology(_))));
}
