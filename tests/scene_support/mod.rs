//! CPU geometry for checking rendered scene layers: the ray of a layer
//! pixel's centre, where it meets surfaces, and a renderer on a validating
//! context.
#![allow(dead_code)] // not every test binary uses every helper

use dioptra::calibration::Calibration;
use dioptra::frame_plan::view_layout::ViewLayout;
use glam::{DMat4, DVec3, DVec4};

/// The eye (nodal point) and unit direction of the ray through the centre of
/// pixel (x, y) of view `v`'s layer, from the view's own f32 matrix (what the
/// GPU uses) through the guard-band viewport.
pub fn pixel_ray(
    cal: &Calibration,
    layout: &ViewLayout,
    v: usize,
    x: u32,
    y: u32,
) -> (DVec3, DVec3) {
    let view = &layout.views[v];
    let eye = cal.eyes[view.eye].nodal_point;
    let ndc = |p: f64, i: usize| {
        (p - layout.viewport_offset[i] as f64) / layout.viewport_size[i] as f64 * 2.0 - 1.0
    };
    let (nx, ny) = (ndc(x as f64 + 0.5, 0), ndc(y as f64 + 0.5, 1));
    let inv = DMat4::from_cols_array(&view.matrix.to_cols_array().map(|c| c as f64)).inverse();
    // A point on the near clip plane (reversed Z: z_ndc = 1 there).
    let p = inv * DVec4::new(nx, ny, 1.0, 1.0);
    let p = p.truncate() / p.w;
    (eye, (p - eye).normalize())
}

/// Where the ray meets the plane z = `z` (head frame).
pub fn hit_z(origin: DVec3, dir: DVec3, z: f64) -> DVec3 {
    origin + dir * ((z - origin.z) / dir.z)
}

/// Distance from `c` to the ray's line.
pub fn ray_distance(origin: DVec3, dir: DVec3, c: DVec3) -> f64 {
    let w = c - origin;
    (w - dir * w.dot(dir)).length()
}

pub fn tiny_calibration() -> Calibration {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny.toml");
    Calibration::from_toml(&std::fs::read_to_string(path).unwrap(), "tiny.toml", None).unwrap()
}

/// A fresh folder under the system temp dir.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One layer pixel's width (m) at `distance_m` from the eyes, for view `view`.
pub fn pixel_width_at(
    cal: &Calibration,
    view: &dioptra::frame_plan::view_layout::ViewParams,
    distance_m: f64,
) -> f64 {
    let rect = &cal.planes[view.plane].rect;
    (rect.lower_right - rect.lower_left).length() / view.layer_size[0] as f64 * distance_m
        / cal.planes[view.plane].distance_m
}
