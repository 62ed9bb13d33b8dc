//! Diffuse maps on lavapipe (validation on): a textured quad at the mid
//! plane's distance shows, on that plane's layers, the map as a CPU bilinear
//! sample of the image predicts at every pixel; PNG and JPEG; a map that is
//! missing or broken is a warning and the default material.

mod scene_support;

use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{RenderOptions, Renderer};
use dioptra::scene::file::from_toml;
use dioptra::scene::texture::srgb_to_linear;
use dioptra::scene::Texture;
use scene_support::{hit_z, pixel_ray, temp_dir};
use std::path::Path;

const W: u32 = 32;
const H: u32 = 24;

/// 4 x 3 blocks of 8 x 8 texels, each block its own colour, so orientation
/// and placement errors show.
fn blocks() -> image::RgbImage {
    image::RgbImage::from_fn(W, H, |x, y| {
        let (bx, by) = (x / 8, y / 8);
        image::Rgb([
            (40 + 60 * bx) as u8,
            (30 + 90 * by) as u8,
            (230 - 50 * bx - 30 * by) as u8,
        ])
    })
}

const QUAD_W: f64 = 0.032;
const QUAD_H: f64 = 0.024;

fn scene_text(file: &str, d: f64) -> String {
    format!(
        r#"
effects = ["textures"]
[[objects]]
primitive = "quad"
diopters = {d}
scale = [{QUAD_W}, {QUAD_H}, 1.0]
material = {{ texture = "{file}", unlit = true }}
"#
    )
}

/// Linear texel (x, y) of `t`, wrapped (the sampler repeats).
fn texel(t: &Texture, x: i64, y: i64) -> [f64; 3] {
    let (w, h) = (t.width as i64, t.height as i64);
    t.linear(x.rem_euclid(w) as u32, y.rem_euclid(h) as u32)
        .map(|c| c as f64)
}

/// Vulkan's bilinear sample at (s, t) in 0..1 (t down from the top row), and
/// the largest spread of the four texels (per channel, max over channels).
fn bilinear(t: &Texture, s: f64, tt: f64) -> ([f64; 3], f64) {
    let (u, v) = (s * t.width as f64 - 0.5, tt * t.height as f64 - 0.5);
    let (i, j) = (u.floor() as i64, v.floor() as i64);
    let (a, b) = (u - u.floor(), v - v.floor());
    let q = [
        texel(t, i, j),
        texel(t, i + 1, j),
        texel(t, i, j + 1),
        texel(t, i + 1, j + 1),
    ];
    let mut out = [0.0; 3];
    let mut spread = 0.0f64;
    for c in 0..3 {
        out[c] = (1.0 - a) * (1.0 - b) * q[0][c]
            + a * (1.0 - b) * q[1][c]
            + (1.0 - a) * b * q[2][c]
            + a * b * q[3][c];
        let (lo, hi) = q.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p[c]), hi.max(p[c]))
        });
        spread = spread.max(hi - lo);
    }
    (out, spread)
}

/// Renders the quad with map `file` (in `dir`) and checks every pixel of the
/// mid plane's layers at least a pixel inside the quad against `expected`.
fn check_textured_quad(dir: &Path, file: &str, expected: &Texture) {
    let cal = Calibration::builtin();
    let mid = 1;
    let d = cal.planes[mid].diopters();
    let scene = from_toml(&scene_text(file, d), "quad.toml", dir).unwrap();
    assert_eq!(scene.textures.len(), 1);
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let bits = unsafe {
        ctx.device
            .instance
            .raw
            .get_physical_device_properties(ctx.device.physical.raw)
    }
    .limits
    .sub_texel_precision_bits;
    let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
    assert!(r.scene_variant().textures);
    r.frame().unwrap();
    let layers = r.read_layers().unwrap();
    let z = -1.0 / d;
    let mut checked = 0;
    let mut worst = 0.0f64;
    for (v, view) in r.layout.views.iter().enumerate() {
        if view.plane != mid {
            continue;
        }
        // One pixel of this view (the quad lies in the plane), in quad uv units.
        let rect = &cal.planes[mid].rect;
        let px_m = (rect.lower_right - rect.lower_left).length() / view.layer_size[0] as f64;
        let px_uv = px_m / QUAD_W;
        let margin = 1.5 * px_uv;
        for y in 0..view.layer_size[1] {
            for x in 0..view.layer_size[0] {
                let (o, dir) = pixel_ray(&cal, &r.layout, v, x, y);
                let p = hit_z(o, dir, z);
                let (u, vv) = (p.x / QUAD_W + 0.5, p.y / QUAD_H + 0.5);
                if !(u > margin && u < 1.0 - margin && vv > margin && vv < 1.0 - margin) {
                    continue;
                }
                // uv (0, 0) is the map's lower left; row 0 its top.
                let (want, spread) = bilinear(expected, u, 1.0 - vv);
                let got = layers.get(v, x, y);
                for c in 0..3 {
                    // f16 texels and f16 layers (2^-11 relative each), the
                    // depth filter's weight at the plane (within 2^-10), the
                    // filter's fixed-point weights (2^-bits per axis) on the
                    // texels' spread.
                    let tol = want[c] * (2.0 * 2f64.powi(-11) + 2f64.powi(-10))
                        + spread * 2.0 * 2f64.powi(-(bits as i32))
                        + 1e-6;
                    let err = (got[c] as f64 - want[c]).abs();
                    worst = worst.max(err / tol);
                    assert!(
                        err <= tol,
                        "{file}: view {v} pixel ({x}, {y}) uv ({u:.4}, {vv:.4}) channel {c}: got {}, CPU bilinear {} (tol {tol:.2e})",
                        got[c],
                        want[c]
                    );
                }
                checked += 1;
            }
        }
    }
    // The quad is about 4.7 x 3.5 degrees: tens of thousands of pixels per eye.
    assert!(checked > 20_000, "{file}: only {checked} pixels checked");
    eprintln!("{file}: {checked} pixels, worst error {worst:.2} of tolerance");
    drop(r);
    ctx.check_validation().unwrap();
}

#[test]
fn png_map_on_a_quad_matches_the_cpu_bilinear_sample() {
    let dir = temp_dir("texture-png");
    let img = blocks();
    img.save(dir.join("blocks.png")).unwrap();
    // The expectation from the pixels written, not from the loader.
    let expected = Texture {
        source: "blocks".into(),
        width: W,
        height: H,
        rgba: img.pixels().flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
    };
    check_textured_quad(&dir, "blocks.png", &expected);
    // And the loader decodes exactly those texels.
    let t = Texture::load(&dir.join("blocks.png")).unwrap();
    assert_eq!(t.rgba, expected.rgba);
    assert_eq!(expected.linear(9, 17)[0], srgb_to_linear(100));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn jpeg_map_on_a_quad_matches_the_cpu_bilinear_sample() {
    let dir = temp_dir("texture-jpeg");
    let file = std::fs::File::create(dir.join("blocks.jpg")).unwrap();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(file, 95);
    enc.encode_image(&blocks()).unwrap();
    // JPEG is lossy: the expectation is the decoded file.
    let expected = Texture::load(&dir.join("blocks.jpg")).unwrap();
    check_textured_quad(&dir, "blocks.jpg", &expected);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_or_broken_map_is_the_default_material() {
    let dir = temp_dir("texture-bad");
    std::fs::write(dir.join("broken.png"), b"not a png").unwrap();
    for file in ["missing.png", "broken.png"] {
        let s = from_toml(&scene_text(file, 2.5), "quad.toml", &dir).unwrap();
        assert!(s.textures.is_empty(), "{file}");
        assert_eq!(s.objects[0].material.texture, None, "{file}");
    }
    // An OBJ whose MTL names a missing map: one warning naming the map.
    std::fs::write(
        dir.join("m.mtl"),
        "newmtl a\nKd 0.5 0.5 0.5\nmap_Kd gone.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n",
    )
    .unwrap();
    let m = dioptra::scene::obj::load_model(&dir.join("m.obj")).unwrap();
    let w: Vec<_> = m
        .warnings
        .iter()
        .filter(|w| w.contains("gone.png"))
        .collect();
    assert_eq!(w.len(), 1, "{:?}", m.warnings);
    assert!(m.parts[0].texture.is_none() && m.textures.is_empty());
    assert_eq!(m.parts[0].diffuse, Some(glam::Vec3::splat(0.5)));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn obj_map_kd_is_loaded_with_its_uvs() {
    let dir = temp_dir("texture-obj");
    blocks().save(dir.join("b.png")).unwrap();
    std::fs::write(dir.join("m.mtl"), "newmtl a\nmap_Kd b.png\n").unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0.25 1\nusemtl a\nf 1/1 2/2 3/3\n",
    )
    .unwrap();
    let m = dioptra::scene::obj::load_model(&dir.join("m.obj")).unwrap();
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    assert_eq!(m.parts[0].texture, Some(0));
    assert_eq!((m.textures[0].width, m.textures[0].height), (W, H));
    let uvs: Vec<[f32; 2]> = m.parts[0].mesh.vertices.iter().map(|v| v.uv).collect();
    assert!(uvs.contains(&[0.25, 1.0]), "{uvs:?}");
    // In a scene: white under the map (no Kd), the map's index in the scene.
    let s = dioptra::scene::obj::model_scene(&dir.join("m.obj"), 0.4).unwrap();
    assert_eq!(s.textures.len(), 1);
    assert_eq!(s.objects[0].material.texture, Some(0));
    assert_eq!(s.objects[0].material.colour, glam::Vec3::ONE);
    std::fs::remove_dir_all(&dir).ok();
}
