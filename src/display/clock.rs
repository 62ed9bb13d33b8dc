//! The pacer's clock, behind a trait so tests can drive it with simulated time.

use std::time::{Duration, Instant};

/// Nanoseconds on one monotonic clock.
pub trait Clock {
    fn now_ns(&self) -> u64;
    fn sleep_until_ns(&self, t: u64);
}

/// CLOCK_MONOTONIC through `Instant`, from the moment it was made.
pub struct SystemClock {
    start: Instant,
}

impl SystemClock {
    pub fn new() -> Self {
        SystemClock {
            start: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }

    fn sleep_until_ns(&self, t: u64) {
        let now = self.now_ns();
        if t > now {
            std::thread::sleep(Duration::from_nanos(t - now));
        }
    }
}

/// Now on the system clock `clk_id` (a `clockid_t`, as the compositor names
/// its presentation clock), in ns; `None` if there is no such clock.
pub fn clock_id_now_ns(clk_id: u32) -> Option<u64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // Safety: ts is a valid out pointer.
    let rc = unsafe { libc::clock_gettime(clk_id as libc::clockid_t, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
}
