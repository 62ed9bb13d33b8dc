//! Exact per-eye, per-plane projections: the matrix agrees with ray geometry.

use dioptra::calibration::Calibration;
use glam::{DVec2, DVec3};
use std::path::Path;

fn shipped() -> Vec<Calibration> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration");
    ["prototype-2004.toml", "laptop.toml"]
        .iter()
        .map(|f| Calibration::load(&dir.join(f)).unwrap())
        .collect()
}

/// A tilted, off-centre, rotated, warped calibration to exercise the general case.
fn general() -> Calibration {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/laptop.toml"))
        .unwrap()
        .replacen(
            "diopters = 3.21\nfov_deg = [18.7, 8.8]",
            "diopters = 3.21\nsize_m = [0.10, 0.047]\ncentre_m = [0.01, -0.005]\ntilt_deg = [7.0, -12.0]",
            1,
        )
        .replacen("origin_px = [83, 235]\nsize_px = [474, 222]", "origin_px = [83, 235]\nsize_px = [474, 222]\nflip_y = true\nhomography = [[1.01, 0.01, -2.0], [-0.005, 0.99, 1.5], [1e-5, -2e-5, 1.0]]", 1)
        .replacen("origin_px = [650, 490]\nsize_px = [620, 290]", "origin_px = [650, 490]\nsize_px = [290, 620]\nrotate_deg = 90\nflip_x = true", 1)
        .replacen("width_px = 1280\nheight_px = 800", "width_px = 1280\nheight_px = 1200", 1);
    let cal = Calibration::from_toml(&text, "general.toml", None).unwrap();
    // Every substitution above took: tilted near plane, warped mid, rotated far.
    assert!(cal.frustum(0, 0).normal().dot(DVec3::Z) < 0.99);
    assert!(!cal.tile(0, 1).warp.is_identity() && cal.tile(0, 1).flip_y);
    assert_eq!(cal.tile(1, 2).rotation.0, 1);
    cal
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Deterministic spread of points: a low-discrepancy walk over the frustum and beyond.
fn points(n: usize) -> impl Iterator<Item = (f64, f64, f64)> {
    (0..n).map(|i| {
        let f = |k: f64| ((i as f64 + 0.5) * k).fract();
        (
            f(0.618_033_988_7) * 1.6 - 0.3,
            f(0.754_877_666_2) * 1.6 - 0.3,
            0.06 + f(0.569_840_290_9) * 20.0,
        )
    })
}

#[test]
fn points_project_where_their_ray_meets_the_plane() {
    let mut cals = shipped();
    cals.push(general());
    for cal in &cals {
        for view in cal.views() {
            let fr = &view.frustum;
            let [lw, lh] = view.tile.layer_size().map(|v| v as f64);
            for (u0, v0, dist) in points(2000) {
                // A point on the ray through (u0, v0), `dist` metres from the eye.
                let (o, dir) = fr.ray(u0, v0);
                let p = o + dir * dist;
                let (u, v, _) = fr.project(p).expect("in front of the eye");
                let (gu, gv) = fr.intersect(p).expect("meets the plane");
                // Layer pixels and monitor pixels, matrix path vs geometry path.
                let (mx, my) = (u * lw, v * lh);
                let (gx, gy) = (gu * lw, gv * lh);
                assert!(
                    rel(mx, gx) < 1e-6 && rel(my, gy) < 1e-6,
                    "{}: view {}/{}: matrix ({mx}, {my}) vs ray ({gx}, {gy})",
                    cal.name,
                    view.eye,
                    view.plane
                );
                assert!(
                    rel(mx, u0 * lw) < 1e-6 && rel(my, v0 * lh) < 1e-6,
                    "ray inverse: ({mx}, {my}) vs ({}, {})",
                    u0 * lw,
                    v0 * lh
                );
                let m = view.tile.layer_to_monitor(DVec2::new(mx, my));
                let g = view.tile.layer_to_monitor(DVec2::new(gx, gy));
                assert!(rel(m.x, g.x) < 1e-6 && rel(m.y, g.y) < 1e-6);
                // And back from the monitor pixel to the layer pixel.
                let back = view.tile.monitor_to_layer(m);
                assert!(rel(back.x, mx) < 1e-6 && rel(back.y, my) < 1e-6);
            }
        }
    }
}

#[test]
fn stored_depth_is_diopters_times_near_clip() {
    for cal in shipped() {
        for view in cal.views() {
            let fr = &view.frustum;
            for dist in [0.06, 0.311, 0.5, 3.0, 1e3] {
                let (o, dir) = fr.ray(0.3, 0.7);
                let p = o + dir * dist;
                let (_, _, s) = fr.project(p).unwrap();
                let d = fr.diopters_of(p);
                assert!(
                    rel(s, d * cal.near_clip_m) < 1e-9,
                    "{s} vs {}",
                    d * cal.near_clip_m
                );
                // Fronto-parallel: along the ray the normal distance is dist * cos(theta).
                let cos = dir.dot(-fr.normal());
                assert!((d - 1.0 / (dist * cos)).abs() <= 1e-9 * d);
            }
        }
    }
}

#[test]
fn plane_corners_map_to_layer_corners() {
    let mut cals = shipped();
    cals.push(general());
    for cal in &cals {
        for view in cal.views() {
            let r = view.frustum.rect;
            for (p, want) in [
                (r.upper_left, (0.0, 0.0)),
                (r.lower_right, (1.0, 1.0)),
                (r.lower_left, (0.0, 1.0)),
            ] {
                let (u, v, _) = view.frustum.project(p).unwrap();
                assert!(
                    (u - want.0).abs() < 1e-9 && (v - want.1).abs() < 1e-9,
                    "{}: {u}, {v}",
                    cal.name
                );
            }
        }
    }
}

#[test]
fn points_behind_the_eye_do_not_project() {
    let cal = Calibration::builtin();
    let fr = cal.frustum(0, 0);
    assert!(fr.project(fr.eye + DVec3::new(0.0, 0.0, 0.5)).is_none());
    assert!(fr.intersect(fr.eye + DVec3::new(0.0, 0.0, 0.5)).is_none());
}

#[test]
fn the_two_eyes_see_a_far_point_with_parallax() {
    // A point straight ahead of the head centre at 0.5 m: the left eye sees it
    // right of its centre, the right eye left of it, symmetrically.
    let cal = Calibration::builtin();
    let p = DVec3::new(0.0, 0.0, -0.5);
    let (ul, vl, _) = cal.frustum(0, 1).project(p).unwrap();
    let (ur, vr, _) = cal.frustum(1, 1).project(p).unwrap();
    assert!(ul > 0.5 && ur < 0.5);
    assert!(
        ((ul - 0.5) + (ur - 0.5)).abs() < 1e-12
            && (vl - 0.5).abs() < 1e-12
            && (vr - 0.5).abs() < 1e-12
    );
}
