//! The calling thread's CPU clock: the time the thread has run, without the
//! time the OS gave other threads (and, under a hypervisor that reports
//! steal time, other machines). A tick timed on it leaves out the OS's
//! preemptions; interrupts served on the thread's time and a hypervisor
//! that does not report steal time (this project's VM) still count.

use std::time::Duration;

/// The calling thread's CPU time, or `None` where the platform has no
/// per-thread CPU clock (the simulator then reports no CPU times).
#[cfg(unix)]
#[allow(unsafe_code)]
pub(crate) fn thread_cpu_time() -> Option<Duration> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the
    // call, and CLOCK_THREAD_CPUTIME_ID is a clock every Unix we build for
    // (Linux, macOS, the BSDs) defines; the call writes nothing else.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &raw mut ts) };
    (rc == 0).then(|| {
        Duration::new(
            u64::try_from(ts.tv_sec).unwrap_or(0),
            u32::try_from(ts.tv_nsec).unwrap_or(0),
        )
    })
}

/// No per-thread CPU clock here.
#[cfg(not(unix))]
pub(crate) fn thread_cpu_time() -> Option<Duration> {
    None
}

/// A span on the thread's CPU clock, started by [`CpuSpan::start`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct CpuSpan(Option<Duration>);

impl CpuSpan {
    /// Starts a span now.
    pub(crate) fn start() -> Self {
        Self(thread_cpu_time())
    }

    /// The CPU time since the start (`None` without a clock).
    pub(crate) fn elapsed(self) -> Option<Duration> {
        Some(thread_cpu_time()?.saturating_sub(self.0?))
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn a_sleeping_thread_spends_almost_no_cpu_time() {
        let span = CpuSpan::start();
        let wall = Instant::now();
        std::thread::sleep(Duration::from_millis(30));
        let cpu = span.elapsed().expect("a thread CPU clock on Unix");
        assert!(wall.elapsed() >= Duration::from_millis(30));
        // A wall clock would read ≥ 30 ms here.
        assert!(cpu < Duration::from_millis(5), "{cpu:?}");
    }

    #[test]
    fn a_busy_thread_spends_cpu_time_no_faster_than_the_wall_clock() {
        let span = CpuSpan::start();
        let wall = Instant::now();
        let mut x = 1.0_f64;
        while wall.elapsed() < Duration::from_millis(20) {
            x = std::hint::black_box(x * 1.000_000_1);
        }
        let cpu = span.elapsed().expect("a thread CPU clock on Unix");
        let wall = wall.elapsed();
        // The thread ran for most of the 20 ms (a preemption may take some)
        // and never longer than the wall clock saw (plus a clock read).
        assert!(cpu > Duration::from_millis(5), "{cpu:?}");
        assert!(
            cpu <= wall + Duration::from_micros(50),
            "{cpu:?} > {wall:?}"
        );
    }
}
