//! Lines at fixed visual directions (grid, cross, nonius), drawn with their
//! exact coverage of each layer pixel in angle: a pixel spans an interval of
//! azimuth (between its left and right edges) and of elevation (top and
//! bottom), and a line of width W covers the part of that interval within
//! W/2 of its direction. The profile is symmetric about the line's
//! direction, so its centroid on the display is the direction's place.

use super::view::ViewGeometry;
use glam::DVec2;

/// Azimuth span of pixel (x, y) (degrees, low to high) along its middle row.
fn azimuth_span(geo: &ViewGeometry, x: u32, y: u32) -> (f64, f64) {
    let yc = y as f64 + 0.5;
    let a = geo.direction_deg(DVec2::new(x as f64, yc)).x;
    let b = geo.direction_deg(DVec2::new(x as f64 + 1.0, yc)).x;
    (a.min(b), a.max(b))
}

/// Elevation span of pixel (x, y) (degrees, low to high) along its middle column.
fn elevation_span(geo: &ViewGeometry, x: u32, y: u32) -> (f64, f64) {
    let xc = x as f64 + 0.5;
    let a = geo.direction_deg(DVec2::new(xc, y as f64)).y;
    let b = geo.direction_deg(DVec2::new(xc, y as f64 + 1.0)).y;
    (a.min(b), a.max(b))
}

/// The fraction of [lo, hi] within `hw` of `centre`.
fn overlap(lo: f64, hi: f64, centre: f64, hw: f64) -> f64 {
    let len = (hi.min(centre + hw) - lo.max(centre - hw)).max(0.0);
    if hi > lo {
        (len / (hi - lo)).min(1.0)
    } else {
        ((centre - lo).abs() <= hw) as u8 as f64
    }
}

/// The fraction of [lo, hi] within `hw` of a multiple of `spacing`.
fn periodic(lo: f64, hi: f64, spacing: f64, hw: f64) -> f64 {
    let k0 = ((lo - hw) / spacing).floor() as i64;
    let k1 = ((hi + hw) / spacing).ceil() as i64;
    (k0..=k1)
        .map(|k| overlap(lo, hi, k as f64 * spacing, hw))
        .sum::<f64>()
        .min(1.0)
}

/// Lines every `spacing` degrees of azimuth and of elevation, `hw` degrees
/// half-wide; where they cross, the brighter (not the sum).
pub fn grid(geo: &ViewGeometry, x: u32, y: u32, spacing: f64, hw: f64) -> f64 {
    let (a0, a1) = azimuth_span(geo, x, y);
    let (e0, e1) = elevation_span(geo, x, y);
    periodic(a0, a1, spacing, hw).max(periodic(e0, e1, spacing, hw))
}

/// The lines of azimuth 0 and elevation 0: the eye's line of sight.
pub fn cross(geo: &ViewGeometry, x: u32, y: u32, hw: f64) -> f64 {
    let (a0, a1) = azimuth_span(geo, x, y);
    let (e0, e1) = elevation_span(geo, x, y);
    overlap(a0, a1, 0.0, hw).max(overlap(e0, e1, 0.0, hw))
}

/// Gap between the horizontal line and the nonius lines, and their length (degrees).
pub const NONIUS_GAP_DEG: f64 = 0.25;
pub const NONIUS_LENGTH_DEG: f64 = 1.0;

/// The azimuths (seen from eye `geo`) of the nonius marks: the points
/// straight ahead of the head centre at `spacing` steps of azimuth (k = −2
/// to 2), on the plane's distance, so that both eyes' marks belong to one
/// point in the world.
pub fn nonius_azimuths(geo: &ViewGeometry, spacing: f64) -> Vec<f64> {
    let d = -geo
        .point(DVec2::new(
            geo.layer_size[0] as f64 / 2.0,
            geo.layer_size[1] as f64 / 2.0,
        ))
        .z;
    (-2..=2)
        .map(|k| {
            let x = d * (k as f64 * spacing).to_radians().tan();
            (x - geo.nodal_point.x)
                .atan2(d - (-geo.nodal_point.z))
                .to_degrees()
        })
        .collect()
}

/// Nonius lines: the left eye's above a horizontal line both eyes see (at
/// elevation 0), the right eye's below it. Aligned eyes see them continue
/// each other.
pub fn nonius(geo: &ViewGeometry, x: u32, y: u32, spacing: f64, hw: f64) -> f64 {
    let (a0, a1) = azimuth_span(geo, x, y);
    let (e0, e1) = elevation_span(geo, x, y);
    let (lo, hi) = if geo.eye == 0 {
        (NONIUS_GAP_DEG, NONIUS_GAP_DEG + NONIUS_LENGTH_DEG)
    } else {
        (-NONIUS_GAP_DEG - NONIUS_LENGTH_DEG, -NONIUS_GAP_DEG)
    };
    let along = overlap(e0, e1, (lo + hi) / 2.0, (hi - lo) / 2.0);
    let vertical: f64 = nonius_azimuths(geo, spacing)
        .into_iter()
        .map(|a| overlap(a0, a1, a, hw))
        .sum::<f64>()
        .min(1.0)
        * along;
    // The horizontal line both eyes see, between the marks' columns.
    let horizontal = overlap(e0, e1, 0.0, hw);
    vertical.max(horizontal)
}
