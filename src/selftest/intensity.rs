//! Intensity constancy along visual lines, end to end: the display image
//! decoded through each plane's transfer function and gain, summed over one
//! eye's planes along a visual line (the mean of the 8x8 dither tile holding
//! the line on each plane), reproduces the single-plane radiance within the
//! optics core's bound (`PlaneEncoder::error_bound`, the mean of one dither
//! tile per plane) plus the rgba16f rounding of each layer value: one ulp,
//! 2^-10 relative, since a colour attachment may round toward zero (lavapipe
//! stores 0.6 as 0.5996094, not the nearer 0.6000977), not half an ulp.

use super::{options, Check, Gpu};
use crate::calibration::{Calibration, View};
use crate::optics::DepthFilter;
use crate::render::renderer::{LayerFormat, Placement};
use crate::scene::builtin;
use anyhow::Result;
use glam::{DVec2, DVec3};

pub const NAME: &str = "intensity";

/// Fronto-parallel cells (distance m, radiance), spanning the planes' range
/// and beyond it on both sides.
pub const CELLS: [(f32, f32); 6] = [
    (0.30, 0.8),
    (0.35, 0.5),
    (0.394, 1.0),
    (0.45, 0.1),
    (0.50, 0.02),
    (0.60, 0.6),
];

/// Visual lines: 2 eyes x 6 cells x 3 lines.
pub const LINES: usize = 36;

pub fn check(gpu: &mut Gpu, cal: &Calibration) -> Check {
    match run(gpu, cal) {
        Ok(c) => c,
        Err(e) => Check::error(NAME, &e),
    }
}

fn run(gpu: &mut Gpu, cal: &Calibration) -> Result<Check> {
    let scene = builtin::fronto_scene(&CELLS);
    let r = gpu.render(
        cal,
        &scene,
        options(Some(DepthFilter::Tent), Placement::Fused, LayerFormat::F16),
        1,
    )?;
    let stack = cal.plane_stack();
    let (mut checked, mut worst_ratio, mut worst_err) = (0usize, 0.0f64, 0.0f64);
    let mut problems: Vec<String> = Vec::new();
    for eye in 0..2 {
        let views: Vec<View> = cal.views().into_iter().filter(|v| v.eye == eye).collect();
        for (i, &(dist, radiance)) in CELLS.iter().enumerate() {
            // Visual lines through the middle of the cell (cells span 3 degrees).
            let a = 3.0f64.to_radians();
            let (col, row) = ((i % 3) as f64, (i / 3) as f64);
            // Near the centre: parallax lets a nearer cell cover up to 0.84
            // degrees of its neighbour's edge in one eye.
            for (ox, oy) in [(0.0, 0.0), (-0.1, 0.1), (0.1, -0.1)] {
                let head = DVec3::new(
                    (col - 1.0 + ox) * a * dist as f64,
                    (0.5 - row + oy) * a * dist as f64,
                    -(dist as f64),
                );
                let w = stack.weights(DepthFilter::Tent, 1.0 / dist as f64)?;
                let (mut sum, mut bound) = (0.0, 0.0);
                let mut inside = true;
                for v in &views {
                    let Some((u, vv, _)) = v.frustum.project(head) else {
                        inside = false;
                        continue;
                    };
                    let [lw, lh] = v.tile.layer_size();
                    let m = v
                        .tile
                        .layer_to_monitor(DVec2::new(u * lw as f64, vv * lh as f64));
                    // The dither tile (8x8 monitor pixels, aligned) holding the line.
                    let (x0, y0) = ((m.x as u32) / 8 * 8, (m.y as u32) / 8 * 8);
                    let enc = cal.encoder(v.plane);
                    let mut mean = 0.0;
                    for y in y0..y0 + 8 {
                        for x in x0..x0 + 8 {
                            if !v.tile.contains(x, y) {
                                inside = false;
                                continue;
                            }
                            mean += enc.decode(
                                r.display[(y * cal.monitor.width_px + x) as usize][1] as u32,
                            ) / 64.0;
                        }
                    }
                    let wi = w.weight(v.plane);
                    sum += mean;
                    let l = radiance as f64;
                    // The layer holds w_i L as f16 before the present pass
                    // reads it. Vulkan leaves the rounding of a conversion to
                    // a narrower float undefined ("rounded to one or the
                    // other" neighbour, fundamentals-fp-conversion), so the
                    // stored value may be off by up to one unit in the last
                    // place, not half of one: with f16's 10 fraction bits
                    // that unit is at most 2^-10 of the value (for normal
                    // values; below 2^-14 it is 2^-24 absolute, far under a
                    // display code's step, which `error_bound` covers).
                    bound += enc.error_bound(l, wi) + wi * l * f64::powi(2.0, -10);
                }
                if !inside {
                    problems.push(format!(
                        "eye {eye} cell {i}: the visual line's dither tile leaves a tile"
                    ));
                    continue;
                }
                let err = (sum - radiance as f64).abs();
                worst_err = worst_err.max(err);
                worst_ratio = worst_ratio.max(err / bound);
                if !(err <= bound + 1e-9) && problems.len() < 3 {
                    problems.push(format!(
                        "eye {eye} cell {i} ({dist} m, L {radiance}): sum {sum}, error {err} > bound {bound}"
                    ));
                }
                checked += 1;
            }
        }
    }
    if checked != LINES {
        problems.push(format!("{checked} of {LINES} visual lines checked"));
    }
    let figure = format!(
        "largest error {worst_err:.2e} = {worst_ratio:.3} x its bound over {checked} visual lines (pass: at most 1 x)"
    );
    Ok(Check::new(
        NAME,
        problems.is_empty(),
        figure,
        problems.join("; "),
    ))
}
