//! Intensity encoding: linear radiance x depth weight x plane gain -> display code.
//!
//! What reaches the eye from plane i is G_i * g_i(code), with G_i the optical
//! throughput of that plane's path and g_i its transfer function. To show
//! radiance L with weight w, plane i is sent
//!     y_i = w * L * G_ref / G_i,   code_i = g_i^-1(y_i),
//! with G_ref = min_i G_i so that y_i <= 1 for every L <= 1 (the dimmest path
//! gets the full code range; brighter paths are attenuated).
//!
//! Quantisation picks one of the two codes bracketing y_i in *luminance*, so
//! the error is bounded by the luminance step of that interval, Delta_i:
//! - nearest: the nearer code; per pixel |decoded - y_i| <= Delta_i / 2;
//! - ordered dither (8x8 Bayer): the upper code when the fraction
//!   f = (y_i - g(c0)) / Delta_i exceeds the threshold (k + 1/2) / 64 of the
//!   pixel's cell; over one 8x8 dither tile the upper code is used in
//!   round(64 f) of 64 pixels, so the tile mean is within Delta_i / 128 of y_i.
//!
//! Through the gain, plane i's error in radiance units is (G_i / G_ref) times
//! that, and the bounds of two planes add.

use super::transfer::TransferFunction;

/// Ordered-dither thresholds: the classic recursive Bayer matrix, values 0..63.
pub const BAYER8: [[u8; 8]; 8] = [
    [0, 32, 8, 40, 2, 34, 10, 42],
    [48, 16, 56, 24, 50, 18, 58, 26],
    [12, 44, 4, 36, 14, 46, 6, 38],
    [60, 28, 52, 20, 62, 30, 54, 22],
    [3, 35, 11, 43, 1, 33, 9, 41],
    [51, 19, 59, 27, 49, 17, 57, 25],
    [15, 47, 7, 39, 13, 45, 5, 37],
    [63, 31, 55, 23, 61, 29, 53, 21],
];

/// Side of the dither tile in pixels.
pub const DITHER_TILE: u32 = 8;

/// Threshold in (0, 1) of monitor pixel (x, y).
pub fn dither_threshold(x: u32, y: u32) -> f64 {
    (BAYER8[(y % 8) as usize][(x % 8) as usize] as f64 + 0.5) / 64.0
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantisation {
    Nearest,
    Dither,
}

/// Encodes one plane's light through its gain and transfer function.
#[derive(Clone, Debug)]
pub struct PlaneEncoder {
    pub transfer: TransferFunction,
    /// G_ref / G_i: the attenuation that equalises this plane's path.
    pub gain_ratio: f64,
    pub quantisation: Quantisation,
}

impl PlaneEncoder {
    pub fn new(
        transfer: TransferFunction,
        gain: f64,
        reference_gain: f64,
        q: Quantisation,
    ) -> Self {
        PlaneEncoder {
            transfer,
            gain_ratio: reference_gain / gain,
            quantisation: q,
        }
    }

    /// Relative luminance this plane must emit for radiance `l` at weight `w`.
    pub fn target(&self, l: f64, w: f64) -> f64 {
        w * l * self.gain_ratio
    }

    /// Output code at monitor pixel (x, y). NaN or negative light encodes as black.
    pub fn encode(&self, l: f64, w: f64, x: u32, y: u32) -> u32 {
        let (c0, f) = self.transfer.bracket(self.target(l, w));
        if c0 >= self.transfer.max_code() {
            return c0;
        }
        let up = match self.quantisation {
            Quantisation::Nearest => f >= 0.5,
            Quantisation::Dither => f > dither_threshold(x, y),
        };
        c0 + up as u32
    }

    /// Light this plane's code delivers to the eye, in radiance units.
    pub fn decode(&self, code: u32) -> f64 {
        self.transfer.luminance(code) / self.gain_ratio
    }

    /// The derived bound on |decode(encode(l, w)) - w l| at one pixel (nearest)
    /// or over one dither tile's mean (dither).
    pub fn error_bound(&self, l: f64, w: f64) -> f64 {
        let step = self.transfer.step_at(self.target(l, w)) / self.gain_ratio;
        match self.quantisation {
            Quantisation::Nearest => step / 2.0,
            Quantisation::Dither => step / (2.0 * 64.0),
        }
    }
}
