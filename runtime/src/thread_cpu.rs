//! CPU time of the calling thread, as the operating system counts it.
//!
//! Compute threads read it when they start and end: their wall time minus the time they
//! waited for work minus their CPU time is the time they spent off the CPU while busy
//! (preempted by other threads or processes, or the virtual machine's core held by its
//! host), which a distributed run on shared cores loses to its network threads and an
//! in-process run barely at all. (About 1 µs a reading here: too dear for every block step.)
//!
//! A worker's `network` figure times grainflow's own code on the network thread (encoding,
//! writing, decoding). The thread's whole cost is larger — quinn, TLS, system calls and the
//! wake-ups themselves — about twice as large on loopback, and on a machine whose cores the
//! compute threads fill, every microsecond of it comes out of compute. The kernel's count of
//! the thread's CPU time is that whole cost.

use std::time::Duration;

/// CPU time (user and system) the calling thread has used so far, where the system tells
/// (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on Unix); `None` elsewhere or on failure.
pub(crate) fn current_thread_cpu() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if rc != 0 {
            return None;
        }
        let secs = u64::try_from(ts.tv_sec).ok()?;
        let nanos = u32::try_from(ts.tv_nsec).ok()?;
        Some(Duration::new(secs, nanos))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn counts_this_threads_work_and_not_its_sleep() {
        let before = current_thread_cpu().expect("thread CPU time on Unix");
        std::thread::sleep(Duration::from_millis(50));
        let slept = current_thread_cpu().expect("thread CPU time on Unix") - before;
        let began = std::time::Instant::now();
        let mut x = 0u64;
        while began.elapsed() < Duration::from_millis(50) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let worked = current_thread_cpu().expect("thread CPU time on Unix") - before - slept;
        assert!(
            slept < Duration::from_millis(20),
            "sleeping counted {slept:?}"
        );
        // Spinning for 50 ms of wall time uses most of it as CPU, even on a shared host.
        assert!(
            worked > Duration::from_millis(10),
            "spinning counted only {worked:?}"
        );
    }
}
