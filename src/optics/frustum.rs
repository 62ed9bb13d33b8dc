//! Exact off-axis projection from an eye's nodal point through one image plane.
//!
//! The generalised perspective projection (Kooima 2008): rotate the head frame
//! into the plane's own basis (right, up, normal toward the eye), then an
//! off-axis frustum whose side planes pass through the rectangle's edges. The
//! depth is reversed with an infinite far plane: z_ndc = near_clip / z, where z
//! is the distance along the plane's normal, so the stored depth is exactly
//! D * near_clip for fronto-parallel planes (docs/depth-filter.md).
//!
//! Conventions: head frame right-handed, x right, y up, the viewer looking down
//! -z. Vulkan clip space: y_ndc = -1 is the top row of the image. Rectangle
//! coordinates (u, v) run over [0, 1]^2 with u rightward and v downward from
//! the top-left corner, as image rows do.

use glam::{DMat4, DVec3, DVec4};

/// A rectangle in the head frame, given by three of its corners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rectangle {
    pub lower_left: DVec3,
    pub lower_right: DVec3,
    pub upper_left: DVec3,
}

impl Rectangle {
    /// A rectangle centred at `centre`, `width` x `height`, whose right and up
    /// edges point along `right` and `up` (unit, orthogonal).
    pub fn from_centre(centre: DVec3, right: DVec3, up: DVec3, width: f64, height: f64) -> Self {
        let hw = right * (0.5 * width);
        let hh = up * (0.5 * height);
        Rectangle {
            lower_left: centre - hw - hh,
            lower_right: centre + hw - hh,
            upper_left: centre - hw + hh,
        }
    }

    pub fn width(&self) -> f64 {
        (self.lower_right - self.lower_left).length()
    }

    pub fn height(&self) -> f64 {
        (self.upper_left - self.lower_left).length()
    }

    pub fn centre(&self) -> DVec3 {
        0.5 * (self.lower_right + self.upper_left)
    }

    /// The point at rectangle coordinates (u, v), v down from the top.
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        self.lower_left
            + u * (self.lower_right - self.lower_left)
            + (1.0 - v) * (self.upper_left - self.lower_left)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrustumError {
    #[error("the rectangle is degenerate (zero width or height, or edges not perpendicular)")]
    Degenerate,
    #[error("the eye is not in front of the plane (distance along its normal {0} m)")]
    EyeBehindPlane(f64),
    #[error("near clip must be finite, > 0 and nearer than the plane (got {near} m, plane at {distance} m)")]
    BadNearClip { near: f64, distance: f64 },
}

/// One view: an eye and the rectangle of one image plane.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewFrustum {
    pub eye: DVec3,
    pub rect: Rectangle,
    pub near_clip: f64,
    right: DVec3,
    up: DVec3,
    normal: DVec3,
    /// Eye-to-plane distance along the normal (m).
    distance: f64,
    matrix: DMat4,
}

impl ViewFrustum {
    pub fn new(eye: DVec3, rect: Rectangle, near_clip: f64) -> Result<Self, FrustumError> {
        let ex = rect.lower_right - rect.lower_left;
        let ey = rect.upper_left - rect.lower_left;
        let (w, h) = (ex.length(), ey.length());
        if !(w > 1e-9 && h > 1e-9) || (ex.dot(ey) / (w * h)).abs() > 1e-9 {
            return Err(FrustumError::Degenerate);
        }
        let right = ex / w;
        let up = ey / h;
        let normal = right.cross(up);
        let distance = -normal.dot(rect.lower_left - eye);
        if !(distance > 0.0) {
            return Err(FrustumError::EyeBehindPlane(distance));
        }
        if !(near_clip.is_finite() && near_clip > 0.0 && near_clip < distance) {
            return Err(FrustumError::BadNearClip {
                near: near_clip,
                distance,
            });
        }
        let n = near_clip;
        let scale = n / distance;
        let l = right.dot(rect.lower_left - eye) * scale;
        let r = right.dot(rect.lower_right - eye) * scale;
        let b = up.dot(rect.lower_left - eye) * scale;
        let t = up.dot(rect.upper_left - eye) * scale;
        // Rows of the projection on plane-basis coordinates (x, y, z, 1).
        let projection = DMat4::from_cols(
            DVec4::new(2.0 * n / (r - l), 0.0, 0.0, 0.0),
            DVec4::new(0.0, -2.0 * n / (t - b), 0.0, 0.0),
            DVec4::new((r + l) / (r - l), -(t + b) / (t - b), 0.0, -1.0),
            DVec4::new(0.0, 0.0, n, 0.0),
        );
        // Head frame -> plane basis: rows right, up, normal; origin at the eye.
        let rotation = DMat4::from_cols(
            DVec4::new(right.x, up.x, normal.x, 0.0),
            DVec4::new(right.y, up.y, normal.y, 0.0),
            DVec4::new(right.z, up.z, normal.z, 0.0),
            DVec4::W,
        );
        let matrix = projection * rotation * DMat4::from_translation(-eye);
        Ok(ViewFrustum {
            eye,
            rect,
            near_clip,
            right,
            up,
            normal,
            distance,
            matrix,
        })
    }

    /// Head frame -> Vulkan clip space.
    pub fn matrix(&self) -> DMat4 {
        self.matrix
    }

    /// Eye-to-plane distance along the plane's normal (m).
    pub fn distance(&self) -> f64 {
        self.distance
    }

    pub fn normal(&self) -> DVec3 {
        self.normal
    }

    /// Rectangle coordinates (u, v) and stored depth of a head-frame point, by
    /// the matrix; `None` for points not in front of the eye.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64, f64)> {
        let c = self.matrix * p.extend(1.0);
        if !(c.w > 0.0) {
            return None;
        }
        Some((0.5 * (c.x / c.w + 1.0), 0.5 * (c.y / c.w + 1.0), c.z / c.w))
    }

    /// Independent geometric reference for `project`: where the line from the
    /// eye through `p` meets the plane, in rectangle coordinates.
    pub fn intersect(&self, p: DVec3) -> Option<(f64, f64)> {
        let dir = p - self.eye;
        let denom = self.normal.dot(dir);
        if !(denom < 0.0) {
            return None;
        }
        let t = self.normal.dot(self.rect.lower_left - self.eye) / denom;
        let q = self.eye + t * dir - self.rect.lower_left;
        Some((
            self.right.dot(q) / self.rect.width(),
            1.0 - self.up.dot(q) / self.rect.height(),
        ))
    }

    /// The ray (origin, unit direction) through rectangle coordinates (u, v).
    pub fn ray(&self, u: f64, v: f64) -> (DVec3, DVec3) {
        (self.eye, (self.rect.point(u, v) - self.eye).normalize())
    }

    /// Dioptric distance of a point, as the depth filter sees it: 1 / distance
    /// along the plane normal.
    pub fn diopters_of(&self, p: DVec3) -> f64 {
        1.0 / -self.normal.dot(p - self.eye)
    }
}
