//! Rendering: view layout, the GPU passes' orchestration and headless output.

pub mod device_limits;
pub mod headless;
pub mod layout;
pub mod lit_check;
pub mod output;
pub mod present_reference;
pub mod renderer;
