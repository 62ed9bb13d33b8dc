//! The frequency-domain optics engine: retinal images as
//! R̂_a(f) = Σ_i H(β_ia, f) · L̂_i(f), H the transfer function of the
//! geometric defocus disc of diameter β pixels on the pixel grid, built from
//! the analytic OTF 2 J1(x) / x, x = π β |f| ([`super::otf`]).
//!
//! Each layer is transformed once (real FFT along rows, complex FFT along
//! columns); each accommodation state is then a multiply-accumulate of the
//! spectra by the tabulated OTF and one inverse transform per channel.
//!
//! - **Padding**: the image sits in the top-left of a `pw` x `ph` array
//!   padded by the largest blur radius (+1 px) on the right and bottom, so a
//!   disc's light does not wrap round onto the opposite edge: zero outside,
//!   the same boundary as [`super::blur`]. A disc wider than the image's
//!   diagonal (+1 px) covers every pixel from every pixel: its image is the
//!   constant total / (π r²), added on the DC bin, so padding never exceeds
//!   the diagonal.
//! - **The transfer function**: the accuracy reference (and the spatial
//!   path's definition, [`super::blur`]) is the image as square pixels
//!   blurred by the disc and sampled at pixel centres, i.e. the kernel of
//!   the disc's area in each pixel. Its DTFT is
//!   Σ_k jinc(π β |f + k|) sinc(f_x + k_x) sinc(f_y + k_y) over all integer
//!   k: the analytic OTF times the pixel's aperture, plus aliases. Three
//!   regimes ([`Plan::transfer`]):
//!   radius ≤ ½ px: the disc lies inside its own pixel, identity;
//!   diameter ≤ [`EXACT_MAX_DIAMETER_PX`]: the exact DTFT of the kernel
//!   (64 x 64 samples across the rim), which by the kernel's symmetry is a
//!   sum of k + 1 separable cosine products per bin (k the kernel's
//!   half-size) — aliases included, error at f32 rounding;
//!   wider: the analytic k = 0 term, jinc(π β |f|) sinc(f_x) sinc(f_y), from a
//!   table; the dropped aliases cost under 1e-4 RMS of full scale there.
//!   Measured against a separately computed 64 x 64-supersampled
//!   convolution in `tests/sim_frequency.rs` and `dioptra bench simulate`.
//! - **Precision**: spectra, transforms and images are f32 (relative
//!   rounding about 1e-7 log2 N, far below 8- or 16-bit display steps); the
//!   OTF table is computed in f64 (the Bessel series loses about 3 digits at
//!   x = 12, see [`super::bessel`]) and stored in f32, interpolated linearly
//!   with step 1/256 (error under h²/8 · max|T''| = 5e-7).
//! - **Parallelism**: rows, columns and bins are split over rayon's threads.

use super::bessel::jinc;
use super::blur::DiscKernel;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::f64::consts::PI;
use std::sync::Arc;

/// A channel's spectrum: `nfx` columns of `ph` bins, column-major.
pub type Spectrum = Vec<Complex32>;

/// Blurs up to this diameter use the exact transfer function of the
/// pixel-integrated disc; wider ones the analytic OTF times the pixel's
/// aperture (their aliases are then small: see the module docs).
pub const EXACT_MAX_DIAMETER_PX: f64 = 48.0;
/// Samples across a rim pixel of the exact regime's kernel.
pub const EXACT_SUPERSAMPLING: usize = 64;

/// One disc's transfer function on a plan's bins.
#[derive(Clone, Debug)]
pub enum Transfer {
    /// Radius at most half a pixel: the disc lies inside its pixel.
    Identity,
    /// Wider than the image's diagonal: the uniform image, on the DC bin (scale).
    Uniform(f64),
    /// Per bin, the DTFT of the pixel-integrated disc.
    Exact(Vec<f32>),
    /// pi x diameter: jinc(pi beta |f|) sinc(fx) sinc(fy).
    Analytic(f32),
    /// Per bin, a complex OTF: an aberrated eye's (`crate::sim::wave_grid`),
    /// H(−f) = conj H(f), so that a real image stays real. Never a disc's.
    Complex(Vec<Complex32>),
}

/// Columns transformed per rayon task.
const COLUMNS_PER_TASK: usize = 16;
/// Steps of the OTF table per unit of x.
const TABLE_STEPS_PER_UNIT: f64 = 256.0;

/// The disc OTF 2 J1(x)/x tabulated on [0, x_max].
#[derive(Clone, Debug)]
pub struct OtfTable {
    values: Vec<f32>,
}

impl OtfTable {
    pub fn new(x_max: f64) -> Self {
        let n = (x_max.max(1.0) * TABLE_STEPS_PER_UNIT).ceil() as usize + 2;
        OtfTable {
            values: (0..n)
                .map(|i| jinc(i as f64 / TABLE_STEPS_PER_UNIT) as f32)
                .collect(),
        }
    }

    pub fn x_max(&self) -> f64 {
        (self.values.len() - 2) as f64 / TABLE_STEPS_PER_UNIT
    }

    /// jinc(x), x >= 0; beyond the table, computed directly.
    #[inline]
    pub fn eval(&self, x: f32) -> f32 {
        let s = x * TABLE_STEPS_PER_UNIT as f32;
        let i = s as usize;
        if i + 1 < self.values.len() {
            let t = s - i as f32;
            let a = self.values[i];
            a + t * (self.values[i + 1] - a)
        } else {
            jinc(x as f64) as f32
        }
    }
}

/// Next even length >= n whose only prime factors are 2, 3, 5, 7.
pub fn fast_even_len(n: usize) -> usize {
    let mut m = super::blur::fast_len(n.max(2));
    while !m.is_multiple_of(2) {
        m = super::blur::fast_len(m + 1);
    }
    m
}

/// How a plan rounds its padded lengths up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Padding {
    /// The next even length with no prime factor above 7 (rustfft is fast there).
    #[default]
    Fast,
    /// The next power of two: what the GPU transform takes
    /// (src/passes/fft_pass.rs), so that the CPU and GPU solve one problem.
    PowerOfTwo,
}

impl Padding {
    pub fn len(self, n: usize) -> usize {
        match self {
            Padding::Fast => fast_even_len(n),
            Padding::PowerOfTwo => n.max(2).next_power_of_two(),
        }
    }
}

/// Transforms of one image size with one padding, and the OTF table.
pub struct Plan {
    pub width: usize,
    pub height: usize,
    pub pw: usize,
    pub ph: usize,
    /// Columns of the half spectrum (pw / 2 + 1).
    pub nfx: usize,
    /// Blur radius (px) above which a disc is taken as uniform.
    pub uniform_radius: f64,
    r2c: Arc<dyn RealToComplex<f32>>,
    c2r: Arc<dyn ComplexToReal<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
    /// |f| (cycles per pixel) of each bin, column-major like the spectra.
    rho: Vec<f32>,
    /// The pixel's square aperture sinc(fx) sinc(fy) per bin.
    aperture: Vec<f32>,
    table: OtfTable,
}

impl Plan {
    /// A plan for `width` x `height` images blurred by discs up to
    /// `max_blur_px` in diameter.
    pub fn new(width: usize, height: usize, max_blur_px: f64) -> Self {
        Self::padded(width, height, max_blur_px, Padding::Fast)
    }

    /// The padded lengths of [`Plan::padded`] and the widest blur's radius
    /// they take (px).
    pub fn padded_size(
        width: usize,
        height: usize,
        max_blur_px: f64,
        padding: Padding,
    ) -> ([usize; 2], f64) {
        let uniform_radius = (width as f64).hypot(height as f64) + 1.0;
        let r = (0.5 * max_blur_px).min(uniform_radius);
        let pad = r.ceil() as usize + 1;
        ([padding.len(width + pad), padding.len(height + pad)], r)
    }

    /// [`Plan::new`] with its lengths rounded up by `padding`.
    pub fn padded(width: usize, height: usize, max_blur_px: f64, padding: Padding) -> Self {
        assert!(width > 0 && height > 0);
        assert!(max_blur_px.is_finite() && max_blur_px >= 0.0);
        let uniform_radius = (width as f64).hypot(height as f64) + 1.0;
        let ([pw, ph], r) = Self::padded_size(width, height, max_blur_px, padding);
        let nfx = pw / 2 + 1;
        let mut rp = RealFftPlanner::<f32>::new();
        let mut cp = FftPlanner::<f32>::new();
        let mut rho = vec![0.0f32; nfx * ph];
        rho.par_chunks_mut(ph).enumerate().for_each(|(x, col)| {
            let fx = x as f64 / pw as f64;
            for (y, v) in col.iter_mut().enumerate() {
                let fy = y.min(ph - y) as f64 / ph as f64;
                *v = fx.hypot(fy) as f32;
            }
        });
        let sinc = |u: f64| {
            if u == 0.0 {
                1.0
            } else {
                (PI * u).sin() / (PI * u)
            }
        };
        let mut aperture = vec![0.0f32; nfx * ph];
        aperture
            .par_chunks_mut(ph)
            .enumerate()
            .for_each(|(x, col)| {
                let sx = sinc(x as f64 / pw as f64);
                for (y, v) in col.iter_mut().enumerate() {
                    let fy = y.min(ph - y) as f64 / ph as f64;
                    *v = (sx * sinc(fy)) as f32;
                }
            });
        // x = pi beta rho, rho <= sqrt(0.5); beta below the uniform limit.
        let x_max = PI * (2.0 * r) * 0.5f64.sqrt() + 1.0;
        Plan {
            width,
            height,
            pw,
            ph,
            nfx,
            uniform_radius,
            r2c: rp.plan_fft_forward(pw),
            c2r: rp.plan_fft_inverse(pw),
            col_fwd: cp.plan_fft_forward(ph),
            col_inv: cp.plan_fft_inverse(ph),
            rho,
            aperture,
            table: OtfTable::new(x_max),
        }
    }

    pub fn bins(&self) -> usize {
        self.nfx * self.ph
    }

    /// The spectrum of a `width` x `height` row-major image.
    pub fn forward(&self, img: &[f32]) -> Spectrum {
        let (w, h, nfx, ph) = (self.width, self.height, self.nfx, self.ph);
        assert_eq!(img.len(), w * h);
        let mut rows = vec![Complex32::new(0.0, 0.0); h * nfx];
        rows.par_chunks_mut(nfx).enumerate().for_each_init(
            || (vec![0.0f32; self.pw], self.r2c.make_scratch_vec()),
            |(buf, scratch), (y, out)| {
                buf[..w].copy_from_slice(&img[y * w..(y + 1) * w]);
                buf[w..].fill(0.0);
                self.r2c
                    .process_with_scratch(buf, out, scratch)
                    .expect("FFT lengths are the plan's");
            },
        );
        let mut spec = vec![Complex32::new(0.0, 0.0); nfx * ph];
        spec.par_chunks_mut(ph * COLUMNS_PER_TASK)
            .enumerate()
            .for_each_init(
                || vec![Complex32::new(0.0, 0.0); self.col_fwd.get_inplace_scratch_len()],
                |scratch, (c, cols)| {
                    for (k, col) in cols.chunks_mut(ph).enumerate() {
                        let x = c * COLUMNS_PER_TASK + k;
                        for y in 0..h {
                            col[y] = rows[y * nfx + x];
                        }
                    }
                    self.col_fwd.process_with_scratch(cols, scratch);
                },
            );
        spec
    }

    /// The `width` x `height` image of a spectrum (consumed as scratch).
    pub fn inverse(&self, mut spec: Spectrum) -> Vec<f32> {
        let (w, h, nfx, ph) = (self.width, self.height, self.nfx, self.ph);
        assert_eq!(spec.len(), nfx * ph);
        spec.par_chunks_mut(ph * COLUMNS_PER_TASK).for_each_init(
            || vec![Complex32::new(0.0, 0.0); self.col_inv.get_inplace_scratch_len()],
            |scratch, cols| self.col_inv.process_with_scratch(cols, scratch),
        );
        let scale = 1.0 / (self.pw * ph) as f32;
        let mut out = vec![0.0f32; w * h];
        out.par_chunks_mut(w).enumerate().for_each_init(
            || {
                (
                    vec![Complex32::new(0.0, 0.0); nfx],
                    vec![0.0f32; self.pw],
                    self.c2r.make_scratch_vec(),
                )
            },
            |(row, buf, scratch), (y, dst)| {
                for (x, v) in row.iter_mut().enumerate() {
                    *v = spec[x * ph + y];
                }
                // A real image's spectrum has real DC and Nyquist columns;
                // drop the rounding in their imaginary parts.
                row[0].im = 0.0;
                row[nfx - 1].im = 0.0;
                let _ = self.c2r.process_with_scratch(row, buf, scratch);
                for (d, s) in dst.iter_mut().zip(buf.iter()) {
                    *d = s * scale;
                }
            },
        );
        out
    }

    /// The transfer function of a disc of `blur_px` diameter (see the
    /// module docs for the regimes).
    pub fn transfer(&self, blur_px: f64) -> Transfer {
        assert!(blur_px.is_finite() && blur_px >= 0.0);
        let r = 0.5 * blur_px;
        if r <= 0.5 {
            Transfer::Identity
        } else if r > self.uniform_radius {
            Transfer::Uniform((self.pw * self.ph) as f64 / (PI * r * r))
        } else if blur_px <= EXACT_MAX_DIAMETER_PX {
            Transfer::Exact(self.exact_transfer(r))
        } else {
            Transfer::Analytic((PI * blur_px) as f32)
        }
    }

    /// The DTFT of the pixel-integrated disc kernel (64 x 64 samples across
    /// the rim), by symmetry a sum of k + 1 separable cosine products per bin.
    fn exact_transfer(&self, r: f64) -> Vec<f32> {
        let kern = DiscKernel::supersampled(r, usize::MAX / 4, usize::MAX / 4, EXACT_SUPERSAMPLING);
        let k = kern.kx;
        let kw = 2 * k + 1;
        let (pw, ph, nfx) = (self.pw, self.ph, self.nfx);
        // Row transforms of the kernel's rows dy = 0..=k (real, even in dx).
        let rx: Vec<Vec<f32>> = (0..=k)
            .map(|dy| {
                let row = &kern.weights[(dy + k) * kw..(dy + k + 1) * kw];
                (0..nfx)
                    .map(|x| {
                        let mut s = row[k];
                        for dx in 1..=k {
                            let c = (2.0 * PI * (x * dx) as f64 / pw as f64).cos();
                            s += 2.0 * row[k + dx] * c;
                        }
                        s as f32
                    })
                    .collect()
            })
            .collect();
        let cy: Vec<Vec<f32>> = (0..=k)
            .map(|dy| {
                let w = if dy == 0 { 1.0 } else { 2.0 };
                (0..ph)
                    .map(|y| (w * (2.0 * PI * ((y * dy) % ph) as f64 / ph as f64).cos()) as f32)
                    .collect()
            })
            .collect();
        let mut h = vec![0.0f32; nfx * ph];
        h.par_chunks_mut(ph).enumerate().for_each(|(x, col)| {
            for (dy, c) in cy.iter().enumerate() {
                let a = rx[dy][x];
                for (v, &cv) in col.iter_mut().zip(c) {
                    *v += a * cv;
                }
            }
        });
        h
    }

    /// A real transfer's value at every bin of the full padded grid
    /// (row-major, `pw` x `ph`): H is real and even, so the half spectrum's
    /// columns mirror, H(-f) = H(f). (Of a complex one, the real part.)
    pub fn transfer_full(&self, t: &Transfer) -> Vec<f32> {
        let ones = vec![Complex32::new(1.0, 0.0); self.bins()];
        let mut half = self.zero_spectrum();
        self.accumulate_with(&mut half, &ones, t);
        let (pw, ph, nfx) = (self.pw, self.ph, self.nfx);
        let mut full = vec![0.0f32; pw * ph];
        for y in 0..ph {
            for x in 0..pw {
                full[y * pw + x] = if x < nfx {
                    half[x * ph + y].re
                } else {
                    half[(pw - x) * ph + (ph - y) % ph].re
                };
            }
        }
        full
    }

    /// The plan's constants for the GPU's disc transfer functions
    /// (src/passes/disc_transfer_pass.rs), computed in f64 as the CPU's are.
    pub fn disc_tables(&self) -> crate::passes::disc_transfer_pass::DiscTables {
        let (pw, ph) = (self.pw, self.ph);
        let cos = |n: usize| -> Vec<f32> {
            (0..n)
                .map(|m| (2.0 * PI * m as f64 / n as f64).cos() as f32)
                .collect()
        };
        let sinc = |n: usize| -> Vec<f32> {
            (0..n)
                .map(|m| {
                    let u = m.min(n - m) as f64 / n as f64;
                    if u == 0.0 {
                        1.0
                    } else {
                        ((PI * u).sin() / (PI * u)) as f32
                    }
                })
                .collect()
        };
        crate::passes::disc_transfer_pass::DiscTables {
            size: [pw as u32, ph as u32],
            supersampling: EXACT_SUPERSAMPLING as u32,
            cos_x: cos(pw),
            cos_y: cos(ph),
            sinc_x: sinc(pw),
            sinc_y: sinc(ph),
            jinc: self.table.values.clone(),
            steps_per_unit: TABLE_STEPS_PER_UNIT as f32,
        }
    }

    /// [`Plan::transfer`] of a disc `blur_px` wide as the GPU computes it.
    pub fn disc(&self, blur_px: f64) -> crate::passes::disc_transfer_pass::DiscGpu {
        use crate::passes::disc_transfer_pass as d;
        let r = 0.5 * blur_px;
        let (mode, factor) = match self.transfer(blur_px) {
            Transfer::Identity => (d::DISC_IDENTITY, 0.0),
            Transfer::Uniform(scale) => (d::DISC_UNIFORM, scale as f32),
            // `transfer` gives a disc's, which is real.
            Transfer::Exact(_) | Transfer::Complex(_) => (d::DISC_EXACT, 0.0),
            Transfer::Analytic(k) => (d::DISC_ANALYTIC, k),
        };
        let n = EXACT_SUPERSAMPLING as f64;
        d::DiscGpu {
            mode,
            k: DiscKernel::half_size(r.max(f64::MIN_POSITIVE)) as u32,
            radius: r as f32,
            factor,
            // The CPU's sample test x² + y² <= r² in units of 1/(2n), where
            // the samples sit on odd integers: exact in f64 (4n² is a power of two).
            limit: ((r * r) * (4.0 * n * n)).floor().min(u32::MAX as f64) as u32,
            pad: [0; 3],
        }
    }

    /// acc += H* · spec: the adjoint of [`Plan::accumulate_with`] (the same
    /// for every real transfer).
    pub fn accumulate_adjoint_with(&self, acc: &mut [Complex32], spec: &[Complex32], t: &Transfer) {
        match t {
            Transfer::Complex(h) => accumulate_complex(acc, spec, h, true),
            real => self.accumulate_with(acc, spec, real),
        }
    }

    /// acc += H · spec for a transfer from [`Plan::transfer`] (or a wave
    /// eye's table).
    pub fn accumulate_with(&self, acc: &mut [Complex32], spec: &[Complex32], t: &Transfer) {
        assert_eq!(acc.len(), spec.len());
        const CHUNK: usize = 4096;
        match t {
            Transfer::Complex(h) => accumulate_complex(acc, spec, h, false),
            Transfer::Identity => acc
                .par_chunks_mut(CHUNK)
                .zip(spec.par_chunks(CHUNK))
                .for_each(|(a, s)| a.iter_mut().zip(s).for_each(|(a, s)| *a += s)),
            // The DC bin is the image's total; its inverse is dc / (pw ph).
            Transfer::Uniform(scale) => acc[0] += spec[0] * *scale as f32,
            Transfer::Exact(h) => acc
                .par_chunks_mut(CHUNK)
                .zip(spec.par_chunks(CHUNK))
                .zip(h.par_chunks(CHUNK))
                .for_each(|((a, s), h)| {
                    for ((a, s), &h) in a.iter_mut().zip(s).zip(h) {
                        *a += s * h;
                    }
                }),
            Transfer::Analytic(k) => acc
                .par_chunks_mut(CHUNK)
                .zip(spec.par_chunks(CHUNK))
                .zip(
                    self.rho
                        .par_chunks(CHUNK)
                        .zip(self.aperture.par_chunks(CHUNK)),
                )
                .for_each(|((a, s), (rho, ap))| {
                    for ((a, s), (&f, &p)) in a.iter_mut().zip(s).zip(rho.iter().zip(ap)) {
                        *a += s * (self.table.eval(k * f) * p);
                    }
                }),
        }
    }

    /// acc += H(blur_px) · spec.
    pub fn accumulate(&self, acc: &mut [Complex32], spec: &[Complex32], blur_px: f64) {
        let t = self.transfer(blur_px);
        self.accumulate_with(acc, spec, &t);
    }

    /// Multiplies a spectrum by a radial transfer function of |f| (cycles per pixel).
    pub fn multiply_radial(&self, spec: &mut [Complex32], mtf: &(dyn Fn(f64) -> f64 + Sync)) {
        spec.par_chunks_mut(4096)
            .zip(self.rho.par_chunks(4096))
            .for_each(|(s, rho)| {
                for (s, &f) in s.iter_mut().zip(rho) {
                    *s *= mtf(f as f64) as f32;
                }
            });
    }

    pub fn zero_spectrum(&self) -> Spectrum {
        vec![Complex32::new(0.0, 0.0); self.bins()]
    }

    /// One image blurred by one disc (a forward and an inverse transform).
    pub fn blur(&self, img: &[f32], blur_px: f64) -> Vec<f32> {
        let s = self.forward(img);
        let mut acc = self.zero_spectrum();
        self.accumulate(&mut acc, &s, blur_px);
        self.inverse(acc)
    }
}

/// Luminance Y = 0.2126 R + 0.7152 G + 0.0722 B (linear), as the scores use.
pub fn luminance_f32(px: &[[f32; 3]]) -> Vec<f32> {
    px.iter()
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .collect()
}

/// One channel of an RGB image.
pub fn channel(px: &[[f32; 3]], c: usize) -> Vec<f32> {
    px.iter().map(|p| p[c]).collect()
}

/// acc += H · spec (H* · spec where `conjugate`), bin by bin.
pub(crate) fn accumulate_complex(
    acc: &mut [Complex32],
    spec: &[Complex32],
    h: &[Complex32],
    conjugate: bool,
) {
    assert_eq!(acc.len(), spec.len());
    assert_eq!(acc.len(), h.len());
    const CHUNK: usize = 4096;
    acc.par_chunks_mut(CHUNK)
        .zip(spec.par_chunks(CHUNK))
        .zip(h.par_chunks(CHUNK))
        .for_each(|((a, s), h)| {
            for ((a, s), h) in a.iter_mut().zip(s).zip(h) {
                *a += s * if conjugate { h.conj() } else { *h };
            }
        });
}
