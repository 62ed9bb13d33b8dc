//! The per-frequency closed form (Mercier et al. 2017) as the solver's
//! start. On the eye's grid, with G_i the layers resampled there, every
//! plane's blur is a convolution, so the regularised least-squares problem
//! separates per spatial frequency f into a P x P system (P planes):
//!
//!   (Σ_s w_s h_s(f)* h_s(f)ᵀ + μ I) Ĝ(f) = Σ_s w_s h_s(f)* T̂_s(f),
//!
//! h_s(f) the planes' OTFs at state s (the simulator's own, so the start
//! fits the eye the scoring uses; complex for an aberrated eye, * the
//! conjugate), T̂_s the targets' spectra. The matrix is Hermitian positive
//! definite (μ > 0; real and symmetric for real OTFs): a Cholesky solve per
//! bin, in f64. It is solved for the start's residual (T_s minus the start's
//! retinal image), so the correction, not the layers, passes through the
//! grid: it goes back into each layer's raster by normalised
//! back-projection, L_i = L0_i + R_iᵀ ΔG_i / R_iᵀ 1 (a layer pixel no grid
//! pixel sees keeps the start's value), and the sum is clamped to
//! [0, L_max,i], with the correction at full, half or quarter length,
//! whichever fits best (the clamp comes after the unconstrained solve).
//! The layers keep what their own rasters hold beyond the grid's pitch
//! (solving for the layers themselves lost it: on the prototype's grid that
//! start fitted worse than the tent's layers).
//!
//! Not exact: the layers live in their own rasters (R_i does not commute
//! with the transform, see the module docs of `super`), the transform's
//! padding makes the per-bin problem a circular one, and the clamp comes
//! after. The monotone FISTA from this start makes up for all three and
//! never raises the objective.

use super::operator::{Images, Operator};
use rayon::prelude::*;
use rustfft::num_complex::{Complex32, Complex64};

/// The regulariser μ: small against the OTFs' |h| ≤ 1 and Σ w_s = 1, so
/// bins every plane passes are solved nearly exactly, and bins no plane
/// passes (beyond every blur's first zero) get a bounded, small answer.
pub const MU: f64 = 1e-3;

/// Solves the P x P system `m` (row-major, Hermitian positive definite)
/// for the right-hand side `b` in place: Cholesky, M = L L^H, in f64. For
/// real OTFs M is real and symmetric and this is the real Cholesky.
fn solve_hpd(m: &mut [Complex64], b: &mut [Complex64], p: usize) {
    for j in 0..p {
        let mut d = m[j * p + j].re;
        for k in 0..j {
            d -= m[j * p + k].norm_sqr();
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        m[j * p + j] = Complex64::new(d, 0.0);
        for i in j + 1..p {
            let mut s = m[i * p + j];
            for k in 0..j {
                s -= m[i * p + k] * m[j * p + k].conj();
            }
            m[i * p + j] = s / d;
        }
    }
    // L y = b, then L^H x = y.
    for i in 0..p {
        let mut s = b[i];
        for k in 0..i {
            s -= m[i * p + k] * b[k];
        }
        b[i] = s / m[i * p + i].re;
    }
    for i in (0..p).rev() {
        let mut s = b[i];
        for k in i + 1..p {
            s -= m[k * p + i].conj() * b[k];
        }
        b[i] = s / m[i * p + i].re;
    }
}

/// The closed form's layers for `targets` ([state][channel] on the grid),
/// in each layer's raster, clamped to `bounds`: `start` corrected by the
/// per-frequency least squares of its residual.
pub fn closed_form(op: &Operator, targets: &Images, start: &Images, bounds: &[f32]) -> Images {
    let (p, states) = (op.planes_d.len(), op.states_d.len());
    let h = op.otf_values();
    let bins = op.plan.bins();
    let grid_px = op.grid.width * op.grid.height;
    let seen: Vec<Vec<f32>> = op
        .resamplers
        .iter()
        .map(|r| r.adjoint(&vec![1.0; grid_px]))
        .collect();
    // Solved for the start's residual, and added to the start: the layers
    // keep what their own rasters hold beyond the grid's pitch.
    let model = op.forward(start);
    // The correction per layer and channel (0 where no grid pixel sees).
    let mut delta: Images = start
        .iter()
        .map(|l| l.iter().map(|c| vec![0.0f32; c.len()]).collect())
        .collect();
    for c in 0..op.channels {
        let t: Vec<Vec<Complex32>> = (0..states)
            .map(|s| {
                let r: Vec<f32> = targets[s][c]
                    .iter()
                    .zip(&model[s][c])
                    .map(|(t, m)| t - m)
                    .collect();
                op.plan.forward(&r)
            })
            .collect();
        // Per bin: the system and its solution, plane by plane.
        let mut g = vec![vec![Complex32::new(0.0, 0.0); bins]; p];
        let solved: Vec<Vec<Complex32>> = (0..bins)
            .into_par_iter()
            .with_min_len(1024)
            .map(|b| {
                let c64 = |v: Complex32| Complex64::new(v.re as f64, v.im as f64);
                let mut m = vec![Complex64::new(0.0, 0.0); p * p];
                let mut rhs = vec![Complex64::new(0.0, 0.0); p];
                for s in 0..states {
                    let w = op.weights[s];
                    let ts = c64(t[s][b]);
                    for i in 0..p {
                        let hi = c64(h[s][i][b]).conj();
                        rhs[i] += w * hi * ts;
                        for j in 0..p {
                            m[i * p + j] += w * hi * c64(h[s][j][b]);
                        }
                    }
                }
                for i in 0..p {
                    m[i * p + i] += MU;
                }
                solve_hpd(&mut m, &mut rhs, p);
                rhs.iter()
                    .map(|v| Complex32::new(v.re as f32, v.im as f32))
                    .collect()
            })
            .collect();
        for (b, x) in solved.into_iter().enumerate() {
            for i in 0..p {
                g[i][b] = x[i];
            }
        }
        for (i, gi) in g.into_iter().enumerate() {
            let grid = op.plan.inverse(gi);
            let back = op.resamplers[i].adjoint(&grid);
            for ((d, &v), &n) in delta[i][c].iter_mut().zip(&back).zip(&seen[i]) {
                if n > 1e-6 {
                    *d = v / n;
                }
            }
        }
    }
    // The clamp comes after the unconstrained solve: where it cuts much off,
    // a shorter step along the correction can fit better. The best of three
    // by the objective (a forward model each).
    let step = |alpha: f32| -> Images {
        start
            .iter()
            .zip(&delta)
            .zip(bounds)
            .map(|((l, d), &b)| {
                l.iter()
                    .zip(d)
                    .map(|(lc, dc)| {
                        lc.iter()
                            .zip(dc)
                            .map(|(&x, &dx)| (x + alpha * dx).clamp(0.0, b))
                            .collect()
                    })
                    .collect()
            })
            .collect()
    };
    STEPS
        .iter()
        .map(|&a| {
            let x = step(a);
            (super::mse(&op.forward(&x), targets, &op.weights), x)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, x)| x)
        .expect("steps to try")
}

/// The lengths of the correction tried.
const STEPS: [f32; 3] = [1.0, 0.5, 0.25];
