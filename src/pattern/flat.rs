//! `flat:CODE`: a radiance that the present pass encodes as exactly CODE on
//! every pixel, dither or not. The pass sends plane i the value
//! y = L · G_ref / G_i (f32) and takes the last code c with lut[c] <= y, then
//! c + 1 where the excess over lut[c] passes the pixel's dither threshold,
//! at least 1/128 of the step (docs/intensity.md). So y aims 1/256 of the
//! step above lut[CODE]: a few ulp of rounding (a warp's bilinear weights)
//! move it neither below lut[CODE] nor past the smallest threshold.

use crate::calibration::Calibration;
use crate::frame_plan::tiles::{tile_params, transfer_lut};

/// The radiance of each plane that shows as `code` (checked ≤ the top code).
pub fn radiance_for_codes(cal: &Calibration, code: u32) -> Vec<f32> {
    let lut = transfer_lut(cal);
    let params = tile_params(cal);
    (0..cal.planes.len())
        .map(|plane| {
            let tp = &params[plane];
            let base = tp.lut_base as usize;
            if code == 0 {
                return 0.0;
            }
            if code >= tp.max_code {
                // Anything at or above white encodes as the top code.
                return 1.0 / tp.gain_ratio;
            }
            let (lo, hi) = (
                lut[base + code as usize] as f64,
                lut[base + code as usize + 1] as f64,
            );
            let aim = lo + (hi - lo) / 256.0;
            let mut l = (aim / tp.gain_ratio as f64) as f32;
            while l * tp.gain_ratio < lut[base + code as usize] {
                l = f32::from_bits(l.to_bits() + 1);
            }
            l
        })
        .collect()
}
