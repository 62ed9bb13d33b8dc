//! Blinn-Phong on lavapipe (validation on): a lit, shiny quad at the mid
//! plane's distance matches a CPU Blinn-Phong evaluation, from each eye's own
//! position, at every pixel of every layer; the highlights sit straight ahead
//! of each eye, so the two eyes' layers differ.

mod scene_support;

use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{LayerFormat, RenderOptions, Renderer};
use dioptra::scene::file::from_toml;
use glam::DVec3;
use scene_support::{hit_z, pixel_ray, pixel_width_at};
use std::path::Path;

const KD: f64 = 0.3;
const KS: [f64; 3] = [0.6, 0.5, 0.4];
const SHININESS: f64 = 200.0;
const LIGHT: f64 = 0.7;
const AMBIENT: f64 = 0.1;

#[test]
fn specular_highlight_matches_cpu_blinn_phong_in_each_eye() {
    let cal = Calibration::builtin();
    let d = cal.planes[1].distance_m;
    // The light travels straight ahead (-z), so on a quad facing +z the
    // highlight is where the view direction is the normal: in front of each eye.
    let text = format!(
        r#"
effects = ["lighting", "specular"]
[light]
direction = [0, 0, -1]
colour = [{LIGHT}, {LIGHT}, {LIGHT}]
ambient = [{AMBIENT}, {AMBIENT}, {AMBIENT}]
[[objects]]
primitive = "quad"
position_m = [0, 0, {z}]
scale = [0.2, 0.1, 1]
material = {{ colour = [{KD}, {KD}, {KD}], specular = [{}, {}, {}], shininess = {SHININESS} }}
"#,
        KS[0],
        KS[1],
        KS[2],
        z = -d
    );
    let scene = from_toml(&text, "shiny.toml", Path::new(".")).unwrap();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    // No depth filter (every layer shows the quad, weight 1) and f32 layers,
    // so the comparison is with the shading alone.
    let options = RenderOptions {
        filter: None,
        layer_format: LayerFormat::F32,
        ..RenderOptions::default()
    };
    let mut r = Renderer::new(&ctx.device, &cal, &scene, options).unwrap();
    assert!(r.scene_variant().specular);
    r.frame().unwrap();
    let layers = r.read_layers().unwrap();
    let n = DVec3::Z;
    let l = DVec3::Z;
    let mut peaks = Vec::new();
    let mut centroids = Vec::new();
    let mut worst = 0.0f64;
    for (v, view) in r.layout.views.iter().enumerate() {
        let mut peak = (0.0f32, 0, 0);
        for y in 0..view.layer_size[1] {
            for x in 0..view.layer_size[0] {
                let (o, dir) = pixel_ray(&cal, &r.layout, v, x, y);
                let p = hit_z(o, dir, -d);
                let h = (l + (o - p).normalize()).normalize();
                let lambert = n.dot(l).max(0.0);
                let got = layers.get(v, x, y);
                for c in 0..3 {
                    let spec = KS[c] * LIGHT * n.dot(h).max(0.0).powf(SHININESS);
                    let want = KD * (AMBIENT + LIGHT * lambert) + spec;
                    // f32 shading: the relative error of n.h (a few ulp after
                    // two normalizations) is raised to the power N, so the
                    // highlight's relative error is about N times 2^-22.
                    let tol = want * 2f64.powi(-22) * (SHININESS + 8.0) + spec * 1e-5;
                    let err = (got[c] as f64 - want).abs();
                    worst = worst.max(err / tol);
                    assert!(
                        err <= tol,
                        "view {v} pixel ({x}, {y}) channel {c}: got {}, CPU Blinn-Phong {want} (tol {tol:.2e})",
                        got[c]
                    );
                }
                if got[0] > peak.0 {
                    peak = (got[0], x, y);
                }
            }
        }
        peaks.push(peak);
        // The highlight is symmetric about the point straight ahead of this
        // view's eye, and the quad is parallel to the image plane (pixels are
        // uniform on it): the centroid of its brighter half lands there.
        let base = (KD * (AMBIENT + LIGHT)) as f32;
        let half = base + 0.5 * (peak.0 - base);
        let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for y in 0..view.layer_size[1] {
            for x in 0..view.layer_size[0] {
                let g = layers.get(v, x, y)[0];
                if g > half {
                    let w = (g - base) as f64;
                    sw += w;
                    sx += w * (x as f64 + 0.5);
                    sy += w * (y as f64 + 0.5);
                }
            }
        }
        let (cx, cy) = (sx / sw, sy / sw);
        let e = view.eye_position.as_dvec3();
        let px_m = pixel_width_at(&cal, view, d);
        // The centroid pixel's ray (rounded to a pixel, then the remainder).
        let (o, dir) = pixel_ray(&cal, &r.layout, v, cx as u32, cy as u32);
        let p = hit_z(o, dir, -d);
        let (fx, fy) = (cx.fract() - 0.5, cy.fract() - 0.5);
        let (px, py) = (p.x + fx * px_m, p.y - fy * px_m);
        centroids.push(DVec3::new(px, py, -d));
        assert!(
            (px - e.x).abs() <= 0.25 * px_m && (py - e.y).abs() <= 0.25 * px_m,
            "view {v}: highlight centroid at ({px:.5}, {py:.5}), eye at ({:.5}, {:.5}), pixel {px_m:.2e} m",
            e.x,
            e.y
        );
    }
    eprintln!("worst error {worst:.2} of tolerance");
    // The eyes differ: their highlights are an interpupillary distance apart
    // on the quad, and where the left eye sees its highlight the right eye
    // sees it much dimmer (n.h = cos 4.5 degrees there: 0.54 of the peak's
    // specular term at N = 200).
    let planes = cal.planes.len();
    let ipd = (cal.eyes[1].nodal_point - cal.eyes[0].nodal_point).length();
    for plane in 0..planes {
        let (a, b) = (centroids[plane], centroids[planes + plane]);
        assert!(((b - a).length() - ipd).abs() < 1e-4, "{a} vs {b}");
        let right = &r.layout.views[planes + plane];
        let c = right.matrix * a.as_vec3().extend(1.0);
        let px = |ndc: f32, i: usize| {
            (r.layout.viewport_offset[i] as f32
                + (ndc + 1.0) / 2.0 * r.layout.viewport_size[i] as f32) as u32
        };
        let (x, y) = (px(c.x / c.w, 0), px(c.y / c.w, 1));
        let there = layers.get(planes + plane, x, y)[0];
        let base = (KD * (AMBIENT + LIGHT)) as f32;
        assert!(
            there - base < 0.6 * (peaks[plane].0 - base),
            "plane {plane}: right eye at the left highlight {there}, left peak {}",
            peaks[plane].0
        );
    }
    drop(r);
    ctx.check_validation().unwrap();
}

#[test]
fn specular_path_only_for_specular_scenes() {
    let cal = scene_support::tiny_calibration();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let obj = "[[objects]]\nprimitive = \"cube\"\nposition_m = [0, 0, -0.4]\nscale = 0.02\n";
    for (text, specular) in [
        (obj.to_string(), false),
        (
            format!("effects = [\"specular\"]\n{obj}material = {{ specular = [0.5, 0.5, 0.5] }}\n"),
            true,
        ),
        // Declared but unused (unlit: nothing to highlight) is allowed, and
        // the declaration is what builds the path.
        (
            format!(
                "effects = [\"specular\"]\n{obj}material = {{ specular = [0.5, 0.5, 0.5], unlit = true }}\n"
            ),
            true,
        ),
        // Unlit and undeclared: no specular use, no path.
        (
            format!("{obj}material = {{ specular = [0.5, 0.5, 0.5], unlit = true }}\n"),
            false,
        ),
    ] {
        let scene = from_toml(&text, "t.toml", Path::new(".")).unwrap();
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
        assert_eq!(r.scene_variant().specular, specular, "{text}");
        r.frame().unwrap();
    }
    ctx.check_validation().unwrap();
}
