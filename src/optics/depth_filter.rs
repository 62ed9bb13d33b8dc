//! Depth filtering: how a surface's radiance is split across the image planes.
//!
//! Planes are kept near to far (strictly decreasing diopters). For a dioptric
//! distance D between planes D_n > D >= D_f the tent gives the near plane
//! w_n = (D - D_f) / (D_n - D_f) and the far plane 1 - w_n; the box gives the
//! whole radiance to the plane nearest in diopters. Outside the stack the
//! weight clamps to the end plane (D = 0, optical infinity, goes to the far
//! plane). Deriving the far weight as 1 - w_n makes w_n + w_f == 1 exactly in
//! IEEE arithmetic (Sterbenz for w_n >= 1/2, a tie-to-even at 1 otherwise), so
//! intensity constancy never depends on two roundings agreeing.
//!
//! The half-open intervals D_n > D >= D_f are what make a point exactly on a
//! plane get weight exactly 1 there: it is the far end of the interval above
//! it, where w_n = 0 exactly, never the near end of one below.

use std::fmt;

/// Which depth filter splits radiance between planes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// Linear in diopters between the two adjacent planes (Akeley 2004).
    Tent,
    /// All radiance to the plane nearest in diopters (for comparison).
    Box,
}

impl FilterKind {
    pub const ALL: [FilterKind; 2] = [FilterKind::Tent, FilterKind::Box];

    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Tent => "tent",
            FilterKind::Box => "box",
        }
    }
}

impl fmt::Display for FilterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FilterKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tent" => Ok(FilterKind::Tent),
            "box" => Ok(FilterKind::Box),
            other => Err(format!("unknown filter '{other}' (expected tent or box)")),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error("dioptric distance must be finite and >= 0, got {0}")]
    InvalidDistance(f64),
    #[error("stored depth must be finite and >= 0, got {0}")]
    InvalidStoredDepth(f32),
    #[error("at least one plane is needed")]
    NoPlanes,
    #[error("plane {index} is at {value} D: plane distances must be finite and >= 0 D")]
    InvalidPlane { index: usize, value: f64 },
    #[error("planes must be strictly ordered near to far: plane {index} ({value} D) is not farther than plane {prev} ({prev_value} D)")]
    NotOrdered {
        index: usize,
        value: f64,
        prev: usize,
        prev_value: f64,
    },
}

/// The image planes of one eye in diopters, near to far (strictly decreasing).
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneStack {
    diopters: Vec<f64>,
}

impl PlaneStack {
    /// Planes given near to far; anything else is an error.
    pub fn new(diopters: Vec<f64>) -> Result<Self, FilterError> {
        if diopters.is_empty() {
            return Err(FilterError::NoPlanes);
        }
        for (index, &value) in diopters.iter().enumerate() {
            if !value.is_finite() || value < 0.0 {
                return Err(FilterError::InvalidPlane { index, value });
            }
            if index > 0 && value >= diopters[index - 1] {
                return Err(FilterError::NotOrdered {
                    index,
                    value,
                    prev: index - 1,
                    prev_value: diopters[index - 1],
                });
            }
        }
        Ok(PlaneStack { diopters })
    }

    /// Planes in any order; returns the stack and, for each plane as given,
    /// its index in the stack. Duplicates are an error.
    pub fn from_unordered(diopters: &[f64]) -> Result<(Self, Vec<usize>), FilterError> {
        let mut order: Vec<usize> = (0..diopters.len()).collect();
        // NaN is rejected by `new`; sort it anywhere meanwhile.
        order.sort_by(|&a, &b| {
            diopters[b]
                .partial_cmp(&diopters[a])
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let sorted: Vec<f64> = order.iter().map(|&i| diopters[i]).collect();
        let stack = PlaneStack::new(sorted).map_err(|e| match e {
            // Report indices as the user gave them.
            FilterError::InvalidPlane { index, value } => FilterError::InvalidPlane {
                index: order[index],
                value,
            },
            FilterError::NotOrdered {
                index,
                value,
                prev,
                prev_value,
            } => FilterError::NotOrdered {
                index: order[index],
                value,
                prev: order[prev],
                prev_value,
            },
            other => other,
        })?;
        let mut position = vec![0; diopters.len()];
        for (stack_index, &given) in order.iter().enumerate() {
            position[given] = stack_index;
        }
        Ok((stack, position))
    }

    pub fn len(&self) -> usize {
        self.diopters.len()
    }

    pub fn is_empty(&self) -> bool {
        self.diopters.is_empty()
    }

    pub fn diopters(&self) -> &[f64] {
        &self.diopters
    }

    /// The weights of a surface at dioptric distance `d` (1 / metres).
    pub fn weights(&self, kind: FilterKind, d: f64) -> Result<PlaneWeights, FilterError> {
        if !d.is_finite() || d < 0.0 {
            return Err(FilterError::InvalidDistance(d));
        }
        let p = &self.diopters;
        let n = p.len();
        if n == 1 || d >= p[0] {
            return Ok(PlaneWeights::new(n, 0, 1.0));
        }
        if d <= p[n - 1] {
            return Ok(PlaneWeights::new(n, n - 2, 0.0));
        }
        // Planes are few (3 in the prototype, 16 in stress tests): a linear scan
        // is what the shader does too.
        let i = (0..n - 1)
            .find(|&i| d >= p[i + 1])
            .expect("d is inside the stack");
        let near = match kind {
            FilterKind::Tent => (d - p[i + 1]) / (p[i] - p[i + 1]),
            FilterKind::Box => {
                if d >= 0.5 * (p[i] + p[i + 1]) {
                    1.0
                } else {
                    0.0
                }
            }
        };
        Ok(PlaneWeights::new(n, i, near))
    }
}

/// At most two non-zero weights, on adjacent planes `index` and `index + 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneWeights {
    planes: usize,
    /// The nearer of the two planes that share the radiance.
    pub index: usize,
    /// The weight of plane `index`; plane `index + 1` gets `1 - near`.
    pub near: f64,
}

impl PlaneWeights {
    fn new(planes: usize, index: usize, near: f64) -> Self {
        PlaneWeights {
            planes,
            index,
            near,
        }
    }

    /// Weight of plane `i` (stack order, near to far).
    pub fn weight(&self, i: usize) -> f64 {
        if i == self.index {
            self.near
        } else if i == self.index + 1 {
            1.0 - self.near
        } else {
            0.0
        }
    }

    /// One weight per plane, near to far.
    pub fn to_vec(&self) -> Vec<f64> {
        (0..self.planes).map(|i| self.weight(i)).collect()
    }
}

/// The same filter expressed on the stored depth of a reversed-Z projection
/// with an infinite far plane, where s = near_clip / z = D * near_clip.
///
/// This is the exact arithmetic the depth-filter shader runs, in f32: plane
/// thresholds S_i = D_i * near_clip and the reciprocal of each interval's width
/// are computed once on the CPU (f64, rounded once to f32) and uploaded, and a
/// pixel's tent weight is min((s - S_f) * k, 1): a subtraction and a product,
/// both correctly rounded in Vulkan, so GPU and CPU agree bit for bit. The
/// clamp guards the rounding of the product near the top of an interval.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredDepthFilter {
    pub kind: FilterKind,
    /// S_i, near to far.
    pub thresholds: Vec<f32>,
    /// 1 / (S_i - S_{i+1}) for each interval i.
    pub inv_spacing: Vec<f32>,
    /// (S_i + S_{i+1}) / 2 for each interval: the box filter's switch point.
    pub midpoints: Vec<f32>,
}

impl StoredDepthFilter {
    pub fn new(stack: &PlaneStack, near_clip_m: f64, kind: FilterKind) -> Self {
        let s: Vec<f64> = stack.diopters().iter().map(|d| d * near_clip_m).collect();
        let thresholds: Vec<f32> = s.iter().map(|&v| v as f32).collect();
        let inv_spacing = thresholds
            .windows(2)
            .map(|w| (1.0 / (w[0] as f64 - w[1] as f64)) as f32)
            .collect();
        let midpoints = thresholds
            .windows(2)
            .map(|w| (0.5 * (w[0] as f64 + w[1] as f64)) as f32)
            .collect();
        StoredDepthFilter {
            kind,
            thresholds,
            inv_spacing,
            midpoints,
        }
    }

    /// Weights for a stored depth value, rejecting NaN, negative and infinite input.
    pub fn weights(&self, s: f32) -> Result<PlaneWeights32, FilterError> {
        if !s.is_finite() || s < 0.0 {
            return Err(FilterError::InvalidStoredDepth(s));
        }
        Ok(self.weights_shader(s))
    }

    /// The shader's function, step for step (see `shaders/depth_filter.glsl`).
    /// Total over f32: NaN and negative values go to the far plane.
    pub fn weights_shader(&self, s: f32) -> PlaneWeights32 {
        let t = &self.thresholds;
        let n = t.len();
        if n == 1 || s >= t[0] {
            return PlaneWeights32::new(n, 0, 1.0);
        }
        // `!(s > far)` also catches NaN.
        if !(s > t[n - 1]) {
            return PlaneWeights32::new(n, n - 2, 0.0);
        }
        let mut i = 0;
        while i + 2 < n && s < t[i + 1] {
            i += 1;
        }
        let near = match self.kind {
            FilterKind::Tent => ((s - t[i + 1]) * self.inv_spacing[i]).min(1.0),
            FilterKind::Box => {
                if s >= self.midpoints[i] {
                    1.0
                } else {
                    0.0
                }
            }
        };
        PlaneWeights32::new(n, i, near)
    }
}

/// f32 twin of [`PlaneWeights`], as the shader produces it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneWeights32 {
    planes: usize,
    pub index: usize,
    pub near: f32,
}

impl PlaneWeights32 {
    fn new(planes: usize, index: usize, near: f32) -> Self {
        PlaneWeights32 {
            planes,
            index,
            near,
        }
    }

    pub fn weight(&self, i: usize) -> f32 {
        if i == self.index {
            self.near
        } else if i == self.index + 1 {
            1.0 - self.near
        } else {
            0.0
        }
    }

    pub fn to_vec(&self) -> Vec<f32> {
        (0..self.planes).map(|i| self.weight(i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prototype() -> PlaneStack {
        PlaneStack::new(vec![1.0 / 0.311, 1.0 / 0.394, 1.0 / 0.536]).unwrap()
    }

    #[test]
    fn midway_splits_evenly() {
        let s = prototype();
        let d = 0.5 * (s.diopters()[0] + s.diopters()[1]);
        let w = s.weights(FilterKind::Tent, d).unwrap().to_vec();
        assert!((w[0] - 0.5).abs() < 1e-12 && (w[1] - 0.5).abs() < 1e-12 && w[2] == 0.0);
    }

    #[test]
    fn unordered_maps_back() {
        let (stack, pos) = PlaneStack::from_unordered(&[1.87, 3.21, 2.54]).unwrap();
        assert_eq!(stack.diopters(), &[3.21, 2.54, 1.87]);
        assert_eq!(pos, vec![2, 0, 1]);
        assert!(PlaneStack::from_unordered(&[1.0, 2.0, 1.0]).is_err());
    }
}
