//! Wave-optics transfer functions on the frequency engine's padded grid: what
//! `simulate stack` and `simulate retina` use under `--optics wave` in place
//! of the geometric disc's ([`super::frequency::Plan::transfer`]).
//!
//! - **What a table holds**: for one (plane or reference-slice diopters D,
//!   accommodation a) pair, the eye's OTF at every bin of the plan's half
//!   spectrum, complex: H(f) = Σ_k w_k OTF_k(f / rad_per_px; ΔD + LCA_k), the
//!   light's luminance-weighted sum (one wavelength, weight 1, for a
//!   monochromatic run), ΔD = D − a, f the bin's frequency in cycles per
//!   pixel. It is the OTF sampled at the bins: the layer's pixels are taken
//!   as samples of a band-limited image, with no pixel aperture, so in focus
//!   it is the diffraction-limited MTF M(ν/ν_c) and not the identity the
//!   geometric disc gives there (the geometric transfer is the DTFT of the
//!   disc's area in each pixel). All channels share one table.
//! - **The ideal eye** (defocus only): the OTF is real and radial. Each table
//!   is [`wave::defocus_otf`] (the exact sheared-pupil quadrature, the
//!   geometric product beyond [`wave::SWITCH_ARGUMENT`]) on a radial table
//!   with steps of at most 1/64 in b = π A |ΔD| ν and 1/4096 of the cutoff,
//!   interpolated linearly: under 1e-5 from the exact value (b's step
//!   bounds h²/8 · max|T''| ≤ (1/64)²/8 · 0.25 = 8e-6; near the cutoff M
//!   goes as (1 − s)^(3/2)).
//! - **Aberrated or apodised eyes** (an eye file): per bin and wavelength a
//!   [`FixedFrequencyOtf`] at the bin's frequency and orientation (the chord
//!   integrals of the aberrations' phase, done once), then every pair's
//!   defocus as one sum over its nodes: exact at every bin, no
//!   interpolation. Orientation: the bin (f_x, f_y) with rows running down
//!   is the pupil angle atan2(−f_y, f_x) (x right, y up); the OTF's sign
//!   convention is `wave.rs`'s (H(−f) = conj H(f), so the image stays real),
//!   not checked against a measured asymmetric PSF.
//! - **Cost**: tables are built once per run, for every pair the run asks for,
//!   before the first state, and timed apart ([`OtfTables::ms`]).

use super::angular_grid::AngularGrid;
use super::frequency::Plan;
use super::otf::{model_effects, SimError};
use crate::optics::chromatic::{lca_defocus_d, Light};
use crate::optics::eye_model::EyeModel;
use crate::optics::wave::{self, FixedFrequencyOtf, PupilFunction};
use crate::optics::zernike::Coefficients;
use rayon::prelude::*;
use rustfft::num_complex::Complex32;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A wave eye at one pupil in one light, checked (the eye file's pupil, the
/// wavelengths) before any work.
#[derive(Clone, Debug)]
pub struct WaveEye {
    pub pupil_mm: f64,
    pub model: EyeModel,
    /// The model's coefficients over `pupil_mm`.
    coefficients: Option<Coefficients>,
    pub light: Light,
    /// Where the accommodation is stated (nm): LCA is 0 there.
    pub reference_nm: f64,
    /// What it includes, as runs print it.
    pub effects: Vec<String>,
    /// Tables this eye has built, for the next run that asks for the same.
    cache: TableCache,
}

/// The grid and pairs a set of tables was built for: the plan's padded
/// size and the pixel's angle fix every bin's frequency (the grid's offset
/// does not enter), the pairs the tables; and the eye's public fields as
/// they were (its pupil, light and model), so that a clone changed after
/// the fact does not read its original's tables.
#[derive(Clone, Debug, PartialEq)]
struct CacheKey {
    pw: usize,
    ph: usize,
    rad_per_px: u64,
    pairs: Vec<(u64, u64)>,
    eye: String,
}

/// An eye's most recent tables, shared by its clones. A study scores every
/// configuration of one scene and plane set against one reference, on one
/// grid, at one set of states: the same pairs, so the tables of an
/// aberrated eye (tens of seconds on the prototype's grid) are built once
/// per scene and plane set instead of once per row. Bounded: the last
/// [`TableCache::CAPACITY`] sets (a study's two eyes at native and half
/// resolution).
#[derive(Clone, Default)]
struct TableCache(Arc<Mutex<Vec<(CacheKey, Arc<OtfTables>)>>>);

impl TableCache {
    const CAPACITY: usize = 4;
}

/// Nothing of what it holds: an eye's `Debug` text is its identity in a
/// sharded study's key (`crate::study::shard::eye_key`), which must not
/// depend on the tables a run happened to build.
impl std::fmt::Debug for TableCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TableCache")
    }
}

impl WaveEye {
    pub fn new(
        pupil_mm: f64,
        model: EyeModel,
        light: Light,
        reference_nm: f64,
    ) -> Result<Self, SimError> {
        if !(pupil_mm.is_finite() && pupil_mm > 0.0) {
            return Err(SimError::Invalid(format!(
                "pupil must be finite and > 0, got {pupil_mm} mm"
            )));
        }
        if !(reference_nm.is_finite() && reference_nm > 250.0) {
            return Err(SimError::Invalid(format!(
                "reference wavelength must be finite and > 250 nm, got {reference_nm}"
            )));
        }
        let coefficients = model.coefficients_at(pupil_mm)?;
        // Every wavelength's pupil function, so that a bad one fails here.
        for &(nm, _) in &light.samples {
            let p = PupilFunction::new(pupil_mm, nm, 0.0)?;
            if let Some(c) = &coefficients {
                p.with_aberrations(c)?;
            }
        }
        let effects = model_effects(
            &model,
            ", 2-D OTF on the frequency grid",
            coefficients.as_ref(),
            pupil_mm,
            &light,
            reference_nm,
        );
        Ok(WaveEye {
            pupil_mm,
            model,
            coefficients,
            light,
            reference_nm,
            effects,
            cache: TableCache::default(),
        })
    }

    /// [`OtfTables::build`] for this eye, or the tables it built before for
    /// the same plan, grid and pairs (then `reused` is true and nothing is
    /// computed).
    pub fn tables(
        &self,
        plan: &Plan,
        grid: &AngularGrid,
        pairs: &[(f64, f64)],
    ) -> Result<(Arc<OtfTables>, bool), SimError> {
        let key = CacheKey {
            pw: plan.pw,
            ph: plan.ph,
            rad_per_px: grid.rad_per_px().to_bits(),
            pairs: pairs.iter().map(|&(d, a)| key(d, a)).collect(),
            eye: format!(
                "{:?} {:?} {:?} {:?}",
                self.pupil_mm.to_bits(),
                self.reference_nm.to_bits(),
                self.light,
                self.model
            ),
        };
        // A poisoned lock only loses the cache.
        if let Ok(cache) = self.cache.0.lock() {
            if let Some((_, t)) = cache.iter().find(|(k, _)| *k == key) {
                return Ok((t.clone(), true));
            }
        }
        let t = Arc::new(OtfTables::build(plan, grid, self, pairs)?);
        if let Ok(mut cache) = self.cache.0.lock() {
            if cache.len() >= TableCache::CAPACITY {
                cache.remove(0);
            }
            cache.push((key, t.clone()));
        }
        Ok((t, false))
    }

    /// Whether the eye's OTF is real (and even): no aberrations and no
    /// apodisation, so a centred circular pupil's, in any light (the
    /// tables are then the radial sums of `ideal_tables`). What the
    /// decomposition's real solvers need (`crate::decompose::operator`).
    pub fn real_otf(&self) -> bool {
        !self.model.has_aberrations()
    }

    /// The ideal eye at one wavelength.
    pub fn ideal(pupil_mm: f64, wavelength_nm: f64) -> Result<Self, SimError> {
        let light =
            Light::monochromatic(wavelength_nm).map_err(|e| SimError::Invalid(e.to_string()))?;
        WaveEye::new(pupil_mm, EyeModel::ideal(), light, wavelength_nm)
    }
}

fn key(d: f64, a: f64) -> (u64, u64) {
    (d.to_bits(), a.to_bits())
}

/// One run's wave transfer functions, one per (diopters, accommodation) pair.
pub struct OtfTables {
    tables: HashMap<(u64, u64), Vec<Complex32>>,
    /// Building them (ms).
    pub ms: f64,
}

/// A bin's frequency (cycles per pixel, f_y up) on `plan`'s half spectrum.
fn bin_frequency(plan: &Plan, x: usize, y: usize) -> (f64, f64) {
    let fx = x as f64 / plan.pw as f64;
    let yy = if 2 * y <= plan.ph {
        y as f64
    } else {
        y as f64 - plan.ph as f64
    };
    // Rows run down; the pupil's y runs up.
    (fx, -yy / plan.ph as f64)
}

impl OtfTables {
    /// The tables of `eye` for `pairs` (diopters, accommodation) on `plan`
    /// (images of `grid`'s pixels); repeated pairs are built once.
    pub fn build(
        plan: &Plan,
        grid: &AngularGrid,
        eye: &WaveEye,
        pairs: &[(f64, f64)],
    ) -> Result<Self, SimError> {
        let t0 = Instant::now();
        let mut unique: Vec<(f64, f64)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for &(d, a) in pairs {
            if !(d.is_finite() && a.is_finite()) {
                return Err(SimError::Invalid(format!(
                    "defocus must be finite, got plane {d} D at {a} D"
                )));
            }
            if seen.insert(key(d, a)) {
                unique.push((d, a));
            }
        }
        let values = if eye.real_otf() {
            let defocus: Vec<f64> = unique.iter().map(|&(d, a)| d - a).collect();
            ideal_tables(plan, grid, eye, &defocus)
        } else {
            aberrated_tables(plan, grid, eye, &unique)?
        };
        let tables = unique
            .iter()
            .zip(values)
            .map(|(&(d, a), v)| (key(d, a), v))
            .collect();
        Ok(OtfTables {
            tables,
            ms: t0.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// How many tables there are.
    pub fn len(&self) -> usize {
        self.tables.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tables.is_empty()
    }

    /// The table of plane (or slice) `d` at accommodation `a`, bins in the
    /// plan's column-major order.
    pub fn get(&self, d: f64, a: f64) -> Option<&[Complex32]> {
        self.tables.get(&key(d, a)).map(|v| v.as_slice())
    }

    /// [`OtfTables::get`], for a pair that must have been built.
    pub fn table(&self, d: f64, a: f64) -> &[Complex32] {
        self.get(d, a)
            .unwrap_or_else(|| panic!("no wave OTF table built for {d} D at {a} D"))
    }
}

/// acc += H · spec, bin by bin.
pub fn accumulate(acc: &mut [Complex32], spec: &[Complex32], h: &[Complex32]) {
    super::frequency::accumulate_complex(acc, spec, h, false);
}

/// Radial tables of the ideal eye, interpolated onto the bins.
fn ideal_tables(
    plan: &Plan,
    grid: &AngularGrid,
    eye: &WaveEye,
    defocus: &[f64],
) -> Vec<Vec<Complex32>> {
    let rad_per_px = grid.rad_per_px();
    let pupil_m = eye.pupil_mm * 1e-3;
    // |f| per bin (cycles per pixel), and the largest.
    let rho: Vec<f64> = (0..plan.nfx)
        .flat_map(|x| (0..plan.ph).map(move |y| (x, y)))
        .map(|(x, y)| {
            let (fx, fy) = bin_frequency(plan, x, y);
            fx.hypot(fy)
        })
        .collect();
    let f_max = rho.iter().cloned().fold(0.0, f64::max).max(1e-12);
    let nu_max = f_max / rad_per_px;
    defocus
        .par_iter()
        .map(|&dd| {
            let mut radial = vec![0.0f64; 0];
            for (k, &(nm, w)) in eye.light.samples.iter().enumerate() {
                let wl = nm * 1e-9;
                let d = dd + lca_defocus_d(nm, eye.reference_nm);
                let b_max = PI * pupil_m * d.abs() * nu_max;
                let s_max = (nu_max * wl / pupil_m).min(1.0);
                let n = ((64.0 * b_max).ceil() as usize)
                    .max((4096.0 * s_max).ceil() as usize)
                    .max(64);
                let t: Vec<f64> = (0..=n)
                    .map(|i| w * wave::defocus_otf(pupil_m, wl, d, nu_max * i as f64 / n as f64))
                    .collect();
                // Components may want different steps: sum on the bins.
                if k == 0 {
                    radial = rho.iter().map(|&f| interpolate(&t, f / f_max)).collect();
                } else {
                    for (r, &f) in radial.iter_mut().zip(&rho) {
                        *r += interpolate(&t, f / f_max);
                    }
                }
            }
            radial
                .into_iter()
                .map(|v| Complex32::new(v as f32, 0.0))
                .collect()
        })
        .collect()
}

/// Linear interpolation in `t` (samples at 0, 1/n, ..., 1) at `u` in [0, 1].
fn interpolate(t: &[f64], u: f64) -> f64 {
    let n = t.len() - 1;
    let s = (u.clamp(0.0, 1.0)) * n as f64;
    let i = (s.floor() as usize).min(n.saturating_sub(1));
    let frac = s - i as f64;
    t[i] + frac * (t[(i + 1).min(n)] - t[i])
}

/// Per bin, every (diopters, accommodation) pair: the aberrated (or
/// apodised) eye's exact OTF, the pairs' phasors factored by value
/// ([`FixedFrequencyOtf::accumulate_pairs`]).
fn aberrated_tables(
    plan: &Plan,
    grid: &AngularGrid,
    eye: &WaveEye,
    pairs: &[(f64, f64)],
) -> Result<Vec<Vec<Complex32>>, SimError> {
    let rad_per_px = grid.rad_per_px();
    let reach = pairs.iter().fold(0.0f64, |m, &(d, a)| m.max((d - a).abs()));
    // The distinct diopters and accommodations, and each pair's indices.
    let index = |values: &mut Vec<f64>, v: f64| match values.iter().position(|&u| u == v) {
        Some(i) => i,
        None => {
            values.push(v);
            values.len() - 1
        }
    };
    let (mut ds, mut accs) = (Vec::new(), Vec::new());
    let at: Vec<(usize, usize)> = pairs
        .iter()
        .map(|&(d, a)| (index(&mut ds, d), index(&mut accs, a)))
        .collect();
    // One pupil function per wavelength.
    let pupils: Vec<(PupilFunction, f64, f64)> = eye
        .light
        .samples
        .iter()
        .map(|&(nm, w)| {
            let mut p = PupilFunction::new(eye.pupil_mm, nm, 0.0)?;
            if let Some(c) = &eye.coefficients {
                p = p.with_aberrations(c)?;
            }
            Ok((p, w, lca_defocus_d(nm, eye.reference_nm)))
        })
        .collect::<Result<_, SimError>>()?;
    let sc = eye.model.stiles_crawford_rho;
    let bins = plan.bins();
    let per_bin: Vec<Vec<Complex32>> = (0..bins)
        .into_par_iter()
        .map(|b| {
            let (x, y) = (b / plan.ph, b % plan.ph);
            let (fx, fy) = bin_frequency(plan, x, y);
            let nu = fx.hypot(fy) / rad_per_px;
            let angle = fy.atan2(fx);
            let mut out = vec![rustfft::num_complex::Complex64::new(0.0, 0.0); pairs.len()];
            let mut shifted = Vec::with_capacity(ds.len());
            for (p, w, lca) in &pupils {
                let o = FixedFrequencyOtf::new(p, sc, nu, angle, reach + lca.abs())?;
                // LCA shifts every plane's defocus alike.
                shifted.clear();
                shifted.extend(ds.iter().map(|&d| d + lca));
                o.accumulate_pairs(*w, &shifted, &accs, &at, &mut out)?;
            }
            Ok(out
                .into_iter()
                .map(|v| Complex32::new(v.re as f32, v.im as f32))
                .collect())
        })
        .collect::<Result<_, SimError>>()?;
    Ok((0..pairs.len())
        .map(|k| per_bin.iter().map(|v| v[k]).collect())
        .collect())
}
