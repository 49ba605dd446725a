//! Frozen actors: a run cut into segments — the actors frozen with their pending inboxes,
//! packed, unpacked and resumed on another executor — gives bitwise the run that never
//! stopped. Migration and checkpoints rest on this.

mod common;

use common::{grid, reference, within_timeout, Cell, Report};
use grainflow_runtime::exec::{ExecError, Frozen, LocalExecutor, SegmentEnd, Start};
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

/// Actors that end the run themselves (at step 20, so after step 21 is reduced nothing
/// more runs), cut into segments of 7 steps: the segments before the end freeze, the
/// one that holds it ends there, and values and reductions are those of the uncut run.
/// An end on a segment's last step (20 of 14..21) is an end, not a freeze.
#[test]
fn segments_of_a_run_its_actors_end_freeze_until_the_end() {
    let end = 20;
    let (want_values, want_sums) = reference(W, H, end + 1);
    let want: Vec<u64> = want_values.iter().map(|v| v.to_bits()).collect();
    let want_sums: Vec<u64> = want_sums.iter().map(|v| v.to_bits()).collect();
    for (every, threads) in [(7, 2), (6, 1), (100, 3)] {
        let got = within_timeout(move || {
            let mut cells = grid(W, H);
            for c in &mut cells {
                c.fault = Some(common::Fault::EndAt(end));
            }
            let exec = LocalExecutor::new(threads);
            let mut sums = Vec::new();
            let mut at = 0;
            let mut frozen: Option<Vec<Frozen<Cell>>> = None;
            let mut froze_at = Vec::new();
            loop {
                let steps = at..at + every;
                let start = match frozen.take() {
                    None => Start::Fresh(cells.clone()),
                    Some(f) => Start::Resume(f),
                };
                let seg = exec
                    .run_segment(start, steps, sums_into(&mut sums))
                    .expect("segment");
                match seg {
                    SegmentEnd::Frozen(seg) => {
                        at += every;
                        froze_at.push(at);
                        frozen = Some(seg.frozen);
                    }
                    SegmentEnd::Ended(out) => break (out, sums, froze_at, at),
                }
            }
        });
        let (out, sums, froze_at, last_start) = got;
        let values: Vec<u64> = out.actors.iter().map(|c| c.value.to_bits()).collect();
        assert_eq!(values, want, "every {every}: values after the end");
        assert_eq!(sums, want_sums, "every {every}: reductions");
        assert_eq!(
            out.stats.steps,
            end + 1 - last_start,
            "every {every}: the ending segment's steps"
        );
        let boundaries: Vec<u64> = (1..).map(|k| k * every).take_while(|&b| b <= end).collect();
        assert_eq!(froze_at, boundaries, "every {every}: frozen segments");
    }
    // The strict variants refuse an end within the segment.
    let mut cells = grid(W, H);
    for c in &mut cells {
        c.fault = Some(common::Fault::EndAt(3));
    }
    let strict = LocalExecutor::new(2).run_frozen(cells, 0..10, |_, _| Ok(()));
    assert!(
        matches!(&strict, Err(ExecError::Protocol { detail, .. }) if detail.contains("cannot end early")),
        "{strict:?}"
    );
}
