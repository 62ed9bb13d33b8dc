//! The retinal image of one eye: every plane's layer resampled onto one
//! angular grid, blurred by its own defocus disc, and summed.
//!
//! Layers of different planes have different angular pixel sizes (the
//! prototype's 1.38, 1.09 and 0.80 arcmin), so they are first resampled
//! (bilinearly, through the exact view geometry) onto a grid of square pixels
//! in angle whose size is the finest layer's and which covers every plane's
//! field. Angles are tangent-plane angles: theta_x = atan(x / -z),
//! theta_y = atan(y / -z) in the eye's frame (looking down -z, y up); row 0 is
//! the top. A grid pixel outside a plane's rectangle gets no light from it.
//!
//! Skips (issue item 4): a plane whose layer is all zero ("empty") and a
//! (plane, accommodation) pair whose blur is under half a pixel ("copy") are
//! not convolved. Each report says what the skipped convolution would have
//! cost, by [`SkipTiming`]: `Estimate` (default) times that same convolution
//! (same kernel, same method choice) once on a crop of the grid, at least
//! 128 x 128 and four kernel widths, and scales by the pixel count (by
//! N log2 N for the FFT); `Measure` times it once on the full grid. Only the
//! convolution is counted, not the resampling an empty layer also skips.

use super::blur::{blur_disc, convolve_disc, Choice, DiscKernel, Method, Rgb};
use super::otf::{diffraction_mtf, DEFAULT_WAVELENGTH_M};
use crate::calibration::summary::angular_pixel_arcmin;
use crate::calibration::{Calibration, EYE_NAMES};
use crate::optics::ARCMIN;
use anyhow::{anyhow, bail, Context, Result};
use glam::DVec3;
use std::path::Path;
use std::time::Instant;

/// The common angular grid.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AngularGrid {
    pub width: usize,
    pub height: usize,
    /// Pixel size (arcmin), the same both ways.
    pub arcmin_per_px: f64,
    /// Left and top edges of the grid (radians, tangent-plane angles).
    pub left_rad: f64,
    pub top_rad: f64,
}

impl AngularGrid {
    pub fn rad_per_px(&self) -> f64 {
        self.arcmin_per_px * ARCMIN
    }

    /// The direction (eye frame, unnormalised, z = -1) through pixel centre (i, j).
    pub fn direction(&self, i: usize, j: usize) -> DVec3 {
        let p = self.rad_per_px();
        let tx = self.left_rad + (i as f64 + 0.5) * p;
        let ty = self.top_rad - (j as f64 + 0.5) * p;
        DVec3::new(tx.tan(), ty.tan(), -1.0)
    }
}

/// One plane of one eye on the common grid.
#[derive(Clone, Debug)]
pub struct PlaneImage {
    pub name: String,
    pub diopters: f64,
    pub image: Rgb,
    /// The layer had no light at all.
    pub empty: bool,
}

/// A rendered eye: its planes on a common grid, near to far.
#[derive(Clone, Debug)]
pub struct EyeStack {
    pub eye: String,
    pub grid: AngularGrid,
    pub planes: Vec<PlaneImage>,
}

/// A layer image as rendered (layer pixels, linear radiance).
pub fn read_png_linear(path: &Path) -> Result<Rgb> {
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder
        .read_info()
        .with_context(|| format!("{}: not a PNG", path.display()))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .with_context(|| format!("{}: cannot decode", path.display()))?;
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        other => bail!("{}: unsupported colour type {other:?}", path.display()),
    };
    let (w, h) = (info.width as usize, info.height as usize);
    let sixteen = info.bit_depth == png::BitDepth::Sixteen;
    let bytes = if sixteen { 2 } else { 1 };
    let max = if sixteen { 65535.0 } else { 255.0 };
    let stride = info.line_size;
    let mut img = Rgb::new(w, h);
    for y in 0..h {
        let row = &buf[y * stride..];
        for x in 0..w {
            let sample = |c: usize| -> f32 {
                let o = (x * channels + c) * bytes;
                let v = if sixteen {
                    u16::from_be_bytes([row[o], row[o + 1]]) as f32
                } else {
                    row[o] as f32
                };
                v / max
            };
            img.px[y * w + x] = if channels >= 3 {
                [sample(0), sample(1), sample(2)]
            } else {
                let g = sample(0);
                [g, g, g]
            };
        }
    }
    Ok(img)
}

/// Linear RGB to a 16-bit PNG (value * 65535, clamped to [0, 1]).
pub fn png_linear16(img: &Rgb) -> Result<Vec<u8>> {
    let rgb: Vec<u16> = img
        .px
        .iter()
        .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16))
        .collect();
    crate::render::output::png_rgb16(img.width as u32, img.height as u32, &rgb)
}

/// The calibration a render used, from its timing.json (`builtin:...` or a path,
/// tried as given and then relative to the render folder).
pub fn render_calibration(dir: &Path) -> Result<Calibration> {
    let path = dir.join("timing.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read (is this a dioptra render output?)",
            path.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let origin = v["calibration"]
        .as_str()
        .ok_or_else(|| anyhow!("{}: no \"calibration\" string", path.display()))?;
    if origin == crate::calibration::PROTOTYPE_2004_NAME {
        return Ok(Calibration::builtin());
    }
    if origin.starts_with("builtin:") {
        bail!(
            "{}: unknown built-in calibration '{origin}'",
            path.display()
        );
    }
    let p = Path::new(origin);
    if p.exists() {
        return Ok(Calibration::load(p)?);
    }
    let rel = dir.join(p);
    if rel.exists() {
        return Ok(Calibration::load(&rel)?);
    }
    bail!(
        "{}: calibration '{origin}' not found (give --calibration)",
        path.display()
    )
}

/// Tangent-plane angles (radians) of a head-frame point seen from `eye`.
fn angles(eye: DVec3, p: DVec3) -> (f64, f64) {
    let d = p - eye;
    (d.x.atan2(-d.z), d.y.atan2(-d.z))
}

/// The common grid of an eye: the finest layer's pixel size over the union
/// of the planes' fields.
pub fn eye_grid(cal: &Calibration, eye: usize) -> AngularGrid {
    let e = cal.eyes[eye].nodal_point;
    let (mut l, mut r, mut b, mut t) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut pix = f64::INFINITY;
    for plane in 0..cal.planes.len() {
        let f = cal.frustum(eye, plane);
        let rect = f.rect;
        for (u, v) in [
            (0.0, 0.0),
            (1.0, 0.0),
            (0.0, 1.0),
            (1.0, 1.0),
            (0.5, 0.0),
            (0.5, 1.0),
            (0.0, 0.5),
            (1.0, 0.5),
        ] {
            let (ax, ay) = angles(e, rect.point(u, v));
            l = l.min(ax);
            r = r.max(ax);
            b = b.min(ay);
            t = t.max(ay);
        }
        let [px, py] = angular_pixel_arcmin(cal, eye, plane);
        pix = pix.min(px).min(py);
    }
    let p = pix * ARCMIN;
    let width = ((r - l) / p).round().max(1.0) as usize;
    let height = ((t - b) / p).round().max(1.0) as usize;
    // Centre the grid on the field.
    let left = 0.5 * (l + r) - 0.5 * width as f64 * p;
    let top = 0.5 * (b + t) + 0.5 * height as f64 * p;
    AngularGrid {
        width,
        height,
        arcmin_per_px: pix,
        left_rad: left,
        top_rad: top,
    }
}

/// Resamples one layer (layer pixels) of (eye, plane) onto `grid`, bilinearly.
pub fn resample(
    cal: &Calibration,
    eye: usize,
    plane: usize,
    layer: &Rgb,
    grid: &AngularGrid,
) -> Rgb {
    let f = cal.frustum(eye, plane);
    let e = cal.eyes[eye].nodal_point;
    let (w, h) = (layer.width as f64, layer.height as f64);
    let mut out = Rgb::new(grid.width, grid.height);
    for j in 0..grid.height {
        for i in 0..grid.width {
            let Some((u, v)) = f.intersect(e + grid.direction(i, j)) else {
                continue;
            };
            if !(0.0..=1.0).contains(&u) || !(0.0..=1.0).contains(&v) {
                continue;
            }
            // Layer pixel centres are at (x + 0.5, y + 0.5); clamp at the border.
            let x = (u * w - 0.5).clamp(0.0, w - 1.0);
            let y = (v * h - 0.5).clamp(0.0, h - 1.0);
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = (
                (x0 + 1).min(layer.width - 1),
                (y0 + 1).min(layer.height - 1),
            );
            let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
            let (a, b, c, d) = (
                layer.get(x0, y0),
                layer.get(x1, y0),
                layer.get(x0, y1),
                layer.get(x1, y1),
            );
            let p = &mut out.px[j * grid.width + i];
            for k in 0..3 {
                let top = a[k] + fx * (b[k] - a[k]);
                let bot = c[k] + fx * (d[k] - c[k]);
                p[k] = top + fy * (bot - top);
            }
        }
    }
    out
}

/// Loads `DIR/layers/<eye>-<plane>.png` for every plane of `eye` and puts
/// them on the eye's common grid.
pub fn load_eye(dir: &Path, cal: &Calibration, eye: usize) -> Result<EyeStack> {
    load_eye_on(dir, cal, eye, eye_grid(cal, eye))
}

/// [`load_eye`] onto a given grid (another render's, to compare on one grid).
pub fn load_eye_on(
    dir: &Path,
    cal: &Calibration,
    eye: usize,
    grid: AngularGrid,
) -> Result<EyeStack> {
    let mut planes = Vec::new();
    for (pi, p) in cal.planes.iter().enumerate() {
        let path = dir
            .join("layers")
            .join(format!("{}-{}.png", EYE_NAMES[eye], p.name));
        let layer = read_png_linear(&path)?;
        let [lw, lh] = cal.tile(eye, pi).layer_size();
        if (layer.width, layer.height) != (lw as usize, lh as usize) {
            bail!(
                "{}: {} x {} pixels, but the calibration's layer is {lw} x {lh}",
                path.display(),
                layer.width,
                layer.height
            );
        }
        let empty = layer.is_zero();
        let image = if empty {
            Rgb::new(grid.width, grid.height)
        } else {
            resample(cal, eye, pi, &layer, &grid)
        };
        planes.push(PlaneImage {
            name: p.name.clone(),
            diopters: p.diopters(),
            image,
            empty,
        });
    }
    Ok(EyeStack {
        eye: EYE_NAMES[eye].to_string(),
        grid,
        planes,
    })
}

/// Which optics engine computes retinal images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// Per-plane disc kernels, direct or FFT ([`super::blur`]): the
    /// independent reference.
    Spatial,
    /// Layers transformed once, the analytic OTF per state
    /// ([`super::frequency`], [`super::spectral`]).
    Frequency,
}

impl Engine {
    pub fn name(self) -> &'static str {
        match self {
            Engine::Spatial => "spatial",
            Engine::Frequency => "frequency",
        }
    }
}

/// Optics of the simulated eye for an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RetinaOptions {
    pub pupil_m: f64,
    pub accommodation_d: f64,
    pub diffraction: bool,
    pub wavelength_m: f64,
    pub choice: Choice,
    /// How the time saved by skips is found.
    pub skip_timing: SkipTiming,
    pub engine: Engine,
}

/// How [`retinal_image`] finds what a skip saved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SkipTiming {
    /// Don't: report 0.
    Off,
    /// Time the skipped convolution on a crop and scale (see the module docs).
    Estimate,
    /// Time the skipped convolution once on the full grid.
    Measure,
}

impl SkipTiming {
    pub fn describe(self) -> &'static str {
        match self {
            SkipTiming::Off => "not timed",
            SkipTiming::Estimate => {
                "estimated: the skipped convolution timed once on a crop (>= 128 x 128 px and 4 kernel widths) and scaled by pixel count (N log2 N for FFT)"
            }
            SkipTiming::Measure => "measured: the skipped convolution timed once on the full grid",
        }
    }
}

/// Time (ms) a skipped convolution of a `w` x `h` image by a disc of
/// `diameter_px` would have taken, by `how`.
pub fn skipped_convolution_ms(
    w: usize,
    h: usize,
    diameter_px: f64,
    choice: Choice,
    mtf: Option<super::blur::Mtf>,
    how: SkipTiming,
) -> f64 {
    if w == 0 || h == 0 || how == SkipTiming::Off {
        return 0.0;
    }
    let (cw, ch) = match how {
        SkipTiming::Measure => (w, h),
        _ => {
            let k = 2 * DiscKernel::half_size(0.5 * diameter_px.max(1e-3)) + 1;
            let side = (4 * k).max(128);
            (w.min(side), h.min(side))
        }
    };
    let mut img = Rgb::new(cw, ch);
    for (i, p) in img.px.iter_mut().enumerate() {
        *p = [((i * 7919) % 101) as f32 / 100.0; 3];
    }
    let t0 = Instant::now();
    let b = convolve_disc(&img, diameter_px, choice, mtf);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    std::hint::black_box(&b.image);
    let (n, m) = ((w * h) as f64, (cw * ch) as f64);
    let scale = if b.method == Method::Fft && m > 1.0 {
        n * n.log2() / (m * m.log2())
    } else {
        n / m
    };
    ms * scale
}

impl RetinaOptions {
    pub fn new(pupil_mm: f64, accommodation_d: f64) -> Self {
        RetinaOptions {
            pupil_m: pupil_mm * 1e-3,
            accommodation_d,
            diffraction: false,
            wavelength_m: DEFAULT_WAVELENGTH_M,
            choice: Choice::Auto,
            skip_timing: SkipTiming::Estimate,
            engine: Engine::Frequency,
        }
    }
}

/// What was done with one plane.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlaneReport {
    pub plane: String,
    pub diopters: f64,
    pub defocus_d: f64,
    pub blur_arcmin: f64,
    pub blur_px: f64,
    /// "empty" (layer all zero: skipped), "copy" (blur under half a pixel),
    /// "direct" or "fft".
    pub method: String,
    pub ms: f64,
    /// For "empty" and "copy": what the skipped convolution would have
    /// taken (ms), by the options' [`SkipTiming`]; 0 otherwise.
    pub saved_ms: f64,
}

/// Totals over reports: (pairs skipped, ms saved).
pub fn skip_totals(reports: &[PlaneReport]) -> (usize, f64) {
    reports
        .iter()
        .filter(|r| r.method == "empty" || r.method == "copy")
        .fold((0, 0.0), |(n, t), r| (n + 1, t + r.saved_ms))
}

/// Blur diameter (arcmin) of a defocus of `dd` diopters with pupil `pupil_m`.
pub fn blur_arcmin(pupil_m: f64, dd: f64) -> f64 {
    pupil_m * dd.abs() / ARCMIN
}

/// The retinal image of a stack for one accommodation state, by the
/// options' engine (the frequency engine's layer transforms are counted in
/// the first lit plane's ms).
pub fn retinal_image(stack: &EyeStack, o: &RetinaOptions) -> Result<(Rgb, Vec<PlaneReport>)> {
    if !(o.pupil_m.is_finite() && o.pupil_m >= 0.0) {
        bail!("pupil must be finite and >= 0, got {} mm", o.pupil_m * 1e3);
    }
    if !o.accommodation_d.is_finite() {
        bail!("accommodation must be finite, got {} D", o.accommodation_d);
    }
    if o.engine == Engine::Frequency {
        use super::spectral::{max_blur_px, plan_for, to_rgb, Channels, SpectralEye};
        let g = &stack.grid;
        let t0 = Instant::now();
        let diopters: Vec<f64> = stack.planes.iter().map(|p| p.diopters).collect();
        let plan = plan_for(
            g,
            max_blur_px(g, o.pupil_m, &diopters, &[o.accommodation_d]),
        );
        let diffraction = o.diffraction.then_some((o.pupil_m, o.wavelength_m));
        let eye = SpectralEye::new(stack, plan, Channels::Rgb, diffraction);
        let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let (ch, mut reports) = eye.retinal(o.pupil_m, o.accommodation_d);
        let state_ms = t1.elapsed().as_secs_f64() * 1e3;
        // Setup and the inverse transforms go to the lit planes, evenly.
        let lit: Vec<usize> = (0..reports.len())
            .filter(|&i| reports[i].method != "empty")
            .collect();
        let plane_ms: f64 = reports.iter().map(|r| r.ms).sum();
        for &i in &lit {
            reports[i].ms += (setup_ms + state_ms - plane_ms).max(0.0) / lit.len() as f64;
        }
        return Ok((to_rgb(g.width, g.height, &ch), reports));
    }
    let g = &stack.grid;
    let mut sum = Rgb::new(g.width, g.height);
    let mut reports = Vec::new();
    let rad_per_px = g.rad_per_px();
    let nu_c = o.pupil_m / o.wavelength_m; // cycles per radian
    let mtf = move |cycles_per_px: f64| diffraction_mtf(cycles_per_px / rad_per_px, nu_c);
    for p in &stack.planes {
        let t0 = Instant::now();
        let dd = p.diopters - o.accommodation_d;
        let arcmin = blur_arcmin(o.pupil_m, dd);
        let px = arcmin / g.arcmin_per_px;
        let mtf_opt: Option<super::blur::Mtf> = if o.diffraction { Some(&mtf) } else { None };
        let method = if p.empty {
            Method::Copy
        } else {
            let b = blur_disc(&p.image, px, o.choice, mtf_opt);
            sum.add_scaled(&b.image, 1.0);
            b.method
        };
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        // Timed after the work, so that the estimate is not in `ms`.
        let saved_ms = if method == Method::Copy {
            skipped_convolution_ms(g.width, g.height, px, o.choice, mtf_opt, o.skip_timing)
        } else {
            0.0
        };
        let method = match method {
            _ if p.empty => "empty",
            Method::Copy => "copy",
            Method::Direct => "direct",
            Method::Fft => "fft",
        }
        .to_string();
        reports.push(PlaneReport {
            plane: p.name.clone(),
            diopters: p.diopters,
            defocus_d: dd,
            blur_arcmin: arcmin,
            blur_px: px,
            method,
            ms,
            saved_ms,
        });
    }
    Ok((sum, reports))
}
