//! Per-tile alignment warp: a 3x3 homography on tile-local pixel coordinates
//! (origin at the tile's top-left, x right, y down), mapping where a layer
//! pixel would land on an ideal display to where it must be drawn so the
//! planes superimpose.

use glam::{DMat3, DVec2, DVec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography {
    forward: DMat3,
    inverse: DMat3,
}

/// Largest Frobenius condition number accepted: beyond it the inverse the
/// present pass samples through loses most of its f32 digits.
pub const MAX_CONDITION: f64 = 1e7;

impl Homography {
    pub fn identity() -> Self {
        Homography {
            forward: DMat3::IDENTITY,
            inverse: DMat3::IDENTITY,
        }
    }

    /// From rows, checked: finite, not (near-)singular, and mapping the tile
    /// `size` (w, h) without sending any of it through the line at infinity.
    pub fn from_rows(rows: [[f64; 3]; 3], size: [u32; 2]) -> Result<Self, String> {
        if rows.iter().flatten().any(|v| !v.is_finite()) {
            return Err("homography has a non-finite entry".into());
        }
        let m = DMat3::from_cols_array_2d(&rows).transpose();
        let norm = frobenius(&m);
        if norm == 0.0 {
            return Err("homography is all zeros".into());
        }
        let m = m * (1.0 / norm);
        let det = m.determinant();
        if det.abs() < 1e-12 {
            return Err(format!(
                "homography is singular (determinant {det:.3e} after scaling to unit norm)"
            ));
        }
        let inverse = m.inverse();
        let condition = frobenius(&m) * frobenius(&inverse);
        if !(condition <= MAX_CONDITION) {
            return Err(format!(
                "homography is near-singular (condition number {condition:.3e} > {MAX_CONDITION:.0e})"
            ));
        }
        let (w, h) = (size[0] as f64, size[1] as f64);
        let corners = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)];
        let ws: Vec<f64> = corners
            .iter()
            .map(|&(x, y)| (m * DVec3::new(x, y, 1.0)).z)
            .collect();
        let sign = ws[0].signum();
        if ws.iter().any(|&z| z.abs() < 1e-12 || z.signum() != sign) {
            return Err("homography sends part of the tile through infinity".into());
        }
        // Keep w > 0 on the tile so callers can divide without sign games.
        let (forward, inverse) = if sign < 0.0 {
            (-m, -inverse)
        } else {
            (m, inverse)
        };
        Ok(Homography { forward, inverse })
    }

    /// Shift, uniform scale and roll about the tile centre.
    pub fn similarity(size: [u32; 2], shift: [f64; 2], scale: f64, roll_deg: f64) -> DMat3 {
        let c = DVec2::new(size[0] as f64 / 2.0, size[1] as f64 / 2.0);
        DMat3::from_translation(c + DVec2::from(shift))
            * DMat3::from_angle(roll_deg.to_radians())
            * DMat3::from_scale(DVec2::splat(scale))
            * DMat3::from_translation(-c)
    }

    pub fn is_identity(&self) -> bool {
        self.forward == DMat3::IDENTITY
    }

    pub fn matrix(&self) -> DMat3 {
        self.forward
    }

    pub fn inverse_matrix(&self) -> DMat3 {
        self.inverse
    }

    pub fn apply(&self, p: DVec2) -> DVec2 {
        project(self.forward, p)
    }

    pub fn apply_inverse(&self, p: DVec2) -> DVec2 {
        project(self.inverse, p)
    }
}

fn project(m: DMat3, p: DVec2) -> DVec2 {
    let q = m * p.extend(1.0);
    DVec2::new(q.x / q.z, q.y / q.z)
}

fn frobenius(m: &DMat3) -> f64 {
    m.to_cols_array().iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Rows of a 3x3 matrix, for files and messages.
pub fn rows_of(m: DMat3) -> [[f64; 3]; 3] {
    m.transpose().to_cols_array_2d()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_singular_and_accepts_similarity() {
        assert!(
            Homography::from_rows([[1., 2., 3.], [2., 4., 6.], [0., 0., 1.]], [10, 10]).is_err()
        );
        let s = Homography::similarity([100, 50], [2.0, -1.0], 1.01, 0.5);
        let h = Homography::from_rows(rows_of(s), [100, 50]).unwrap();
        let p = DVec2::new(13.0, 7.0);
        assert!((h.apply_inverse(h.apply(p)) - p).length() < 1e-12);
    }
}
