//! Scene files: every file in `assets/` loads and renders on lavapipe with
//! validation on; bad keys and values are one-line errors naming file and key.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::ContextOptions;
use dioptra::render::headless::render;
use dioptra::render::renderer::RenderOptions;
use dioptra::scene::file::from_toml;
use dioptra::scene::load_scene;
use std::path::Path;

fn opts() -> RenderOptions {
    RenderOptions::default()
}

#[test]
fn every_shipped_scene_loads_and_renders() {
    let cal = Calibration::builtin();
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets"));
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let scene = load_scene(p.to_str().unwrap()).unwrap_or_else(|e| panic!("{e:#}"));
        let r = render(&cal, &scene, opts(), 2, &ContextOptions::validating())
            .unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
        assert_eq!(r.validation_errors, 0);
        let lit = r
            .display
            .iter()
            .filter(|p| p.iter().any(|&c| c > 0))
            .count();
        assert!(lit > 1000, "{}: only {lit} lit pixels", p.display());
        n += 1;
    }
    assert!(n >= 2, "{n} scene files in assets/");
}

#[test]
fn scene_file_builds_what_it_says() {
    let s = from_toml(
        r#"
effects = ["lighting", "animation"]
[light]
ambient = [0.1, 0.1, 0.1]
[[objects]]
primitive = "cube"
diopters = 2.0
offset_m = [0.01, 0.02]
scale = 0.5
spin = { axis = [0, 2, 0], deg_per_s = 180 }
material = { colour = [1, 0, 0], unlit = true }
"#,
        "t.toml",
        Path::new("."),
    )
    .unwrap();
    assert_eq!(s.objects.len(), 1);
    let m = s.objects[0].model;
    assert!((m.w_axis.truncate() - glam::Vec3::new(0.01, 0.02, -0.5)).length() < 1e-6);
    assert!((m.x_axis.truncate().length() - 0.5).abs() < 1e-6);
    assert!(s.objects[0].material.unlit);
    assert_eq!(s.ambient, glam::Vec3::splat(0.1));
    assert_eq!(s.spins.len(), 1);
    assert!((s.spins[0].rad_per_s - std::f32::consts::PI).abs() < 1e-6);
    assert_eq!(s.spins[0].axis, glam::Vec3::Y);
}

#[test]
fn bad_keys_and_values_name_file_and_key() {
    let obj = "[[objects]]\nprimitive = \"cube\"\nposition_m = [0, 0, -0.4]\n";
    let cases = [
        ("colr = 1\n".to_string() + obj, "colr"),
        (format!("{obj}colour = [1, 1, 1]\n"), "colour"),
        (format!("{obj}scale = \"big\"\n"), "objects[0].scale"),
        (format!("{obj}scale = -1.0\n"), "objects[0].scale"),
        (
            format!("{obj}material = {{ checker = \"x\" }}\n"),
            "objects[0].material",
        ),
        (format!("{obj}material = {{ shiny = 1 }}\n"), "shiny"),
        (
            format!("{obj}[[objects]]\nprimitive = \"cone\"\ndiopters = 2\n"),
            "objects[1].primitive",
        ),
        (
            format!("{obj}[[objects]]\nprimitive = \"quad\"\n"),
            "objects[1].position_m",
        ),
        (
            format!("{obj}[[objects]]\nprimitive = \"quad\"\ndiopters = -2\n"),
            "objects[1].diopters",
        ),
        (
            format!("{obj}[[objects]]\nmodel = \"missing.obj\"\ndiopters = 2\n"),
            "objects[1].model",
        ),
        (format!("effects = [\"sparkle\"]\n{obj}"), "effects[0]"),
        (
            format!("[light]\ndirection = [0, 0, 0]\n{obj}"),
            "light.direction",
        ),
        (format!("[light]\nspeed = 1\n{obj}"), "speed"),
        (format!("{obj}material = {{ checker = 4 }}\n"), "effects"),
        (
            format!("{obj}spin = {{ axis = [0, 1, 0], deg_per_s = 1 }}\n"),
            "effects",
        ),
        (
            format!("{obj}rotation_deg = [0, nan, 0]\n"),
            "objects[0].rotation_deg",
        ),
        ("".to_string(), "objects"),
    ];
    for (text, key) in cases {
        let e = from_toml(&text, "bad.toml", Path::new(".")).expect_err(&text);
        let msg = format!("{e:#}");
        assert!(!msg.contains('\n'), "one line: {msg}");
        assert!(msg.starts_with("bad.toml: "), "names the file: {msg}");
        assert!(msg.contains(key), "names {key}: {msg}");
    }
}

#[test]
fn load_scene_names_the_file() {
    let dir = std::env::temp_dir().join(format!("dioptra-scene-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.toml");
    std::fs::write(
        &p,
        "[[objects]]\nprimitive = \"cube\"\nposition = [0, 0, -1]\n",
    )
    .unwrap();
    let msg = format!("{:#}", load_scene(p.to_str().unwrap()).unwrap_err());
    assert!(
        msg.contains(&p.display().to_string()) && msg.contains("position"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
