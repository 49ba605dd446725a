//! The compute pool of a run: a fixed set of scoped threads running the scheduler's loop
//! while the calling thread drives the run (reducing steps, or reporting them to a
//! coordinator).

use std::sync::mpsc::{self, Receiver};
use std::thread;

use super::scheduler::{Event, Outlet, Shared, StopOnDrop};
use super::stats::ThreadStats;
use crate::actor::Actor;

/// Runs `shared` on up to `threads` compute threads (at least one must start), calling
/// `drive` on the calling thread with the channel of their events. When `drive` returns (or
/// unwinds) the threads are told to stop and joined. Returns what `drive` returned, the
/// threads' summed accounting and the number of threads that ran.
///
/// Messages for actors on other nodes go to `outlet`.
pub(crate) fn run_pool<A: Actor, T>(
    shared: &Shared<A>,
    threads: usize,
    outlet: &dyn Outlet<A::Message>,
    drive: impl FnOnce(&Receiver<Event<A::Report>>) -> T,
) -> (T, ThreadStats, usize) {
    let mut totals = ThreadStats::new();
    let mut used = 0;
    let driven = thread::scope(|scope| {
        // Created first: if anything below unwinds, the threads are told to stop before
        // the scope joins them.
        let stop = StopOnDrop(shared);
        let (events, received) = mpsc::channel();
        let mut handles = Vec::with_capacity(threads);
        for k in 0..threads {
            let events = events.clone();
            let spawned = thread::Builder::new()
                .name(format!("grainflow-compute-{k}"))
                .spawn_scoped(scope, move || shared.work(events, outlet));
            match spawned {
                Ok(handle) => handles.push(handle),
                // Run on the threads we got; with none, nothing can run.
                Err(e) if handles.is_empty() => panic!("cannot spawn a compute thread: {e}"),
                Err(e) => {
                    tracing::warn!(
                        wanted = threads,
                        got = k,
                        "cannot spawn more compute threads: {e}"
                    );
                    break;
                }
            }
        }
        used = handles.len();
        drop(events);
        let driven = drive(&received);
        drop(stop);
        for handle in handles {
            match handle.join() {
                Ok(t) => totals.add(&t),
                Err(payload) => std::panic::resume_unwind(payload),
            }
        }
        driven
    });
    (driven, totals, used)
}
