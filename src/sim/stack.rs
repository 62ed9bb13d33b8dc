//! Focal-stack accuracy (issue item 3): for N accommodation states, the
//! retinal image of the multi-plane presentation against that of the real
//! scene the presentation stands for.
//!
//! **Display**: [`super::retina::retinal_image`] (each plane's layer blurred by
//! its own defocus disc, summed).
//!
//! **Reference**: radiance = the sum of the eye's layers on the common angular
//! grid (the depth filter's weights sum to 1 along a visual line, so this is
//! the scene's unfiltered radiance); depth = the layers' depth PNGs
//! (`layers/<eye>-<plane>-depth.png`, millidiopters, see
//! `crate::render::headless`) resampled onto the same grid by nearest sample,
//! taking the nearest surface (largest diopters) over planes. Each pixel is
//! blurred by the disc of its own defocus. Approximation (occlusion-aware,
//! approximately): depths are grouped into at most `max_slices` slices (each
//! distinct millidiopter value its own slice when there are few, else equal
//! dioptric bins, each blurred at its pixels' mean depth); each slice's
//! premultiplied radiance and its coverage are blurred by the slice's disc and
//! composited far to near with "over" (out = C + (1 - A) out). Blur within a
//! slice is one disc, so the error is at most half a bin's blur difference;
//! occluded light behind a near slice's blurred edge is attenuated rather
//! than reconstructed (the usual layered depth-of-field approximation).
//!
//! **Scores**, on luminance Y = 0.2126 R + 0.7152 G + 0.0722 B (linear,
//! full scale 1): PSNR = 10 log10(1 / max(MSE, 1e-12)) dB (capped at 120 dB,
//! so identical images stay finite); SSIM with an 11 x 11 Gaussian window
//! (sigma 1.5 px, clamped at the edges), C1 = (0.01)^2, C2 = (0.03)^2, the
//! mean over all grid pixels.
//!
//! **Contrast** at 2, 4, 8, 16 cpd: computed, not measured: |OTF_sum| of the
//! render's depth filter for a sinusoid at the scene's median dioptric
//! distance (median depth over lit reference pixels), against the real
//! target's single-plane defocus OTF at that distance (geometric, no
//! diffraction) — `super::otf::response`.

use super::blur::{blur_disc, Choice, Rgb};
use super::eye_stack::{self, AngularGrid, EyeStack, PlaneReport};
use super::otf::{geometric_effects, response, Eye, ModelEye, WeightedPlanes};
use super::retina::{self, Engine, RetinaOptions, SkipTiming};
use super::spectral::{max_blur_px, Channels, SpectralEye, SpectralReference};
use super::wave_grid::WaveEye;
use crate::calibration::{Calibration, EYE_NAMES};
use crate::optics::DepthFilter;
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::time::Instant;

pub const CPDS: [f64; 4] = [2.0, 4.0, 8.0, 16.0];
pub const PSNR_CAP_DB: f64 = 120.0;

/// A depth PNG (16-bit gray millidiopters) as diopters: (width, height, values).
pub fn read_depth_png(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let (info, buf) = eye_stack::decode_png(path)?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        bail!(
            "{}: a depth PNG must be 16-bit gray, got {:?} {:?}",
            path.display(),
            info.color_type,
            info.bit_depth
        );
    }
    let (w, h) = (info.width as usize, info.height as usize);
    let mut v = Vec::with_capacity(w * h);
    for y in 0..h {
        let row = &buf[y * info.line_size..];
        for x in 0..w {
            v.push(u16::from_be_bytes([row[2 * x], row[2 * x + 1]]) as f32 / 1000.0);
        }
    }
    Ok((w, h, v))
}

/// The real-scene reference of one eye on the stack's grid.
#[derive(Clone, Debug)]
pub struct Reference {
    pub image: Rgb,
    /// Diopters per grid pixel (0 where no plane has a surface).
    pub depth_d: Vec<f32>,
}

/// Builds the reference from the loaded stack and the depth PNGs in `dir`.
pub fn load_reference(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    stack: &EyeStack,
) -> Result<Reference> {
    let g = stack.grid;
    let mut image = Rgb::new(g.width, g.height);
    for p in &stack.planes {
        image.add_scaled(&p.image, 1.0);
    }
    let mut depth_d = vec![0.0f32; g.width * g.height];
    for (pi, p) in cal.planes.iter().enumerate() {
        let path = dir
            .join("layers")
            .join(format!("{}-{}-depth.png", EYE_NAMES[eye], p.name));
        let (w, h, d) = read_depth_png(&path).with_context(|| {
            "the reference needs depth PNGs (written by dioptra render since depth output was added)"
        })?;
        for (k, at) in nearest_texels(cal, eye, pi, &g, w, h)
            .into_iter()
            .enumerate()
        {
            if let Some(t) = at {
                depth_d[k] = depth_d[k].max(d[t]);
            }
        }
    }
    Ok(Reference { image, depth_d })
}

/// Per grid pixel (row-major), the texel of (eye, plane)'s `w` x `h`
/// raster that its line of sight meets (nearest, as an index), None off
/// the plane: where the reference reads each plane's depth.
pub fn nearest_texels(
    cal: &Calibration,
    eye: usize,
    plane: usize,
    g: &AngularGrid,
    w: usize,
    h: usize,
) -> Vec<Option<usize>> {
    let f = cal.frustum(eye, plane);
    let e = cal.eyes[eye].nodal_point;
    let mut out = vec![None; g.width * g.height];
    for j in 0..g.height {
        for i in 0..g.width {
            let Some((u, v)) = f.intersect(e + g.direction(i, j)) else {
                continue;
            };
            if !(0.0..=1.0).contains(&u) || !(0.0..=1.0).contains(&v) {
                continue;
            }
            let x = ((u * w as f64) as usize).min(w - 1);
            let y = ((v * h as f64) as usize).min(h - 1);
            out[j * g.width + i] = Some(y * w + x);
        }
    }
    out
}

/// Depth slices: representative diopters and each pixel's slice.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Slices {
    pub diopters: Vec<f64>,
    #[serde(skip)]
    pub of_pixel: Vec<u16>,
}

impl Slices {
    /// A plan padded for the largest blur of the display's planes or these
    /// slices at any of `states_d`: the one plan the planes' spectra and the
    /// reference's share (the study, `bench simulate`, the decomposition).
    pub fn plan_with(
        &self,
        g: &AngularGrid,
        pupil_m: f64,
        planes_d: &[f64],
        states_d: &[f64],
        padding: crate::sim::frequency::Padding,
    ) -> std::sync::Arc<crate::sim::frequency::Plan> {
        let mut ds = planes_d.to_vec();
        ds.extend(&self.diopters);
        super::spectral::plan_padded(g, max_blur_px(g, pupil_m, &ds, states_d), padding)
    }
}

impl Reference {
    /// The reference cut into `sl`'s slices, as spectra on `plan`.
    pub fn spectral(
        &self,
        sl: &Slices,
        g: &AngularGrid,
        plan: std::sync::Arc<crate::sim::frequency::Plan>,
        channels: Channels,
    ) -> SpectralReference {
        SpectralReference::new(&self.image, &sl.diopters, &sl.of_pixel, g, plan, channels)
    }
}

/// The reference's depth slices: every distinct depth (in millidiopters)
/// where there are at most `max_slices`, else `max_slices` equal bins over
/// the depth range, each at its pixels' mean depth (empty bins dropped).
pub fn slices(depth_d: &[f32], max_slices: usize) -> Slices {
    let max_slices = max_slices.clamp(1, 1000);
    let mut distinct: Vec<u32> = depth_d
        .iter()
        .map(|&d| (d * 1000.0).round() as u32)
        .collect();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.is_empty() {
        return Slices {
            diopters: vec![],
            of_pixel: vec![],
        };
    }
    if distinct.len() <= max_slices {
        let of_pixel = depth_d
            .iter()
            .map(|&d| {
                distinct
                    .binary_search(&((d * 1000.0).round() as u32))
                    .unwrap() as u16
            })
            .collect();
        return Slices {
            diopters: distinct.iter().map(|&m| m as f64 / 1000.0).collect(),
            of_pixel,
        };
    }
    // Bins in integer millidiopters, so the GPU's slicing
    // (shaders/targets_slices.comp) follows the same rule exactly.
    let (lo, hi) = (distinct[0] as u64, *distinct.last().unwrap() as u64);
    let n = max_slices;
    let bin = |m: u32| ((((m as u64 - lo) * n as u64) / (hi - lo)) as usize).min(n - 1);
    let mut sum = vec![0u64; n];
    let mut count = vec![0u64; n];
    let quantised: Vec<u32> = depth_d
        .iter()
        .map(|&d| (d * 1000.0).round() as u32)
        .collect();
    for &m in &quantised {
        let b = bin(m);
        sum[b] += m as u64;
        count[b] += 1;
    }
    // Drop empty bins, renumber.
    let mut index = vec![u16::MAX; n];
    let mut diopters = Vec::new();
    for b in 0..n {
        if count[b] > 0 {
            index[b] = diopters.len() as u16;
            diopters.push(sum[b] as f64 / count[b] as f64 / 1000.0);
        }
    }
    Slices {
        diopters,
        of_pixel: quantised.iter().map(|&m| index[bin(m)]).collect(),
    }
}

/// The reference's retinal image at `accommodation_d`: slices far to near,
/// each blurred by its own disc, composited "over". Returns the image and the
/// number of slice blurs skipped (under half a pixel).
pub fn reference_retinal(
    r: &Reference,
    s: &Slices,
    grid: &AngularGrid,
    pupil_m: f64,
    accommodation_d: f64,
    choice: Choice,
) -> (Rgb, usize) {
    let (w, h) = (grid.width, grid.height);
    let mut out = Rgb::new(w, h);
    let mut copies = 0;
    // Far (small diopters) first.
    for (k, &d) in s.diopters.iter().enumerate() {
        let mut c = Rgb::new(w, h);
        let mut a = Rgb::new(w, h);
        for (i, &sl) in s.of_pixel.iter().enumerate() {
            if sl as usize == k {
                c.px[i] = r.image.px[i];
                a.px[i] = [1.0, 0.0, 0.0];
            }
        }
        let px = eye_stack::blur_arcmin(pupil_m, d - accommodation_d) / grid.arcmin_per_px;
        let cb = blur_disc(&c, px, choice, None);
        if cb.method == super::blur::Method::Copy {
            copies += 1;
        }
        let ab = blur_disc(&a, px, choice, None).image;
        for i in 0..w * h {
            let t = 1.0 - ab.px[i][0].clamp(0.0, 1.0);
            for ch in 0..3 {
                out.px[i][ch] = cb.image.px[i][ch] + t * out.px[i][ch];
            }
        }
    }
    (out, copies)
}

pub fn luminance(img: &Rgb) -> Vec<f64> {
    img.px
        .iter()
        .map(|p| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64)
        .collect()
}

/// PSNR (dB) of luminance images with full scale 1, capped at [`PSNR_CAP_DB`].
pub fn psnr(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    if a.is_empty() {
        return PSNR_CAP_DB;
    }
    let mse = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len() as f64;
    (10.0 * (1.0 / mse.max(1e-12)).log10()).min(PSNR_CAP_DB)
}

fn gaussian_filter(v: &[f64], w: usize, h: usize) -> Vec<f64> {
    const R: i64 = 5;
    let sigma = 1.5f64;
    let k: Vec<f64> = (-R..=R)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let ks: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|x| x / ks).collect();
    let clamp = |i: i64, n: usize| i.clamp(0, n as i64 - 1) as usize;
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-R..=R)
                .map(|d| k[(d + R) as usize] * v[y * w + clamp(x as i64 + d, w)])
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (-R..=R)
                .map(|d| k[(d + R) as usize] * tmp[clamp(y as i64 + d, h) * w + x])
                .sum();
        }
    }
    out
}

/// Mean SSIM of two luminance images (see the module docs). In [-1, 1].
pub fn ssim(a: &[f64], b: &[f64], w: usize, h: usize) -> f64 {
    assert_eq!(a.len(), w * h);
    assert_eq!(b.len(), w * h);
    if a.is_empty() {
        return 1.0;
    }
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let ma = gaussian_filter(a, w, h);
    let mb = gaussian_filter(b, w, h);
    let prod = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).collect::<Vec<f64>>();
    let saa = gaussian_filter(&prod(a, a), w, h);
    let sbb = gaussian_filter(&prod(b, b), w, h);
    let sab = gaussian_filter(&prod(a, b), w, h);
    let mut total = 0.0;
    for i in 0..w * h {
        let (mx, my) = (ma[i], mb[i]);
        let vx = (saa[i] - mx * mx).max(0.0);
        let vy = (sbb[i] - my * my).max(0.0);
        let cxy = sab[i] - mx * my;
        let s =
            ((2.0 * mx * my + c1) * (2.0 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
        total += s.clamp(-1.0, 1.0);
    }
    total / (w * h) as f64
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CpdContrast {
    pub cpd: f64,
    /// |OTF_sum| of the presentation at the median distance.
    pub display: f64,
    /// Defocus OTF of a real target at the median distance.
    pub reference: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct StateResult {
    pub accommodation_d: f64,
    /// Against the report's `reference` (layered, or the pupil-sampled one).
    pub psnr_db: f64,
    pub ssim: f64,
    /// The contrast-sensitivity-weighted error (`super::csf_error`: an RMS
    /// contrast, 0 for equal images), against the same reference.
    pub csf_error: f64,
    /// Pixels left out at each border of the grid in the scores (0 against
    /// the layered reference).
    pub scored_margin_px: usize,
    /// With the pupil-sampled reference: how far the layered one is from it.
    pub layered_vs_pupil: Option<ReferenceError>,
    /// With the pupil-sampled reference: its K, cost and error bound.
    pub pupil: Option<super::pupil_reference::PupilState>,
    /// With the pupil-sampled reference: the layered reference's luminance
    /// minus the pupil-sampled one's, per grid pixel.
    #[serde(skip)]
    pub layered_minus_pupil: Option<Vec<f32>>,
    pub contrast: Vec<CpdContrast>,
    pub display_ms: f64,
    pub reference_ms: f64,
    #[serde(skip)]
    pub planes: Vec<PlaneReport>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct StackReport {
    pub eye: String,
    /// What `psnr_db` and `ssim` are against: "layered" (the depth-sliced
    /// reference from the render's layers) or "pupil" (the scene
    /// pupil-sampled on the GPU, src/sim/pupil_reference.rs).
    pub reference: &'static str,
    pub filter: String,
    /// For a `dioptra decompose` output: its solve, from decompose.json.
    pub decomposition: Option<DecompositionSummary>,
    pub grid: AngularGrid,
    pub pupil_mm: f64,
    pub planes_d: Vec<f64>,
    pub median_d: f64,
    pub slices_d: Vec<f64>,
    pub load_ms: f64,
    pub engine: Engine,
    /// Frequency engine: transforming the layers and reference slices once (ms).
    pub transform_ms: f64,
    /// "geometric" (the disc) or "wave" (the eye's OTF, src/sim/wave_grid.rs).
    pub optics: &'static str,
    /// What the optics include, as `simulate atf` prints them.
    pub effects: Vec<String>,
    /// Wave optics: the (plane or slice, state) OTF tables built, and their
    /// cost (ms), apart from the states' times; 0 for geometric optics.
    pub otf_tables: usize,
    pub otf_tables_ms: f64,
    /// The tables were the eye's from an earlier run on the same grid and
    /// pairs (a study's rows on one plane set): built then, 0 ms here.
    pub otf_tables_reused: bool,
    pub states: Vec<StateResult>,
    /// (plane, state) pairs of the display skipped (empty layer or blur under
    /// half a pixel), of all pairs, and the time that saved.
    pub skipped_pairs: usize,
    pub total_pairs: usize,
    pub saved_ms: f64,
    pub skip_timing: String,
    pub reference_slices_copied: usize,
    pub contrast_method: &'static str,
    pub reference_method: &'static str,
}

#[derive(Clone, Copy, Debug)]
pub struct StackOptions {
    pub states: usize,
    pub pupil_mm: f64,
    /// Accommodation from the farthest plane - margin to the nearest + margin.
    pub margin_d: f64,
    pub max_slices: usize,
    pub choice: Choice,
    pub skip_timing: SkipTiming,
    pub engine: Engine,
}

impl Default for StackOptions {
    fn default() -> Self {
        StackOptions {
            states: 9,
            pupil_mm: 4.0,
            margin_d: 0.3,
            max_slices: 12,
            choice: Choice::Auto,
            skip_timing: SkipTiming::Estimate,
            engine: Engine::Frequency,
        }
    }
}

/// N states evenly over [min plane - margin, max plane + margin] (lower end
/// at least 0); one state is the middle.
pub fn accommodation_states(planes_d: &[f64], margin_d: f64, n: usize) -> Vec<f64> {
    let lo = planes_d.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = planes_d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = ((lo - margin_d).max(0.0), hi + margin_d);
    match n {
        0 => vec![],
        1 => vec![0.5 * (lo + hi)],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// The render's depth filter, from its timing.json (None for "none").
pub fn render_filter(dir: &Path) -> Result<Option<DepthFilter>> {
    let path = dir.join("timing.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    match v["filter"].as_str().unwrap_or("tent") {
        "none" => Ok(None),
        f => Ok(Some(f.parse::<DepthFilter>().map_err(|e| {
            anyhow::anyhow!("{}: filter: {e}", path.display())
        })?)),
    }
}

/// The "filter" string of a render's timing.json ("tent" if absent).
pub fn render_filter_name(dir: &Path) -> Result<String> {
    let path = dir.join("timing.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    Ok(v["filter"].as_str().unwrap_or("tent").to_string())
}

/// What a decomposed folder's decompose.json says about one eye's solve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DecompositionSummary {
    pub iterations: usize,
    pub solve_ms: f64,
    pub ms_per_iteration: f64,
    /// Retinal PSNR over the fit states (RGB) at the start and at the end.
    pub fit_psnr_start_db: f64,
    pub fit_psnr_db: f64,
    pub fit_states_d: Vec<f64>,
}

fn decomposition_summary(dir: &Path, eye: usize) -> Option<DecompositionSummary> {
    let text = std::fs::read_to_string(dir.join("decompose.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let e = &v["eyes"][eye];
    let it = e["iterations"].as_array()?;
    let n = it.len().saturating_sub(1);
    let solve_ms = e["solve_ms"].as_f64()?;
    Some(DecompositionSummary {
        iterations: n,
        solve_ms,
        ms_per_iteration: solve_ms / n.max(1) as f64,
        fit_psnr_start_db: it.first()?["psnr_db"].as_f64()?,
        fit_psnr_db: it.last()?["psnr_db"].as_f64()?,
        fit_states_d: v["states_d"]
            .as_array()?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect(),
    })
}

/// The layered reference's error against the pupil-sampled one, on
/// luminance (full scale 1).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct ReferenceError {
    pub psnr_db: f64,
    /// Largest |Y_layered - Y_pupil| anywhere.
    pub worst: f64,
    /// Largest |Y_layered - Y_pupil| near depth edges (see [`edge_band`]),
    /// and the fraction of grid pixels that are near one.
    pub worst_near_edges: f64,
    pub edge_fraction: f64,
}

/// The border left out of scores against the pupil-sampled reference: the
/// largest blur's radius plus a pixel, at most what leaves a 1-pixel image.
pub fn interior_margin(max_blur_px: f64, w: usize, h: usize) -> usize {
    let m = (0.5 * max_blur_px).ceil() as usize + 1;
    m.min((w.min(h).saturating_sub(1)) / 2)
}

/// The `w` x `h` image `v` without `margin` pixels at each border.
pub fn crop<T: Copy>(v: &[T], w: usize, h: usize, margin: usize) -> Vec<T> {
    if margin == 0 {
        return v.to_vec();
    }
    (margin..h - margin)
        .flat_map(|y| v[y * w + margin..y * w + w - margin].iter().copied())
        .collect()
}

/// A depth step: 4-neighbours more than this apart (D).
pub const EDGE_STEP_D: f64 = 0.05;

/// Pixels within `radius_px` (square neighbourhood) of a depth step of the
/// grid's depth map (4-neighbours over [`EDGE_STEP_D`] apart).
pub fn edge_band(depth_d: &[f32], w: usize, h: usize, radius_px: usize) -> Vec<bool> {
    let mut step = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let d = depth_d[y * w + x] as f64;
            let far = |x2: usize, y2: usize| (depth_d[y2 * w + x2] as f64 - d).abs() > EDGE_STEP_D;
            if (x + 1 < w && far(x + 1, y)) || (y + 1 < h && far(x, y + 1)) {
                step[y * w + x] = true;
                if x + 1 < w && far(x + 1, y) {
                    step[y * w + x + 1] = true;
                }
                if y + 1 < h && far(x, y + 1) {
                    step[(y + 1) * w + x] = true;
                }
            }
        }
    }
    // Separable dilation: rows, then columns.
    let r = radius_px as i64;
    let mut rows = vec![false; w * h];
    for y in 0..h {
        dilate_line(&step, &mut rows, y * w, 1, w, r);
    }
    let mut out = vec![false; w * h];
    for x in 0..w {
        dilate_line(&rows, &mut out, x, w, h, r);
    }
    out
}

/// One line of a separable dilation, the `len` pixels `start + k · stride`:
/// `dst` is set where a pixel set in `src` on the line lies within `r`.
fn dilate_line(src: &[bool], dst: &mut [bool], start: usize, stride: usize, len: usize, r: i64) {
    let at = |k: usize| start + k * stride;
    let mut next = vec![i64::MAX / 2; len];
    let mut n = i64::MAX / 2;
    for k in (0..len).rev() {
        if src[at(k)] {
            n = k as i64;
        }
        next[k] = n;
    }
    let mut last = i64::MIN / 2;
    for k in 0..len {
        if src[at(k)] {
            last = k as i64;
        }
        dst[at(k)] = k as i64 - last <= r || next[k] - k as i64 <= r;
    }
}

/// The layered reference `layered` against the pupil-sampled `pupil`
/// (luminance), edges from `depth_d` within `radius_px`.
pub fn reference_error(
    layered: &[f64],
    pupil: &[f64],
    depth_d: &[f32],
    w: usize,
    h: usize,
    radius_px: usize,
) -> ReferenceError {
    let band = edge_band(depth_d, w, h, radius_px);
    let (mut worst, mut worst_edge, mut n_edge) = (0.0f64, 0.0f64, 0usize);
    for i in 0..w * h {
        let e = (layered[i] - pupil[i]).abs();
        worst = worst.max(e);
        if band[i] {
            worst_edge = worst_edge.max(e);
            n_edge += 1;
        }
    }
    ReferenceError {
        psnr_db: psnr(layered, pupil),
        worst,
        worst_near_edges: worst_edge,
        edge_fraction: n_edge as f64 / (w * h).max(1) as f64,
    }
}

/// Where a render folder's reference radiance and depth come from: the
/// folder itself, or for a decomposed folder the render it was decomposed
/// from, kept in its `reference/` (`crate::decompose::problem::write_dir`):
/// the decomposed layers' sum is not the scene's radiance.
pub fn reference_dir(dir: &Path) -> std::path::PathBuf {
    let r = dir.join(REFERENCE_SUBDIR);
    if r.join("layers").is_dir() {
        r
    } else {
        dir.to_path_buf()
    }
}

/// The subfolder of a decomposed folder holding the render it came from.
pub const REFERENCE_SUBDIR: &str = "reference";

/// The whole comparison for one eye of a render output, against its own
/// reference ([`reference_dir`]).
pub fn run_stack(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    o: &StackOptions,
) -> Result<StackReport> {
    run_stack_against(dir, cal, eye, o, None, None)
}

/// [`run_stack`] against the reference of another render of the same scene
/// (`reference`: its folder and calibration; on that render's eye grid, so
/// that renders of other resolutions or planes are scored against one
/// layered reference on one grid), and scored against `pupil` where given
/// (its states must be this stack's [`accommodation_states`], on the grid),
/// with the layered reference's error against it per state.
pub fn run_stack_against(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    o: &StackOptions,
    reference: Option<(&Path, &Calibration)>,
    pupil: Option<&super::pupil_reference::PupilStack>,
) -> Result<StackReport> {
    run_stack_with(dir, cal, eye, o, reference, pupil, None)
}

/// [`run_stack_against`] with the eye's optics: `wave` None is geometric (the
/// disc); Some the wave OTF of that eye ([`super::wave_grid`]) for every
/// plane and reference slice at every state, the frequency engine and the
/// layered reference only. The tables are built once, before the first
/// state, and timed apart (`otf_tables_ms`).
pub fn run_stack_with(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    o: &StackOptions,
    reference: Option<(&Path, &Calibration)>,
    pupil: Option<&super::pupil_reference::PupilStack>,
    wave: Option<&WaveEye>,
) -> Result<StackReport> {
    if wave.is_some() {
        if o.engine != Engine::Frequency {
            bail!("--optics wave: the frequency engine only (not --engine spatial)");
        }
        if pupil.is_some() {
            bail!("--optics wave: not with --reference pupil (the pupil-sampled reference is geometric optics)");
        }
    }
    if !(o.pupil_mm.is_finite() && o.pupil_mm > 0.0) {
        bail!("pupil must be finite and > 0, got {} mm", o.pupil_mm);
    }
    if o.states == 0 {
        bail!("--states: need at least 1");
    }
    let optimal = render_filter_name(dir)? == "optimal";
    let filter = if optimal { None } else { render_filter(dir)? };
    let t0 = Instant::now();
    let own = reference_dir(dir);
    let (ref_dir, ref_cal) = reference.unwrap_or((own.as_path(), cal));
    let grid = eye_stack::eye_grid(ref_cal, eye);
    let stack = eye_stack::load_eye_on(dir, cal, eye, grid)?;
    let reference = if ref_dir == dir {
        load_reference(dir, cal, eye, &stack)?
    } else {
        let ref_stack = eye_stack::load_eye_on(ref_dir, ref_cal, eye, grid)?;
        load_reference(ref_dir, ref_cal, eye, &ref_stack)?
    };
    let sl = slices(&reference.depth_d, o.max_slices);
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let g = stack.grid;
    let planes_d: Vec<f64> = stack.planes.iter().map(|p| p.diopters).collect();
    // Median depth over lit pixels (all pixels if none is lit).
    let lum = luminance(&reference.image);
    let mut lit: Vec<f64> = reference
        .depth_d
        .iter()
        .zip(&lum)
        .filter(|(_, &y)| y > 0.0)
        .map(|(&d, _)| d as f64)
        .collect();
    if lit.is_empty() {
        lit = reference.depth_d.iter().map(|&d| d as f64).collect();
    }
    lit.sort_by(|a, b| a.total_cmp(b));
    let median_d = lit.get(lit.len() / 2).copied().unwrap_or(0.0);
    let weighted = match filter {
        _ if optimal => {
            // No per-depth weights: each plane's share of the light.
            let y: Vec<f64> = stack
                .planes
                .iter()
                .map(|p| luminance(&p.image).iter().sum::<f64>())
                .collect();
            let total: f64 = y.iter().sum::<f64>().max(1e-30);
            WeightedPlanes {
                diopters: planes_d.clone(),
                weights: y.iter().map(|v| v / total).collect(),
            }
        }
        Some(k) => WeightedPlanes::filtered(&cal.plane_stack(), k, median_d)?,
        None => WeightedPlanes {
            diopters: planes_d.clone(),
            weights: vec![1.0 / planes_d.len() as f64; planes_d.len()],
        },
    };
    let real = WeightedPlanes {
        diopters: vec![median_d],
        weights: vec![1.0],
    };
    let mut states = Vec::new();
    let (mut skipped, mut saved, mut copies) = (0, 0.0, 0);
    let states_d = accommodation_states(&planes_d, o.margin_d, o.states);
    let pupil_m = o.pupil_mm * 1e-3;
    if let Some(p) = pupil {
        let same = p.states.len() == states_d.len()
            && p.states
                .iter()
                .zip(&states_d)
                .all(|(s, a)| (s.accommodation_d - a).abs() < 1e-9);
        if !same || p.grid != g || p.eye != eye || (p.pupil_mm - o.pupil_mm).abs() > 1e-12 {
            bail!("the pupil-sampled reference was made for other states, grid, eye or pupil");
        }
    }
    // The frequency engine: luminance alone, since only Y is scored.
    let spectral = (o.engine == Engine::Frequency).then(|| {
        let plan = sl.plan_with(&g, pupil_m, &planes_d, &states_d, Default::default());
        let eye = SpectralEye::new(&stack, plan.clone(), Channels::Luminance, None);
        (eye, reference.spectral(&sl, &g, plan, Channels::Luminance))
    });
    let transform_ms = spectral
        .as_ref()
        .map_or(0.0, |(e, r)| e.transform_ms + r.transform_ms);
    // Wave optics: every (plane or slice, state) pair's OTF, once.
    let tables = match (wave, &spectral) {
        (Some(w), Some((e, _))) => {
            let pairs: Vec<(f64, f64)> = planes_d
                .iter()
                .chain(&sl.diopters)
                .flat_map(|&d| states_d.iter().map(move |&a| (d, a)))
                .collect();
            Some(w.tables(&e.plan, &g, &pairs)?)
        }
        _ => None,
    };
    let reused = tables.as_ref().is_some_and(|t| t.1);
    let tables = tables.map(|t| t.0);
    // The contrast's eye per frequency: geometric, or the wave eye's OTF
    // (along x) over the states' range.
    let contrast_eyes: Option<Vec<ModelEye>> = match wave {
        Some(w) => {
            let (lo, hi) = states_d
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| {
                    (l.min(a), h.max(a))
                });
            let mut all = weighted.diopters.clone();
            all.push(median_d);
            let reach = WeightedPlanes {
                weights: vec![1.0; all.len()],
                diopters: all,
            };
            Some(
                CPDS.iter()
                    .map(|&cpd| {
                        ModelEye::new(
                            &Eye::new(o.pupil_mm, cpd),
                            &w.model,
                            &w.light,
                            w.reference_nm,
                            &reach,
                            lo,
                            hi,
                        )
                    })
                    .collect::<Result<_, _>>()?,
            )
        }
        None => None,
    };
    for (si, &a) in states_d.iter().enumerate() {
        let (ld, lr, planes, display_ms, reference_ms) = match &spectral {
            Some((eye, r)) => {
                let t0 = Instant::now();
                let (d, planes) = eye.retinal_with(pupil_m, a, tables.as_deref());
                let display_ms = t0.elapsed().as_secs_f64() * 1e3;
                let t1 = Instant::now();
                let rr = r.retinal_with(pupil_m, a, tables.as_deref());
                let reference_ms = t1.elapsed().as_secs_f64() * 1e3;
                let f64s = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
                (f64s(&d[0]), f64s(&rr[0]), planes, display_ms, reference_ms)
            }
            None => {
                let mut ro = RetinaOptions::new(o.pupil_mm, a);
                ro.choice = o.choice;
                ro.skip_timing = o.skip_timing;
                ro.engine = Engine::Spatial;
                let (disp, planes) = retina::retinal_image(&stack, &ro)?;
                let display_ms = planes.iter().map(|r| r.ms).sum();
                let t1 = Instant::now();
                let (refimg, c) = reference_retinal(&reference, &sl, &g, ro.pupil_m, a, o.choice);
                let reference_ms = t1.elapsed().as_secs_f64() * 1e3;
                copies += c;
                (
                    luminance(&disp),
                    luminance(&refimg),
                    planes,
                    display_ms,
                    reference_ms,
                )
            }
        };
        let (n, s) = eye_stack::skip_totals(&planes);
        skipped += n;
        saved += s;
        let contrast = CPDS
            .iter()
            .enumerate()
            .map(|(k, &cpd)| match &contrast_eyes {
                Some(m) => CpdContrast {
                    cpd,
                    display: m[k].response(&weighted, a).contrast,
                    reference: m[k].response(&real, a).contrast,
                },
                None => {
                    let eye = Eye::new(o.pupil_mm, cpd);
                    CpdContrast {
                        cpd,
                        display: response(&eye, &weighted, a).contrast,
                        reference: response(&eye, &real, a).contrast,
                    }
                }
            })
            .collect();
        // Against the pupil-sampled reference, the scores leave out a border
        // as wide as the state's largest blur radius: there the pupil image
        // sees the scene beyond the grid's edge, which the layers (and so the
        // display's image and the layered reference) do not have.
        let (against, margin, layered_vs_pupil, pupil_state) = match pupil {
            Some(p) => {
                let lp = luminance(&p.images[si]);
                let margin = interior_margin(p.states[si].max_blur_px, g.width, g.height);
                // Edges reach as far as the widest blur at this state.
                let widest = sl
                    .diopters
                    .iter()
                    .map(|&d| eye_stack::blur_arcmin(pupil_m, d - a) / g.arcmin_per_px)
                    .fold(0.0, f64::max);
                let radius = (0.5 * widest).ceil() as usize + 1;
                let (w2, h2) = (g.width - 2 * margin, g.height - 2 * margin);
                let err = reference_error(
                    &crop(&lr, g.width, g.height, margin),
                    &crop(&lp, g.width, g.height, margin),
                    &crop(&reference.depth_d, g.width, g.height, margin),
                    w2,
                    h2,
                    radius,
                );
                let d = lr.iter().zip(&lp).map(|(x, y)| (x - y) as f32).collect();
                (lp, margin, Some(err), Some((p.states[si].clone(), d)))
            }
            None => (lr, 0, None, None),
        };
        let (pupil_state, layered_minus_pupil) = pupil_state.unzip();
        let (w2, h2) = (g.width - 2 * margin, g.height - 2 * margin);
        let (ld, against) = (
            crop(&ld, g.width, g.height, margin),
            crop(&against, g.width, g.height, margin),
        );
        states.push(StateResult {
            accommodation_d: a,
            psnr_db: psnr(&ld, &against),
            ssim: ssim(&ld, &against, w2, h2),
            csf_error: super::csf_error::csf_weighted_error(&ld, &against, w2, h2, g.arcmin_per_px),
            scored_margin_px: margin,
            layered_vs_pupil,
            pupil: pupil_state,
            layered_minus_pupil,
            contrast,
            display_ms,
            reference_ms,
            planes,
        });
    }
    Ok(StackReport {
        eye: EYE_NAMES[eye].to_string(),
        reference: if pupil.is_some() { "pupil" } else { "layered" },
        filter: if optimal {
            "optimal".to_string()
        } else {
            filter.map_or("none".to_string(), |f| f.to_string())
        },
        decomposition: if optimal {
            decomposition_summary(dir, eye)
        } else {
            None
        },
        grid: g,
        pupil_mm: o.pupil_mm,
        planes_d,
        median_d,
        slices_d: sl.diopters.clone(),
        load_ms,
        engine: o.engine,
        transform_ms,
        optics: if wave.is_some() { "wave" } else { "geometric" },
        effects: match wave {
            Some(w) => w.effects.clone(),
            None => geometric_effects(false, 555.0),
        },
        otf_tables: tables.as_ref().map_or(0, |t| t.len()),
        otf_tables_ms: if reused {
            0.0
        } else {
            tables.as_ref().map_or(0.0, |t| t.ms)
        },
        otf_tables_reused: reused,
        total_pairs: states.len() * stack.planes.len(),
        states,
        skipped_pairs: skipped,
        saved_ms: saved,
        skip_timing: o.skip_timing.describe().to_string(),
        reference_slices_copied: copies,
        contrast_method: if wave.is_some() {
            if optimal {
                "computed: |OTF_sum| with each plane's share of the layers' luminance as its weight, at the median lit depth, vs the OTF of a real target there; wave optics of the run's eye (aberrated eyes: the OTF along x, a vertical grating)"
            } else {
                "computed: |OTF_sum| of the render's filter for a sinusoid at the median lit depth (display) vs the OTF of a real target there (reference); wave optics of the run's eye (aberrated eyes: the OTF along x, a vertical grating)"
            }
        } else if optimal {
            "computed: |OTF_sum| with each plane's share of the layers' luminance as its weight (the decomposition has no per-depth weights), at the median lit depth, vs the defocus OTF of a real target there; geometric optics"
        } else {
            "computed: |OTF_sum| of the render's filter for a sinusoid at the median lit depth (display) vs the defocus OTF of a real target there (reference); geometric optics"
        },
        reference_method: if pupil.is_some() {
            "the scene rendered on the GPU from K points over the pupil, each with the off-axis projection through the focus plane, averaged (accumulation-buffer depth of field); the layered reference is scored against it in layered_vs_pupil"
        } else {
            "sum of layers at depth-PNG depth, split into depth slices each blurred by its own disc and composited far to near (over)"
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_band_reaches_the_radius_around_a_depth_step() {
        // A step between columns 4 and 5: both sides are step pixels.
        let (w, h) = (10, 5);
        let step = |near: f32| -> Vec<f32> {
            (0..w * h)
                .map(|i| if i % w < 5 { near } else { 1.0 })
                .collect()
        };
        let b = edge_band(&step(2.0), w, h, 2);
        for y in 0..h {
            for x in 0..w {
                assert_eq!(b[y * w + x], (2..=7).contains(&x), "{x}, {y}");
            }
        }
        // Under the threshold there is no step.
        assert!(edge_band(&step(1.04), w, h, 2).iter().all(|&x| !x));
        // One nearer pixel at (3, 3): it and its right and lower neighbours
        // are step pixels (so are its left and upper ones, whose right and
        // lower neighbour it is); the band is every pixel within 1 of them
        // along rows and columns both (a square about each).
        let (w, h) = (9, 8);
        let mut d = vec![1.0f32; w * h];
        d[3 * w + 3] = 2.0;
        let b = edge_band(&d, w, h, 1);
        let steps = [(3, 3), (4, 3), (3, 4), (2, 3), (3, 2)];
        for y in 0..h {
            for x in 0..w {
                let want = steps.iter().any(|&(sx, sy): &(i64, i64)| {
                    (x as i64 - sx).abs() <= 1 && (y as i64 - sy).abs() <= 1
                });
                assert_eq!(b[y * w + x], want, "{x}, {y}");
            }
        }
    }

    #[test]
    fn crop_keeps_the_interior() {
        let v: Vec<usize> = (0..20).collect();
        assert_eq!(crop(&v, 5, 4, 1), vec![6, 7, 8, 11, 12, 13]);
        assert_eq!(crop(&v, 5, 4, 0), v);
        assert_eq!(interior_margin(30.0, 100, 100), 16);
        assert_eq!(interior_margin(1e9, 5, 4), 1);
    }
}
