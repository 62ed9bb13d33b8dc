//! Optical transfer functions of the eye and the apparent focal distance of a
//! multi-plane display (docs/defocus.md).
//!
//! - Geometric defocus: a uniform disc of angular diameter beta = A |dD| radians
//!   (A the pupil diameter in metres, dD in diopters) has the OTF
//!   T(nu) = 2 J1(pi beta nu) / (pi beta nu), nu in cycles per radian. It goes
//!   negative (contrast reversal) past the first zero at pi beta nu = 3.8317.
//! - Diffraction of a circular pupil: M(s) = (2/pi)(acos s - s sqrt(1 - s^2)),
//!   s = nu / nu_c, nu_c = A / lambda. Applied, as in the design notes, as a
//!   factor common to every plane: it scales the contrast but cannot move the
//!   apparent focus.
//! - Wave optics ([`Optics::Wave`]): T is the exact OTF of the defocused
//!   pupil (`crate::optics::wave`), diffraction included, so no separate
//!   diffraction factor. Within a few wavelengths of defocus, the range
//!   between planes, it differs from the geometric T times M.
//! - A stack: OTF_sum(nu; D_a) = sum_i w_i T(nu; D_i - D_a). The apparent focal
//!   distance is the D_a that maximises |OTF_sum|.
//!
//! Near focus T is 1 - O(x^2), so |OTF_sum| is computed as W - deficit with
//! deficit = sum_i w_i (1 - T_i) evaluated without cancellation: the maximum
//! stays resolvable for pupils down to 1e-9 m and beyond. At exactly zero
//! blur everywhere (pupil or frequency 0) the curve is flat; the apparent focus
//! is then defined as its limit, the weight-averaged plane distance.

use super::bessel::{jinc, one_minus_jinc};
use crate::optics::chromatic::{lca_defocus_d, Light};
use crate::optics::eye_model::{EyeFileError, EyeModel};
use crate::optics::wave::{self, FixedFrequencyOtf, PupilFunction, WaveError};
use crate::optics::{DepthFilter, FilterError, PlaneStack};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
pub use wave::diffraction_mtf;

/// Cycles per radian from cycles per degree (x 180/pi).
pub fn cpd_to_cycles_per_radian(cpd: f64) -> f64 {
    cpd * 180.0 / PI
}

/// Mean photopic wavelength (m).
pub const DEFAULT_WAVELENGTH_M: f64 = 555e-9;

/// How a plane's defocus becomes an OTF.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Optics {
    /// The uniform blur disc, 2 J1(x)/x; diffraction only as the optional
    /// common factor. Fast, and right for large blur.
    #[default]
    Geometric,
    /// The defocused pupil's exact OTF (diffraction inherent).
    Wave,
}

/// The eye: pupil, frequency, optics model and optional diffraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eye {
    /// Pupil diameter (m), >= 0.
    pub pupil_m: f64,
    /// Spatial frequency (cycles per degree), >= 0.
    pub cpd: f64,
    /// Multiply by the diffraction-limited MTF of the pupil (geometric optics
    /// only: wave optics has it already).
    pub diffraction: bool,
    pub wavelength_m: f64,
    pub optics: Optics,
}

impl Eye {
    pub fn new(pupil_mm: f64, cpd: f64) -> Self {
        Eye {
            pupil_m: pupil_mm * 1e-3,
            cpd,
            diffraction: false,
            wavelength_m: DEFAULT_WAVELENGTH_M,
            optics: Optics::Geometric,
        }
    }

    pub fn with_optics(mut self, optics: Optics) -> Self {
        self.optics = optics;
        self
    }

    /// One plane's OTF, diffraction factor excluded, for a defocus of `dd`.
    pub fn plane_otf(&self, dd: f64) -> f64 {
        match self.optics {
            Optics::Geometric => self.defocus_otf(dd),
            Optics::Wave => wave::defocus_otf(
                self.pupil_m,
                self.wavelength_m,
                dd,
                cpd_to_cycles_per_radian(self.cpd),
            ),
        }
    }

    pub fn with_diffraction(mut self, on: bool) -> Self {
        self.diffraction = on;
        self
    }

    /// x = pi beta nu for a defocus of `dd` diopters.
    pub fn defocus_argument(&self, dd: f64) -> f64 {
        PI * self.pupil_m * dd.abs() * cpd_to_cycles_per_radian(self.cpd)
    }

    /// Geometric defocus OTF for a defocus of `dd` diopters.
    pub fn defocus_otf(&self, dd: f64) -> f64 {
        jinc(self.defocus_argument(dd))
    }

    /// Diffraction MTF factor (1 when diffraction is off or inherent).
    pub fn diffraction_factor(&self) -> f64 {
        if !self.diffraction || self.optics == Optics::Wave {
            return 1.0;
        }
        let nu_c = self.pupil_m / self.wavelength_m;
        diffraction_mtf(cpd_to_cycles_per_radian(self.cpd), nu_c)
    }

    fn check(&self) -> Result<(), SimError> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !ok(self.pupil_m) {
            return Err(SimError::Invalid(format!(
                "pupil must be finite and >= 0, got {} mm",
                self.pupil_m * 1e3
            )));
        }
        if !ok(self.cpd) {
            return Err(SimError::Invalid(format!(
                "spatial frequency must be finite and >= 0, got {} cpd",
                self.cpd
            )));
        }
        if !(self.wavelength_m.is_finite() && self.wavelength_m > 0.0) {
            return Err(SimError::Invalid(format!(
                "wavelength must be > 0, got {} m",
                self.wavelength_m
            )));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Filter(#[from] FilterError),
    #[error(transparent)]
    EyeFile(#[from] EyeFileError),
    #[error(transparent)]
    Wave(#[from] WaveError),
}

/// Planes (near to far) with the weights one depth-filtered point puts on them.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightedPlanes {
    pub diopters: Vec<f64>,
    pub weights: Vec<f64>,
}

impl WeightedPlanes {
    /// The weights `kind` gives a point at `target_d` diopters.
    pub fn filtered(
        stack: &PlaneStack,
        kind: DepthFilter,
        target_d: f64,
    ) -> Result<Self, SimError> {
        let w = stack.weights(kind, target_d)?;
        Ok(WeightedPlanes {
            diopters: stack.diopters().to_vec(),
            weights: w.to_vec(),
        })
    }

    fn total(&self) -> f64 {
        self.weights.iter().sum()
    }
}

/// One accommodation state's response.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Response {
    pub accommodation_d: f64,
    /// OTF_sum, signed (negative: contrast reversal), diffraction included if asked.
    pub otf: f64,
    /// |OTF_sum|.
    pub contrast: f64,
}

/// OTF_sum(nu; D_a) without the diffraction factor, and the score
/// |OTF_sum| - W, for geometric optics computed without cancellation
/// (W = sum of weights). The wave OTF is below 1 at any nu > 0 (diffraction),
/// so its sum needs no such care.
fn evaluate(eye: &Eye, planes: &WeightedPlanes, da: f64) -> (f64, f64) {
    let total = planes.total();
    if eye.optics == Optics::Wave {
        let otf: f64 = planes
            .diopters
            .iter()
            .zip(&planes.weights)
            .filter(|(_, &w)| w != 0.0)
            .map(|(&d, &w)| w * eye.plane_otf(d - da))
            .sum();
        return (otf, otf.abs() - total);
    }
    let mut deficit = 0.0;
    for (&d, &w) in planes.diopters.iter().zip(&planes.weights) {
        if w != 0.0 {
            deficit += w * one_minus_jinc(eye.defocus_argument(d - da));
        }
    }
    let otf = total - deficit;
    let score = if otf >= 0.0 {
        -deficit
    } else {
        deficit - 2.0 * total
    };
    (otf, score)
}

/// The response at accommodation `da` (diopters).
pub fn response(eye: &Eye, planes: &WeightedPlanes, da: f64) -> Response {
    let m = eye.diffraction_factor();
    let (otf, _) = evaluate(eye, planes, da);
    Response {
        accommodation_d: da,
        otf: otf * m,
        contrast: (otf * m).abs(),
    }
}

/// The apparent focal distance and its contrast.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ApparentFocus {
    pub apparent_d: f64,
    pub peak_contrast: f64,
    /// The signed OTF at the peak (negative: seen contrast-reversed).
    pub peak_otf: f64,
}

/// The accommodation range searched: the planes and the target, widened on
/// each side by max(0.5 D, their dioptric extent); the far end is clamped at
/// 0 D (an eye cannot focus beyond infinity).
pub fn search_range(planes: &WeightedPlanes, target_d: f64) -> (f64, f64) {
    let mut lo = target_d;
    let mut hi = target_d;
    for &d in &planes.diopters {
        lo = lo.min(d);
        hi = hi.max(d);
    }
    let margin = (hi - lo).max(0.5);
    ((lo - margin).max(0.0), hi + margin)
}

/// The D_a in [lo, hi] maximising |OTF_sum|: a dense scan (step at most 1/32
/// of the OTF's oscillation period in diopters, 1 / (A nu)), then
/// golden-section refinement around the best few samples. Deterministic; ties
/// go to the nearer accommodation (larger D).
pub fn apparent_focus_in(
    eye: &Eye,
    planes: &WeightedPlanes,
    lo: f64,
    hi: f64,
) -> Result<ApparentFocus, SimError> {
    check_inputs(eye, planes, lo, hi)?;
    Ok(search(eye, planes, lo, hi, &|da| evaluate(eye, planes, da)))
}

/// What [`apparent_focus_in`] refuses.
fn check_inputs(eye: &Eye, planes: &WeightedPlanes, lo: f64, hi: f64) -> Result<(), SimError> {
    eye.check()?;
    if planes.diopters.is_empty() || planes.diopters.len() != planes.weights.len() {
        return Err(SimError::Invalid("at least one plane is needed".into()));
    }
    if planes
        .diopters
        .iter()
        .chain(&planes.weights)
        .any(|v| !v.is_finite())
    {
        return Err(SimError::Invalid(
            "plane distances and weights must be finite".into(),
        ));
    }
    if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
        return Err(SimError::Invalid(format!(
            "bad accommodation range {lo}..{hi} D"
        )));
    }
    Ok(())
}

/// The search of [`apparent_focus_in`] over any evaluation `eval(D_a)` =
/// (signed OTF_sum, score), inputs checked already.
fn search(
    eye: &Eye,
    planes: &WeightedPlanes,
    lo: f64,
    hi: f64,
    eval: &dyn Fn(f64) -> (f64, f64),
) -> ApparentFocus {
    let evaluate = |_: &Eye, _: &WeightedPlanes, da: f64| eval(da);
    let total = planes.total();
    let m = eye.diffraction_factor();
    let finish = |da: f64| {
        let (otf, _) = evaluate(eye, planes, da);
        ApparentFocus {
            apparent_d: da,
            peak_contrast: (otf * m).abs(),
            peak_otf: otf * m,
        }
    };
    let a_nu = eye.pupil_m * cpd_to_cycles_per_radian(eye.cpd);
    let flat_limit = || {
        // Zero blur everywhere: the limit of the argmax as A nu -> 0 is the
        // minimum of sum w_i (D_i - D_a)^2, the weighted mean.
        let mean = if total != 0.0 {
            planes
                .diopters
                .iter()
                .zip(&planes.weights)
                .map(|(d, w)| d * w)
                .sum::<f64>()
                / total
        } else {
            0.5 * (lo + hi)
        };
        mean.clamp(lo, hi)
    };
    if a_nu == 0.0 || total == 0.0 || hi == lo {
        return finish(if hi == lo { lo } else { flat_limit() });
    }
    let period = 1.0 / a_nu;
    let span = hi - lo;
    let steps = ((span / (period / 32.0)).ceil() as usize).clamp(400, 400_000);
    let h = span / steps as f64;
    // Scan from the near end so ties go to the larger D.
    let samples: Vec<(f64, f64)> = (0..=steps)
        .map(|k| {
            let da = hi - k as f64 * h;
            (da, evaluate(eye, planes, da).1)
        })
        .collect();
    let best_score = samples
        .iter()
        .map(|s| s.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let worst_score = samples.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    if best_score == worst_score {
        return finish(flat_limit());
    }
    // Local maxima of the samples, best first; refine the top few.
    let mut peaks: Vec<usize> = (0..samples.len())
        .filter(|&k| {
            let s = samples[k].1;
            (k == 0 || s >= samples[k - 1].1) && (k + 1 == samples.len() || s >= samples[k + 1].1)
        })
        .collect();
    peaks.sort_by(|&a, &b| samples[b].1.total_cmp(&samples[a].1).then(a.cmp(&b)));
    peaks.truncate(4);
    let mut best: Option<(f64, f64)> = None;
    for &k in &peaks {
        let a = (samples[k].0 - h).max(lo);
        let b = (samples[k].0 + h).min(hi);
        let (da, s) = golden_max(|x| evaluate(eye, planes, x).1, a, b, samples[k]);
        let better = match best {
            None => true,
            Some((bd, bs)) => s > bs || (s == bs && da > bd),
        };
        if better {
            best = Some((da, s));
        }
    }
    finish(best.expect("at least one sample").0)
}

/// Golden-section search for the maximum of `f` on [a, b]; returns the best
/// point seen, including `seed` (a sample already known).
fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, seed: (f64, f64)) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut best = seed;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..100 {
        if (b - a).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    for (x, fx) in [(c, fc), (d, fd)] {
        if fx > best.1 || (fx == best.1 && x > best.0) {
            best = (x, fx);
        }
    }
    best
}

/// Apparent focus of a point at `target_d` depth-filtered onto `stack`, over
/// [`search_range`].
pub fn apparent_focus(
    eye: &Eye,
    stack: &PlaneStack,
    kind: DepthFilter,
    target_d: f64,
) -> Result<ApparentFocus, SimError> {
    let planes = WeightedPlanes::filtered(stack, kind, target_d)?;
    let (lo, hi) = search_range(&planes, target_d);
    apparent_focus_in(eye, &planes, lo, hi)
}

/// `n` (>= 2) evenly spaced accommodation states from `hi` down to `lo`.
pub fn sweep(eye: &Eye, planes: &WeightedPlanes, lo: f64, hi: f64, n: usize) -> Vec<Response> {
    let n = n.max(2);
    (0..n)
        .map(|k| {
            let da = hi - (hi - lo) * k as f64 / (n - 1) as f64;
            response(eye, planes, da)
        })
        .collect()
}

/// One wavelength of a [`ModelEye`]'s light.
#[derive(Clone, Debug)]
struct Component {
    /// Luminance weight (the light's weights sum to 1).
    weight: f64,
    wavelength_m: f64,
    /// LCA: Rx(λ) − Rx(λ_ref), added to every plane's defocus.
    lca_d: f64,
    /// The aberrated (or apodised) pupil's OTF; None: defocus only, exact.
    otf: Option<FixedFrequencyOtf>,
}

/// What a wave eye in a light includes, one phrase per effect, as runs print
/// them (`effects: ...`): the model and its optics, diffraction, the
/// aberrations over the pupil in use (`coefficients`, rescaled to it), any
/// Stiles-Crawford apodisation, and the light (monochromatic, or LCA).
/// `aberrated_otf` says how an aberrated eye's OTF is taken (for the
/// apparent focus: along x).
pub fn model_effects(
    model: &EyeModel,
    aberrated_otf: &str,
    coefficients: Option<&crate::optics::zernike::Coefficients>,
    pupil_mm: f64,
    light: &Light,
    reference_nm: f64,
) -> Vec<String> {
    let aberrated = model.has_aberrations();
    let mut effects = vec![format!(
        "defocus (wave optics, eye {}{})",
        model.name,
        if aberrated { aberrated_otf } else { "" }
    )];
    effects.push("diffraction".into());
    if let Some(c) = coefficients {
        let n = c.terms.iter().filter(|t| t.0.n > 0 && t.1 != 0.0).count();
        effects.push(format!(
            "aberrations ({n} Zernike terms, RMS {:.4} um over {pupil_mm} mm, from {})",
            c.terms
                .iter()
                .filter(|t| t.0.n > 0)
                .map(|t| t.1 * t.1)
                .sum::<f64>()
                .sqrt(),
            model.origin
        ));
    }
    if model.stiles_crawford_rho != 0.0 {
        effects.push(format!(
            "Stiles-Crawford apodisation (rho {} /mm^2)",
            model.stiles_crawford_rho
        ));
    }
    if light.is_monochromatic() {
        effects.push(format!("monochromatic {} nm (no LCA)", light.samples[0].0));
    } else {
        effects.push(format!(
                "LCA (Thibos 1992, accommodation stated at {reference_nm} nm; light {}, {} wavelengths, V(lambda) luminance)",
                light.name,
                light.samples.len()
            ));
    }
    effects
}

/// What geometric optics includes, as runs print it: the blur disc, and the
/// diffraction-limited MTF at `wavelength_nm` when `diffraction` is on.
pub fn geometric_effects(diffraction: bool, wavelength_nm: f64) -> Vec<String> {
    let mut effects = vec!["defocus (geometric blur disc)".to_string()];
    if diffraction {
        effects.push("diffraction".into());
        effects.push(format!("monochromatic {wavelength_nm} nm (no LCA)"));
    } else {
        effects.push("no diffraction, no wavelength (no LCA)".into());
    }
    effects
}

/// An eye with a wavefront model (`optics::eye_model`) in a light
/// (`optics::chromatic`): each plane's OTF is the luminance-weighted sum over
/// the light's wavelengths of the wave OTF with the eye's aberrations and the
/// defocus (D_i − D_a) + Rx(λ) − Rx(λ_ref), D_a the accommodation at λ_ref.
/// Aberrated eyes are not rotationally symmetric: the OTF is taken along the
/// pupil's x axis (horizontal frequency, a vertical grating), complex; the
/// contrast is |Σ|. Monochromatic light at λ_ref on the ideal eye is exactly
/// [`Optics::Wave`] (same numbers, bit for bit).
#[derive(Clone, Debug)]
pub struct ModelEye {
    /// Pupil, frequency; optics Wave, wavelength λ_ref.
    pub eye: Eye,
    components: Vec<Component>,
    /// What this eye includes, for the run's report.
    pub effects: Vec<String>,
}

/// The largest |defocus| the search over [lo, hi] asks of a plane.
pub fn max_plane_defocus(planes: &WeightedPlanes, lo: f64, hi: f64) -> f64 {
    planes
        .diopters
        .iter()
        .map(|&d| (d - lo).abs().max((d - hi).abs()))
        .fold(0.0, f64::max)
}

impl ModelEye {
    /// `eye` gives pupil and frequency (its optics and wavelength are
    /// replaced); `reference_nm` is where the accommodation is stated;
    /// `lo..hi` the accommodation range it will be asked about.
    pub fn new(
        eye: &Eye,
        model: &EyeModel,
        light: &Light,
        reference_nm: f64,
        planes: &WeightedPlanes,
        lo: f64,
        hi: f64,
    ) -> Result<Self, SimError> {
        let reach = max_plane_defocus(planes, lo, hi);
        ModelEye::with_reach(eye, model, light, reference_nm, reach)
    }

    /// [`ModelEye::new`] good for any plane defocus up to `reach` diopters
    /// (before LCA): one eye for many searches (`simulate atf-curves`).
    pub fn with_reach(
        eye: &Eye,
        model: &EyeModel,
        light: &Light,
        reference_nm: f64,
        reach: f64,
    ) -> Result<Self, SimError> {
        eye.check()?;
        if !(reach.is_finite() && reach >= 0.0) {
            return Err(SimError::Invalid(format!(
                "defocus reach must be finite and >= 0, got {reach} D"
            )));
        }
        if !(reference_nm.is_finite() && reference_nm > 250.0) {
            return Err(SimError::Invalid(format!(
                "reference wavelength must be finite and > 250 nm, got {reference_nm}"
            )));
        }
        let mut base = *eye;
        base.optics = Optics::Wave;
        base.diffraction = false;
        base.wavelength_m = reference_nm * 1e-9;
        let pupil_mm = eye.pupil_m * 1e3;
        let coefficients = model.coefficients_at(pupil_mm)?;
        let nu = cpd_to_cycles_per_radian(eye.cpd);
        let aberrated = model.has_aberrations();
        let mut components = Vec::with_capacity(light.samples.len());
        for &(nm, weight) in &light.samples {
            let lca_d = lca_defocus_d(nm, reference_nm);
            let otf = if aberrated {
                let mut p = PupilFunction::new(pupil_mm, nm, 0.0)?;
                if let Some(c) = &coefficients {
                    p = p.with_aberrations(c)?;
                }
                Some(FixedFrequencyOtf::new(
                    &p,
                    model.stiles_crawford_rho,
                    nu,
                    0.0,
                    reach + lca_d.abs(),
                )?)
            } else {
                None
            };
            components.push(Component {
                weight,
                wavelength_m: nm * 1e-9,
                lca_d,
                otf,
            });
        }
        let effects = model_effects(
            model,
            ", OTF along x: a vertical grating",
            coefficients.as_ref(),
            pupil_mm,
            light,
            reference_nm,
        );
        Ok(ModelEye {
            eye: base,
            components,
            effects,
        })
    }

    /// One plane's OTF at defocus `dd` (at λ_ref), over the light.
    pub fn plane_otf(&self, dd: f64) -> Complex64 {
        let nu = cpd_to_cycles_per_radian(self.eye.cpd);
        let mut sum = Complex64::new(0.0, 0.0);
        for c in &self.components {
            let d = dd + c.lca_d;
            let v = match &c.otf {
                None => Complex64::new(
                    wave::defocus_otf(self.eye.pupil_m, c.wavelength_m, d, nu),
                    0.0,
                ),
                // The bound was set from the search range: never refused.
                Some(o) => o.at(d).unwrap_or(Complex64::new(f64::NAN, f64::NAN)),
            };
            sum += c.weight * v;
        }
        sum
    }

    fn evaluate(&self, planes: &WeightedPlanes, da: f64) -> (f64, f64) {
        let total = planes.total();
        let mut re = 0.0;
        let mut im = 0.0;
        for (&d, &w) in planes.diopters.iter().zip(&planes.weights) {
            if w != 0.0 {
                let v = self.plane_otf(d - da);
                re += w * v.re;
                im += w * v.im;
            }
        }
        let otf = if im == 0.0 {
            re
        } else {
            re.hypot(im).copysign(re)
        };
        (otf, otf.abs() - total)
    }

    /// The response at accommodation `da`; `otf` signed by its real part.
    pub fn response(&self, planes: &WeightedPlanes, da: f64) -> Response {
        let (otf, _) = self.evaluate(planes, da);
        Response {
            accommodation_d: da,
            otf,
            contrast: otf.abs(),
        }
    }

    /// The apparent focus over [lo, hi] (the range given to [`ModelEye::new`]).
    pub fn apparent_focus_in(
        &self,
        planes: &WeightedPlanes,
        lo: f64,
        hi: f64,
    ) -> Result<ApparentFocus, SimError> {
        check_inputs(&self.eye, planes, lo, hi)?;
        Ok(search(&self.eye, planes, lo, hi, &|da| {
            self.evaluate(planes, da)
        }))
    }

    pub fn sweep(&self, planes: &WeightedPlanes, lo: f64, hi: f64, n: usize) -> Vec<Response> {
        let n = n.max(2);
        (0..n)
            .map(|k| {
                let da = hi - (hi - lo) * k as f64 / (n - 1) as f64;
                self.response(planes, da)
            })
            .collect()
    }
}
