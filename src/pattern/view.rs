//! Visual directions on one (eye, plane) layer: where each layer pixel lies
//! as seen from that eye's nodal point. No Vulkan; the pattern generators
//! draw in these angles so that one direction is one place on every plane.
//!
//! A direction is given by its tangent-plane angles from the eye's line of
//! sight (−z of the head frame): azimuth atan(dx / −dz), elevation
//! atan(dy / −dz), d the vector from the nodal point. Lines of constant
//! azimuth (or elevation) are planes through the eye, so they are straight
//! lines on every image plane, tilted or not.

use crate::calibration::Calibration;
use crate::optics::Rectangle;
use glam::{DVec2, DVec3};

#[derive(Clone, Debug)]
pub struct ViewGeometry {
    pub eye: usize,
    pub plane: usize,
    /// The eye's nodal point, head frame (m).
    pub nodal_point: DVec3,
    /// The plane's rectangle in the head frame.
    pub rect: Rectangle,
    /// The layer's rectangle (pixels): layer (0, 0) is the rectangle's upper
    /// left corner, (w, h) its lower right (src/frame_plan/view_layout.rs).
    pub layer_size: [u32; 2],
}

impl ViewGeometry {
    pub fn new(cal: &Calibration, eye: usize, plane: usize) -> Self {
        let f = cal.frustum(eye, plane);
        ViewGeometry {
            eye,
            plane,
            nodal_point: f.eye,
            rect: f.rect,
            layer_size: cal.tile(eye, plane).layer_size(),
        }
    }

    /// Head-frame point of layer coordinate `p` (pixels, v down, continuous).
    pub fn point(&self, p: DVec2) -> DVec3 {
        let r = &self.rect;
        let (w, h) = (self.layer_size[0] as f64, self.layer_size[1] as f64);
        r.upper_left
            + (r.lower_right - r.lower_left) * (p.x / w)
            + (r.lower_left - r.upper_left) * (p.y / h)
    }

    /// Azimuth and elevation (degrees) of layer coordinate `p`.
    pub fn direction_deg(&self, p: DVec2) -> DVec2 {
        let d = self.point(p) - self.nodal_point;
        DVec2::new(d.x.atan2(-d.z).to_degrees(), d.y.atan2(-d.z).to_degrees())
    }

    /// Azimuth and elevation (degrees) of layer pixel (x, y)'s centre.
    pub fn pixel_direction_deg(&self, x: u32, y: u32) -> DVec2 {
        self.direction_deg(DVec2::new(x as f64 + 0.5, y as f64 + 0.5))
    }
}

impl ViewGeometry {
    /// The layer coordinates of direction `dir` (azimuth, elevation,
    /// degrees): where the ray from the nodal point meets the plane; None if
    /// it does not (the plane behind or parallel to the ray).
    pub fn layer_point_of(&self, dir: DVec2) -> Option<DVec2> {
        let r = &self.rect;
        let ray = DVec3::new(dir.x.to_radians().tan(), dir.y.to_radians().tan(), -1.0);
        let right = r.lower_right - r.lower_left;
        let down = r.lower_left - r.upper_left;
        let normal = right.cross(down);
        let denom = normal.dot(ray);
        if denom.abs() < 1e-15 {
            return None;
        }
        let t = normal.dot(r.upper_left - self.nodal_point) / denom;
        if t <= 0.0 {
            return None;
        }
        let q = self.nodal_point + ray * t - r.upper_left;
        let (w, h) = (self.layer_size[0] as f64, self.layer_size[1] as f64);
        Some(DVec2::new(
            q.dot(right) / right.length_squared() * w,
            q.dot(down) / down.length_squared() * h,
        ))
    }
}
