//! The pupil as a set of viewpoints: the accumulation-buffer depth of field
//! (Haeberli & Akeley 1990) that the exact retinal reference is made of
//! (docs/defocus.md, "The exact reference"). Pure geometry, no GPU.
//!
//! - [`pupil_points`]: K points over the unit disc, a Fibonacci (sunflower)
//!   spiral, each the centre of an equal-area cell: r_k = sqrt((k + 1/2) / K),
//!   angle k times the golden angle. K = 1 is the disc's centre (the pinhole).
//! - [`pupil_view_matrix`]: the generalised off-axis projection from one
//!   pupil point whose plane of zero parallax is the focus plane at 1/a, so
//!   every viewpoint sees the focus plane on the same pixels.
//! - [`samples_for_blur`]: how many points a blur of so many pixels needs,
//!   and [`step_error_bound`], what that leaves on an edge.

use glam::{DMat4, DVec3, DVec4};

/// The most pupil points a state is given by the rule (`--pupil-samples`
/// may ask for more).
pub const MAX_SAMPLES: usize = 1024;

/// K points over the unit disc (x right, y up), equal-area sunflower cells.
pub fn pupil_points(k: usize) -> Vec<[f64; 2]> {
    if k <= 1 {
        return vec![[0.0, 0.0]];
    }
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..k)
        .map(|i| {
            let r = ((i as f64 + 0.5) / k as f64).sqrt();
            let t = i as f64 * golden;
            [r * t.cos(), r * t.sin()]
        })
        .collect()
}

/// The fewest points a blur of half a pixel or more is given: the step
/// error bound is then at most 0.068 ([`step_error_bound`]).
pub const MIN_SAMPLES: usize = 64;

/// Points for a largest blur of `blur_px` grid pixels (diameter): one below
/// half a pixel (the simulator's own threshold for a copy), else one per
/// pixel of the blur disc's area, so that neighbouring viewpoints' images
/// of any point land within about a pixel of each other, and at least
/// [`MIN_SAMPLES`]; at most [`MAX_SAMPLES`].
pub fn samples_for_blur(blur_px: f64) -> usize {
    if !(blur_px >= 0.5) {
        return 1;
    }
    let k = (std::f64::consts::FRAC_PI_4 * blur_px * blur_px).ceil();
    (k as usize).clamp(MIN_SAMPLES, MAX_SAMPLES)
}

/// A bound on the pattern's error on a unit step edge, whatever the blur:
/// the largest difference between the fraction of the K points on one side
/// of a line and the fraction of the disc's area there (the half-plane
/// discrepancy). Measured for this pattern over 720 directions
/// ([`half_plane_discrepancy`]) for every K from 8 to 1024: at most
/// 1.5136 K^(-3/4) (at K = 871), so 1.52 K^(-3/4) (0.067 at K = 64, 0.0084
/// at K = 1024), and at most 0.65 below K = 8; a smooth image's error is far
/// smaller. (An earlier 1.4, fitted to a few K, fails at K = 71.)
pub fn step_error_bound(k: usize) -> f64 {
    (1.52 * (k.max(1) as f64).powf(-0.75)).min(0.65)
}

/// Fraction of the unit disc's area with x <= c.
pub fn disc_fraction_below(c: f64) -> f64 {
    let c = c.clamp(-1.0, 1.0);
    1.0 - ((c.acos() - c * (1.0 - c * c).sqrt()) / std::f64::consts::PI)
}

/// The half-plane discrepancy of `points` (in the unit disc) over
/// `directions` directions evenly over half a turn.
pub fn half_plane_discrepancy(points: &[[f64; 2]], directions: usize) -> f64 {
    let n = points.len() as f64;
    let mut worst: f64 = 0.0;
    for d in 0..directions.max(1) {
        let t = std::f64::consts::PI * d as f64 / directions.max(1) as f64;
        let (c, s) = (t.cos(), t.sin());
        let mut x: Vec<f64> = points.iter().map(|p| p[0] * c + p[1] * s).collect();
        x.sort_by(|a, b| a.total_cmp(b));
        for (j, &v) in x.iter().enumerate() {
            let a = disc_fraction_below(v);
            worst = worst
                .max(((j + 1) as f64 / n - a).abs())
                .max((j as f64 / n - a).abs());
        }
    }
    worst
}

/// A window on the focus plane in tangent coordinates (x / -z, y / -z from
/// the eye's nodal point, looking down -z): what the raster covers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentWindow {
    pub left: f64,
    pub right: f64,
    pub bottom: f64,
    pub top: f64,
}

/// Head frame -> Vulkan clip space for the viewpoint `eye + offset` (offset
/// in the pupil plane z = 0, metres), focused at `accommodation_d`: the
/// window's tangent rectangle scaled onto the plane z = -1/a in front of the
/// nodal point is the image, reversed Z with an infinite far plane and
/// `near_clip` (m), as `ViewFrustum` (src/optics/frustum.rs). A focus-plane
/// point at tangent t projects from the viewpoint p at t - p a on the near
/// plane's scale, so the window there is shifted by -p a: finite at a = 0
/// (focus at infinity: the viewpoints only translate).
pub fn pupil_view_matrix(
    eye: DVec3,
    offset: DVec3,
    accommodation_d: f64,
    w: &TangentWindow,
    near_clip: f64,
) -> DMat4 {
    let n = near_clip;
    let a = accommodation_d;
    let l = n * (w.left - offset.x * a);
    let r = n * (w.right - offset.x * a);
    let b = n * (w.bottom - offset.y * a);
    let t = n * (w.top - offset.y * a);
    let projection = DMat4::from_cols(
        DVec4::new(2.0 * n / (r - l), 0.0, 0.0, 0.0),
        DVec4::new(0.0, -2.0 * n / (t - b), 0.0, 0.0),
        DVec4::new((r + l) / (r - l), -(t + b) / (t - b), 0.0, -1.0),
        DVec4::new(0.0, 0.0, n, 0.0),
    );
    projection * DMat4::from_translation(-(eye + offset))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optics::{Rectangle, ViewFrustum};

    #[test]
    fn one_point_is_the_centre_and_points_fill_the_disc() {
        assert_eq!(pupil_points(1), vec![[0.0, 0.0]]);
        for k in [2, 7, 64, 1000] {
            let p = pupil_points(k);
            assert_eq!(p.len(), k);
            assert!(p.iter().all(|q| q[0].hypot(q[1]) < 1.0));
            // Equal-area cells: the mean of r^2 is 1/2, as over the disc.
            let m = p.iter().map(|q| q[0] * q[0] + q[1] * q[1]).sum::<f64>() / k as f64;
            assert!((m - 0.5).abs() < 1e-12, "{m}");
        }
    }

    /// The bound is a measurement, not a derivation: the sunflower's
    /// half-plane discrepancy has no closed form. So it is checked for every
    /// point count the code can use, the ones below 8 and every one from
    /// `MIN_SAMPLES` to `MAX_SAMPLES` ([`samples_for_blur`]), over the same
    /// 720 directions it was measured on: a new point count or pattern that
    /// exceeds it fails here.
    #[test]
    fn the_error_bound_holds_for_the_pattern() {
        for k in (1..8).chain(MIN_SAMPLES..=MAX_SAMPLES) {
            let d = half_plane_discrepancy(&pupil_points(k), 720);
            assert!(
                d <= step_error_bound(k),
                "K = {k}: {d} > {}",
                step_error_bound(k)
            );
        }
    }

    #[test]
    fn samples_follow_the_blur() {
        assert_eq!(samples_for_blur(0.0), 1);
        assert_eq!(samples_for_blur(0.49), 1);
        assert_eq!(samples_for_blur(0.5), MIN_SAMPLES);
        assert!(step_error_bound(MIN_SAMPLES) <= 0.068);
        assert_eq!(samples_for_blur(f64::NAN), 1);
        assert_eq!(samples_for_blur(10.0), 79);
        assert_eq!(samples_for_blur(1e6), MAX_SAMPLES);
    }

    #[test]
    fn matches_the_off_axis_frustum_through_the_focus_plane() {
        let eye = DVec3::new(-0.031, 0.002, 0.001);
        let w = TangentWindow {
            left: -0.16,
            right: 0.17,
            bottom: -0.08,
            top: 0.075,
        };
        for (a, off) in [
            (2.5, DVec3::new(0.0015, -0.0007, 0.0)),
            (0.5, DVec3::new(-0.002, 0.001, 0.0)),
        ] {
            let f = 1.0 / a;
            let at = |x: f64, y: f64| eye + DVec3::new(x * f, y * f, -f);
            let rect = Rectangle {
                lower_left: at(w.left, w.bottom),
                lower_right: at(w.right, w.bottom),
                upper_left: at(w.left, w.top),
            };
            let want = ViewFrustum::new(eye + off, rect, 0.05).unwrap().matrix();
            let got = pupil_view_matrix(eye, off, a, &w, 0.05);
            assert!(got.abs_diff_eq(want, 1e-9), "a = {a}: {got:?} vs {want:?}");
        }
        // At a = 0 the viewpoints only translate.
        let m0 = pupil_view_matrix(eye, DVec3::ZERO, 0.0, &w, 0.05);
        let m1 = pupil_view_matrix(eye, DVec3::new(0.001, 0.0, 0.0), 0.0, &w, 0.05);
        let p = DVec3::new(0.3, 0.1, -5.0);
        let c0 = m0 * (p - DVec3::new(0.001, 0.0, 0.0)).extend(1.0);
        let c1 = m1 * p.extend(1.0);
        assert!((c0 / c0.w - c1 / c1.w).abs().max_element() < 1e-12);
        assert!(m1.is_finite());
    }
}
