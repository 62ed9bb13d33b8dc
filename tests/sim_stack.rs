//! `dioptra simulate stack` on a hand-made render output (tests/data/tiny.toml).

use dioptra::calibration::{Calibration, EYE_NAMES};
use dioptra::render::headless::{millidiopters, png_gray16};
use dioptra::render::output::png_rgb16;
use dioptra::sim::stack::{read_depth_png, run_stack, ssim, StackOptions};
use std::path::PathBuf;

fn tiny() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.toml")
}

/// Only `lit` (a plane index) has light: a checkerboard; its depth PNG says `depth_d`.
fn make_dir(name: &str, lit: usize, depth_d: f64) -> (PathBuf, Calibration) {
    let dir = std::env::temp_dir().join(format!("dioptra-sim-stack-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("layers")).unwrap();
    let cal = Calibration::load(&tiny()).unwrap();
    for eye in 0..2 {
        for (pi, p) in cal.planes.iter().enumerate() {
            let [w, h] = cal.tile(eye, pi).layer_size();
            let mut rgb = Vec::new();
            let mut depth = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let v = if pi == lit && ((x / 4 + y / 4) % 2 == 0) {
                        50000u16
                    } else {
                        0
                    };
                    rgb.extend([v, v, v]);
                    depth.push(if pi == lit { millidiopters(depth_d) } else { 0 });
                }
            }
            let base = format!("{}-{}", EYE_NAMES[eye], p.name);
            std::fs::write(
                dir.join(format!("layers/{base}.png")),
                png_rgb16(w, h, &rgb).unwrap(),
            )
            .unwrap();
            std::fs::write(
                dir.join(format!("layers/{base}-depth.png")),
                png_gray16(w, h, &depth).unwrap(),
            )
            .unwrap();
        }
    }
    let timing = serde_json::json!({"calibration": tiny().display().to_string(), "filter": "box"});
    std::fs::write(dir.join("timing.json"), timing.to_string()).unwrap();
    (dir, cal)
}

fn opts() -> StackOptions {
    StackOptions {
        states: 5,
        ..StackOptions::default()
    }
}

#[test]
fn depth_png_round_trip() {
    let v: Vec<u16> = [0.0, 0.5, 1.8666, 2.54, 3.2149, 70.0, -1.0, f64::NAN]
        .iter()
        .map(|&d| millidiopters(d))
        .collect();
    assert_eq!(v, [0, 500, 1867, 2540, 3215, 65535, 0, 0]);
    let path = std::env::temp_dir().join(format!("dioptra-depth-rt-{}.png", std::process::id()));
    std::fs::write(&path, png_gray16(4, 2, &v).unwrap()).unwrap();
    let (w, h, d) = read_depth_png(&path).unwrap();
    assert_eq!((w, h), (4, 2));
    for (a, b) in d.iter().zip(&v) {
        assert!((a * 1000.0 - *b as f32).abs() < 0.01, "{a} {b}");
    }
    let _ = std::fs::remove_file(&path);
}

#[test]
fn one_plane_scene_is_best_at_its_plane_and_scores_are_sane() {
    let (dir, cal) = make_dir("onplane", 1, 2.54);
    let r = run_stack(&dir, &cal, 0, &opts()).unwrap();
    assert_eq!(r.states.len(), 5);
    for s in &r.states {
        assert!(s.psnr_db.is_finite() && s.ssim.is_finite(), "{s:?}");
        assert!((-1.0..=1.0).contains(&s.ssim), "{s:?}");
        for c in &s.contrast {
            assert!(c.display.is_finite() && c.reference.is_finite());
        }
    }
    // The middle state is the mid plane (planes 1.87..3.21, margin symmetric).
    let mid = &r.states[2];
    assert!(
        (mid.accommodation_d - 2.54).abs() < 1e-9,
        "{}",
        mid.accommodation_d
    );
    assert!(mid.psnr_db > 60.0, "{mid:?}");
    for s in &r.states {
        assert!(mid.psnr_db >= s.psnr_db, "{} vs {}", mid.psnr_db, s.psnr_db);
    }
    // Near and far layers are empty: skipped at every state.
    assert!(r.skipped_pairs >= 2 * 5, "{}", r.skipped_pairs);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reference_uses_depth_off_plane_content_scores_lower_at_the_plane() {
    let (on, cal) = make_dir("on", 1, 2.54);
    let (off, _) = make_dir("off", 1, 1.54);
    let a = run_stack(&on, &cal, 0, &opts()).unwrap();
    let b = run_stack(&off, &cal, 0, &opts()).unwrap();
    assert!(
        b.states[2].psnr_db < a.states[2].psnr_db - 10.0,
        "{} {}",
        a.states[2].psnr_db,
        b.states[2].psnr_db
    );
    assert!(b.states[2].ssim < a.states[2].ssim);
    assert!((b.median_d - 1.54).abs() < 1e-3);
    let _ = std::fs::remove_dir_all(&on);
    let _ = std::fs::remove_dir_all(&off);
}

#[test]
fn ssim_of_identical_is_one_and_bounded() {
    let a: Vec<f64> = (0..400).map(|i| ((i * 37) % 17) as f64 / 17.0).collect();
    assert!((ssim(&a, &a, 20, 20) - 1.0).abs() < 1e-9);
    let b: Vec<f64> = a.iter().map(|v| 1.0 - v).collect();
    let s = ssim(&a, &b, 20, 20);
    assert!((-1.0..=1.0).contains(&s) && s < 0.0, "{s}");
}
