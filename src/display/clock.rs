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
