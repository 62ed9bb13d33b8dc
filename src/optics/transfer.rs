//! The display's transfer function: relative luminance for each output code.
//!
//! Stored as a table over every code so a gamma law and photometer readings
//! share one code path (and one lookup table on the GPU). Luminance is relative
//! to the controllable range: (L - L_black) / (L_white - L_black), because the
//! panel's black level is light no code can remove and is the same whatever
//! the depth filter does.

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    #[error("gamma exponent must be finite and > 0, got {0}")]
    BadGamma(f64),
    #[error("bits per channel must be 1 to 16, got {0}")]
    BadBits(u32),
    #[error("table needs at least two rows")]
    TooShort,
    #[error("row {row}: {what} is not finite")]
    NotFinite { row: usize, what: &'static str },
    #[error("row {row}: code {code} is not an integer in 0..={max}")]
    BadCode { row: usize, code: f64, max: u32 },
    #[error("row {row}: codes must strictly increase (code {code} after {prev})")]
    CodesNotIncreasing { row: usize, code: f64, prev: f64 },
    #[error("table must start at code 0 and end at code {max} (got {first}..{last})")]
    BadRange { first: f64, last: f64, max: u32 },
    #[error(
        "non-monotone: row {row} (code {code}) has luminance {lum} below the previous row's {prev}"
    )]
    NonMonotone {
        row: usize,
        code: f64,
        lum: f64,
        prev: f64,
    },
    #[error("white ({white}) is not brighter than black ({black})")]
    NoRange { black: f64, white: f64 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// Relative luminance of each code; lut[0] = 0, lut[max] = 1, non-decreasing.
    lut: Vec<f64>,
}

impl TransferFunction {
    /// A power law L = (code / max)^gamma.
    pub fn gamma(exponent: f64, bits: u32) -> Result<Self, TransferError> {
        if !exponent.is_finite() || exponent <= 0.0 {
            return Err(TransferError::BadGamma(exponent));
        }
        let max = max_code(bits)?;
        let lut = (0..=max)
            .map(|c| (c as f64 / max as f64).powf(exponent))
            .collect();
        Ok(TransferFunction { lut })
    }

    /// Photometer readings (code, luminance in any unit), from code 0 to the
    /// top code; codes between rows are interpolated linearly.
    pub fn from_table(rows: &[(f64, f64)], bits: u32) -> Result<Self, TransferError> {
        let max = max_code(bits)?;
        if rows.len() < 2 {
            return Err(TransferError::TooShort);
        }
        for (row, &(code, lum)) in rows.iter().enumerate() {
            if !code.is_finite() {
                return Err(TransferError::NotFinite { row, what: "code" });
            }
            if !lum.is_finite() {
                return Err(TransferError::NotFinite {
                    row,
                    what: "luminance",
                });
            }
            if code < 0.0 || code > max as f64 || code.fract() != 0.0 {
                return Err(TransferError::BadCode { row, code, max });
            }
            if row > 0 {
                let (prev_code, prev_lum) = rows[row - 1];
                if code <= prev_code {
                    return Err(TransferError::CodesNotIncreasing {
                        row,
                        code,
                        prev: prev_code,
                    });
                }
                if lum < prev_lum {
                    return Err(TransferError::NonMonotone {
                        row,
                        code,
                        lum,
                        prev: prev_lum,
                    });
                }
            }
        }
        let (first, black) = rows[0];
        let (last, white) = rows[rows.len() - 1];
        if first != 0.0 || last != max as f64 {
            return Err(TransferError::BadRange { first, last, max });
        }
        if white <= black {
            return Err(TransferError::NoRange { black, white });
        }
        let mut lut = Vec::with_capacity(max as usize + 1);
        let mut seg = 0;
        for c in 0..=max {
            let c = c as f64;
            while rows[seg + 1].0 < c {
                seg += 1;
            }
            let (c0, l0) = rows[seg];
            let (c1, l1) = rows[seg + 1];
            let l = l0 + (l1 - l0) * (c - c0) / (c1 - c0);
            lut.push(((l - black) / (white - black)).clamp(0.0, 1.0));
        }
        // Exact ends, whatever the rounding above did.
        lut[0] = 0.0;
        *lut.last_mut().unwrap() = 1.0;
        Ok(TransferFunction { lut })
    }

    pub fn max_code(&self) -> u32 {
        (self.lut.len() - 1) as u32
    }

    /// Relative luminance of `code` (clamped to the top code).
    pub fn luminance(&self, code: u32) -> f64 {
        self.lut[(code as usize).min(self.lut.len() - 1)]
    }

    pub fn table(&self) -> &[f64] {
        &self.lut
    }

    /// The code interval holding relative luminance `y`: the last code c0 with
    /// g(c0) <= y and the fraction f = (y - g(c0)) / (g(c0 + 1) - g(c0)) in
    /// [0, 1). `y` is clamped to [0, 1]; NaN counts as 0 (black, never NaN out).
    pub fn bracket(&self, y: f64) -> (u32, f64) {
        let y = if y.is_nan() { 0.0 } else { y.clamp(0.0, 1.0) };
        let max = self.lut.len() - 1;
        let c0 = self.lut.partition_point(|&g| g <= y) - 1;
        if c0 >= max {
            return (max as u32, 0.0);
        }
        let (g0, g1) = (self.lut[c0], self.lut[c0 + 1]);
        (c0 as u32, ((y - g0) / (g1 - g0)).clamp(0.0, 1.0))
    }

    /// Luminance step of the code interval that holds `y` (0 at the top).
    pub fn step_at(&self, y: f64) -> f64 {
        let (c0, _) = self.bracket(y);
        if c0 >= self.max_code() {
            0.0
        } else {
            self.luminance(c0 + 1) - self.luminance(c0)
        }
    }

    /// The largest luminance step between adjacent codes.
    pub fn max_step(&self) -> f64 {
        self.lut.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max)
    }
}

fn max_code(bits: u32) -> Result<u32, TransferError> {
    if !(1..=16).contains(&bits) {
        return Err(TransferError::BadBits(bits));
    }
    Ok((1u32 << bits) - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_ends_and_bracket() {
        let t = TransferFunction::gamma(2.2, 8).unwrap();
        assert_eq!(t.luminance(0), 0.0);
        assert_eq!(t.luminance(255), 1.0);
        assert_eq!(t.bracket(1.0), (255, 0.0));
        assert_eq!(t.bracket(0.0), (0, 0.0));
        let (c, f) = t.bracket(t.luminance(100));
        assert_eq!((c, f), (100, 0.0));
        assert_eq!(t.bracket(f64::NAN), (0, 0.0));
    }

    #[test]
    fn table_interpolates_and_normalises() {
        let t = TransferFunction::from_table(&[(0.0, 0.5), (255.0, 100.5)], 8).unwrap();
        assert!((t.luminance(51) - 0.2).abs() < 1e-12);
    }
}
