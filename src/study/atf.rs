//! The apparent focal distance: where accommodation puts the retinal
//! image's contrast at its peak, against where the content really is.
//!
//! Two ways, each named in the study's rows:
//! - **analytic** (linear filters, any scene): the peak of |OTF_sum| of the
//!   filter's weights for a sinusoid at each of the scene's depths
//!   (`crate::sim::otf::apparent_focus_in`, geometric optics), as
//!   `dioptra simulate atf` computes it;
//! - **measured** (any filter, `builtin:grating` scenes): the render's own
//!   layers through the simulator's eye (frequency engine, luminance), the
//!   grating's contrast on the retina (√2 · standard deviation / mean over
//!   the middle of the grating, phase-free) at accommodation states scanned
//!   every 0.05 D and refined by golden section to 0.002 D. This is the one
//!   that sees what the decomposition did to the layers.

use crate::calibration::Calibration;
use crate::optics::{FilterKind, PlaneStack};
use crate::sim::otf::{apparent_focus_in, search_range, Eye, WeightedPlanes};
use crate::sim::retina::{load_eye, EyeStack};
use crate::sim::spectral::{max_blur_px, plan_for, Channels, SpectralEye};
use anyhow::Result;
use std::path::Path;

/// A `builtin:grating` scene's sinusoid: where it is and how fine.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GratingTarget {
    pub cpd: f64,
    pub diopters: f64,
    /// Its extent (degrees, seen from the head centre).
    pub width_deg: f64,
    pub height_deg: f64,
}

impl GratingTarget {
    /// The grating of a `builtin:grating?...` spec, None for any other scene.
    pub fn of_spec(spec: &str) -> Result<Option<Self>> {
        let Some(rest) = spec.strip_prefix("builtin:") else {
            return Ok(None);
        };
        let mut p = crate::scene::spec::Params::parse(rest)?;
        if p.name != "grating" {
            return Ok(None);
        }
        // The keys builtin:grating takes (src/scene/builtin.rs).
        p.keys(&[
            "cpd",
            "distance_m",
            "diopters",
            "contrast",
            "mean",
            "width_deg",
            "height_deg",
            "phase_deg",
        ])?;
        let d = crate::scene::builtin::Grating::default();
        Ok(Some(GratingTarget {
            cpd: p.f32("cpd", d.cpd)? as f64,
            diopters: 1.0 / p.distance(d.distance_m)? as f64,
            width_deg: p.f32("width_deg", d.width_deg)? as f64,
            height_deg: p.f32("height_deg", d.height_deg)? as f64,
        }))
    }
}

/// The analytic apparent distance (D) of a point at `target_d` under `kind`.
pub fn analytic_apparent_d(
    stack: &PlaneStack,
    kind: FilterKind,
    pupil_mm: f64,
    cpd: f64,
    target_d: f64,
) -> Result<f64> {
    let planes = WeightedPlanes::filtered(stack, kind, target_d)?;
    let (lo, hi) = search_range(&planes, target_d);
    Ok(apparent_focus_in(&Eye::new(pupil_mm, cpd), &planes, lo, hi)?.apparent_d)
}

/// The worst |apparent - true| (D) over `depths_d`, and the depth it is at.
pub fn analytic_worst(
    stack: &PlaneStack,
    kind: FilterKind,
    pupil_mm: f64,
    cpd: f64,
    depths_d: &[f64],
) -> Result<(f64, f64)> {
    let mut worst = (0.0f64, f64::NAN);
    for &d in depths_d {
        let e = analytic_apparent_d(stack, kind, pupil_mm, cpd, d)? - d;
        if worst.1.is_nan() || e.abs() > worst.0.abs() {
            worst = (e, d);
        }
    }
    Ok(worst)
}

/// The middle of the grating on `stack`'s grid: the pixels whose visual
/// line meets the grating's plane within all but `margin_deg` of its edges.
fn window(
    stack: &EyeStack,
    cal: &Calibration,
    eye: usize,
    g: &GratingTarget,
    margin_deg: f64,
) -> Vec<usize> {
    let grid = stack.grid;
    let e = cal.eyes[eye].nodal_point;
    let dist = 1.0 / g.diopters;
    let half_w = (g.width_deg / 2.0 - margin_deg)
        .max(0.25)
        .to_radians()
        .tan()
        * dist;
    let half_h = (g.height_deg / 2.0 - margin_deg)
        .max(0.25)
        .to_radians()
        .tan()
        * dist;
    let mut px = Vec::new();
    for j in 0..grid.height {
        for i in 0..grid.width {
            let d = grid.direction(i, j);
            // The point on z = -dist along the line (d.z = -1).
            let p = e + d * (dist + e.z);
            if p.x.abs() < half_w && p.y.abs() < half_h {
                px.push(j * grid.width + i);
            }
        }
    }
    px
}

/// √2 · standard deviation / mean of `img` over `px`.
fn contrast(img: &[f32], px: &[usize]) -> f64 {
    let n = px.len().max(1) as f64;
    let mean = px.iter().map(|&i| img[i] as f64).sum::<f64>() / n;
    let var = px
        .iter()
        .map(|&i| (img[i] as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    if mean > 0.0 {
        (2.0 * var).sqrt() / mean
    } else {
        0.0
    }
}

/// The measured apparent distance (D) of the grating in render `dir` for
/// `eye`: see the module doc.
pub fn measured_apparent_d(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    pupil_mm: f64,
    g: &GratingTarget,
) -> Result<f64> {
    let stack = load_eye(dir, cal, eye)?;
    let planes_d: Vec<f64> = stack.planes.iter().map(|p| p.diopters).collect();
    let lo = planes_d
        .iter()
        .chain([&g.diopters])
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = planes_d
        .iter()
        .chain([&g.diopters])
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = ((lo - 0.5).max(0.0), hi + 0.5);
    let pupil_m = pupil_mm * 1e-3;
    let grid = stack.grid;
    let plan = plan_for(&grid, max_blur_px(&grid, pupil_m, &planes_d, &[lo, hi]));
    // Margin: the largest blur's radius, and half a degree.
    let blur_deg = crate::sim::retina::blur_arcmin(pupil_m, hi - lo) / 60.0;
    let px = window(&stack, cal, eye, g, 0.5 + blur_deg / 2.0);
    anyhow::ensure!(
        px.len() >= 64,
        "the grating at {:.3} D covers only {} pixels of the {} eye's grid",
        g.diopters,
        px.len(),
        stack.eye
    );
    let spectral = SpectralEye::new(&stack, plan, Channels::Luminance, None);
    let at = |a: f64| contrast(&spectral.retinal(pupil_m, a).0[0], &px);
    let steps = ((hi - lo) / 0.05).ceil() as usize;
    let (mut best_a, mut best_c) = (lo, f64::NEG_INFINITY);
    for k in 0..=steps {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let c = at(a);
        if c > best_c {
            (best_a, best_c) = (a, c);
        }
    }
    // Golden section on [best - step, best + step].
    let step = (hi - lo) / steps as f64;
    let (mut a, mut b) = ((best_a - step).max(lo), (best_a + step).min(hi));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - r * (b - a), a + r * (b - a));
    let (mut f1, mut f2) = (at(x1), at(x2));
    while b - a > 0.002 {
        if f1 >= f2 {
            b = x2;
            (x2, f2) = (x1, f1);
            x1 = b - r * (b - a);
            f1 = at(x1);
        } else {
            a = x1;
            (x1, f1) = (x2, f2);
            x2 = a + r * (b - a);
            f2 = at(x2);
        }
    }
    Ok(0.5 * (a + b))
}
