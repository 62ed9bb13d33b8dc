//! Built-in stimuli: parameters, their errors, the grating's cycles per
//! degree, and every built-in rendering on lavapipe with validation on.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::ContextOptions;
use dioptra::render::headless::render;
use dioptra::render::renderer::RenderOptions;
use dioptra::scene::builtin::NAMES;
use dioptra::scene::load_scene;
use glam::Vec3;

#[test]
fn bad_specs_are_one_line_errors_naming_the_key() {
    for (spec, want) in [
        ("builtin:nope", "nope"),
        ("builtin:grating?cdp=3", "'cdp'"),
        ("builtin:grating?cpd=abc", "'cpd'"),
        ("builtin:grating?cpd=inf", "'cpd'"),
        ("builtin:grating?contrast=2", "'contrast'"),
        ("builtin:grating?distance_m=0.4&diopters=2", "diopters"),
        ("builtin:ramp?near_m=0.5&far_m=0.3", "'far_m'"),
        ("builtin:fuse?seed=-1", "'seed'"),
        ("builtin:fuse?dots", "dots"),
        ("builtin:default?x=1", "'x'"),
    ] {
        let msg = format!("{:#}", load_scene(spec).expect_err(spec));
        assert!(!msg.contains('\n') && msg.contains(want), "{spec}: {msg}");
    }
}

#[test]
fn grating_is_exact_in_cycles_per_degree_from_the_head_centre() {
    for (cpd, d) in [(2.0f32, 0.394f32), (7.5, 0.311)] {
        let s = load_scene(&format!(
            "builtin:grating?cpd={cpd}&distance_m={d}&contrast=0.8"
        ))
        .unwrap();
        let verts = &s.meshes[0].vertices;
        assert!(s.objects.iter().all(|o| o.material.unlit));
        for v in verts {
            let p = Vec3::from(v.position);
            assert!((p.z + d).abs() < 1e-6, "fronto-parallel at {d}");
            let deg = (p.x / -p.z).atan().to_degrees();
            let want = 0.5 * (1.0 + 0.8 * (std::f32::consts::TAU * cpd * deg).sin());
            assert!(
                (v.colour[0] - want).abs() < 2e-3,
                "at {deg} deg: {} vs {want}",
                v.colour[0]
            );
        }
        // 16 vertex columns per cycle: linear interpolation stays within 2 %.
        let cols = verts.len() / 2;
        assert!(cols as f32 >= 16.0 * cpd * 8.0);
    }
}

#[test]
fn fuse_is_deterministic_in_its_seed() {
    let a = load_scene("builtin:fuse?seed=7&dots=50").unwrap();
    let b = load_scene("builtin:fuse?seed=7&dots=50").unwrap();
    let c = load_scene("builtin:fuse?seed=8&dots=50").unwrap();
    assert_eq!(a.meshes, b.meshes);
    assert_ne!(a.meshes, c.meshes);
    assert_eq!(a.triangles(), 100);
    // The central square is nearer by offset_d diopters.
    let f = load_scene("builtin:fuse?diopters=2&offset_d=0.5&dots=400").unwrap();
    let zs: Vec<f32> = f.meshes[0]
        .vertices
        .iter()
        .map(|v| -v.position[2])
        .collect();
    assert!(zs
        .iter()
        .all(|&z| (z - 0.5).abs() < 1e-5 || (z - 0.4).abs() < 1e-5));
    assert!(zs.iter().any(|&z| (z - 0.4).abs() < 1e-5));
}

#[test]
fn every_builtin_renders() {
    let cal = Calibration::builtin();
    for name in NAMES {
        let spec = format!("builtin:{name}");
        let scene = load_scene(&spec).unwrap();
        let r = render(
            &cal,
            &scene,
            RenderOptions::default(),
            1,
            &ContextOptions::validating(),
        )
        .unwrap_or_else(|e| panic!("{spec}: {e:#}"));
        assert_eq!(r.validation_errors, 0);
        let lit = r
            .display
            .iter()
            .filter(|p| p.iter().any(|&c| c > 0))
            .count();
        assert!(lit > 1000, "{spec}: only {lit} lit pixels");
    }
}
