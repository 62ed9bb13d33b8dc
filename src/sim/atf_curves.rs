//! The analytic apparent focal distance of a depth-filtering rule against the
//! distance it simulates, for one eye (`crate::sim::eye_optics`): one point
//! ([`analytic_apparent_d`], as `simulate atf` finds it) or whole curves
//! over the planes' range ([`curves`]: `study`'s atf.png and `simulate
//! atf-curves`).

use super::eye_optics::EyeOptics;
use super::otf::{search_range, WeightedPlanes};
use crate::optics::{DepthFilter, PlaneStack};
use anyhow::Result;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The analytic apparent distance (D) of a point at `target_d` under `kind`.
pub fn analytic_apparent_d(
    stack: &PlaneStack,
    kind: DepthFilter,
    pupil_mm: f64,
    cpd: f64,
    target_d: f64,
    eye: &EyeOptics,
) -> Result<f64> {
    let planes = WeightedPlanes::filtered(stack, kind, target_d)?;
    let (lo, hi) = search_range(&planes, target_d);
    eye.apparent_d(pupil_mm, cpd, &planes, lo, hi)
}

/// One analytic apparent-focus curve of `atf.png`: a rule at one frequency,
/// against true distance, for the study's eye.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AtfCurve {
    pub cpd: f64,
    pub filter: String,
    pub truth_d: Vec<f64>,
    pub apparent_d: Vec<f64>,
    /// Where the same eye focuses a real object at each `truth_d`
    /// ([`EyeOptics::real_object_d`]): the curve a rule is judged against.
    /// Equal to `truth_d` for a symmetric eye (and for study files written
    /// before it was kept).
    #[serde(default)]
    pub real_d: Vec<f64>,
}

impl AtfCurve {
    /// The reference at point `i`: the real object's focus, or the true
    /// distance where none was kept.
    pub fn reference_d(&self, i: usize) -> f64 {
        self.real_d.get(i).copied().unwrap_or(self.truth_d[i])
    }
}

/// The curves for `rules` at each of `cpds` over the planes `planes_d` and
/// 0.4 D beyond them, 121 distances, for `eye`: one focuser per frequency
/// ([`EyeOptics::focuser`]), built for the widest search any point asks
/// for, and the points in parallel.
pub fn curves(
    planes_d: &[f64],
    rules: &[DepthFilter],
    cpds: &[f64],
    pupil_mm: f64,
    eye: &EyeOptics,
) -> Result<Vec<AtfCurve>> {
    let stack = PlaneStack::new(planes_d.to_vec())?;
    let lo = planes_d.iter().cloned().fold(f64::INFINITY, f64::min) - 0.4;
    let hi = planes_d.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 0.4;
    let n = 121;
    let truth: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    // Every search: a rule's planes over search_range (all within [lo, hi],
    // widened by at most their extent or 0.5 D), a real object over ±1 D.
    let margin = (hi - lo).max(1.0);
    let (a0, a1) = ((lo - margin).max(0.0), hi + margin);
    let reach = (hi - a0).max(a1 - lo);
    let mut out = Vec::new();
    for &cpd in cpds {
        let focus = eye.focuser(pupil_mm, cpd, reach)?;
        let points = truth
            .par_iter()
            .map(|&d| {
                let real = focus.real_object_d(d)?;
                let rules = rules
                    .iter()
                    .map(|&kind| {
                        let planes = WeightedPlanes::filtered(&stack, kind, d)?;
                        let (lo, hi) = search_range(&planes, d);
                        focus.apparent_d(&planes, lo, hi)
                    })
                    .collect::<Result<Vec<f64>>>()?;
                Ok((real, rules))
            })
            .collect::<Result<Vec<(f64, Vec<f64>)>>>()?;
        let real_d: Vec<f64> = points.iter().map(|p| p.0).collect();
        for (k, &kind) in rules.iter().enumerate() {
            out.push(AtfCurve {
                cpd,
                filter: kind.to_string(),
                truth_d: truth.clone(),
                apparent_d: points.iter().map(|p| p.1[k]).collect(),
                real_d: real_d.clone(),
            });
        }
    }
    Ok(out)
}
