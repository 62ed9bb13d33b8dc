//! Dioptra: a renderer for multi-focal-plane stereo displays (Akeley 2004).

pub mod bench;
pub mod calibration;
pub mod cli;
pub mod display;
pub mod gpu;
pub mod input_file;
pub mod optics;
pub mod passes;
pub mod render;
pub mod scene;
pub mod sim;
pub mod stats;
