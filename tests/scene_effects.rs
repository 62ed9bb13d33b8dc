//! The scene pass builds only the work a scene calls for: no texture path
//! when nothing is textured, no per-frame upload when nothing moves.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{RenderOptions, Renderer};
use dioptra::scene::load_scene;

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

/// A scene file's effects choose the pipeline: what a scene uses must be
/// declared (one-line error naming the file and the key that uses it); what is
/// declared is built, used or not.
#[test]
fn effects_drive_the_pipeline() {
    use dioptra::scene::file::from_toml;
    let cal = Calibration::from_toml(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny.toml"))
            .unwrap(),
        "tiny.toml",
        None,
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("dioptra-effects-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbImage::from_pixel(4, 4, image::Rgb([200, 100, 50]))
        .save(dir.join("m.png"))
        .unwrap();
    std::fs::write(
        dir.join("shiny.mtl"),
        "newmtl s\nKd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 20\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("shiny.obj"),
        "mtllib shiny.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl s\nf 1 2 3\n",
    )
    .unwrap();
    let obj = "[[objects]]\nprimitive = \"quad\"\nposition_m = [0, 0, -0.4]\nscale = 0.05\n";
    let model = "[[objects]]\nmodel = \"shiny.obj\"\nposition_m = [0, 0, -0.4]\nscale = 0.05\n";
    for (text, key, effect) in [
        (
            format!("{obj}material = {{ texture = \"m.png\" }}\n"),
            "objects[0].material.texture",
            "textures",
        ),
        (
            format!("{obj}material = {{ specular = [1, 1, 1] }}\n"),
            "objects[0].material.specular",
            "specular",
        ),
        (
            format!("effects = [\"textures\"]\n{obj}{model}"),
            "objects[1].model",
            "specular",
        ),
        (
            format!("{obj}translate = {{ axis = [1, 0, 0], amplitude_m = 0.01, period_s = 1 }}\n"),
            "objects[0].translate",
            "animation",
        ),
    ] {
        let e = from_toml(&text, "fx.toml", &dir).expect_err(&text);
        let msg = format!("{e:#}");
        assert!(
            !msg.contains('\n')
                && msg.starts_with(&format!("fx.toml: {key}: "))
                && msg.contains(&format!("\"{effect}\"")),
            "{msg}"
        );
    }
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    for (text, textures, images, specular) in [
        // Nothing declared: no texture path, no image, sampler or set.
        (obj.to_string(), false, 0, false),
        // Declared, unused: the path is built, over one white texel.
        (format!("effects = [\"textures\"]\n{obj}"), true, 1, false),
        (format!("effects = [\"textures\", \"specular\"]\n{obj}material = {{ texture = \"m.png\" }}\n{model}"), true, 1, true),
        // A map that cannot be loaded: the default material, path as declared.
        (format!("effects = [\"textures\"]\n{obj}material = {{ texture = \"gone.png\" }}\n"), true, 1, false),
    ] {
        let scene = from_toml(&text, "fx.toml", &dir).unwrap_or_else(|e| panic!("{e:#}"));
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
        let v = r.scene_variant();
        assert_eq!((v.textures, r.scene_texture_images(), v.specular), (textures, images, specular), "{text}");
        r.frame().unwrap();
    }
    ctx.check_validation().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}
