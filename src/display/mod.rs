//! Driving the display: pacing, statistics and the time-multiplexed sequence,
//! apart from rendering. The window and swapchain live in `window.rs`.

pub mod clock;
pub mod driver;
pub mod keys;
pub mod pacer;
pub mod presentation_time;
pub mod sequential;
pub mod stats;
pub mod window;
