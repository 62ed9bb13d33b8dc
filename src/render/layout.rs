//! How the (eye, plane) views are laid out in layered images and multiview
//! passes. Pure math, no Vulkan.
//!
//! All layers of one image share a size, but each plane's tile has its own, so
//! every layer is as large as the largest tile and view v draws only into its
//! top-left `layer_size` rectangle. The shrink to that rectangle is folded into
//! the view's matrix (an affine map of NDC, linear in clip space) and two clip
//! distances cut what would spill past its right and bottom edges, so layer
//! pixels map one to one onto tile pixels with no resampling.

use crate::calibration::Calibration;
use glam::{DMat4, DVec4, Mat4, Vec4};
use std::ops::Range;

#[derive(Clone, Debug, PartialEq)]
pub struct ViewParams {
    pub eye: usize,
    pub plane: usize,
    /// The rectangle of the layer this view draws into (pixels).
    pub layer_size: [u32; 2],
    /// Head frame -> clip, shrunk to `layer_size` within the layer.
    pub matrix: Mat4,
    /// (2 w/W - 1, 2 h/H - 1, 0, 0): the NDC right and bottom edges of the rectangle.
    pub edges: Vec4,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ViewLayout {
    /// Size of every layer: the largest tile's layer size.
    pub extent: [u32; 2],
    /// Eye-major: view index = eye * planes + plane = layer index.
    pub views: Vec<ViewParams>,
    pub planes: usize,
    /// Views drawn by each multiview pass (at most `max_views` each).
    pub passes: Vec<Range<usize>>,
}

impl ViewLayout {
    pub fn new(cal: &Calibration, max_views: usize) -> Self {
        let views_cal = cal.views();
        let extent = views_cal.iter().fold([1, 1], |e, v| {
            let s = v.tile.layer_size();
            [e[0].max(s[0]), e[1].max(s[1])]
        });
        let views = views_cal
            .iter()
            .map(|v| {
                let size = v.tile.layer_size();
                let (ax, ay) = (
                    size[0] as f64 / extent[0] as f64,
                    size[1] as f64 / extent[1] as f64,
                );
                // x' = ax x + (ax - 1) w, y' = ay y + (ay - 1) w: NDC [-1, 1] -> [-1, 2a - 1].
                let shrink = DMat4::from_cols(
                    DVec4::new(ax, 0.0, 0.0, 0.0),
                    DVec4::new(0.0, ay, 0.0, 0.0),
                    DVec4::new(0.0, 0.0, 1.0, 0.0),
                    DVec4::new(ax - 1.0, ay - 1.0, 0.0, 1.0),
                );
                ViewParams {
                    eye: v.eye,
                    plane: v.plane,
                    layer_size: size,
                    matrix: (shrink * v.frustum.matrix()).as_mat4(),
                    edges: Vec4::new((2.0 * ax - 1.0) as f32, (2.0 * ay - 1.0) as f32, 0.0, 0.0),
                }
            })
            .collect::<Vec<_>>();
        let max_views = max_views.max(1);
        let passes = (0..views.len())
            .step_by(max_views)
            .map(|start| start..(start + max_views).min(views.len()))
            .collect();
        ViewLayout {
            extent,
            views,
            planes: cal.planes.len(),
            passes,
        }
    }

    pub fn layers(&self) -> usize {
        self.views.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_views_over_passes() {
        let cal = Calibration::builtin();
        let l = ViewLayout::new(&cal, 6);
        assert_eq!(l.passes, vec![0..6]);
        assert_eq!(l.extent, [1418, 662]);
        let l = ViewLayout::new(&cal, 4);
        assert_eq!(l.passes, vec![0..4, 4..6]);
    }

    #[test]
    fn shrunk_matrix_maps_plane_corners_to_the_rectangle() {
        let cal = Calibration::builtin();
        let l = ViewLayout::new(&cal, 6);
        for (v, cv) in l.views.iter().zip(cal.views()) {
            let p = cv.frustum.rect.lower_right.as_vec3();
            let c = v.matrix * p.extend(1.0);
            let (x, y) = (c.x / c.w, c.y / c.w);
            assert!((x - v.edges.x).abs() < 1e-5 && (y - v.edges.y).abs() < 1e-5);
            let px = (x + 1.0) / 2.0 * l.extent[0] as f32;
            assert!((px - v.layer_size[0] as f32).abs() < 0.01);
        }
    }
}
