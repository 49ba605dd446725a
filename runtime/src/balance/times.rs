//! Per-worker predicted times with the most and least loaded worker in O(log W).
//!
//! Strategies move one block at a time and need, after each move, the largest worker time
//! (to predict the step time) and often the smallest; scanning all workers per move would cost
//! O(moves × workers). [`WorkerTimes`] keeps a max-heap and a min-heap of `(time, worker)`
//! entries with lazy deletion: an update pushes fresh entries stamped with the worker's new
//! version, and stale entries are dropped when they reach the top.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

/// A heap entry: time, then worker id (ties broken by id, so results are deterministic).
#[derive(Debug, Clone, Copy)]
struct Entry {
    time: f64,
    worker: u32,
    version: u32,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        self.time
            .total_cmp(&other.time)
            .then(other.worker.cmp(&self.worker))
            .then(self.version.cmp(&other.version))
    }
}

/// Predicted time of each worker (seconds per step), with its maximum and minimum.
#[derive(Debug, Clone)]
pub(crate) struct WorkerTimes {
    time: Vec<f64>,
    version: Vec<u32>,
    max: BinaryHeap<Entry>,
    min: BinaryHeap<Reverse<Entry>>,
}

impl WorkerTimes {
    /// Workers `0..times.len()` with these times.
    pub(crate) fn new(times: Vec<f64>) -> Self {
        let entries: Vec<Entry> = times
            .iter()
            .enumerate()
            .map(|(w, &time)| Entry {
                time,
                worker: w as u32,
                version: 0,
            })
            .collect();
        WorkerTimes {
            version: vec![0; times.len()],
            time: times,
            min: entries.iter().copied().map(Reverse).collect(),
            max: entries.into_iter().collect(),
        }
    }

    /// Time of `worker`.
    pub(crate) fn get(&self, worker: u32) -> f64 {
        self.time[worker as usize]
    }

    /// Adds `delta` to the time of `worker`.
    pub(crate) fn add(&mut self, worker: u32, delta: f64) {
        let w = worker as usize;
        self.time[w] += delta;
        self.version[w] = self.version[w].wrapping_add(1);
        let e = Entry {
            time: self.time[w],
            worker,
            version: self.version[w],
        };
        self.max.push(e);
        self.min.push(Reverse(e));
    }

    fn current(&self, e: &Entry) -> bool {
        self.version[e.worker as usize] == e.version
    }

    /// The most loaded worker and its time (the lowest id among equals); `None` if no worker.
    pub(crate) fn max(&mut self) -> Option<(u32, f64)> {
        while let Some(e) = self.max.peek() {
            if self.current(e) {
                return Some((e.worker, e.time));
            }
            self.max.pop();
        }
        None
    }

    /// The least loaded worker and its time (the highest id among equals); `None` if no worker.
    pub(crate) fn min(&mut self) -> Option<(u32, f64)> {
        while let Some(Reverse(e)) = self.min.peek() {
            if self.current(e) {
                return Some((e.worker, e.time));
            }
            self.min.pop();
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balance_times_track_max_and_min_through_updates() {
        let mut t = WorkerTimes::new(vec![3.0, 1.0, 2.0]);
        assert_eq!(t.max(), Some((0, 3.0)));
        assert_eq!(t.min(), Some((1, 1.0)));
        t.add(0, -2.5);
        t.add(1, 4.0);
        assert_eq!(t.max(), Some((1, 5.0)));
        assert_eq!(t.min(), Some((0, 0.5)));
        assert_eq!(t.get(2), 2.0);
        assert_eq!(WorkerTimes::new(vec![]).max(), None);
    }
}
