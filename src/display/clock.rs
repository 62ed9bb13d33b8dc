//! The pacer's clock, behind a trait so tests can drive it with simulated time.

use std::time::Duration;

/// Nanoseconds on one monotonic clock.
pub trait Clock {
    fn now_ns(&self) -> u64;
    fn sleep_until_ns(&self, t: u64);
}

/// CLOCK_MONOTONIC, counted from the moment it was made (so the onset log
/// can give each time on CLOCK_MONOTONIC itself: `monotonic_ns`).
pub struct SystemClock {
    origin_ns: u64,
}

/// The clock id of CLOCK_MONOTONIC.
pub const CLOCK_MONOTONIC: u32 = libc::CLOCK_MONOTONIC as u32;

impl SystemClock {
    pub fn new() -> Self {
        SystemClock {
            origin_ns: clock_id_now_ns(CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC"),
        }
    }

    /// Time `t` of this clock on CLOCK_MONOTONIC (ns).
    pub fn monotonic_ns(&self, t: u64) -> u64 {
        self.origin_ns + t
    }

    /// Where this clock's 0 is on CLOCK_MONOTONIC (ns).
    pub fn origin_monotonic_ns(&self) -> u64 {
        self.origin_ns
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now_ns(&self) -> u64 {
        clock_id_now_ns(CLOCK_MONOTONIC)
            .expect("CLOCK_MONOTONIC")
            .saturating_sub(self.origin_ns)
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
