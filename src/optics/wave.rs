//! Wave optics of the eye's pupil: the generalised pupil function
//! P = A·exp(i2πW/λ) over a circular pupil of radius R (A = 1 inside: no
//! apodisation yet), W the wavefront error: defocus ΔD·r²/2 (ΔD in diopters,
//! r in metres; as a Zernike term c20 = ΔD·R²/(4√3)) plus optional
//! higher-order Zernike terms (OSA, µm, rescaled to the pupil in use).
//!
//! The incoherent OTF is the normalised autocorrelation of P (Hopkins 1955):
//! OTF(ν) = (1/πR²) ∫ P(u + s/2) P*(u − s/2) du over the overlap of the two
//! sheared discs, s = λν (ν in cycles per radian). Here it is integrated
//! directly: each half of the lens-shaped overlap is mapped to
//! x = R sin φ − s/2, y = R cos φ · η (Jacobian R² cos² φ, so the square-root
//! edges become smooth) and integrated by Gauss–Legendre in φ and η. This is
//! exact for any W; for W = defocus only, the phase difference is 2πνΔD·x,
//! independent of y, and one η node suffices. The FFT form (PSF and a 2-D
//! OTF grid) is in [`super::psf`].
//!
//! Diffraction-limited: OTF = M(ν/ν_c), ν_c = 2R/λ. Large defocus: the OTF
//! tends to the geometric disc's 2J1(b)/b times M, b = π·2R·|ΔD|·ν; see
//! [`SWITCH_ARGUMENT`] for where the wave OTF hands over to that product.

use super::bessel::jinc;
use super::quadrature;
use super::zernike::{Coefficients, Polynomial, ZernikeError};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Diffraction-limited MTF of a circular pupil at `nu` with cutoff `nu_c`
/// (same units). 1 at nu = 0, 0 at and beyond the cutoff; a zero cutoff gives
/// 0 for every nu > 0.
pub fn diffraction_mtf(nu: f64, nu_c: f64) -> f64 {
    if nu <= 0.0 {
        return 1.0;
    }
    if !(nu_c > 0.0) {
        return 0.0;
    }
    let s = nu / nu_c;
    if s >= 1.0 {
        return 0.0;
    }
    (2.0 / PI) * (s.acos() - s * (1.0 - s * s).sqrt())
}

/// The switch to geometric optics, in the geometric defocus argument
/// b = π A |ΔD| ν (A the pupil diameter). The sheared pupils' phase
/// difference is b·x/R: b/π cycles across the pupil. Beyond 80 cycles, the
/// Nyquist limit of a 160-sample pupil grid, the pupil phase is taken as no
/// longer sampled and the OTF is 2J1(b)/b × M(ν/ν_c). There the two differ
/// by at most about 2·√(8/π)·b^(-3/2) = 8e-4 (both tend to the same
/// b^(-3/2) envelope with phases b(1 − ν/ν_c) and b); measured at the seam
/// over ν/ν_c in (0, 1): at most 6.7e-4 (tests/wave_optics.rs). They agree
/// within 1e-3 from b ≈ 210 on, so the switch lies inside that range.
pub const SWITCH_ARGUMENT: f64 = 80.0 * PI;

/// The most quadrature nodes per axis (aberrated pupils with more phase than
/// this resolves are refused, not approximated).
pub const MAX_NODES: usize = quadrature::MAX_CACHED;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WaveError {
    #[error("pupil_mm: must be finite and > 0, got {0}")]
    BadPupil(f64),
    #[error("wavelength_nm: must be finite and > 0, got {0}")]
    BadWavelength(f64),
    #[error("defocus_d: must be finite, got {0}")]
    BadDefocus(f64),
    #[error("frequency: must be finite and >= 0, got {0} cycles/radian")]
    BadFrequency(f64),
    #[error(transparent)]
    Zernike(#[from] ZernikeError),
    #[error(
        "wavefront: {cycles:.0} cycles of phase across the pupil need more samples \
         than the {limit} available (less defocus, a smaller pupil or fewer aberrations)"
    )]
    Undersampled { cycles: f64, limit: usize },
}

/// The pupil function of one eye state: pupil, wavelength, defocus and
/// higher-order aberrations over the pupil in use.
#[derive(Clone, Debug, PartialEq)]
pub struct PupilFunction {
    pub pupil_m: f64,
    pub wavelength_m: f64,
    /// Defocus ΔD (diopters): object vergence minus accommodation.
    pub defocus_d: f64,
    /// Higher-order terms (µm), over `pupil_m` (already rescaled).
    aberrations: Coefficients,
    /// The same, as a polynomial in x and y (what the quadratures evaluate).
    polynomial: Polynomial,
}

impl PupilFunction {
    pub fn new(pupil_mm: f64, wavelength_nm: f64, defocus_d: f64) -> Result<Self, WaveError> {
        if !(pupil_mm.is_finite() && pupil_mm > 0.0) {
            return Err(WaveError::BadPupil(pupil_mm));
        }
        if !(wavelength_nm.is_finite() && wavelength_nm > 0.0) {
            return Err(WaveError::BadWavelength(wavelength_nm));
        }
        if !defocus_d.is_finite() {
            return Err(WaveError::BadDefocus(defocus_d));
        }
        Ok(PupilFunction {
            pupil_m: pupil_mm * 1e-3,
            wavelength_m: wavelength_nm * 1e-9,
            defocus_d,
            aberrations: Coefficients {
                pupil_mm,
                terms: Vec::new(),
            },
            polynomial: Coefficients {
                pupil_mm,
                terms: Vec::new(),
            }
            .polynomial(),
        })
    }

    /// Add Zernike terms measured over their own pupil, rescaled to this one
    /// (refused if this pupil is larger).
    pub fn with_aberrations(mut self, c: &Coefficients) -> Result<Self, WaveError> {
        // The pupil in mm as given (pupil_m·1e3 can round above it).
        let mut r = c.rescaled(self.aberrations.pupil_mm)?;
        r.terms.extend(self.aberrations.terms);
        self.polynomial = r.polynomial();
        self.aberrations = r;
        Ok(self)
    }

    pub fn aberrations(&self) -> &Coefficients {
        &self.aberrations
    }

    /// W (m) at normalised pupil polar coordinates (ρ ≤ 1).
    pub fn wavefront_m(&self, rho: f64, theta: f64) -> f64 {
        self.wavefront_xy_m(rho * theta.cos(), rho * theta.sin())
    }

    /// W (m) at normalised pupil coordinates (x right, y up; x² + y² ≤ 1).
    pub fn wavefront_xy_m(&self, x: f64, y: f64) -> f64 {
        let r = 0.5 * self.pupil_m;
        0.5 * self.defocus_d * r * r * (x * x + y * y) + 1e-6 * self.polynomial.eval(x, y)
    }

    /// Cutoff frequency 2R/λ (cycles per radian).
    pub fn cutoff(&self) -> f64 {
        self.pupil_m / self.wavelength_m
    }

    /// A bound on the higher-order terms' phase range (radians): each |Z| ≤ N.
    fn aberration_phase_bound(&self) -> f64 {
        let k = 2.0 * PI / self.wavelength_m;
        let sum: f64 = self
            .aberrations
            .terms
            .iter()
            .filter(|t| t.0.n > 0)
            .map(|&(z, c)| c.abs() * z.normalisation())
            .sum();
        2.0 * k * 1e-6 * sum
    }

    /// OTF at `nu` cycles per radian along direction `angle` (radians from
    /// the pupil's x axis). Complex: aberrations without symmetry shift
    /// the phase of the image's gratings.
    pub fn otf(&self, nu: f64, angle: f64) -> Result<Complex64, WaveError> {
        if !(nu.is_finite() && nu >= 0.0) {
            return Err(WaveError::BadFrequency(nu));
        }
        if self.aberrations.terms.iter().all(|t| t.0.n == 0) {
            return Ok(defocus_otf(self.pupil_m, self.wavelength_m, self.defocus_d, nu).into());
        }
        let sigma = nu / self.cutoff();
        if sigma >= 1.0 {
            return Ok(Complex64::new(0.0, 0.0));
        }
        let b = PI * self.pupil_m * self.defocus_d.abs() * nu;
        let hoa = self.aberration_phase_bound();
        let (n_phi, n_eta) = overlap_nodes(b, hoa)?;
        let k = 2.0 * PI / self.wavelength_m;
        let (ca, sa) = (angle.cos(), angle.sin());
        // Points in units of R in the shear frame, rotated onto the pupil.
        let w = |xs: f64, y: f64| self.wavefront_xy_m(xs * ca - y * sa, xs * sa + y * ca);
        let phase = |x: f64, y: f64| k * (w(x + sigma, y) - w(x - sigma, y));
        Ok(overlap_integral(sigma, n_phi, Some(n_eta), phase))
    }

    /// The OTF at `nu` along x, real part: the whole OTF for a rotationally
    /// symmetric W (defocus, spherical terms).
    pub fn radial_otf(&self, nu: f64) -> Result<f64, WaveError> {
        Ok(self.otf(nu, 0.0)?.re)
    }
}

/// Gauss–Legendre nodes enough for `phase` radians of variation across an
/// axis: Gauss converges once there are more nodes than about half the phase.
fn nodes_for(phase: f64) -> usize {
    16 + (0.75 * phase).ceil() as usize
}

/// The overlap integral's nodes across and along the shear for a defocus
/// phase span `b` and an aberrations' bound `hoa` (radians), or the error
/// where either is past [`MAX_NODES`].
fn overlap_nodes(b: f64, hoa: f64) -> Result<(usize, usize), WaveError> {
    let (n_phi, n_eta) = (nodes_for(b + hoa), nodes_for(hoa));
    if n_phi > MAX_NODES || n_eta > MAX_NODES {
        return Err(WaveError::Undersampled {
            cycles: (b + hoa) / PI,
            limit: MAX_NODES,
        });
    }
    Ok((n_phi, n_eta))
}

/// (1/πR²)·∫ exp(i·phase) over the overlap of two discs of radius R sheared
/// by ±σR along x (σ = s/2R < 1), `phase(x, y)` in units of R. `n_eta`
/// None: the phase does not depend on y (defocus), whose integral is then
/// the chord length.
fn overlap_integral(
    sigma: f64,
    n_phi: usize,
    n_eta: Option<usize>,
    phase: impl Fn(f64, f64) -> f64,
) -> Complex64 {
    let rule_phi = quadrature::cached(n_phi);
    let rule_eta = n_eta.map(quadrature::cached);
    let mut sum = Complex64::new(0.0, 0.0);
    for (phi, wp) in rule_phi.on(sigma.asin(), 0.5 * PI) {
        let (s, c) = phi.sin_cos();
        let x = s - sigma;
        let chord = c * c * wp;
        for side in [x, -x] {
            match rule_eta {
                None => sum += 2.0 * chord * Complex64::from_polar(1.0, phase(side, 0.0)),
                Some(r) => {
                    for (eta, we) in r.on(-1.0, 1.0) {
                        sum += chord * we * Complex64::from_polar(1.0, phase(side, c * eta));
                    }
                }
            }
        }
    }
    sum / PI
}

/// The OTF of a pupil with defocus only, at `nu` cycles per radian (the
/// apparent-focus path: real, even in ΔD). Exact by quadrature up to
/// [`SWITCH_ARGUMENT`], the geometric product beyond.
pub fn defocus_otf(pupil_m: f64, wavelength_m: f64, defocus_d: f64, nu: f64) -> f64 {
    if nu <= 0.0 {
        return 1.0;
    }
    let nu_c = pupil_m / wavelength_m;
    let sigma = nu / nu_c;
    if !(sigma < 1.0) {
        return 0.0;
    }
    let b = PI * pupil_m * defocus_d.abs() * nu;
    if b > SWITCH_ARGUMENT {
        return jinc(b) * diffraction_mtf(nu, nu_c);
    }
    // Phase difference 2πνΔD·x (x in metres) = b·x/R, its sign irrelevant.
    overlap_integral(sigma, nodes_for(b), None, |x, _| b * x).re
}

/// The OTF at one frequency and orientation of an eye with higher-order
/// terms (and optional Stiles–Crawford apodisation), for any defocus up to a
/// stated bound: the apparent-focus search evaluates it hundreds of times.
/// The defocus phase across the sheared pupils, b·x (b = πAΔDν, signed), does
/// not depend on the chord coordinate, so the chord integrals of the
/// aberrations' phase (and the apodisation) are done once:
/// OTF(ΔD) = Σ_φ,side H(φ, side)·exp(i b x). Same nodes and mapping as
/// [`PupilFunction::otf`] (defocus as Z(2,0): W = ΔD r²/2, the piston it
/// differs by leaves the OTF unchanged).
#[derive(Clone, Debug)]
pub struct FixedFrequencyOtf {
    /// π A ν: b per diopter of defocus.
    b_per_d: f64,
    max_defocus_d: f64,
    /// (x, H at +x, H at −x) per φ node: exp(i b (−x)) is the conjugate of
    /// exp(i b x), so one phasor serves both sides.
    chords: Vec<(f64, Complex64, Complex64)>,
    /// Beyond the cutoff: identically 0.
    zero: bool,
}

impl FixedFrequencyOtf {
    /// `aberrations` over `pupil` (rescaled already); `sc_rho` the
    /// Stiles–Crawford coefficient (per mm², intensity 10^(−ρr²), 0 for none);
    /// `nu` cycles per radian along `angle` (radians from the pupil's x axis);
    /// good for |ΔD| ≤ `max_defocus_d`.
    pub fn new(
        pupil: &PupilFunction,
        sc_rho: f64,
        nu: f64,
        angle: f64,
        max_defocus_d: f64,
    ) -> Result<Self, WaveError> {
        if !(nu.is_finite() && nu >= 0.0) {
            return Err(WaveError::BadFrequency(nu));
        }
        if !max_defocus_d.is_finite() {
            return Err(WaveError::BadDefocus(max_defocus_d));
        }
        let max_defocus_d = max_defocus_d.abs();
        let b_per_d = PI * pupil.pupil_m * nu;
        let sigma = nu / pupil.cutoff();
        if sigma >= 1.0 {
            return Ok(FixedFrequencyOtf {
                b_per_d,
                max_defocus_d,
                chords: Vec::new(),
                zero: true,
            });
        }
        let hoa = pupil.aberration_phase_bound();
        let b = b_per_d * max_defocus_d;
        let (n_phi, n_eta) = overlap_nodes(b, hoa)?;
        // Phase per µm of wavefront.
        let k = 2.0 * PI / pupil.wavelength_m * 1e-6;
        let r_mm = 0.5 * pupil.pupil_m * 1e3;
        // A(xp, y)·A(xm, y) = 10^(−ρr²(xp² + xm² + 2y²)/2), A = √(10^(−ρ r²)).
        let sc = 0.5 * sc_rho * r_mm * r_mm * std::f64::consts::LN_10;
        // ∫ A² over the unit disc: π for no apodisation.
        let norm = if sc_rho == 0.0 {
            PI
        } else {
            let a = 2.0 * sc;
            PI * (1.0 - (-a).exp()) / a
        };
        // The shear frame's u axis along the frequency: along each chord
        // (u fixed) the phase difference is a polynomial in y, found once.
        let turned = pupil.polynomial.rotated(angle);
        let rule_phi = quadrature::cached(n_phi);
        let rule_eta = quadrature::cached(n_eta);
        let mut line = Vec::new();
        let mut chord_h = |side: f64, c: f64| {
            turned.shear_difference_in_y(side, sigma, &mut line);
            let (xp, xm) = (side + sigma, side - sigma);
            let mut h = Complex64::new(0.0, 0.0);
            for (eta, we) in rule_eta.on(-1.0, 1.0) {
                let y = c * eta;
                let ph = k * super::zernike::horner(&line, y);
                let amp = if sc == 0.0 {
                    1.0
                } else {
                    (-sc * (xp * xp + xm * xm + 2.0 * y * y)).exp()
                };
                h += we * amp * Complex64::from_polar(1.0, ph);
            }
            h
        };
        let mut chords = Vec::with_capacity(rule_phi.nodes.len());
        for (phi, wp) in rule_phi.on(sigma.asin(), 0.5 * PI) {
            let (s, c) = phi.sin_cos();
            let x = s - sigma;
            let chord = c * c * wp / norm;
            chords.push((x, chord * chord_h(x, c), chord * chord_h(-x, c)));
        }
        Ok(FixedFrequencyOtf {
            b_per_d,
            max_defocus_d,
            chords,
            zero: false,
        })
    }

    fn check(&self, defocus_d: f64) -> Result<(), WaveError> {
        if !(defocus_d.is_finite() && defocus_d.abs() <= self.max_defocus_d * (1.0 + 1e-12)) {
            return Err(WaveError::BadDefocus(defocus_d));
        }
        Ok(())
    }

    /// The OTF at defocus `defocus_d` (diopters; beyond the bound it is
    /// refused, the nodes no longer resolving the phase).
    pub fn at(&self, defocus_d: f64) -> Result<Complex64, WaveError> {
        self.check(defocus_d)?;
        if self.zero {
            return Ok(Complex64::new(0.0, 0.0));
        }
        let b = self.b_per_d * defocus_d;
        Ok(self
            .chords
            .iter()
            .map(|&(x, hp, hm)| {
                let e = Complex64::from_polar(1.0, b * x);
                hp * e + hm * e.conj()
            })
            .sum())
    }

    /// `weight` × the OTF at every pair's defocus d_p − a_q, added into
    /// `out[k]` for `pairs[k]` = (p, q): [`FixedFrequencyOtf::at`] for many
    /// pairs at once. exp(i b (d − a) x) = exp(i b d x)·exp(−i b a x), so the
    /// phasors are taken once per value, not once per pair (a focal stack
    /// asks for every plane and slice at every state).
    pub fn accumulate_pairs(
        &self,
        weight: f64,
        d: &[f64],
        a: &[f64],
        pairs: &[(usize, usize)],
        out: &mut [Complex64],
    ) -> Result<(), WaveError> {
        for &(p, q) in pairs {
            self.check(d[p] - a[q])?;
        }
        if self.zero {
            return Ok(());
        }
        let n = self.chords.len();
        // Per plane value: (H+ e_d, H− conj e_d); per state: exp(−i b a x).
        let mut g = Vec::with_capacity(d.len() * n);
        for &dp in d {
            let b = self.b_per_d * dp;
            g.extend(self.chords.iter().map(|&(x, hp, hm)| {
                let e = Complex64::from_polar(1.0, b * x);
                (hp * e, hm * e.conj())
            }));
        }
        let mut f = Vec::with_capacity(a.len() * n);
        for &aq in a {
            let b = self.b_per_d * aq;
            f.extend(
                self.chords
                    .iter()
                    .map(|&(x, _, _)| Complex64::from_polar(1.0, -b * x)),
            );
        }
        for (o, &(p, q)) in out.iter_mut().zip(pairs) {
            let s: Complex64 = g[p * n..p * n + n]
                .iter()
                .zip(&f[q * n..q * n + n])
                .map(|(&(gp, gm), &e)| gp * e + gm * e.conj())
                .sum();
            *o += weight * s;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_focus_is_the_diffraction_mtf() {
        let p = PupilFunction::new(3.0, 555.0, 0.0).unwrap();
        for k in 0..=40 {
            let nu = p.cutoff() * k as f64 / 40.0;
            let got = p.radial_otf(nu).unwrap();
            assert!(
                (got - diffraction_mtf(nu, p.cutoff())).abs() < 1e-12,
                "{k}: {got}"
            );
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert_eq!(
            PupilFunction::new(-1.0, 555.0, 0.0),
            Err(WaveError::BadPupil(-1.0))
        );
        assert!(matches!(
            PupilFunction::new(3.0, 0.0, 0.0),
            Err(WaveError::BadWavelength(_))
        ));
        assert!(matches!(
            PupilFunction::new(3.0, 555.0, f64::NAN),
            Err(WaveError::BadDefocus(_))
        ));
        let p = PupilFunction::new(3.0, 555.0, 0.0).unwrap();
        assert!(matches!(p.otf(-1.0, 0.0), Err(WaveError::BadFrequency(_))));
    }
}
