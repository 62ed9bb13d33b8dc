//! From photometer readings to a transfer table (`dioptra calibrate
//! transfer`): a power law with a black level, L(c) = black + (white −
//! black) · (c / top)^gamma, fitted by weighted least squares (for each
//! gamma the other two are linear; gamma by a scan and golden-section
//! refinement). A photometer's error grows with the light (a fraction of
//! the reading, over a floor), so each reading is weighted by
//! 1 / (L + 1 % of the range)², L from a first, unweighted fit: unweighted,
//! the bright readings' noise would set the black level. And
//! a monotone interpolant through the readings: the mean at each code made
//! monotone by isotonic regression (pool adjacent violators, weighted by the
//! number of readings), then PCHIP (Fritsch–Carlson), which keeps monotone
//! data monotone. The calibration interpolates a table linearly between rows
//! (docs/intensity.md), so the table has a row for every code.
//!
//! Noise: the pooled standard deviation of repeated readings at one code;
//! without repeats, 1.4826 × the median absolute residual of the power law
//! (robust to the one bad reading being looked for); never under 1e-4 of the
//! range (a photometer's digits). A mean further than 4 σ/√n from the
//! isotonic fit is non-monotone beyond noise: an error, not a smoothed table.

use super::readings::{ReadingsError, ReadingsProblem};
use std::ops::Add;

pub const MIN_READINGS: usize = 5;
/// How many standard errors a mean may sit off the monotone fit.
pub const NOISE_SIGMAS: f64 = 4.0;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PowerLaw {
    pub gamma: f64,
    pub black: f64,
    pub white: f64,
}

impl PowerLaw {
    pub fn luminance(&self, code: f64, top: u32) -> f64 {
        self.black + (self.white - self.black) * (code / top as f64).powf(self.gamma)
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TransferFit {
    pub top: u32,
    pub power_law: PowerLaw,
    /// Power-law residuals over every reading (same unit as the readings).
    pub residual_rms: f64,
    pub residual_max: f64,
    /// The noise the monotonicity check allows, and where it came from.
    pub noise_sigma: f64,
    pub noise_from: &'static str,
    /// Each measured code: its mean, its number of readings, the monotone fit there.
    pub codes: Vec<CodeMean>,
    /// The monotone table, one luminance per code 0..=top.
    pub table: Vec<f64>,
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CodeMean {
    pub code: u32,
    pub mean: f64,
    pub n: usize,
    pub monotone: f64,
}

/// Weighted least squares of `lum` on (x^gamma, 1): (black, white, weighted
/// sum of squares).
fn linear_at(gamma: f64, xs: &[f64], lum: &[f64], w: &[f64]) -> (f64, f64, f64) {
    let f: Vec<f64> = xs.iter().map(|x| x.powf(gamma)).collect();
    let sw: f64 = w.iter().sum();
    let mf = f.iter().zip(w).map(|(a, w)| a * w).sum::<f64>() / sw;
    let ml = lum.iter().zip(w).map(|(a, w)| a * w).sum::<f64>() / sw;
    let (mut sff, mut sfl) = (0.0, 0.0);
    for ((a, b), w) in f.iter().zip(lum).zip(w) {
        sff += w * (a - mf) * (a - mf);
        sfl += w * (a - mf) * (b - ml);
    }
    let slope = if sff > 0.0 { sfl / sff } else { 0.0 };
    let black = ml - slope * mf;
    let ss = f
        .iter()
        .zip(lum)
        .zip(w)
        .map(|((a, b), w)| w * (b - black - slope * a).powi(2))
        .sum();
    (black, black + slope, ss)
}

/// The power law with black level that fits `readings` best.
pub fn fit_power_law(readings: &[(u32, f64)], top: u32) -> PowerLaw {
    let first = fit_weighted(readings, top, &vec![1.0; readings.len()]);
    let floor = 0.01 * (first.white - first.black).abs().max(f64::MIN_POSITIVE);
    let w: Vec<f64> = readings
        .iter()
        .map(|&(c, _)| {
            1.0 / (first.luminance(c as f64, top) - first.black)
                .max(0.0)
                .add(floor)
                .powi(2)
        })
        .collect();
    fit_weighted(readings, top, &w)
}

fn fit_weighted(readings: &[(u32, f64)], top: u32, w: &[f64]) -> PowerLaw {
    let xs: Vec<f64> = readings.iter().map(|r| r.0 as f64 / top as f64).collect();
    let lum: Vec<f64> = readings.iter().map(|r| r.1).collect();
    let cost = |g: f64| linear_at(g, &xs, &lum, w).2;
    // A scan, then golden section around the best point.
    let grid: Vec<f64> = (0..=116).map(|i| 0.2 + 0.05 * i as f64).collect();
    let best = grid
        .iter()
        .copied()
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
        .unwrap();
    let (mut lo, mut hi) = ((best - 0.05).max(0.05), best + 0.05);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (a, b) = (hi - r * (hi - lo), lo + r * (hi - lo));
        if cost(a) < cost(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let gamma = (lo + hi) / 2.0;
    let (black, white, _) = linear_at(gamma, &xs, &lum, w);
    PowerLaw {
        gamma,
        black,
        white,
    }
}

/// Isotonic (non-decreasing) regression of `v` with weights `w`: pool
/// adjacent violators.
pub fn isotonic(v: &[f64], w: &[f64]) -> Vec<f64> {
    // Blocks of (value, weight, count).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::new();
    for (&x, &wt) in v.iter().zip(w) {
        blocks.push((x, wt, 1));
        while blocks.len() > 1 && blocks[blocks.len() - 2].0 > blocks[blocks.len() - 1].0 {
            let (b, a) = (blocks.pop().unwrap(), blocks.pop().unwrap());
            let wt = a.1 + b.1;
            blocks.push(((a.0 * a.1 + b.0 * b.1) / wt, wt, a.2 + b.2));
        }
    }
    blocks
        .into_iter()
        .flat_map(|(x, _, n)| std::iter::repeat_n(x, n))
        .collect()
}

/// PCHIP (Fritsch–Carlson) through knots (x strictly increasing), at `at`.
pub fn pchip(x: &[f64], y: &[f64], at: impl Iterator<Item = f64>) -> Vec<f64> {
    let n = x.len();
    let h: Vec<f64> = x.windows(2).map(|p| p[1] - p[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    let mut d = vec![0.0; n];
    if n == 2 {
        d = vec![delta[0]; 2];
    } else {
        for i in 1..n - 1 {
            if delta[i - 1] * delta[i] > 0.0 {
                // Weighted harmonic mean (Fritsch & Butland).
                let (w1, w2) = (2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]);
                d[i] = (w1 + w2) / (w1 / delta[i - 1] + w2 / delta[i]);
            }
        }
        // One-sided, shape-preserving ends.
        let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
            let v = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if v.signum() != d0.signum() {
                0.0
            } else if d0.signum() != d1.signum() && v.abs() > 3.0 * d0.abs() {
                3.0 * d0
            } else {
                v
            }
        };
        d[0] = end(h[0], h[1], delta[0], delta[1]);
        d[n - 1] = end(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    }
    at.map(|t| {
        let i = match x.iter().rposition(|&k| k <= t) {
            Some(i) if i >= n - 1 => n - 2,
            Some(i) => i,
            None => 0,
        };
        let s = (t - x[i]) / h[i];
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * s) * (1.0 - s).powi(2),
            s * (1.0 - s).powi(2),
            s * s * (3.0 - 2.0 * s),
            s * s * (s - 1.0),
        );
        h00 * y[i] + h10 * h[i] * d[i] + h01 * y[i + 1] + h11 * h[i] * d[i + 1]
    })
    .collect()
}

/// Fits `readings` (code, luminance; repeats allowed) of a monitor whose top
/// code is `top`; `file` names the readings in errors.
pub fn fit(file: &str, readings: &[(u32, f64)], top: u32) -> Result<TransferFit, ReadingsError> {
    let err = |key: String, kind, problem: String| ReadingsError::new(file, key, kind, problem);
    let mut codes: Vec<u32> = readings.iter().map(|r| r.0).collect();
    codes.sort_unstable();
    codes.dedup();
    if readings.len() < MIN_READINGS || codes.len() < MIN_READINGS {
        return Err(err(
            "readings".into(),
            ReadingsProblem::TooFew,
            format!(
                "{} readings at {} codes: at least {MIN_READINGS} readings at {MIN_READINGS} different codes are needed",
                readings.len(),
                codes.len()
            ),
        ));
    }
    if codes[0] != 0 || *codes.last().unwrap() != top {
        return Err(err(
            "readings".into(),
            ReadingsProblem::MissingEnd,
            format!(
                "codes {}..{} measured: the table needs code 0 (black) and code {top} (white)",
                codes[0],
                codes.last().unwrap()
            ),
        ));
    }
    let power_law = fit_power_law(readings, top);
    let residuals: Vec<f64> = readings
        .iter()
        .map(|&(c, l)| l - power_law.luminance(c as f64, top))
        .collect();
    let residual_rms =
        (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    let residual_max = residuals.iter().fold(0.0f64, |m, r| m.max(r.abs()));

    let mut means: Vec<CodeMean> = codes
        .iter()
        .map(|&code| {
            let ls: Vec<f64> = readings
                .iter()
                .filter(|r| r.0 == code)
                .map(|r| r.1)
                .collect();
            CodeMean {
                code,
                mean: ls.iter().sum::<f64>() / ls.len() as f64,
                n: ls.len(),
                monotone: 0.0,
            }
        })
        .collect();
    let (black, white) = (means[0].mean, means.last().unwrap().mean);
    if white <= black {
        return Err(err(
            format!("code {top}"),
            ReadingsProblem::NoRange,
            format!("white ({white}) is not brighter than black ({black})"),
        ));
    }

    // Noise: repeats if there are any, else the power law's robust residual.
    let (mut ss, mut dof) = (0.0, 0usize);
    for m in &means {
        for r in readings.iter().filter(|r| r.0 == m.code) {
            ss += (r.1 - m.mean).powi(2);
        }
        dof += m.n - 1;
    }
    let floor = 1e-4 * (white - black);
    let (noise_sigma, noise_from) = if dof > 0 {
        ((ss / dof as f64).sqrt().max(floor), "repeated readings")
    } else {
        let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
        abs.sort_by(f64::total_cmp);
        (
            (1.4826 * abs[abs.len() / 2]).max(floor),
            "power-law residuals",
        )
    };

    let v: Vec<f64> = means.iter().map(|m| m.mean).collect();
    let w: Vec<f64> = means.iter().map(|m| m.n as f64).collect();
    let iso = isotonic(&v, &w);
    for (m, &y) in means.iter_mut().zip(&iso) {
        m.monotone = y;
    }
    // The worst departure from monotone, in standard errors.
    let worst = means
        .iter()
        .enumerate()
        .map(|(i, m)| {
            (
                i,
                (m.mean - m.monotone).abs() * (m.n as f64).sqrt() / noise_sigma,
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    if worst.1 > NOISE_SIGMAS {
        let (i, m) = (worst.0, &means[worst.0]);
        // The code it contradicts: a brighter one below it, or a darker one above.
        let other = if m.mean < m.monotone {
            means[..i].iter().max_by(|a, b| a.mean.total_cmp(&b.mean))
        } else {
            means[i + 1..]
                .iter()
                .min_by(|a, b| a.mean.total_cmp(&b.mean))
        };
        let against = other.map_or(String::new(), |o| {
            format!(" against code {} at {:.6}", o.code, o.mean)
        });
        return Err(err(
            format!("code {}", m.code),
            ReadingsProblem::NonMonotone,
            format!(
                "luminance {:.6}{against} is non-monotone beyond the noise ({:.1} standard errors; noise {:.3e} from {noise_from})",
                m.mean, worst.1, noise_sigma
            ),
        ));
    }
    let xs: Vec<f64> = means.iter().map(|m| m.code as f64).collect();
    let mut table = pchip(&xs, &iso, (0..=top).map(|c| c as f64));
    // PCHIP keeps monotone data monotone; rounding must not undo it.
    for i in 1..table.len() {
        table[i] = table[i].max(table[i - 1]);
    }
    Ok(TransferFit {
        top,
        power_law,
        residual_rms,
        residual_max,
        noise_sigma,
        noise_from,
        codes: means,
        table,
    })
}

impl TransferFit {
    /// The table as the calibration reads it: `code,luminance` rows, every code.
    pub fn csv(&self) -> String {
        let mut s = String::from("code,luminance\n");
        for (c, l) in self.table.iter().enumerate() {
            s.push_str(&format!("{c},{l:.9e}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotonic_pools_violators_by_weight() {
        assert_eq!(
            isotonic(&[1.0, 3.0, 2.0, 4.0], &[1.0; 4]),
            vec![1.0, 2.5, 2.5, 4.0]
        );
        assert_eq!(
            isotonic(&[1.0, 3.0, 1.0], &[1.0, 1.0, 3.0]),
            vec![1.0, 1.5, 1.5]
        );
    }

    #[test]
    fn pchip_passes_through_its_knots_and_stays_monotone() {
        let x = [0.0, 17.0, 34.0, 100.0, 255.0];
        let y = [0.0, 0.1, 5.0, 5.0, 200.0];
        let v = pchip(&x, &y, (0..=255).map(|c| c as f64));
        for (k, &xk) in x.iter().enumerate() {
            assert!((v[xk as usize] - y[k]).abs() < 1e-9);
        }
        assert!(v.windows(2).all(|p| p[1] >= p[0] - 1e-12));
        // Flat between equal knots.
        assert!(v[34..=100].iter().all(|&l| (l - 5.0).abs() < 1e-9));
    }
}
