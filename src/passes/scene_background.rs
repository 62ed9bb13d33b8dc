//! The scene's background: linear radiance at infinity (stored depth 0),
//! cleared into each layer before the scene is drawn over it.

use crate::frame_plan::ViewLayout;
use crate::gpu::recorder::ImageUse;
use crate::gpu::{Device, Image};
use crate::optics::StoredDepthFilter;
use crate::scene::Scene;
use ash::vk;

/// Each layer's clear colour for the scene's background. Fused, the fragment
/// shader never sees cleared pixels, so the clear itself carries the plane's
/// weight at depth 0 (all on the farthest plane for tent and box); with the
/// separate filter pass, that pass weights cleared pixels by their depth like
/// any other. None when black.
pub fn background_layers(
    scene: &Scene,
    layout: &ViewLayout,
    filter: Option<&StoredDepthFilter>,
    fused: bool,
) -> Option<Vec<[f32; 4]>> {
    if scene.background == glam::Vec3::ZERO {
        return None;
    }
    let at_infinity = filter.map(|f| f.weights_shader(0.0));
    Some(
        layout
            .views
            .iter()
            .map(|v| {
                let w = match (&at_infinity, fused) {
                    (Some(w), true) => w.weight(v.plane),
                    _ => 1.0,
                };
                (scene.background * w).extend(1.0).to_array()
            })
            .collect(),
    )
}

/// Clears each layer of `colour` to its colour (`dst`: how the step that
/// records it declared `colour`): a multiview pass has one clear value for
/// all its views.
pub fn record_clear(
    device: &Device,
    cmd: vk::CommandBuffer,
    (colour, dst): (&Image, ImageUse),
    colours: &[[f32; 4]],
) {
    for (layer, c) in colours.iter().enumerate() {
        let value = vk::ClearColorValue { float32: *c };
        unsafe {
            device.raw.cmd_clear_color_image(
                cmd,
                dst.image,
                dst.layout(),
                &value,
                &[colour.layers_range(layer as u32, 1)],
            )
        };
    }
}
