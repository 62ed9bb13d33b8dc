//! Marker geometry: small emissive squares, placed in the head frame, land on
//! the CPU-projected pixel within 0.5 px in every layer (the exact off-axis
//! projection of each view) and in every tile of the display image (through
//! the tile's flips, quarter turns and alignment homography).

use super::{options, Check, Gpu};
use crate::calibration::{summary, Calibration};
use crate::render::renderer::{LayerFormat, Placement};
use crate::scene::builtin;
use anyhow::Result;
use glam::{DVec2, Vec3};

pub const NAME: &str = "markers";

/// Largest distance (px) between a marker's found and expected centre.
pub const MAX_ERROR_PX: f64 = 0.5;

/// Marker side (m): 0.29 degrees at the nearest marker.
pub const SIZE_M: f32 = 0.0015;

/// Nine markers, each at its own elevation (0.8 degrees apart: the eyes have
/// no vertical parallax, so no two overlap in any view), spread in azimuth
/// and in distance across the planes' range.
pub fn points() -> Vec<Vec3> {
    (0..9)
        .map(|k| {
            let elevation = (-3.2f32 + 0.8 * k as f32).to_radians();
            let azimuth = [-2.0f32, 1.0, -1.0, 2.0, 0.0, -1.5, 1.5, -0.5, 0.5][k].to_radians();
            let d = [0.30f32, 0.36, 0.42, 0.48, 0.55, 0.33, 0.39, 0.45, 0.52][k];
            Vec3::new(azimuth.tan() * d, elevation.tan() * d, -d)
        })
        .collect()
}

pub fn check(gpu: &mut Gpu, cals: &[Calibration]) -> Check {
    match run(gpu, cals) {
        Ok(c) => c,
        Err(e) => Check::error(NAME, &e),
    }
}

fn run(gpu: &mut Gpu, cals: &[Calibration]) -> Result<Check> {
    let points = points();
    let scene = builtin::marker_scene(&points, SIZE_M);
    let (mut worst_layer, mut worst_tile, mut found_n) = (0.0f64, 0.0f64, 0usize);
    let mut problems: Vec<String> = Vec::new();
    for cal in cals {
        let r = gpu.render(
            cal,
            &scene,
            options(None, Placement::Fused, LayerFormat::F32),
            1,
        )?;
        for view in cal.views() {
            let l = view.eye * cal.planes.len() + view.plane;
            let [lw, lh] = view.tile.layer_size();
            // Search 0.35 degrees around: a marker is 0.29 degrees at most,
            // its nearest neighbour 0.8 degrees away.
            let arcmin = summary::angular_pixel_arcmin(cal, view.eye, view.plane)[0];
            let radius = (0.35 * 60.0 / arcmin).ceil() as i64;
            for p in &points {
                // The CPU reference: the marker's corners projected exactly, and
                // the pixels whose centres they enclose (the rasterisation rule).
                let px = |q: Vec3| -> Option<DVec2> {
                    let (u, v, _) = view.frustum.project(q.as_dvec3())?;
                    Some(DVec2::new(u * lw as f64, v * lh as f64))
                };
                let h = SIZE_M / 2.0;
                let corners: Option<Vec<DVec2>> = [(-h, -h), (h, -h), (h, h), (-h, h)]
                    .iter()
                    .map(|&(dx, dy)| px(*p + Vec3::new(dx, dy, 0.0)))
                    .collect();
                let (Some(corners), Some(centre)) = (corners, px(*p)) else {
                    note(
                        &mut problems,
                        format!("{}: layer {l}: marker at {p} does not project", cal.name),
                    );
                    continue;
                };
                let corners = [corners[0], corners[1], corners[2], corners[3]];
                let Some(want) = coverage_centroid(&corners) else {
                    note(
                        &mut problems,
                        format!(
                            "{}: layer {l}: marker at {centre} covers no pixel centre",
                            cal.name
                        ),
                    );
                    continue;
                };
                if (want - centre).abs().max_element() > 0.5 {
                    note(
                        &mut problems,
                        format!("{}: coverage centroid {want} vs centre {centre}", cal.name),
                    );
                }
                let got = centroid(
                    |x, y| r.layers.get(l, x, y)[0] as f64,
                    [lw, lh],
                    want,
                    radius,
                );
                match got {
                    Some(got) if (got - want).length() < MAX_ERROR_PX => {
                        worst_layer = worst_layer.max((got - want).length());
                        found_n += 1;
                    }
                    Some(got) => {
                        worst_layer = worst_layer.max((got - want).length());
                        note(
                            &mut problems,
                            format!(
                                "{}: layer {l}: marker expected at {want} found at {got}",
                                cal.name
                            ),
                        );
                    }
                    None => note(
                        &mut problems,
                        format!("{}: layer {l}: nothing found near {want}", cal.name),
                    ),
                }
                // The same marker on the monitor, through the tile's mapping.
                let m = view.tile.layer_to_monitor(want);
                let mon = [cal.monitor.width_px, cal.monitor.height_px];
                let enc = cal.encoder(view.plane);
                let found = centroid(
                    |x, y| {
                        if view.tile.contains(x, y) {
                            enc.decode(r.display[(y * mon[0] + x) as usize][0] as u32)
                        } else {
                            0.0
                        }
                    },
                    mon,
                    m,
                    radius + 2,
                );
                match found {
                    Some(found) if (found - m).length() < MAX_ERROR_PX => {
                        worst_tile = worst_tile.max((found - m).length());
                        found_n += 1;
                    }
                    Some(found) => {
                        worst_tile = worst_tile.max((found - m).length());
                        note(
                            &mut problems,
                            format!("{}: tile {l}: marker at {m} found at {found}", cal.name),
                        );
                    }
                    None => note(
                        &mut problems,
                        format!("{}: tile {l}: nothing found near {m}", cal.name),
                    ),
                }
            }
        }
    }
    let expected: usize = cals
        .iter()
        .map(|c| 2 * c.views().len() * points.len())
        .sum();
    let names: Vec<&str> = cals.iter().map(|c| c.name.as_str()).collect();
    let figure = format!(
        "largest error {worst_layer:.3} px in layers, {worst_tile:.3} px in tiles (bound {MAX_ERROR_PX}); {found_n} of {expected} markers found ({})",
        names.join(", ")
    );
    Ok(Check::new(
        NAME,
        problems.is_empty() && found_n == expected,
        figure,
        problems.join("; "),
    ))
}

/// Keeps the first few failures: enough to see the pattern.
fn note(problems: &mut Vec<String>, s: String) {
    if problems.len() < 3 {
        problems.push(s);
    }
}

/// Centre of the pixel centres inside a convex polygon (corners in order);
/// None when it covers no pixel centre.
pub fn coverage_centroid(c: &[DVec2; 4]) -> Option<DVec2> {
    let lo = c
        .iter()
        .fold(DVec2::splat(f64::MAX), |a, p| a.min(*p))
        .floor();
    let hi = c
        .iter()
        .fold(DVec2::splat(f64::MIN), |a, p| a.max(*p))
        .ceil();
    let (mut n, mut acc) = (0.0, DVec2::ZERO);
    for y in lo.y as i64..hi.y as i64 {
        for x in lo.x as i64..hi.x as i64 {
            let q = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let side = |a: DVec2, b: DVec2| (b - a).perp_dot(q - a);
            let s: Vec<f64> = (0..4).map(|i| side(c[i], c[(i + 1) % 4])).collect();
            if s.iter().all(|&v| v > 0.0) || s.iter().all(|&v| v < 0.0) {
                n += 1.0;
                acc += q;
            }
        }
    }
    (n > 0.0).then(|| acc / n)
}

/// Brightness-weighted centre of the pixels within `radius` of `near`
/// (pixel centres at integer + 0.5); None when all of them are dark.
pub fn centroid(
    value: impl Fn(u32, u32) -> f64,
    size: [u32; 2],
    near: DVec2,
    radius: i64,
) -> Option<DVec2> {
    let (mut sum, mut acc) = (0.0, DVec2::ZERO);
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            let (x, y) = (near.x as i64 + dx, near.y as i64 + dy);
            if x < 0 || y < 0 || x >= size[0] as i64 || y >= size[1] as i64 {
                continue;
            }
            let v = value(x as u32, y as u32);
            sum += v;
            acc += v * DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
        }
    }
    (sum > 0.0).then(|| acc / sum)
}
