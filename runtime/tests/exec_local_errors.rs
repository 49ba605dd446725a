//! The local executor on broken runs: topology and protocol errors, actor errors and panics,
//! reducer errors; each is reported (not a panic) and stops the run without hanging.

mod common;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use common::{grid, within_timeout, Cell, Diverged, Fault};
use grainflow_runtime::exec::{ExecError, LocalExecutor};

fn run_faulty(threads: usize, cells: Vec<Cell>, steps: u64) -> ExecError<Diverged> {
    within_timeout(
        move || match LocalExecutor::new(threads).run(cells, 0..steps, |_, _| Ok(())) {
            Ok(_) => panic!("the run should fail"),
            Err(e) => e,
        },
    )
}

fn with_fault(w: usize, h: usize, id: u32, fault: Fault) -> Vec<Cell> {
    let mut cells = grid(w, h);
    for c in &mut cells {
        if c.id == id {
            c.fault = Some(fault);
        }
    }
    cells
}

fn topology_error(cells: Vec<Cell>) -> String {
    match LocalExecutor::new(2).run(cells, 0..5, |_, _| Ok(())) {
        Err(ExecError::Topology(msg)) => msg,
        Err(other) => panic!("expected a topology error, got {other:?}"),
        Ok(_) => panic!("expected a topology error, the run succeeded"),
    }
}

#[test]
fn asymmetric_neighbours_are_rejected() {
    let mut cells = grid(3, 2);
    // Cell 1 (corner) drops its neighbour 4, which still lists 1.
    let c = cells.iter_mut().find(|c| c.id == 1).expect("cell 1");
    c.neighbours.retain(|&n| n != 4);
    let msg = topology_error(cells);
    assert!(
        msg.contains("asymmetric") && msg.contains('1') && msg.contains('4'),
        "{msg}"
    );
}

#[test]
fn unknown_neighbours_are_rejected() {
    let mut cells = grid(3, 2);
    cells[0].neighbours.push(10_000);
    let msg = topology_error(cells);
    assert!(
        msg.contains("10000") && msg.contains("not an actor"),
        "{msg}"
    );
}

#[test]
fn duplicate_ids_are_rejected() {
    let mut cells = grid(3, 2);
    let twin = cells[2].clone();
    cells.push(twin);
    assert!(topology_error(cells).contains("duplicate actor id"));
}

#[test]
fn unsorted_and_self_neighbour_lists_are_rejected() {
    let mut cells = grid(3, 2);
    cells[0].neighbours.reverse();
    assert!(topology_error(cells).contains("ascending"));
    let mut cells = grid(3, 2);
    let id = cells[1].id;
    cells[1].neighbours.push(id);
    cells[1].neighbours.sort_unstable();
    assert!(topology_error(cells).contains("itself"));
}

fn assert_protocol(err: ExecError<Diverged>, actor: u32, step: u64, detail: &str) {
    match err {
        ExecError::Protocol {
            actor: a,
            step: s,
            detail: d,
        } => {
            assert_eq!((a, s), (actor, step), "{d}");
            assert!(d.contains(detail), "{d:?} should contain {detail:?}");
        }
        other => panic!("expected a protocol error, got {other:?}"),
    }
}

#[test]
fn missing_message_is_a_protocol_error() {
    for threads in [1, 3] {
        let err = run_faulty(threads, with_fault(4, 3, 13, Fault::Missing(4)), 20);
        assert_protocol(err, 13, 4, "no message to neighbour");
    }
}

#[test]
fn stray_and_duplicate_messages_are_protocol_errors() {
    let err = run_faulty(2, with_fault(4, 3, 7, Fault::Stray(2)), 20);
    assert_protocol(err, 7, 2, "not a neighbour");
    let err = run_faulty(2, with_fault(4, 3, 7, Fault::Duplicate(3)), 20);
    assert_protocol(err, 7, 3, "more than one message");
}

#[test]
fn bad_start_outbox_is_a_protocol_error() {
    let err = run_faulty(2, with_fault(4, 3, 10, Fault::StartMissing), 20);
    assert_protocol(err, 10, 0, "no message to neighbour");
}

#[test]
fn actor_error_stops_the_run() {
    for threads in [1, 2, 8] {
        match run_faulty(threads, with_fault(5, 4, 22, Fault::Error(7)), 1_000_000) {
            ExecError::Actor {
                actor: 22,
                step: 7,
                source,
            } => assert_eq!(source, Diverged(22, 7)),
            other => panic!("{threads} threads: expected actor 22's error at 7, got {other:?}"),
        }
    }
    match run_faulty(2, with_fault(5, 4, 4, Fault::StartError), 10) {
        ExecError::Actor {
            actor: 4, step: 0, ..
        } => {}
        other => panic!("expected actor 4's start error, got {other:?}"),
    }
}

#[test]
fn actor_panic_is_caught_and_stops_the_run() {
    for threads in [1, 3] {
        match run_faulty(threads, with_fault(5, 4, 31, Fault::Panic(9)), 1_000_000) {
            ExecError::Panic {
                actor: 31,
                step: 9,
                message,
            } => assert!(message.contains("boom in cell 31 at step 9"), "{message}"),
            other => panic!("{threads} threads: expected a panic of 31 at 9, got {other:?}"),
        }
    }
}

#[test]
fn lowest_step_then_lowest_id_wins() {
    // Two failures at the same step: with one thread, actors run in id order, so both are
    // seen only if the lower one does not stop the run first; either way it must be 4.
    let mut cells = with_fault(4, 3, 4, Fault::Error(6));
    for c in &mut cells {
        if c.id == 25 {
            c.fault = Some(Fault::Error(6));
        }
    }
    match run_faulty(1, cells, 50) {
        ExecError::Actor {
            actor: 4, step: 6, ..
        } => {}
        other => panic!("expected actor 4 at step 6, got {other:?}"),
    }
    // An earlier failure far from a later one wins whatever the interleaving.
    for threads in [1, 2, 3] {
        let mut cells = with_fault(6, 1, 1, Fault::Panic(3));
        for c in &mut cells {
            if c.id == 16 {
                c.fault = Some(Fault::Error(2));
            }
        }
        match run_faulty(threads, cells, 50) {
            ExecError::Actor {
                actor: 16, step: 2, ..
            } => {}
            other => panic!("{threads} threads: expected actor 16 at step 2, got {other:?}"),
        }
    }
}

#[test]
fn reducer_error_stops_the_run() {
    let calls = Arc::new(AtomicU64::new(0));
    let counted = Arc::clone(&calls);
    let err = within_timeout(move || {
        let out = LocalExecutor::new(2).run(grid(4, 3), 0..1_000_000, |step, _| {
            counted.fetch_add(1, Ordering::SeqCst);
            if step == 10 {
                Err(Diverged(u32::MAX, step))
            } else {
                Ok(())
            }
        });
        match out {
            Ok(_) => panic!("the run should fail"),
            Err(e) => e,
        }
    });
    match err {
        ExecError::Reducer { step: 10, source } => assert_eq!(source, Diverged(u32::MAX, 10)),
        other => panic!("expected the reducer's error at 10, got {other:?}"),
    }
    assert_eq!(
        calls.load(Ordering::SeqCst),
        11,
        "the reducer ran after its error"
    );
}

#[test]
fn reducer_panic_propagates_without_hanging() {
    let panicked = within_timeout(|| {
        let run = std::panic::catch_unwind(|| {
            LocalExecutor::new(2).run(grid(4, 3), 0..1_000_000, |step, _| {
                assert!(step < 5, "reducer gives up at step {step}");
                Ok(())
            })
        });
        run.is_err()
    });
    assert!(
        panicked,
        "a panicking reducer should panic the run's caller"
    );
}

#[test]
fn actors_disagreeing_on_an_early_end_are_a_protocol_error_not_a_hang() {
    for threads in [1, 2] {
        // One cell ends the run at step 7 while its neighbours go on.
        let err = run_faulty(threads, with_fault(4, 3, 1, Fault::EndAt(7)), 50);
        match err {
            ExecError::Protocol { step, detail, .. } => {
                assert!(step >= 7, "{step}: {detail}");
                assert!(detail.contains("ended the run"), "{detail}");
            }
            other => panic!("expected a protocol error, got {other:?}"),
        }
    }
}

#[test]
fn segments_refuse_an_early_end() {
    let mut cells = grid(3, 3);
    for c in &mut cells {
        c.fault = Some(Fault::EndAt(4));
    }
    let err = within_timeout(move || {
        match LocalExecutor::new(2).run_frozen(cells, 0..10, |_, _| Ok(())) {
            Ok(_) => panic!("a segment cannot end early"),
            Err(e) => e,
        }
    });
    assert!(
        matches!(&err, ExecError::Protocol { step: 4, detail, .. } if detail.contains("cannot end early")),
        "{err:?}"
    );
}
