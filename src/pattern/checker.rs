//! A checkerboard of squares `spacing` degrees of azimuth and elevation on a
//! side, corners on the eye's line of sight; edges antialiased by 4 × 4
//! samples per pixel.

use super::view::ViewGeometry;
use glam::DVec2;

pub const SAMPLES: u32 = 4;

pub fn coverage(geo: &ViewGeometry, x: u32, y: u32, spacing: f64) -> f64 {
    let mut lit = 0;
    for j in 0..SAMPLES {
        for i in 0..SAMPLES {
            let p = DVec2::new(
                x as f64 + (i as f64 + 0.5) / SAMPLES as f64,
                y as f64 + (j as f64 + 0.5) / SAMPLES as f64,
            );
            let d = geo.direction_deg(p) / spacing;
            lit += ((d.x.floor() + d.y.floor()) as i64).rem_euclid(2);
        }
    }
    lit as f64 / (SAMPLES * SAMPLES) as f64
}
