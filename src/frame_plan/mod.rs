//! The plan of a frame, with no Vulkan in it: which (eye, plane) view draws
//! into which layer with which projection, how views are grouped into
//! multiview passes, and each tile's constants for the present stage. The
//! passes, the CPU references and the simulator all read it.

pub mod tiles;
pub mod view_layout;

pub use tiles::{tile_params, transfer_lut, TileParams, TILE_PARAMS_SIZE};
pub use view_layout::{ViewLayout, ViewParams};
