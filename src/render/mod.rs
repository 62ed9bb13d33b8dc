//! Rendering: view layout, the GPU passes' orchestration and headless output.

pub mod layout;
