//! How the (eye, plane) views are laid out in layered images and multiview
//! passes. Pure math, no Vulkan.
//!
//! All layers of one image share a size, but each plane's tile has its own, so
//! every layer is as large as the largest tile and view v's plane maps onto
//! its top-left `layer_size` rectangle: layer pixels map one to one onto tile
//! pixels with no resampling. What a smaller view draws beyond its rectangle
//! lands in the unused rest of its layer, which no later pass reads.
//!
//! The viewport is a guard band several times the layer's size (the scissor
//! keeps the layer), with the map from NDC folded into each view's matrix (an
//! affine map of NDC, linear in clip space). Primitives then rarely need
//! clipping, which matters on lavapipe (Mesa 22.3): there, a primitive that is
//! clipped in a multiview pass is lost in every view but the first.

use crate::calibration::Calibration;
use glam::{DMat4, DVec4, Mat4, Vec3};
use std::ops::Range;

#[derive(Clone, Debug, PartialEq)]
pub struct ViewParams {
    pub eye: usize,
    pub plane: usize,
    /// The eye's nodal point, head frame (m): where view-dependent shading looks from.
    pub eye_position: Vec3,
    /// The rectangle of the layer this view draws into (pixels).
    pub layer_size: [u32; 2],
    /// Head frame -> clip, shrunk to `layer_size` within the layer.
    pub matrix: Mat4,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ViewLayout {
    /// Size of every layer: the largest tile's layer size.
    pub extent: [u32; 2],
    /// The guard-band viewport: offset (negative) and size, pixels.
    pub viewport_offset: [i32; 2],
    pub viewport_size: [u32; 2],
    /// Eye-major: view index = eye * planes + plane = layer index.
    pub views: Vec<ViewParams>,
    pub planes: usize,
    /// Views drawn by each multiview pass (at most `max_views` each).
    pub passes: Vec<Range<usize>>,
}

impl ViewLayout {
    /// `max_viewport`: the device's maxViewportDimensions.
    pub fn new(cal: &Calibration, max_views: usize, max_viewport: [u32; 2]) -> Self {
        let views_cal = cal.views();
        let extent = views_cal.iter().fold([1, 1], |e, v| {
            let s = v.tile.layer_size();
            [e[0].max(s[0]), e[1].max(s[1])]
        });
        let (viewport_offset, viewport_size) = guard_band(extent, max_viewport, 4);
        let views = views_cal
            .iter()
            .map(|v| {
                let size = v.tile.layer_size();
                ViewParams {
                    eye: v.eye,
                    plane: v.plane,
                    eye_position: v.frustum.eye.as_vec3(),
                    layer_size: size,
                    matrix: (fold(size, viewport_offset, viewport_size) * v.frustum.matrix())
                        .as_mat4(),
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
            viewport_offset,
            viewport_size,
            views,
            planes: cal.planes.len(),
            passes,
        }
    }

    pub fn layers(&self) -> usize {
        self.views.len()
    }

    /// Whether some vertex of `scene` (at rest) lies outside view `v`'s
    /// guard band (within 2 %) or nearer than its near clip, so that its
    /// primitives would be clipped: on lavapipe (Mesa 22.3) a clipped
    /// primitive is lost in every view of a multiview pass but the first.
    pub fn clips(&self, scene: &crate::scene::Scene, v: usize) -> bool {
        let m = self.views[v].matrix;
        scene.objects.iter().any(|o| {
            let mm = m * o.model;
            scene.meshes[o.mesh].vertices.iter().any(|p| {
                let c = mm * Vec3::from(p.position).extend(1.0);
                let w = 0.98 * c.w;
                !(c.w > 0.0 && c.x.abs() <= w && c.y.abs() <= w && c.z <= c.w)
            })
        })
    }

    /// Views that all draw a whole `extent` raster, each from its own
    /// viewpoint (eye position, head frame -> clip): the pupil reference's
    /// samples (src/sim/pupil_reference.rs). `eye` and `plane` are 0.
    /// `groups`: numbers of consecutive views (summing to all of them) that
    /// no multiview pass spans.
    pub fn uniform(
        extent: [u32; 2],
        views: &[(Vec3, DMat4)],
        groups: &[usize],
        max_views: usize,
        max_viewport: [u32; 2],
    ) -> Self {
        // As wide a guard band as the device allows: a pupil view often
        // looks at geometry far beyond its small field.
        let (viewport_offset, viewport_size) = guard_band(extent, max_viewport, u32::MAX);
        let fold = fold(extent, viewport_offset, viewport_size);
        let views: Vec<ViewParams> = views
            .iter()
            .map(|&(eye_position, m)| ViewParams {
                eye: 0,
                plane: 0,
                eye_position,
                layer_size: extent,
                matrix: (fold * m).as_mat4(),
            })
            .collect();
        let max_views = max_views.max(1);
        let mut passes = Vec::new();
        let mut start = 0;
        for &n in groups {
            let end = (start + n).min(views.len());
            passes.extend(
                (start..end)
                    .step_by(max_views)
                    .map(|s| s..(s + max_views).min(end)),
            );
            start = end;
        }
        ViewLayout {
            extent,
            viewport_offset,
            viewport_size,
            views,
            planes: 1,
            passes,
        }
    }
}

/// Up to `most` layer widths of guard band on each side, as the device
/// allows: the viewport's offset (negative) and size.
fn guard_band(extent: [u32; 2], max_viewport: [u32; 2], most: u32) -> ([i32; 2], [u32; 2]) {
    let guard = |e: u32, max: u32| ((max.saturating_sub(e) / 2) / e.max(1)).min(most) * e;
    let g = [
        guard(extent[0], max_viewport[0]),
        guard(extent[1], max_viewport[1]),
    ];
    (
        [-(g[0] as i32), -(g[1] as i32)],
        [extent[0] + 2 * g[0], extent[1] + 2 * g[1]],
    )
}

/// The map from a view's NDC onto pixels [0, size] of the guard-band
/// viewport: the plane's NDC [-1, 1] must land there through a viewport at
/// offset o and of size V: x' = a x + b (and y), with a = size / V,
/// b = (size - 2 o) / V - 1; in clip space x'_c = a x_c + b w_c.
fn fold(size: [u32; 2], viewport_offset: [i32; 2], viewport_size: [u32; 2]) -> DMat4 {
    let f = |i: usize| {
        let (sz, o, vs) = (
            size[i] as f64,
            viewport_offset[i] as f64,
            viewport_size[i] as f64,
        );
        (sz / vs, (sz - 2.0 * o) / vs - 1.0)
    };
    let ((ax, bx), (ay, by)) = (f(0), f(1));
    DMat4::from_cols(
        DVec4::new(ax, 0.0, 0.0, 0.0),
        DVec4::new(0.0, ay, 0.0, 0.0),
        DVec4::new(0.0, 0.0, 1.0, 0.0),
        DVec4::new(bx, by, 0.0, 1.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_views_over_passes() {
        let cal = Calibration::builtin();
        let l = ViewLayout::new(&cal, 6, [16384, 16384]);
        assert_eq!(l.passes, vec![0..6]);
        assert_eq!(l.extent, [1418, 662]);
        assert_eq!(l.viewport_size, [9 * 1418, 9 * 662]);
        let l = ViewLayout::new(&cal, 4, [4096, 4096]);
        // 4096 leaves no room for a horizontal guard band of whole layer widths.
        assert_eq!(l.viewport_size, [1418, 5 * 662]);
        assert_eq!(l.passes, vec![0..4, 4..6]);
    }

    #[test]
    fn shrunk_matrix_maps_plane_corners_to_the_rectangle() {
        let cal = Calibration::builtin();
        let l = ViewLayout::new(&cal, 6, [16384, 16384]);
        for (v, cv) in l.views.iter().zip(cal.views()) {
            for (p, want) in [
                (cv.frustum.rect.lower_right, v.layer_size.map(|s| s as f32)),
                (cv.frustum.rect.upper_left, [0.0; 2]),
            ] {
                let c = v.matrix * p.as_vec3().extend(1.0);
                let (x, y) = (c.x / c.w, c.y / c.w);
                // Window coordinates through the guard-band viewport.
                let px = l.viewport_offset[0] as f32 + (x + 1.0) / 2.0 * l.viewport_size[0] as f32;
                let py = l.viewport_offset[1] as f32 + (y + 1.0) / 2.0 * l.viewport_size[1] as f32;
                assert!(
                    (px - want[0]).abs() < 0.01 && (py - want[1]).abs() < 0.01,
                    "{px}, {py} vs {want:?}"
                );
            }
        }
    }
}
