//! Blurring an image by the geometric defocus PSF: a uniform disc.
//!
//! The kernel's pixel weights are the disc's area inside each pixel (exact for
//! pixels wholly inside or outside, 16 x 16 supersampling across the rim),
//! normalised by the sum over the *whole* disc, so blurring preserves total
//! luminance except for light spread past the image's edges (outside is dark:
//! zero padding). Kernels wider than the image are cropped to the offsets that
//! can connect two of its pixels, without changing that normalisation.
//!
//! Direct convolution for small kernels, FFT (rustfft) for large ones, chosen
//! by an operation count; both give the same result to rounding.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// A linear RGB image, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Rgb {
    pub width: usize,
    pub height: usize,
    pub px: Vec<[f32; 3]>,
}

impl Rgb {
    pub fn new(width: usize, height: usize) -> Self {
        Rgb {
            width,
            height,
            px: vec![[0.0; 3]; width * height],
        }
    }

    pub fn get(&self, x: usize, y: usize) -> [f32; 3] {
        self.px[y * self.width + x]
    }

    /// Per-channel sums, in f64.
    pub fn totals(&self) -> [f64; 3] {
        let mut t = [0.0f64; 3];
        for p in &self.px {
            for c in 0..3 {
                t[c] += p[c] as f64;
            }
        }
        t
    }

    pub fn is_zero(&self) -> bool {
        self.px.iter().all(|p| p.iter().all(|&v| v == 0.0))
    }

    /// Adds `other` (same size) scaled by `s`.
    pub fn add_scaled(&mut self, other: &Rgb, s: f32) {
        assert_eq!((self.width, self.height), (other.width, other.height));
        for (a, b) in self.px.iter_mut().zip(&other.px) {
            for c in 0..3 {
                a[c] += s * b[c];
            }
        }
    }
}

/// How a blur was computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Blur under half a pixel across: the image unchanged.
    Copy,
    Direct,
    Fft,
}

/// What to use; `Auto` picks by operation count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    Auto,
    Direct,
    Fft,
}

/// A disc kernel of radius `radius` pixels, cropped to |dx| <= kx, |dy| <= ky.
#[derive(Clone, Debug)]
pub struct DiscKernel {
    pub radius: f64,
    /// Half-width and half-height of the stored (possibly cropped) kernel.
    pub kx: usize,
    pub ky: usize,
    /// (2 kx + 1) x (2 ky + 1), row-major, dy = -ky first; normalised so the
    /// uncropped disc sums to 1.
    pub weights: Vec<f64>,
}

const SUPERSAMPLE: usize = 16;

/// Area of the disc of radius r (centred at 0) inside the unit pixel centred
/// at (dx, dy), with n x n samples across a rim pixel.
fn coverage_n(r: f64, dx: i64, dy: i64, n: usize) -> f64 {
    let (ax, ay) = ((dx.abs() as f64), (dy.abs() as f64));
    let near = (ax - 0.5).max(0.0).hypot((ay - 0.5).max(0.0));
    if near >= r {
        return 0.0;
    }
    let far = (ax + 0.5).hypot(ay + 0.5);
    if far <= r {
        return 1.0;
    }
    let r2 = r * r;
    let mut inside = 0usize;
    for j in 0..n {
        let y = dy as f64 - 0.5 + (j as f64 + 0.5) / n as f64;
        for i in 0..n {
            let x = dx as f64 - 0.5 + (i as f64 + 0.5) / n as f64;
            if x * x + y * y <= r2 {
                inside += 1;
            }
        }
    }
    inside as f64 / (n * n) as f64
}

impl DiscKernel {
    /// The full disc's half-size in pixels.
    pub fn half_size(radius: f64) -> usize {
        (radius + 0.5).ceil() as usize
    }

    /// A disc of `radius` pixels (> 0, finite), cropped to `max_kx`, `max_ky`.
    pub fn new(radius: f64, max_kx: usize, max_ky: usize) -> Self {
        Self::supersampled(radius, max_kx, max_ky, SUPERSAMPLE)
    }

    /// [`DiscKernel::new`] with `n` x `n` samples per rim pixel (the
    /// accuracy reference uses 64), normalised by the same sampled sum over
    /// the whole disc, so that a blur preserves total light.
    pub fn supersampled(radius: f64, max_kx: usize, max_ky: usize, n: usize) -> Self {
        assert!(radius.is_finite() && radius > 0.0, "radius {radius}");
        let k = Self::half_size(radius) as i64;
        let (kx, ky) = ((k as usize).min(max_kx), (k as usize).min(max_ky));
        // The normalisation: the whole disc, row by row (rows beyond the crop
        // are summed but not stored; within a row, interior pixels in bulk).
        let mut total = 0.0;
        for dy in -k..=k {
            total += row_sum(radius, dy, k, n);
        }
        let (w, h) = (2 * kx + 1, 2 * ky + 1);
        let mut weights = vec![0.0; w * h];
        for (j, dy) in (-(ky as i64)..=ky as i64).enumerate() {
            for (i, dx) in (-(kx as i64)..=kx as i64).enumerate() {
                weights[j * w + i] = coverage_n(radius, dx, dy, n) / total;
            }
        }
        DiscKernel {
            radius,
            kx,
            ky,
            weights,
        }
    }

    pub fn taps(&self) -> usize {
        self.weights.iter().filter(|&&v| v != 0.0).count()
    }
}

/// Sum of coverage over the row dy of a disc with half-size k.
fn row_sum(r: f64, dy: i64, k: i64, n: usize) -> f64 {
    let ay = dy.abs() as f64;
    // Pixels with |dx| <= full are wholly inside.
    let full_sq = r * r - (ay + 0.5) * (ay + 0.5);
    let full = if full_sq >= 0.0 {
        (full_sq.sqrt() - 0.5).floor() as i64
    } else {
        -1
    };
    let mut s = 0.0;
    let start = if full >= 0 {
        s += (2 * full + 1) as f64;
        full + 1
    } else {
        0
    };
    for dx in start..=k {
        let c = coverage_n(r, dx, dy, n);
        s += if dx == 0 { c } else { 2.0 * c };
    }
    s
}

/// Next length >= n whose only prime factors are 2, 3, 5, 7.
pub fn fast_len(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut v = m;
        for p in [2, 3, 5, 7] {
            while v.is_multiple_of(p) {
                v /= p;
            }
        }
        if v == 1 {
            return m;
        }
        m += 1;
    }
}

/// Result of one blur.
#[derive(Clone, Debug)]
pub struct Blurred {
    pub image: Rgb,
    pub method: Method,
}

/// Optional extra transfer function (radially symmetric), multiplied in the
/// frequency domain: the argument is the radial frequency in cycles per pixel.
pub type Mtf<'a> = &'a dyn Fn(f64) -> f64;

/// Blurs `img` by a disc of `diameter_px` pixels. Under half a pixel it is a
/// copy (unless an MTF is given, which needs the FFT path).
pub fn blur_disc(img: &Rgb, diameter_px: f64, choice: Choice, mtf: Option<Mtf>) -> Blurred {
    blur_disc_inner(img, diameter_px, choice, mtf, false)
}

/// Like [`blur_disc`] but never takes the under-half-a-pixel copy: a blur
/// under half a pixel (and over 0) is convolved with its small disc kernel.
/// This is the work [`blur_disc`] skips, for timing what skipping saves.
pub fn convolve_disc(img: &Rgb, diameter_px: f64, choice: Choice, mtf: Option<Mtf>) -> Blurred {
    blur_disc_inner(img, diameter_px.max(1e-3), choice, mtf, true)
}

fn blur_disc_inner(
    img: &Rgb,
    diameter_px: f64,
    choice: Choice,
    mtf: Option<Mtf>,
    force: bool,
) -> Blurred {
    assert!(diameter_px.is_finite() && diameter_px >= 0.0);
    if img.width == 0 || img.height == 0 {
        return Blurred {
            image: img.clone(),
            method: Method::Copy,
        };
    }
    let small = diameter_px < 0.5 && !force;
    if small && mtf.is_none() {
        return Blurred {
            image: img.clone(),
            method: Method::Copy,
        };
    }
    let kernel = if small {
        None
    } else {
        Some(DiscKernel::new(
            0.5 * diameter_px,
            img.width - 1,
            img.height - 1,
        ))
    };
    let method = match (choice, mtf.is_some() || kernel.is_none()) {
        (_, true) | (Choice::Fft, _) => Method::Fft,
        (Choice::Direct, _) => Method::Direct,
        (Choice::Auto, _) => {
            let k = kernel.as_ref().unwrap();
            let n = (img.width * img.height) as f64;
            let direct = n * k.taps() as f64 * 3.0;
            let (pw, ph) = (
                fast_len(img.width + k.kx) as f64,
                fast_len(img.height + k.ky) as f64,
            );
            // Three 2-D transforms (kernel, 2 packed signals) each way.
            let fft = 6.0 * 5.0 * pw * ph * (pw * ph).log2();
            if direct <= fft {
                Method::Direct
            } else {
                Method::Fft
            }
        }
    };
    let image = match method {
        Method::Direct => direct(img, kernel.as_ref().unwrap()),
        _ => fft(img, kernel.as_ref(), mtf),
    };
    Blurred { image, method }
}

/// `img` convolved with `k` by the f64 FFT path (zero outside): the
/// accuracy reference's convolution, whatever the kernel's size.
pub fn convolve_kernel(img: &Rgb, k: &DiscKernel) -> Rgb {
    fft(img, Some(k), None)
}

fn direct(img: &Rgb, k: &DiscKernel) -> Rgb {
    let (w, h) = (img.width as i64, img.height as i64);
    let (kx, ky) = (k.kx as i64, k.ky as i64);
    let kw = (2 * kx + 1) as usize;
    let mut acc = vec![[0.0f64; 3]; img.px.len()];
    for dy in -ky..=ky {
        for dx in -kx..=kx {
            let wgt = k.weights[(dy + ky) as usize * kw + (dx + kx) as usize];
            if wgt == 0.0 {
                continue;
            }
            // out(x, y) += wgt * in(x - dx, y - dy)
            let y0 = dy.max(0);
            let y1 = (h + dy).min(h);
            let x0 = dx.max(0);
            let x1 = (w + dx).min(w);
            for y in y0..y1 {
                let src = ((y - dy) * w) as usize;
                let dst = (y * w) as usize;
                for x in x0..x1 {
                    let s = img.px[src + (x - dx) as usize];
                    let a = &mut acc[dst + x as usize];
                    a[0] += wgt * s[0] as f64;
                    a[1] += wgt * s[1] as f64;
                    a[2] += wgt * s[2] as f64;
                }
            }
        }
    }
    Rgb {
        width: img.width,
        height: img.height,
        px: acc
            .into_iter()
            .map(|a| [a[0] as f32, a[1] as f32, a[2] as f32])
            .collect(),
    }
}

/// In-place 2-D FFT of a pw x ph row-major buffer.
fn fft2(
    planner: &mut FftPlanner<f64>,
    buf: &mut [Complex<f64>],
    pw: usize,
    ph: usize,
    inverse: bool,
) {
    let row = if inverse {
        planner.plan_fft_inverse(pw)
    } else {
        planner.plan_fft_forward(pw)
    };
    row.process(buf);
    let mut t = vec![Complex::new(0.0, 0.0); pw * ph];
    for y in 0..ph {
        for x in 0..pw {
            t[x * ph + y] = buf[y * pw + x];
        }
    }
    let col = if inverse {
        planner.plan_fft_inverse(ph)
    } else {
        planner.plan_fft_forward(ph)
    };
    col.process(&mut t);
    for x in 0..pw {
        for y in 0..ph {
            buf[y * pw + x] = t[x * ph + y];
        }
    }
}

fn fft(img: &Rgb, k: Option<&DiscKernel>, mtf: Option<Mtf>) -> Rgb {
    let (w, h) = (img.width, img.height);
    let (kx, ky) = k.map_or((0, 0), |k| (k.kx, k.ky));
    let (pw, ph) = (fast_len(w + kx), fast_len(h + ky));
    let mut planner = FftPlanner::<f64>::new();
    let zero = Complex::new(0.0, 0.0);
    // The kernel's spectrum, wrapped so its centre is at (0, 0).
    let mut ks = vec![zero; pw * ph];
    match k {
        Some(k) => {
            let kw = 2 * kx + 1;
            for j in 0..=2 * ky {
                for i in 0..=2 * kx {
                    let x = (i as i64 - kx as i64).rem_euclid(pw as i64) as usize;
                    let y = (j as i64 - ky as i64).rem_euclid(ph as i64) as usize;
                    ks[y * pw + x].re += k.weights[j * kw + i];
                }
            }
        }
        None => ks[0].re = 1.0,
    }
    fft2(&mut planner, &mut ks, pw, ph, false);
    if let Some(m) = mtf {
        for y in 0..ph {
            let fy = y.min(ph - y) as f64 / ph as f64;
            for x in 0..pw {
                let fx = x.min(pw - x) as f64 / pw as f64;
                ks[y * pw + x] *= m(fx.hypot(fy));
            }
        }
    }
    let scale = 1.0 / (pw * ph) as f64;
    let mut run = |get: &dyn Fn([f32; 3]) -> Complex<f64>| -> Vec<Complex<f64>> {
        let mut b = vec![zero; pw * ph];
        for y in 0..h {
            for x in 0..w {
                b[y * pw + x] = get(img.px[y * w + x]);
            }
        }
        fft2(&mut planner, &mut b, pw, ph, false);
        for (v, kv) in b.iter_mut().zip(&ks) {
            *v *= kv * scale;
        }
        fft2(&mut planner, &mut b, pw, ph, true);
        b
    };
    // Red and green share one complex transform (the kernel is real).
    let rg = run(&|p| Complex::new(p[0] as f64, p[1] as f64));
    let bb = if img.px.iter().any(|p| p[2] != 0.0) {
        Some(run(&|p| Complex::new(p[2] as f64, 0.0)))
    } else {
        None
    };
    let mut out = Rgb::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = y * pw + x;
            out.px[y * w + x] = [
                rg[i].re as f32,
                rg[i].im as f32,
                bb.as_ref().map_or(0.0, |b| b[i].re as f32),
            ];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impulse(w: usize, h: usize, x: usize, y: usize) -> Rgb {
        let mut img = Rgb::new(w, h);
        img.px[y * w + x] = [1.0, 0.5, 0.25];
        img
    }

    #[test]
    fn kernel_sums_to_one() {
        for r in [0.3, 0.5, 1.0, 2.7, 10.0, 33.3] {
            let k = DiscKernel::new(r, 1000, 1000);
            let s: f64 = k.weights.iter().sum();
            assert!((s - 1.0).abs() < 1e-12, "r {r}: {s}");
            // The disc's area, to supersampling accuracy.
            let area: f64 = (0..=2 * k.ky as i64)
                .map(|j| row_sum(r, j - k.ky as i64, k.kx as i64, SUPERSAMPLE))
                .sum();
            let tol = if r < 1.0 { 0.05 } else { 0.01 };
            assert!(
                (area / (std::f64::consts::PI * r * r) - 1.0).abs() < tol,
                "r {r}: {area}"
            );
        }
    }

    #[test]
    fn direct_and_fft_agree() {
        let mut img = impulse(40, 30, 20, 15);
        img.px[3] = [0.2, 0.3, 0.4];
        for d in [1.0, 4.5, 13.0] {
            let a = blur_disc(&img, d, Choice::Direct, None).image;
            let b = blur_disc(&img, d, Choice::Fft, None).image;
            for (p, q) in a.px.iter().zip(&b.px) {
                for c in 0..3 {
                    assert!((p[c] - q[c]).abs() < 1e-6);
                }
            }
        }
    }
}
