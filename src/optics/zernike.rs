//! Zernike polynomials, OSA/ANSI Z80.28 indexing and normalisation (Thibos,
//! Applegate, Schwiegerling, Webb 2002, "Standards for reporting the optical
//! aberrations of eyes"): Z_n^m(ρ, θ) = N R_n^|m|(ρ) cos(mθ) for m ≥ 0 and
//! −N R_n^|m|(ρ) sin(mθ) for m < 0, N = √(2(n+1)/(1+δ_m0)), so that each has
//! unit variance over the unit disc: (1/π)∫ Z_i Z_j = δ_ij. Single index
//! j = (n(n+2) + m)/2; Z_4 = Z(2,0) = √3(2ρ² − 1) is defocus.

use super::quadrature::GaussLegendre;
use std::f64::consts::PI;

/// One Zernike mode, radial order n and angular frequency m
/// (|m| ≤ n, n − |m| even).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Mode {
    pub n: u32,
    pub m: i32,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ZernikeError {
    #[error("zernike mode (n {n}, m {m}): need |m| <= n and n - |m| even")]
    BadMode { n: u32, m: i32 },
    #[error("zernike term j {0}: OSA index beyond radial order {MAX_ORDER} (j <= {MAX_INDEX})")]
    BadIndex(usize),
    #[error("zernike term j {j} (n {n}, m {m}): coefficient must be finite, got {value} um")]
    NotFinite {
        j: usize,
        n: u32,
        m: i32,
        value: f64,
    },
    #[error("zernike pupil: coefficients' pupil diameter must be finite and > 0, got {0} mm")]
    BadPupil(f64),
    #[error(
        "zernike pupil: the coefficients were measured over {measured_mm} mm; \
         they cannot describe a larger pupil ({wanted_mm} mm)"
    )]
    PupilLargerThanMeasured { measured_mm: f64, wanted_mm: f64 },
}

/// Highest radial order accepted (OSA j up to 230); enough for any measured eye.
pub const MAX_ORDER: u32 = 20;
/// The last OSA index of that order.
pub const MAX_INDEX: usize = (MAX_ORDER * (MAX_ORDER + 2) + MAX_ORDER) as usize / 2;

impl Mode {
    pub fn new(n: u32, m: i32) -> Result<Self, ZernikeError> {
        if n > MAX_ORDER || m.unsigned_abs() > n || !(n - m.unsigned_abs()).is_multiple_of(2) {
            return Err(ZernikeError::BadMode { n, m });
        }
        Ok(Mode { n, m })
    }

    /// From the OSA/ANSI single index j = (n(n+2) + m)/2.
    pub fn from_osa(j: usize) -> Result<Self, ZernikeError> {
        if j > MAX_INDEX {
            return Err(ZernikeError::BadIndex(j));
        }
        let n = ((-3.0 + (9.0 + 8.0 * j as f64).sqrt()) / 2.0).ceil() as u32;
        let m = 2 * j as i64 - (n as i64) * (n as i64 + 2);
        Mode::new(n, m as i32)
    }

    pub fn osa(self) -> usize {
        ((self.n * (self.n + 2)) as i64 + self.m as i64) as usize / 2
    }

    /// The normalisation N: the largest |Z| over the unit disc (|R| ≤ 1).
    pub fn normalisation(self) -> f64 {
        let k = if self.m == 0 { 1.0 } else { 2.0 };
        (k * (self.n as f64 + 1.0)).sqrt()
    }

    /// R_n^|m|(ρ) = Σ_k c_k ρ^(n−2k): (power, c_k) for k = 0..=(n−|m|)/2,
    /// c_k = (−1)^k (n−k)! / (k! ((n+|m|)/2−k)! ((n−|m|)/2−k)!).
    pub fn radial_terms(self) -> Vec<(u32, f64)> {
        let (n, m) = (self.n as i64, self.m.unsigned_abs() as i64);
        let fact = |k: i64| (1..=k).map(|i| i as f64).product::<f64>();
        (0..=(n - m) / 2)
            .map(|k| {
                let c = fact(n - k) / (fact(k) * fact((n + m) / 2 - k) * fact((n - m) / 2 - k));
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                ((n - 2 * k) as u32, sign * c)
            })
            .collect()
    }

    /// R_n^|m|(ρ) by its explicit sum.
    pub fn radial(self, rho: f64) -> f64 {
        self.radial_terms()
            .into_iter()
            .map(|(p, c)| c * rho.powi(p as i32))
            .sum()
    }

    /// Z(ρ, θ), ρ in the unit disc.
    pub fn eval(self, rho: f64, theta: f64) -> f64 {
        let a = self.normalisation() * self.radial(rho);
        let m = self.m as f64;
        if self.m >= 0 {
            a * (m * theta).cos()
        } else {
            // −sin(mθ) = sin(|m|θ): Z(1,−1) = 2ρ sin θ, tilt about x.
            -a * (m * theta).sin()
        }
    }
}

/// A wavefront as a polynomial in Cartesian pupil coordinates (units of the
/// pupil radius, x right, y up, θ = atan2(y, x)): W(x, y) = Σ a_ij x^i y^j
/// (µm), the exact expansion of its Zernike terms. It costs (n + 1)²
/// multiply-adds a point for radial order n, where the terms cost a
/// factorial sum, a power and a cosine each (the aberrated OTF's quadrature
/// evaluates W at every node: `crate::optics::wave::FixedFrequencyOtf`).
#[derive(Clone, Debug, PartialEq)]
pub struct Polynomial {
    degree: usize,
    /// The coefficient of x^i y^j at i·(degree + 1) + j.
    a: Vec<f64>,
}

impl Polynomial {
    /// W (µm) at (x, y).
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let w = self.degree + 1;
        let mut acc = 0.0;
        for i in (0..w).rev() {
            let row = &self.a[i * w..i * w + w - i];
            acc = acc * x + row.iter().rev().fold(0.0, |p, &c| p * y + c);
        }
        acc
    }

    /// The same wavefront in axes turned by `angle` (radians, anticlockwise):
    /// P_r(u, v) = P(u cos a − v sin a, u sin a + v cos a), exact (each
    /// monomial expanded by the binomial theorem). The aberrated OTF along a
    /// direction integrates in the frame whose u axis is that direction.
    pub fn rotated(&self, angle: f64) -> Polynomial {
        let d = self.degree;
        let w = d + 1;
        let (ca, sa) = (angle.cos(), angle.sin());
        // Powers of x = ca·u − sa·v and y = sa·u + ca·v: p[k][m] is the
        // coefficient of u^(k−m) v^m.
        let powers = |cu: f64, cv: f64| {
            let mut p = vec![vec![1.0]];
            for k in 0..d {
                let mut next = vec![0.0; k + 2];
                for (m, &c) in p[k].iter().enumerate() {
                    next[m] += c * cu;
                    next[m + 1] += c * cv;
                }
                p.push(next);
            }
            p
        };
        let (px, py) = (powers(ca, -sa), powers(sa, ca));
        let mut a = vec![0.0; w * w];
        for i in 0..=d {
            for j in 0..=d - i {
                let c = self.a[i * w + j];
                if c == 0.0 {
                    continue;
                }
                // x^i y^j: the product of two homogeneous polynomials.
                for (m1, &c1) in px[i].iter().enumerate() {
                    for (m2, &c2) in py[j].iter().enumerate() {
                        let m = m1 + m2;
                        a[(i + j - m) * w + m] += c * c1 * c2;
                    }
                }
            }
        }
        Polynomial { degree: d, a }
    }

    /// P(x + s, y) − P(x − s, y) as a polynomial in y: `out[j]` is the
    /// coefficient of y^j (j ≤ degree; `out` is resized). What the sheared
    /// pupils' phase difference is along one chord of their overlap.
    pub fn shear_difference_in_y(&self, x: f64, s: f64, out: &mut Vec<f64>) {
        let w = self.degree + 1;
        out.clear();
        out.resize(w, 0.0);
        let (xp, xm) = (x + s, x - s);
        // Σ_i a_ij (xp^i − xm^i), by Horner in each.
        for (j, o) in out.iter_mut().enumerate() {
            let (mut hp, mut hm) = (0.0, 0.0);
            for i in (0..w - j).rev() {
                let c = self.a[i * w + j];
                hp = hp * xp + c;
                hm = hm * xm + c;
            }
            *o = hp - hm;
        }
    }
}

/// Σ c_j y^j by Horner's rule.
pub fn horner(c: &[f64], y: f64) -> f64 {
    c.iter().rev().fold(0.0, |p, &cj| p * y + cj)
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |b, i| b * (n - i) as f64 / (i + 1) as f64)
}

/// Zernike coefficients (µm) of a wavefront over a pupil of stated diameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    pub pupil_mm: f64,
    pub terms: Vec<(Mode, f64)>,
}

impl Coefficients {
    /// From (OSA j, µm) pairs measured over `pupil_mm`: every value checked.
    pub fn from_osa(pupil_mm: f64, terms: &[(usize, f64)]) -> Result<Self, ZernikeError> {
        if !(pupil_mm.is_finite() && pupil_mm > 0.0) {
            return Err(ZernikeError::BadPupil(pupil_mm));
        }
        let mut out = Vec::with_capacity(terms.len());
        for &(j, c) in terms {
            let mode = Mode::from_osa(j)?;
            if !c.is_finite() {
                return Err(ZernikeError::NotFinite {
                    j,
                    n: mode.n,
                    m: mode.m,
                    value: c,
                });
            }
            out.push((mode, c));
        }
        Ok(Coefficients {
            pupil_mm,
            terms: out,
        })
    }

    /// The same wavefront as a polynomial in x and y. Each term is
    /// N Σ_k c_k (x² + y²)^((n − 2k − |m|)/2) · A(x, y), with A = ρ^|m| cos(|m|θ)
    /// = Re (x + iy)^|m| for m ≥ 0 and ρ^|m| sin(|m|θ) = Im (x + iy)^|m|
    /// for m < 0, both by the binomial theorem.
    pub fn polynomial(&self) -> Polynomial {
        let degree = self.terms.iter().map(|t| t.0.n as usize).max().unwrap_or(0);
        let w = degree + 1;
        let mut a = vec![0.0; w * w];
        for &(mode, c) in &self.terms {
            let am = mode.m.unsigned_abs() as usize;
            // A's coefficients: (power of x, power of y, value).
            let angular: Vec<(usize, usize, f64)> = (0..=am)
                .filter_map(|l| {
                    // i^l: real for even l, imaginary for odd.
                    let (re, im) = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][l % 4];
                    let v = if mode.m >= 0 { re } else { im };
                    (v != 0.0).then(|| (am - l, l, binomial(am, l) * v))
                })
                .collect();
            let scale = c * mode.normalisation();
            for (power, ck) in mode.radial_terms() {
                let j = (power as usize - am) / 2;
                for t in 0..=j {
                    let bt = scale * ck * binomial(j, t);
                    for &(px, py, v) in &angular {
                        a[(px + 2 * t) * w + py + 2 * (j - t)] += bt * v;
                    }
                }
            }
        }
        Polynomial { degree, a }
    }

    /// W(ρ, θ) in µm over this pupil.
    pub fn wavefront_um(&self, rho: f64, theta: f64) -> f64 {
        self.terms
            .iter()
            .map(|&(z, c)| c * z.eval(rho, theta))
            .sum()
    }

    /// The same wavefront described over a smaller concentric pupil. The
    /// wavefront restricted to a disc of radius ε = d/D is a polynomial of the
    /// same orders, so projecting it back onto the Zernike basis (Gauss in ρ,
    /// uniform in θ: both exact for these degrees) is the exact rescaling
    /// (Schwiegerling 2002, Campbell 2003, in closed form). A larger pupil
    /// is refused: the wavefront beyond the measured disc is unknown.
    pub fn rescaled(&self, pupil_mm: f64) -> Result<Self, ZernikeError> {
        if !(pupil_mm.is_finite() && pupil_mm > 0.0) {
            return Err(ZernikeError::BadPupil(pupil_mm));
        }
        if pupil_mm > self.pupil_mm {
            return Err(ZernikeError::PupilLargerThanMeasured {
                measured_mm: self.pupil_mm,
                wanted_mm: pupil_mm,
            });
        }
        let eps = pupil_mm / self.pupil_mm;
        if eps == 1.0 || self.terms.is_empty() {
            return Ok(Coefficients {
                pupil_mm,
                terms: self.terms.clone(),
            });
        }
        let n_max = self.terms.iter().map(|t| t.0.n).max().unwrap_or(0);
        let radial = GaussLegendre::new(n_max as usize + 2);
        let n_theta = 2 * n_max as usize + 4;
        let samples: Vec<(f64, f64, f64)> = radial
            .on(0.0, 1.0)
            .flat_map(|(rho, w)| {
                (0..n_theta).map(move |k| {
                    let theta = 2.0 * PI * k as f64 / n_theta as f64;
                    (rho, theta, w * rho * 2.0 * PI / n_theta as f64)
                })
            })
            .collect();
        let mut terms = Vec::new();
        for n in 0..=n_max {
            for m in (-(n as i32)..=n as i32).step_by(2) {
                let z = Mode { n, m };
                let c: f64 = samples
                    .iter()
                    .map(|&(rho, th, w)| w * self.wavefront_um(eps * rho, th) * z.eval(rho, th))
                    .sum::<f64>()
                    / PI;
                if c.abs() > 1e-15 {
                    terms.push((z, c));
                }
            }
        }
        Ok(Coefficients { pupil_mm, terms })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn osa_index_round_trips_and_names_defocus() {
        for j in 0..=MAX_INDEX {
            assert_eq!(Mode::from_osa(j).unwrap().osa(), j);
        }
        assert_eq!(
            Mode::from_osa(MAX_INDEX + 1),
            Err(ZernikeError::BadIndex(MAX_INDEX + 1))
        );
        assert_eq!(
            Mode::from_osa(MAX_INDEX).unwrap(),
            Mode {
                n: MAX_ORDER,
                m: MAX_ORDER as i32
            }
        );
        assert_eq!(Mode::from_osa(4).unwrap(), Mode { n: 2, m: 0 });
        assert_eq!(Mode::from_osa(3).unwrap(), Mode { n: 2, m: -2 });
        assert_eq!(Mode::from_osa(12).unwrap(), Mode { n: 4, m: 0 });
        let z = Mode::from_osa(4).unwrap();
        for rho in [0.0, 0.3, 1.0] {
            let want = 3f64.sqrt() * (2.0 * rho * rho - 1.0);
            assert!((z.eval(rho, 0.7) - want).abs() < 1e-14);
        }
        assert!(Mode::new(3, 0).is_err() && Mode::new(2, 4).is_err());
    }

    /// The Cartesian polynomial is the terms' wavefront: every mode to
    /// radial order 12 alone (a unit coefficient), and all of them at once
    /// with varied coefficients, at 400 points over the unit disc (by a
    /// hash, rim included), against the polar sum. Known answers too:
    /// Z(2,0) = √3(2x² + 2y² − 1), Z(2,2) = √6(x² − y²), Z(1,−1) = 2y.
    #[test]
    fn the_cartesian_polynomial_is_the_zernike_sum() {
        let points: Vec<(f64, f64)> = (0..400u64)
            .map(|i| {
                let h = i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                let u = (h >> 11) as f64 / (1u64 << 53) as f64;
                let v = (h.rotate_left(21) >> 11) as f64 / (1u64 << 53) as f64;
                let rho = if i % 20 == 0 { 1.0 } else { u.sqrt() };
                (rho, 2.0 * PI * v)
            })
            .collect();
        let check = |c: &Coefficients| {
            let p = c.polynomial();
            let scale = c.terms.iter().map(|t| t.1.abs()).sum::<f64>().max(1.0);
            for &(rho, theta) in &points {
                let (x, y) = (rho * theta.cos(), rho * theta.sin());
                let (got, want) = (p.eval(x, y), c.wavefront_um(rho, theta));
                assert!(
                    (got - want).abs() < 1e-9 * scale,
                    "{:?} at rho {rho} theta {theta}: {got} vs {want}",
                    c.terms
                );
            }
        };
        let last = (12 * 14 + 12) / 2;
        for j in 0..=last {
            check(&Coefficients::from_osa(6.0, &[(j, 1.0)]).unwrap());
        }
        let all: Vec<(usize, f64)> = (0..=last).map(|j| (j, 0.3 - 0.01 * j as f64)).collect();
        check(&Coefficients::from_osa(6.0, &all).unwrap());
        let (x, y) = (0.3, -0.55);
        let one = |j: usize| {
            Coefficients::from_osa(6.0, &[(j, 1.0)])
                .unwrap()
                .polynomial()
        };
        let r2 = x * x + y * y;
        assert!((one(4).eval(x, y) - 3f64.sqrt() * (2.0 * r2 - 1.0)).abs() < 1e-14);
        assert!((one(5).eval(x, y) - 6f64.sqrt() * (x * x - y * y)).abs() < 1e-14);
        assert!((one(1).eval(x, y) - 2.0 * y).abs() < 1e-14);
        assert_eq!(
            Coefficients::from_osa(6.0, &[])
                .unwrap()
                .polynomial()
                .eval(x, y),
            0.0
        );
    }

    /// The turned polynomial and its sheared difference against the polar
    /// Zernike sum at the turned points (every term to radial order 7, the
    /// typical eye's, at once), and a known answer: Z(1,1) = 2x turned by a
    /// quarter turn is −2v.
    #[test]
    fn the_turned_and_sheared_polynomial_is_the_zernike_sum() {
        let all: Vec<(usize, f64)> = (0..36).map(|j| (j, 0.2 - 0.013 * j as f64)).collect();
        let c = Coefficients::from_osa(6.0, &all).unwrap();
        let polar = |x: f64, y: f64| c.wavefront_um(x.hypot(y), y.atan2(x));
        let mut line = Vec::new();
        for angle in [0.0, 0.4, -2.1, 0.5 * PI, 3.0] {
            let r = c.polynomial().rotated(angle);
            let (ca, sa) = (f64::cos(angle), f64::sin(angle));
            let at = |u: f64, v: f64| polar(u * ca - v * sa, u * sa + v * ca);
            for (u, v) in [(0.1, 0.2), (-0.6, 0.3), (0.0, -0.9), (0.7, 0.7)] {
                assert!((r.eval(u, v) - at(u, v)).abs() < 1e-12, "{angle}: {u} {v}");
            }
            for (x, s, y) in [(0.1, 0.05, 0.3), (-0.2, 0.4, -0.5), (0.0, 0.3, 0.0)] {
                r.shear_difference_in_y(x, s, &mut line);
                let want = at(x + s, y) - at(x - s, y);
                assert!(
                    (horner(&line, y) - want).abs() < 1e-12,
                    "{angle}: {x} {s} {y}"
                );
            }
        }
        let tilt = Coefficients::from_osa(6.0, &[(2, 1.0)]).unwrap();
        let q = tilt.polynomial().rotated(0.5 * PI);
        assert!((q.eval(0.3, 0.4) + 0.8).abs() < 1e-15);
    }

    /// Defocus over 6 mm seen over 3 mm: Z(2,0) scales by ε² and the
    /// piston it leaves is dropped into Z(0,0); spherical feeds defocus.
    #[test]
    fn rescaling_defocus_and_spherical() {
        let c = Coefficients::from_osa(6.0, &[(4, 1.0)]).unwrap();
        let r = c.rescaled(3.0).unwrap();
        let get =
            |r: &Coefficients, j| r.terms.iter().find(|t| t.0.osa() == j).map_or(0.0, |t| t.1);
        assert!((get(&r, 4) - 0.25).abs() < 1e-12, "{r:?}");
        // Same wavefront, point by point.
        let s = Coefficients::from_osa(6.0, &[(12, 0.2), (7, -0.1), (3, 0.05)]).unwrap();
        let r = s.rescaled(4.0).unwrap();
        for (rho, th) in [(0.1, 0.3), (0.5, 2.0), (0.99, -1.0)] {
            let a = s.wavefront_um(rho * 4.0 / 6.0, th);
            let b = r.wavefront_um(rho, th);
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        // Schwiegerling's closed form for spherical: c40' = ε⁴ c40 and
        // c20' = ε² c20 + √15 (ε⁴ − ε²) c40.
        let e: f64 = 4.0 / 6.0;
        assert!((get(&r, 12) - 0.2 * e.powi(4)).abs() < 1e-12);
        assert!((get(&r, 4) - 15f64.sqrt() * (e.powi(4) - e * e) * 0.2).abs() < 1e-12);
        assert!(
            (get(&r, 7) + 0.1 * e.powi(3)).abs() < 1e-12,
            "coma scales as ε³"
        );
    }
}
