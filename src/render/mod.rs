//! Rendering: view layout, the GPU passes' orchestration and headless output.

pub mod headless;
pub mod layout;
pub mod output;
pub mod present_reference;
pub mod renderer;
