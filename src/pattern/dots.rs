//! A grid of round dots at fixed visual directions, every `spacing` degrees
//! of azimuth and elevation; the dot on the eye's line of sight is twice as
//! wide, so a camera tool can tell which dot is which (src/calibration/align).
//! Coverage from 4 × 4 samples per pixel near a dot.

use super::view::ViewGeometry;
use glam::DVec2;

pub const SAMPLES: u32 = 4;

/// How many times wider the dot on the line of sight is.
pub const ANCHOR_SCALE: f64 = 2.0;

/// The radius (degrees) of dot (i, j), at azimuth i·spacing, elevation j·spacing.
pub fn radius(i: i64, j: i64, r: f64) -> f64 {
    if i == 0 && j == 0 {
        r * ANCHOR_SCALE
    } else {
        r
    }
}

/// The fraction of pixel (x, y) inside a dot; `r` the dots' radius (degrees).
pub fn coverage(geo: &ViewGeometry, x: u32, y: u32, spacing: f64, r: f64) -> f64 {
    let centre = geo.pixel_direction_deg(x, y);
    let (i, j) = (
        (centre.x / spacing).round() as i64,
        (centre.y / spacing).round() as i64,
    );
    let dot = DVec2::new(i as f64 * spacing, j as f64 * spacing);
    let rr = radius(i, j, r);
    // The pixel's own angular size bounds how far its samples are from its centre.
    let corner = geo.direction_deg(DVec2::new(x as f64, y as f64));
    let reach = (corner - centre).length() * 1.5;
    let dist = (centre - dot).length();
    if dist > rr + reach {
        return 0.0;
    }
    if dist + reach < rr {
        return 1.0;
    }
    let mut inside = 0;
    for b in 0..SAMPLES {
        for a in 0..SAMPLES {
            let p = DVec2::new(
                x as f64 + (a as f64 + 0.5) / SAMPLES as f64,
                y as f64 + (b as f64 + 0.5) / SAMPLES as f64,
            );
            inside += ((geo.direction_deg(p) - dot).length() <= rr) as u32;
        }
    }
    inside as f64 / (SAMPLES * SAMPLES) as f64
}

/// Every dot whose centre lies on layer `geo` (more than a radius inside
/// it): its grid index (i, j) and its layer coordinates.
pub fn dots_on_layer(geo: &ViewGeometry, spacing: f64, r: f64) -> Vec<((i64, i64), DVec2)> {
    let [w, h] = geo.layer_size.map(|v| v as f64);
    let corners = [
        DVec2::ZERO,
        DVec2::new(w, 0.0),
        DVec2::new(0.0, h),
        DVec2::new(w, h),
    ]
    .map(|c| geo.direction_deg(c));
    let lo = corners
        .iter()
        .fold(DVec2::splat(f64::INFINITY), |a, c| a.min(*c));
    let hi = corners
        .iter()
        .fold(DVec2::splat(f64::NEG_INFINITY), |a, c| a.max(*c));
    let mut out = Vec::new();
    for j in (lo.y / spacing).floor() as i64..=(hi.y / spacing).ceil() as i64 {
        for i in (lo.x / spacing).floor() as i64..=(hi.x / spacing).ceil() as i64 {
            let dir = DVec2::new(i as f64 * spacing, j as f64 * spacing);
            let Some(p) = geo.layer_point_of(dir) else {
                continue;
            };
            // Whole dots only, with a pixel to spare.
            let rr = radius(i, j, r);
            let edge = [
                dir + DVec2::new(rr, 0.0),
                dir - DVec2::new(rr, 0.0),
                dir + DVec2::new(0.0, rr),
                dir - DVec2::new(0.0, rr),
            ];
            let inside = edge.iter().all(|d| {
                geo.layer_point_of(*d)
                    .is_some_and(|q| q.x >= 1.0 && q.y >= 1.0 && q.x <= w - 1.0 && q.y <= h - 1.0)
            });
            if inside {
                out.push(((i, j), p));
            }
        }
    }
    out
}
