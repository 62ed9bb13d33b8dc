//! The accuracy reference of the optics engines: the image as square
//! pixels, blurred by the disc integrated over each pixel with 64 x 64
//! samples across the rim (pixels wholly inside or outside exact), applied
//! by an f64 FFT with zero outside — the definition the spatial engine
//! approximates with 16 x 16 samples ([`super::blur`]), computed more finely.

use super::blur::{convolve_kernel, DiscKernel, Rgb};

pub const REFERENCE_SUPERSAMPLING: usize = 64;

/// One channel blurred by a disc of `diameter_px` (under half a pixel: a copy,
/// as the disc then lies inside its own pixel).
pub fn supersampled_blur(img: &[f32], w: usize, h: usize, diameter_px: f64) -> Vec<f64> {
    if diameter_px < 0.5 || w == 0 || h == 0 {
        return img.iter().map(|&v| v as f64).collect();
    }
    let mut rgb = Rgb::new(w, h);
    for (p, &v) in rgb.px.iter_mut().zip(img) {
        *p = [v, 0.0, 0.0];
    }
    let k = DiscKernel::supersampled(0.5 * diameter_px, w - 1, h - 1, REFERENCE_SUPERSAMPLING);
    convolve_kernel(&rgb, &k)
        .px
        .iter()
        .map(|p| p[0] as f64)
        .collect()
}

/// RMS and largest absolute difference.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ErrorStats {
    pub rms: f64,
    pub max: f64,
}

/// Accumulates differences over several images.
#[derive(Clone, Copy, Debug, Default)]
pub struct ErrorAccumulator {
    sq: f64,
    n: usize,
    max: f64,
}

impl ErrorAccumulator {
    pub fn add<A: Copy + Into<f64>>(&mut self, a: &[A], reference: &[f64]) {
        for (&x, &y) in a.iter().zip(reference) {
            let d = (x.into() - y).abs();
            self.sq += d * d;
            self.max = self.max.max(d);
        }
        self.n += a.len().min(reference.len());
    }

    pub fn stats(&self) -> ErrorStats {
        ErrorStats {
            rms: (self.sq / self.n.max(1) as f64).sqrt(),
            max: self.max,
        }
    }
}
