//! The scene pass builds only the work a scene calls for: no texture path
//! when nothing is textured, no per-frame upload when nothing moves.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{RenderOptions, Renderer};
use dioptra::scene::obj::load_scene;

#[test]
fn texture_path_and_uploads_only_when_called_for() {
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let cal = Calibration::from_toml(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny.toml"))
            .unwrap(),
        "tiny.toml",
        None,
    )
    .unwrap();
    for (spec, textured, animated) in [
        ("builtin:fronto", false, false),
        ("builtin:grating?cpd=2", false, false),
        ("builtin:default", true, false),
        ("builtin:spin", true, true),
    ] {
        let scene = load_scene(spec).unwrap();
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
        assert_eq!(r.scene_textured(), textured, "{spec}: texture path");
        assert_eq!(r.scene_animated(), animated, "{spec}: per-frame upload");
        // No built-in has a diffuse map: no image, sampler or set for one.
        assert!(!r.scene_variant().textures, "{spec}: map path");
        assert_eq!(r.scene_texture_images(), 0, "{spec}: map images");
        r.frame_for(None, Some(0.5)).unwrap();
        let layers = r.read_layers().unwrap();
        assert!(
            layers.texels.iter().any(|t| t[0] > 0.01),
            "{spec}: nothing rendered"
        );
    }
    // A scene with a map builds the map path, and only its one image.
    let asset = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/textured-planes.toml");
    let scene = load_scene(asset).unwrap();
    let r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
    assert!(r.scene_variant().textures && !r.scene_variant().checker);
    assert_eq!(r.scene_texture_images(), 1);
    drop(r);
    ctx.check_validation().unwrap();
}
