//! Alignment from camera photos (`dioptra calibrate align`): for one eye, a
//! photo per plane taken by a camera at the eye while the `dots` pattern
//! (src/pattern/dots.rs) shows on that plane alone. No Vulkan.
//!
//! A plane's tile, the optics and the camera are planes mapped to planes, so
//! a photo is a homography G_p of the layer (where the current calibration
//! puts each dot: its layer coordinates ℓ_k) plus noise. The spots found in
//! the photo (src/align/detect.rs) are matched to the dots from the dot on
//! the line of sight (the one twice as wide) outwards, refitting G_p as
//! matches are added. Dot k of the reference plane is seen at c_ref,k; plane
//! p would show it there from layer point G_p⁻¹(c_ref,k), so its tile must
//! draw dot k at monitor point m'_k = tile_p(G_p⁻¹(c_ref,k)). The new warp
//! is the homography taking each dot's ideal tile point to m'_k.

pub mod detect;
pub mod dlt;
pub mod nudge;
pub mod session;

use crate::calibration::homography::Homography;
use crate::calibration::Calibration;
use crate::pattern::{dots, Pattern, PatternKind, ViewGeometry};
use detect::{Photo, Spot};
use dlt::{fit_homography, map};
use glam::{DMat3, DVec2};

/// Fewest dots matched in a photo for a fit.
pub const MIN_DOTS: usize = 8;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhotoProblem {
    Unreadable,
    /// Nothing bright enough to be a dot.
    Blank,
    /// Bright shapes that are not the dots pattern (lines, one large field).
    WrongPattern,
    TooFewDots,
}

/// One-line error naming the photo.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{photo}: {problem}")]
pub struct PhotoError {
    pub photo: String,
    pub kind: PhotoProblem,
    pub problem: String,
}

/// One plane's photo, its dots matched.
pub struct PlaneDots {
    pub plane: usize,
    /// (dot grid index, layer point under the current calibration, photo point).
    pub matches: Vec<((i64, i64), DVec2, DVec2)>,
    /// Layer -> photo.
    pub camera: DMat3,
    pub dots_expected: usize,
    pub spots: usize,
    /// The photo's width and height (pixels).
    pub size: [usize; 2],
}

fn err(photo: &str, kind: PhotoProblem, problem: String) -> PhotoError {
    PhotoError {
        photo: photo.to_string(),
        kind,
        problem,
    }
}

/// Finds and matches the dots of `pattern` (a `dots` pattern) for (eye,
/// plane) of `cal` in `photo` (named `name` in errors).
pub fn match_dots(
    name: &str,
    photo: &Photo,
    cal: &Calibration,
    eye: usize,
    plane: usize,
    pattern: &Pattern,
) -> Result<PlaneDots, PhotoError> {
    let lv = detect::levels(photo);
    if !(lv.peak - lv.background > 6.0 * lv.noise.max(1e-4)) {
        return Err(err(
            name,
            PhotoProblem::Blank,
            format!(
                "no dots: the photo is blank (background {:.4}, brightest {:.4}, noise {:.4})",
                lv.background, lv.peak, lv.noise
            ),
        ));
    }
    // Spots of a few pixels at least; specks of dust and hot pixels are not dots.
    let spots: Vec<Spot> = detect::spots(photo, &lv)
        .into_iter()
        .filter(|s| s.area >= 4)
        .collect();
    let geo = ViewGeometry::new(cal, eye, plane);
    let r = pattern.dot_arcmin / 60.0 / 2.0;
    let dots = dots::dots_on_layer(&geo, pattern.spacing_deg, r);
    if dots.len() < MIN_DOTS {
        return Err(err(
            name,
            PhotoProblem::TooFewDots,
            format!(
                "the pattern {} puts only {} whole dots on this tile (at least {MIN_DOTS} are needed): a smaller spacing_deg",
                pattern.spec,
                dots.len()
            ),
        ));
    }
    if spots.is_empty() {
        return Err(err(name, PhotoProblem::Blank, "no dots found".into()));
    }
    // The pattern's shape: compact spots, one of them (the line of sight's)
    // about four times the area of the typical one.
    let mut areas: Vec<usize> = spots.iter().map(|s| s.area).collect();
    areas.sort_unstable();
    let typical = areas[areas.len() / 2] as f64;
    let compact = spots
        .iter()
        .filter(|s| s.fill() > 0.5 && s.aspect() < 2.0)
        .count();
    let anchor = spots
        .iter()
        .max_by(|a, b| a.light.total_cmp(&b.light))
        .unwrap();
    if compact * 2 < spots.len() || spots.len() < 3 {
        return Err(err(
            name,
            PhotoProblem::WrongPattern,
            format!(
                "not the dots pattern: {} bright shapes, {compact} of them round",
                spots.len()
            ),
        ));
    }
    let ratio = anchor.area as f64 / typical;
    if !(2.0..=8.0).contains(&ratio) {
        return Err(err(
            name,
            PhotoProblem::WrongPattern,
            format!(
                "not the dots pattern: the largest spot has {ratio:.1} times the typical area (the dot on the line of sight has {:.0})",
                dots::ANCHOR_SCALE * dots::ANCHOR_SCALE
            ),
        ));
    }
    let Some(&(_, l0)) = dots.iter().find(|(ij, _)| *ij == (0, 0)) else {
        return Err(err(
            name,
            PhotoProblem::TooFewDots,
            "the dot on the line of sight is not on this plane's tile".into(),
        ));
    };
    // Scale: the typical spacing of spots in the photo over that of dots on the layer.
    let nearest = |pts: &[DVec2]| -> f64 {
        let mut d: Vec<f64> = pts
            .iter()
            .map(|p| {
                pts.iter()
                    .filter(|q| *q != p)
                    .map(|q| (*q - *p).length())
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let spot_pts: Vec<DVec2> = spots.iter().map(|s| s.centroid).collect();
    let dot_pts: Vec<DVec2> = dots.iter().map(|d| d.1).collect();
    let photo_spacing = nearest(&spot_pts);
    let s = photo_spacing / nearest(&dot_pts);
    // Start: a scaled copy of the layer about the anchor; then refit as
    // matches are added, from the anchor outwards.
    let mut camera = DMat3::from_cols(
        glam::DVec3::new(s, 0.0, 0.0),
        glam::DVec3::new(0.0, s, 0.0),
        (anchor.centroid - l0 * s).extend(1.0),
    );
    let by_ring = |ring: i64| {
        dots.iter()
            .filter(move |((i, j), _)| i.abs().max(j.abs()) <= ring)
    };
    let mut matches = Vec::new();
    let max_ring = dots
        .iter()
        .map(|((i, j), _)| i.abs().max(j.abs()))
        .max()
        .unwrap_or(0);
    for ring in 1..=max_ring + 1 {
        for _ in 0..2 {
            matches = by_ring(ring)
                .filter_map(|&(ij, l)| {
                    let c = map(&camera, l);
                    let best = spot_pts
                        .iter()
                        .min_by(|a, b| (**a - c).length().total_cmp(&(**b - c).length()))?;
                    ((*best - c).length() < 0.3 * photo_spacing).then_some((ij, l, *best))
                })
                .collect();
            let (from, to): (Vec<DVec2>, Vec<DVec2>) = matches.iter().map(|m| (m.1, m.2)).unzip();
            if let Some(m) = fit_homography(&from, &to) {
                camera = m;
            }
        }
    }
    if matches.len() < MIN_DOTS {
        return Err(err(
            name,
            PhotoProblem::TooFewDots,
            format!(
                "only {} of the {} dots found ({} spots; at least {MIN_DOTS} are needed)",
                matches.len(),
                dots.len(),
                spots.len()
            ),
        ));
    }
    Ok(PlaneDots {
        plane,
        matches,
        camera,
        dots_expected: dots.len(),
        spots: spots.len(),
        size: [photo.width, photo.height],
    })
}

/// One plane's new alignment and its residuals (arcmin, as the camera sees
/// them against the reference plane).
pub struct PlaneAlignment {
    pub plane: usize,
    /// Tile-local: the new `homography` of the tile.
    pub warp: DMat3,
    pub rms_before_arcmin: f64,
    pub rms_after_arcmin: f64,
    pub dots_used: usize,
}

/// The new warps of every plane but the reference, from matched photos
/// (`photos[p]` of plane p).
/// What the planes are aligned to.
#[derive(Clone, Copy, Debug)]
pub enum Target {
    /// The dots of this plane's photo (its tile stays as it is).
    Reference(usize),
    /// The dots' ideal directions, for a camera of this focal length (pixels
    /// per unit of tan(angle)) looking along the eye's line of sight,
    /// upright, its principal point at the photo's centre: every tile
    /// moves, and the camera's own pointing error goes into all of them.
    Camera { focal_px: f64 },
}

pub fn solve(
    cal: &Calibration,
    eye: usize,
    target: Target,
    photos: &[PlaneDots],
    pattern: &Pattern,
) -> Result<Vec<PlaneAlignment>, String> {
    match target {
        Target::Reference(r) => solve_to(cal, eye, Some(r), photos, pattern, |ij| {
            photos[r].matches.iter().find(|m| m.0 == ij).map(|m| m.2)
        }),
        Target::Camera { focal_px } => {
            let s = pattern.spacing_deg;
            let centre = DVec2::new(photos[0].size[0] as f64, photos[0].size[1] as f64) / 2.0;
            solve_to(cal, eye, None, photos, pattern, |(i, j)| {
                let (az, el) = ((i as f64 * s).to_radians(), (j as f64 * s).to_radians());
                Some(centre + DVec2::new(az.tan(), -el.tan()) * focal_px)
            })
        }
    }
}

/// Aligns every plane but `reference` so that dot (i, j) is seen at `seen(i, j)`.
fn solve_to(
    cal: &Calibration,
    eye: usize,
    reference: Option<usize>,
    photos: &[PlaneDots],
    pattern: &Pattern,
    seen: impl Fn((i64, i64)) -> Option<DVec2>,
) -> Result<Vec<PlaneAlignment>, String> {
    let refp = &photos[reference.unwrap_or(photos.len() / 2)];
    // Arcmin per photo pixel: the dots' spacing in angle over their spacing in the photo.
    let arcmin_per_px = {
        let mut d = Vec::new();
        for &((i, j), _, c) in &refp.matches {
            if let Some(&(_, _, c2)) = refp.matches.iter().find(|m| m.0 == (i + 1, j)) {
                d.push((c2 - c).length());
            }
        }
        d.sort_by(f64::total_cmp);
        let px = d
            .get(d.len() / 2)
            .copied()
            .ok_or("the reference photo has no two neighbouring dots")?;
        pattern.spacing_deg * 60.0 / px
    };
    let mut out = Vec::new();
    for p in photos.iter().filter(|p| Some(p.plane) != reference) {
        let tile = cal.tile(eye, p.plane);
        let o = DVec2::new(tile.origin[0] as f64, tile.origin[1] as f64);
        let inv = p.camera.inverse();
        let (mut from, mut to, mut before, mut ideal_dirs) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &(ij, l, c) in &p.matches {
            let Some(c_ref) = seen(ij) else {
                continue;
            };
            // Where plane p's tile must draw the dot: seen at c_ref.
            let layer_target = map(&inv, c_ref);
            let m_target = tile.layer_to_monitor(layer_target);
            from.push(tile.layer_to_ideal(l));
            to.push(m_target - o);
            before.push((c - c_ref).length() * arcmin_per_px);
            ideal_dirs.push(c_ref);
        }
        if from.len() < MIN_DOTS {
            return Err(format!(
                "plane '{}': only {} dots seen in both its photo and the reference's",
                cal.planes[p.plane].name,
                from.len()
            ));
        }
        let warp = fit_homography(&from, &to).ok_or_else(|| {
            format!(
                "plane '{}': the dots give no homography",
                cal.planes[p.plane].name
            )
        })?;
        // After: where the camera would see each dot drawn through the new warp.
        let after: Vec<f64> = from
            .iter()
            .zip(&ideal_dirs)
            .map(|(q, c_ref)| {
                let m = map(&warp, *q) + o;
                let layer_now = tile.monitor_to_layer(m);
                (map(&p.camera, layer_now) - *c_ref).length() * arcmin_per_px
            })
            .collect();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        Homography::from_rows(crate::calibration::homography::rows_of(warp), tile.size).map_err(
            |e| {
                format!(
                    "plane '{}': the fitted homography: {e}",
                    cal.planes[p.plane].name
                )
            },
        )?;
        out.push(PlaneAlignment {
            plane: p.plane,
            warp,
            rms_before_arcmin: rms(&before),
            rms_after_arcmin: rms(&after),
            dots_used: from.len(),
        });
    }
    Ok(out)
}

/// The `dots` pattern `spec` (default parameters when None), checked.
pub fn dots_pattern(spec: Option<&str>) -> Result<Pattern, String> {
    let p: Pattern = spec.unwrap_or("dots").parse().map_err(|e| format!("{e}"))?;
    if p.kind != PatternKind::Dots {
        return Err(format!("--pattern {}: must be a dots pattern", p.spec));
    }
    Ok(p)
}
