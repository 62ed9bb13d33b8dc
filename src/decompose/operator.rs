//! The decomposition's linear model and its adjoint. For accommodation
//! state s, the retinal image of layer images L_i (each in its own raster)
//! is A_s L = Σ_i K_si R_i L_i, R_i the bilinear map onto the eye's grid
//! ([`super::resampler`]) and K_si the disc blur of plane i at state s,
//! applied per frequency by [`crate::sim::frequency`] (or, for a wave eye,
//! the eye's OTF: [`wave_transfers`]). The disc's OTF, and an ideal eye's,
//! is real and even, so K_si is its own transpose; an aberrated eye's is
//! complex, H(−f) = conj H(f), and K_si^T multiplies by conj H. Either way
//! A_s^T r = (R_i^T K_si^T r)_i.
//!
//! The per-frequency step (multiply-accumulate of spectra by tabulated OTFs)
//! and the per-pixel steps (resampling, clamping in [`super`]) are separate
//! functions so that each maps onto one compute pass.

use crate::sim::eye_stack::AngularGrid;
use crate::sim::frequency::{Plan, Spectrum, Transfer};
use crate::sim::otf::SimError;
use crate::sim::resampler::Resampler;
use crate::sim::spectral::blur_px;
use crate::sim::wave_grid::{OtfTables, WaveEye};
use rustfft::num_complex::Complex32;
use std::sync::Arc;

/// Images per plane (or state), per channel, per pixel.
pub type Images = Vec<Vec<Vec<f32>>>;

pub struct Operator {
    pub plan: Arc<Plan>,
    pub grid: AngularGrid,
    pub pupil_m: f64,
    pub planes_d: Vec<f64>,
    pub states_d: Vec<f64>,
    /// One weight per state, summing to 1.
    pub weights: Vec<f64>,
    pub resamplers: Vec<Resampler>,
    pub channels: usize,
    /// K_si's transfer function, [state][plane], built once.
    pub transfers: Vec<Vec<Transfer>>,
}

/// The transfer functions of every (state, plane) pair.
pub fn transfers(
    plan: &Plan,
    grid: &AngularGrid,
    pupil_m: f64,
    planes_d: &[f64],
    states_d: &[f64],
) -> Vec<Vec<Transfer>> {
    states_d
        .iter()
        .map(|&a| {
            planes_d
                .iter()
                .map(|&d| plan.transfer(blur_px(grid, pupil_m, d - a)))
                .collect()
        })
        .collect()
}

/// [`transfers`] through a wave eye: its OTF tables (`crate::sim::wave_grid`,
/// as `simulate stack --optics wave` blurs with them) as per-bin tables:
/// real for an eye without aberrations (sums of the defocused circular
/// pupil's radial OTF, in any light), complex for an aberrated one.
pub fn wave_transfers(
    plan: &Plan,
    grid: &AngularGrid,
    eye: &WaveEye,
    planes_d: &[f64],
    states_d: &[f64],
) -> Result<Vec<Vec<Transfer>>, SimError> {
    let pairs: Vec<(f64, f64)> = states_d
        .iter()
        .flat_map(|&a| planes_d.iter().map(move |&d| (d, a)))
        .collect();
    let tables = OtfTables::build(plan, grid, eye, &pairs)?;
    Ok(states_d
        .iter()
        .map(|&a| {
            planes_d
                .iter()
                .map(|&d| {
                    let h = tables.table(d, a);
                    match eye.real_otf() {
                        true => Transfer::Exact(h.iter().map(|h| h.re).collect()),
                        false => Transfer::Complex(h.to_vec()),
                    }
                })
                .collect()
        })
        .collect())
}

impl Operator {
    /// Each transfer's value at every bin of the plan's half spectrum
    /// (columns of `ph` bins), `[state][plane]`.
    pub fn otf_values(&self) -> Vec<Vec<Vec<Complex32>>> {
        let ones = vec![Complex32::new(1.0, 0.0); self.plan.bins()];
        self.transfers
            .iter()
            .map(|row| {
                row.iter()
                    .map(|t| {
                        let mut acc = self.plan.zero_spectrum();
                        self.plan.accumulate_with(&mut acc, &ones, t);
                        acc
                    })
                    .collect()
            })
            .collect()
    }

    /// Whether some K_si is complex (an aberrated eye's), which the GPU's
    /// passes, taking real OTFs, cannot apply.
    pub fn complex(&self) -> bool {
        self.transfers
            .iter()
            .flatten()
            .any(|t| matches!(t, Transfer::Complex(_)))
    }

    /// Σ_i OTF_si · X_i for each state, given each plane's spectra.
    pub fn combine_planes(&self, spectra: &[Vec<Spectrum>]) -> Vec<Vec<Spectrum>> {
        (0..self.states_d.len())
            .map(|s| {
                (0..self.channels)
                    .map(|c| {
                        let mut acc = self.plan.zero_spectrum();
                        for (i, sp) in spectra.iter().enumerate() {
                            self.plan
                                .accumulate_with(&mut acc, &sp[c], &self.transfers[s][i]);
                        }
                        acc
                    })
                    .collect()
            })
            .collect()
    }

    /// Σ_s conj(OTF_si) · Y_s for each plane, given each state's spectra.
    pub fn combine_states(&self, spectra: &[Vec<Spectrum>]) -> Vec<Vec<Spectrum>> {
        (0..self.planes_d.len())
            .map(|i| {
                (0..self.channels)
                    .map(|c| {
                        let mut acc = self.plan.zero_spectrum();
                        for (s, sp) in spectra.iter().enumerate() {
                            self.plan.accumulate_adjoint_with(
                                &mut acc,
                                &sp[c],
                                &self.transfers[s][i],
                            );
                        }
                        acc
                    })
                    .collect()
            })
            .collect()
    }

    /// A L: the retinal image at every state ([state][channel][grid pixel]).
    pub fn forward(&self, layers: &Images) -> Images {
        let spectra: Vec<Vec<Spectrum>> = layers
            .iter()
            .zip(&self.resamplers)
            .map(|(l, r)| l.iter().map(|c| self.plan.forward(&r.apply(c))).collect())
            .collect();
        self.combine_planes(&spectra)
            .into_iter()
            .map(|s| s.into_iter().map(|c| self.plan.inverse(c)).collect())
            .collect()
    }

    /// Σ_s A_s^T r_s: one image per plane in its raster.
    pub fn adjoint(&self, residuals: &Images) -> Images {
        let spectra: Vec<Vec<Spectrum>> = residuals
            .iter()
            .map(|s| s.iter().map(|c| self.plan.forward(c)).collect())
            .collect();
        self.combine_states(&spectra)
            .into_iter()
            .zip(&self.resamplers)
            .map(|(p, r)| {
                p.into_iter()
                    .map(|c| r.adjoint(&self.plan.inverse(c)))
                    .collect()
            })
            .collect()
    }

    /// A bound on the Lipschitz constant of the gradient of
    /// ½ Σ_s w_s ‖A_s L − T_s‖²: ‖Σ_s w_s A_s^T A_s‖ ≤ max_s ‖A_s‖², and
    /// ‖A_s‖² = ‖Σ_i K_si R_i R_i^T K_si‖ ≤ Σ_i ‖R_i‖² (|OTF| ≤ 1), with
    /// ‖R_i‖² at most its largest column sum times its largest row sum (1).
    pub fn lipschitz(&self) -> f64 {
        self.resamplers
            .iter()
            .map(|r| r.max_column_sum())
            .sum::<f64>()
            .max(1e-12)
    }
}
