//! Translation animation on lavapipe (validation on): a quad moving to and fro
//! covers, at each time asked for, exactly the pixels the CPU predicts from
//! offset(t) = axis · amplitude · sin(2π t / period).

mod scene_support;

use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{LayerFormat, RenderOptions, Renderer};
use dioptra::scene::file::from_toml;
use glam::DVec3;
use scene_support::{hit_z, pixel_ray, pixel_width_at, tiny_calibration};
use std::path::Path;

const SIDE: f64 = 0.012;
const AMPLITUDE: f64 = 0.01;
const PERIOD: f64 = 2.0;

#[test]
fn translating_quad_is_where_the_cpu_predicts() {
    let cal = tiny_calibration();
    let d = cal.planes[1].distance_m;
    let axis = DVec3::new(3.0, 1.0, 0.0).normalize();
    let text = format!(
        r#"
effects = ["animation"]
[[objects]]
primitive = "quad"
position_m = [0.002, -0.001, {z}]
scale = [{SIDE}, {SIDE}, 1]
material = {{ colour = [1, 1, 1], unlit = true }}
translate = {{ axis = [3, 1, 0], amplitude_m = {AMPLITUDE}, period_s = {PERIOD} }}
"#,
        z = -d
    );
    let scene = from_toml(&text, "moving.toml", Path::new(".")).unwrap();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let options = RenderOptions {
        filter: None,
        layer_format: LayerFormat::F32,
        ..RenderOptions::default()
    };
    // Vertices snap to the rasteriser's sub-pixel grid: a pixel centre that
    // close to an edge may fall either way.
    let bits = unsafe {
        ctx.device
            .instance
            .raw
            .get_physical_device_properties(ctx.device.physical.raw)
    }
    .limits
    .sub_pixel_precision_bits;
    let tie_px = 2f64.powi(-(bits as i32));
    let mut r = Renderer::new(&ctx.device, &cal, &scene, options).unwrap();
    assert!(r.scene_animated());
    let mut lit_counts = Vec::new();
    for t in [0.0, 0.5, 1.3, 0.25, 7.77] {
        r.frame_for(None, Some(t)).unwrap();
        let layers = r.read_layers().unwrap();
        let s = AMPLITUDE * (std::f64::consts::TAU * t / PERIOD).sin();
        let centre = DVec3::new(0.002, -0.001, -d) + axis * s;
        let (mut lit, mut ties) = (0, 0);
        for (v, view) in r.layout.views.iter().enumerate() {
            let px_m = pixel_width_at(&cal, view, d);
            for y in 0..view.layer_size[1] {
                for x in 0..view.layer_size[0] {
                    let (o, dir) = pixel_ray(&cal, &r.layout, v, x, y);
                    let p = hit_z(o, dir, -d) - centre;
                    // Signed distance (m) of the pixel centre inside the quad's edges.
                    let inside = (SIDE / 2.0 - p.x.abs()).min(SIDE / 2.0 - p.y.abs());
                    let got = layers.get(v, x, y)[0] > 0.5;
                    if inside.abs() < tie_px * px_m {
                        ties += 1; // on an edge: the rasteriser's tie rule decides
                        continue;
                    }
                    assert_eq!(
                        got,
                        inside > 0.0,
                        "t {t}: view {v} pixel ({x}, {y}) is {}lit; CPU: {:.3} px inside",
                        if got { "" } else { "not " },
                        inside / px_m
                    );
                    lit += got as usize;
                }
            }
        }
        // An edge may run along a row of pixel centres, but most are clear.
        assert!(
            ties * 4 < lit,
            "t {t}: {ties} pixel centres on edges, {lit} lit"
        );
        lit_counts.push(lit);
    }
    // Every view of the quad is about 9 x 9 pixels here.
    assert!(lit_counts.iter().all(|&n| n > 6 * 50), "{lit_counts:?}");
    drop(r);
    ctx.check_validation().unwrap();
}

#[test]
fn translate_values_are_checked() {
    let obj =
        "effects = [\"animation\"]\n[[objects]]\nprimitive = \"cube\"\nposition_m = [0, 0, -0.4]\n";
    for (t, key) in [
        (
            "{ axis = [0, 0, 0], amplitude_m = 0.01, period_s = 1 }",
            "objects[0].translate.axis",
        ),
        (
            "{ axis = [1, 0, 0], amplitude_m = -1, period_s = 1 }",
            "objects[0].translate.amplitude_m",
        ),
        (
            "{ axis = [1, 0, 0], amplitude_m = 0.01, period_s = 0 }",
            "objects[0].translate.period_s",
        ),
        (
            "{ axis = [1, 0, 0], amplitude_m = 0.01 }",
            "objects[0].translate",
        ),
    ] {
        let text = format!("{obj}translate = {t}\n");
        let msg = format!(
            "{:#}",
            from_toml(&text, "bad.toml", Path::new(".")).unwrap_err()
        );
        assert!(
            !msg.contains('\n') && msg.starts_with("bad.toml: ") && msg.contains(key),
            "{key}: {msg}"
        );
    }
    // Undeclared animation names the effects key.
    let text = "[[objects]]\nprimitive = \"cube\"\nposition_m = [0, 0, -0.4]\ntranslate = { axis = [1, 0, 0], amplitude_m = 0.01, period_s = 1 }\n";
    let msg = format!(
        "{:#}",
        from_toml(text, "bad.toml", Path::new(".")).unwrap_err()
    );
    assert!(
        msg.starts_with("bad.toml: objects[0].translate: ") && msg.contains("\"animation\""),
        "{msg}"
    );
}
