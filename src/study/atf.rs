//! The apparent focal distance: where accommodation puts the retinal
//! image's contrast at its peak, against where the content really is.
//!
//! Two ways, each named in the study's rows:
//! - **analytic** (linear filters, any scene): the peak of |OTF_sum| of the
//!   filter's weights for a sinusoid at each of the scene's depths, for the
//!   study's eye ([`EyeOptics::apparent_d`]), as `dioptra simulate atf`
//!   computes it;
//! - **measured** (any filter, `builtin:grating` scenes): the grating's
//!   amplitude in each of the render's own layers (on the simulator's eye
//!   grid) as that plane's weight, then the same peak search
//!   ([`measured_apparent_d`]). This is the one that sees what the
//!   decomposition did to the layers.

use crate::calibration::Calibration;
use crate::optics::{DepthFilter, PlaneStack};
pub use crate::sim::atf_curves::analytic_apparent_d;
use crate::sim::eye_optics::EyeOptics;
use crate::sim::eye_stack::{load_eye, EyeStack};
use crate::sim::otf::{max_plane_defocus, search_range, WeightedPlanes};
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
        let g = crate::scene::builtin::Grating::from_params(&mut p)?;
        Ok(Some(GratingTarget {
            cpd: g.cpd as f64,
            diopters: 1.0 / g.distance_m as f64,
            width_deg: g.width_deg as f64,
            height_deg: g.height_deg as f64,
        }))
    }
}

/// The worst |apparent - real| (D) over `depths_d`, and the depth it is at:
/// the apparent focus against where the same eye focuses a real object at
/// that depth ([`EyeOptics::real_object_d`]; the depth itself for the disc
/// and the monochromatic ideal eye).
pub fn analytic_worst(
    stack: &PlaneStack,
    kind: DepthFilter,
    pupil_mm: f64,
    cpd: f64,
    depths_d: &[f64],
    eye: &EyeOptics,
) -> Result<(f64, f64)> {
    let mut worst = (0.0f64, f64::NAN);
    // An asymmetric eye is built once for every depth (its chord integrals
    // are the cost); the others as `simulate atf` builds them, per depth.
    let focuser = match eye.is_symmetric() || depths_d.is_empty() {
        true => None,
        false => {
            // Each depth's rule search, and its real object's (1 D).
            let mut reach: f64 = 1.0;
            for &d in depths_d {
                let planes = WeightedPlanes::filtered(stack, kind, d)?;
                let (lo, hi) = search_range(&planes, d);
                reach = reach.max(max_plane_defocus(&planes, lo, hi));
            }
            Some(eye.focuser(pupil_mm, cpd, reach)?)
        }
    };
    for &d in depths_d {
        let e = match &focuser {
            None => analytic_apparent_d(stack, kind, pupil_mm, cpd, d, eye)? - d,
            Some(f) => {
                let planes = WeightedPlanes::filtered(stack, kind, d)?;
                let (lo, hi) = search_range(&planes, d);
                f.apparent_d(&planes, lo, hi)? - f.real_object_d(d)?
            }
        };
        if worst.1.is_nan() || e.abs() > worst.0.abs() {
            worst = (e, d);
        }
    }
    Ok(worst)
}

/// The middle of the grating on `stack`'s grid: the pixels whose visual
/// line meets the grating's plane within all but `margin_deg` of its edges,
/// with the grating's azimuth there (degrees, seen from the head centre,
/// as `crate::scene::builtin::Grating::radiance` takes it).
fn window(
    stack: &EyeStack,
    cal: &Calibration,
    eye: usize,
    g: &GratingTarget,
    margin_deg: f64,
) -> Vec<(usize, f64)> {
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
                px.push((j * grid.width + i, (p.x / dist).atan().to_degrees()));
            }
        }
    }
    px
}

/// The measured apparent distance (D) of the grating in render `dir` for
/// `eye`. Each plane's layer, on the eye's grid, is projected onto the
/// grating's sinusoid over the middle of the grating (its complex amplitude
/// in the grating's own phase); the amplitudes, taken along their sum's
/// phase, are the planes' measured weights, and the apparent distance is
/// the peak of |OTF_sum| with those weights (the study's eye, as
/// [`analytic_apparent_d`]). So a linear filter's render gives back
/// its analytic ATF, and a decomposition's layers their own. Measuring the
/// peak on simulated retinal images instead would be limited by the grid:
/// a blur within one grid pixel is no blur on it (`crate::sim::frequency`).
pub fn measured_apparent_d(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    pupil_mm: f64,
    g: &GratingTarget,
    optics: &EyeOptics,
) -> Result<f64> {
    let stack = load_eye(dir, cal, eye)?;
    let px = window(&stack, cal, eye, g, 0.5);
    anyhow::ensure!(
        px.len() >= 64,
        "the grating at {:.3} D covers only {} pixels of the {} eye's grid",
        g.diopters,
        px.len(),
        stack.eye
    );
    let w = 2.0 * std::f64::consts::PI * g.cpd;
    let amplitudes: Vec<(f64, f64)> = stack
        .planes
        .iter()
        .map(|p| {
            let y = crate::sim::stack::luminance(&p.image);
            let (mut re, mut im) = (0.0, 0.0);
            for &(i, deg) in &px {
                re += y[i] * (w * deg).cos();
                im -= y[i] * (w * deg).sin();
            }
            let n = px.len() as f64;
            (2.0 * re / n, 2.0 * im / n)
        })
        .collect();
    let (sr, si) = amplitudes
        .iter()
        .fold((0.0, 0.0), |a, c| (a.0 + c.0, a.1 + c.1));
    let norm = (sr * sr + si * si).sqrt();
    anyhow::ensure!(
        norm > 1e-9,
        "the grating at {:.3} D has no contrast in the {} eye's layers",
        g.diopters,
        stack.eye
    );
    let planes = WeightedPlanes {
        diopters: stack.planes.iter().map(|p| p.diopters).collect(),
        weights: amplitudes
            .iter()
            .map(|&(r, i)| (r * sr + i * si) / norm)
            .collect(),
    };
    let (lo, hi) = search_range(&planes, g.diopters);
    optics.apparent_d(pupil_mm, g.cpd, &planes, lo, hi)
}
