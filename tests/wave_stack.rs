//! `simulate stack` and `simulate retina` under `--optics wave` (issue 26,
//! items 1 and 4): the wave OTF tables on the frequency engine's grid against
//! the analytic diffraction-limited MTF and the exact radial OTF, the wave
//! stack against the geometric one where geometric optics holds, and bad eye
//! files through the command.

use dioptra::calibration::{Calibration, EYE_NAMES};
use dioptra::optics::chromatic::{lca_defocus_d, Light};
use dioptra::optics::eye_model::EyeModel;
use dioptra::optics::wave::PupilFunction;
use dioptra::render::headless::{millidiopters, png_gray16};
use dioptra::render::output::png_rgb16;
use dioptra::sim::angular_grid::AngularGrid;
use dioptra::sim::frequency::Plan;
use dioptra::sim::stack::{run_stack, run_stack_with, StackOptions, StackReport};
use dioptra::sim::wave_grid::{OtfTables, WaveEye};
use std::path::{Path, PathBuf};

fn tiny() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.toml")
}

/// A render folder of the tiny layout: plane `lit` holds a checkerboard of
/// `square` px, its depth PNG says `depth_d`; the other planes are black.
fn make_dir(name: &str, lit: usize, depth_d: f64, square: u32) -> (PathBuf, Calibration) {
    let dir =
        std::env::temp_dir().join(format!("dioptra-wave-stack-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("layers")).unwrap();
    let cal = Calibration::load(&tiny()).unwrap();
    for (eye, eye_name) in EYE_NAMES.iter().enumerate() {
        for (pi, p) in cal.planes.iter().enumerate() {
            let [w, h] = cal.tile(eye, pi).layer_size();
            let mut rgb = Vec::new();
            let mut depth = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let v = if pi == lit && (x / square + y / square).is_multiple_of(2) {
                        50000u16
                    } else {
                        0
                    };
                    rgb.extend([v, v, v]);
                    depth.push(if pi == lit { millidiopters(depth_d) } else { 0 });
                }
            }
            let base = format!("{eye_name}-{}", p.name);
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

fn both(dir: &Path, cal: &Calibration, o: &StackOptions) -> (StackReport, StackReport) {
    let g = run_stack(dir, cal, 0, o).unwrap();
    let eye = WaveEye::ideal(o.pupil_mm, 555.0).unwrap();
    let w = run_stack_with(dir, cal, 0, o, None, None, Some(&eye)).unwrap();
    (g, w)
}

/// (a) Where geometric optics holds, the wave stack scores as the geometric
/// one. 6 mm pupil, states 0 and 11.21 D (margin 8 D): at 11.21 D the lit
/// plane (2.54 D) and its reference slice (2.2 D) are 8.7-9.0 D out of focus,
/// 70 waves of defocus and a blur 25 px wide, where the wave OTF is the disc's
/// 2J1(b)/b times the diffraction MTF (wave.rs: within 6.7e-4 at the switch,
/// closer beyond) and M >= 0.995 below 1/8 cycle per pixel (the cutoff is
/// 15 cycles per pixel here). What is left is the pixel aperture the
/// geometric transfer has and the wave one has not, sinc(1/32) = 0.998 at
/// the 16 px checkerboard's fundamental. Tolerance 0.1 dB (a 1.2 % change in
/// the RMS error; measured 0.036 dB) and 1e-3 in SSIM (measured 1e-4). The
/// test can fail: at 0 D (2.2-2.5 D of defocus, a 5 px blur, 20 waves) the
/// two differ by 0.5 dB, and in focus (below) by more than 40 dB.
#[test]
fn wave_stack_scores_as_geometric_where_the_geometric_approximation_holds() {
    let (dir, cal) = make_dir("geometric-regime", 1, 2.2, 16);
    let o = StackOptions {
        states: 2,
        pupil_mm: 6.0,
        margin_d: 8.0,
        ..StackOptions::default()
    };
    let (g, w) = both(&dir, &cal, &o);
    assert_eq!(w.optics, "wave");
    assert_eq!(g.optics, "geometric");
    assert_eq!(w.otf_tables, 2 * (3 + w.slices_d.len()));
    let (a, b) = (&g.states[1], &w.states[1]);
    assert!(
        (a.accommodation_d - 11.21).abs() < 1e-9,
        "{}",
        a.accommodation_d
    );
    assert!(
        (a.psnr_db - b.psnr_db).abs() < 0.1 && (a.ssim - b.ssim).abs() < 1e-3,
        "geometric {} dB {}, wave {} dB {}",
        a.psnr_db,
        a.ssim,
        b.psnr_db,
        b.ssim
    );
    // Nearer focus the two part: the comparison above can fail.
    let (a0, b0) = (&g.states[0], &w.states[0]);
    assert!(
        (a0.psnr_db - b0.psnr_db).abs() > 0.3,
        "{} {}",
        a0.psnr_db,
        b0.psnr_db
    );
    let o5 = StackOptions {
        states: 5,
        pupil_mm: 6.0,
        ..StackOptions::default()
    };
    let (g5, w5) = both(&dir, &cal, &o5);
    // 2.54 D: the plane in focus, the slice 0.34 D off, under half a pixel
    // of geometric blur (identical images) but 1.3 waves of defocus.
    let (gp, wp) = (g5.states[2].psnr_db, w5.states[2].psnr_db);
    assert!(gp > 100.0 && wp < 60.0, "{gp} {wp}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The diffraction-limited MTF of a circular pupil, written here apart from
/// src/optics: (2/π)(acos s − s√(1 − s²)), s = ν/ν_c, 0 past the cutoff.
fn mtf(s: f64) -> f64 {
    if s >= 1.0 {
        0.0
    } else {
        (2.0 / std::f64::consts::PI) * (s.acos() - s * (1.0 - s * s).sqrt())
    }
}

fn grid(width: usize, height: usize, arcmin_per_px: f64) -> AngularGrid {
    AngularGrid {
        width,
        height,
        arcmin_per_px,
        left_rad: 0.0,
        top_rad: 0.0,
    }
}

/// Every bin's frequency (cycles per pixel) on `plan`'s half spectrum, in
/// its column-major order: (f_x, f_y), f_y signed by the FFT's wrap.
fn bins(plan: &Plan) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for x in 0..plan.nfx {
        for y in 0..plan.ph {
            let yy = if 2 * y <= plan.ph {
                y as f64
            } else {
                y as f64 - plan.ph as f64
            };
            v.push((x as f64 / plan.pw as f64, yy / plan.ph as f64));
        }
    }
    v
}

/// (b) In focus the wave transfer is the diffraction-limited MTF on every
/// bin of the engine's padded grid, within 1e-4, imaginary part 0: pupils and
/// pixels chosen so that the cutoff falls inside the grid (0.57 and 0.76
/// cycles per pixel), near its corner and far beyond it (15 cycles per pixel,
/// the tiny layout at 4 mm). A wrong frequency scale, a pixel aperture or a
/// defocus left in would fail it (at 0.15 mm the MTF falls from 1 to 0
/// across the grid).
#[test]
fn in_focus_the_wave_transfer_is_the_diffraction_mtf() {
    for (pupil_mm, arcmin, wl) in [
        (0.15, 7.247, 555.0),
        (0.2, 7.247, 555.0),
        (1.0, 1.0, 450.0),
        (4.0, 7.247, 555.0),
    ] {
        let g = grid(155, 73, arcmin);
        let plan = Plan::new(g.width, g.height, 6.0);
        let eye = WaveEye::ideal(pupil_mm, wl).unwrap();
        let t = OtfTables::build(&plan, &g, &eye, &[(2.54, 2.54), (1.87, 2.54)]).unwrap();
        assert_eq!(t.len(), 2);
        let h = t.table(2.54, 2.54);
        let nu_c = pupil_mm * 1e-3 / (wl * 1e-9);
        let rad_per_px = arcmin / 60.0 * std::f64::consts::PI / 180.0;
        let mut worst = 0.0f64;
        for (v, (fx, fy)) in h.iter().zip(bins(&plan)) {
            let want = mtf(fx.hypot(fy) / rad_per_px / nu_c);
            worst = worst.max((v.re as f64 - want).abs()).max(v.im.abs() as f64);
        }
        assert!(worst < 1e-4, "{pupil_mm} mm, {arcmin}': {worst}");
        // Out of focus it is not the MTF (the defocus is in the table).
        let off = t.table(1.87, 2.54);
        let d: f64 = off
            .iter()
            .zip(h)
            .map(|(a, b)| (a.re - b.re).abs() as f64)
            .fold(0.0, f64::max);
        assert!(d > 1e-3 || pupil_mm < 0.5, "{pupil_mm} mm: {d}");
    }
}

/// An eye file's rotationally symmetric aberration (spherical only) on the
/// 2-D path (per bin, FixedFrequencyOtf at the bin's orientation): real,
/// and at every bin the pupil function's own OTF at |f| (within f32).
#[test]
fn an_eye_files_table_is_the_pupil_functions_otf_at_every_bin() {
    let model = EyeModel::from_toml(
        "name = \"sa\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj12 = 0.1\n",
        "sa.toml",
    )
    .unwrap();
    let g = grid(40, 24, 2.0);
    let plan = Plan::new(g.width, g.height, 4.0);
    let light = Light::monochromatic(555.0).unwrap();
    let eye = WaveEye::new(4.0, model.clone(), light, 555.0).unwrap();
    let t = OtfTables::build(&plan, &g, &eye, &[(2.0, 2.5)]).unwrap();
    let c = model.coefficients_at(4.0).unwrap().unwrap();
    let p = PupilFunction::new(4.0, 555.0, -0.5)
        .unwrap()
        .with_aberrations(&c)
        .unwrap();
    let rad_per_px = g.rad_per_px();
    let mut worst = 0.0f64;
    for (v, (fx, fy)) in t.table(2.0, 2.5).iter().zip(bins(&plan)) {
        let want = p.radial_otf(fx.hypot(fy) / rad_per_px).unwrap();
        worst = worst.max((v.re as f64 - want).abs()).max(v.im.abs() as f64);
    }
    assert!(worst < 1e-6, "{worst}");
}

fn dioptra(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap()
}

/// (c) A bad eye file, an unknown eye and a wave eye with the spatial engine
/// through `simulate stack` and `simulate retina`: one line naming the file
/// and key (or the flag), non-zero exit, no output written; a wave run
/// reports its effects and its tables' cost.
#[test]
fn simulate_stack_and_retina_eye_models_and_bad_eye_files() {
    let (dir, _) = make_dir("cli", 1, 2.2, 4);
    let from = dir.to_str().unwrap();
    let bad = dir.join("bad-eye.toml");
    std::fs::write(
        &bad,
        "name = \"bad\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj12 = nan\n",
    )
    .unwrap();
    let small = dir.join("small-eye.toml");
    std::fs::write(
        &small,
        "name = \"small\"\npupil_mm = 3.0\nwavelength_nm = 555.0\n[zernike_um]\nj12 = 0.1\n",
    )
    .unwrap();
    let out = dir.join("out");
    let png = dir.join("retina.png");
    let o = out.to_str().unwrap();
    let p = png.to_str().unwrap();
    let stack = |extra: &[&str]| {
        let mut a = vec![
            "simulate", "stack", "--from", from, "--states", "3", "--out", o,
        ];
        a.extend_from_slice(extra);
        dioptra(&a)
    };
    let retina = |extra: &[&str]| {
        let mut a = vec![
            "simulate",
            "retina",
            "--from",
            from,
            "--eye",
            "left",
            "--accommodation-d",
            "2.54",
            "--out",
            p,
        ];
        a.extend_from_slice(extra);
        dioptra(&a)
    };
    let bad_s = bad.to_str().unwrap();
    let small_s = small.to_str().unwrap();
    for (run, args, wants) in [
        (0, vec!["--eye-model", bad_s], "zernike_um.j12"),
        (1, vec!["--eye-model", bad_s], "zernike_um.j12"),
        (0, vec!["--eye-model", small_s], "pupil_mm"),
        (0, vec!["--eye-model", "nosuch"], "--eye-model \"nosuch\""),
        (1, vec!["--eye-model", "nosuch"], "--eye-model \"nosuch\""),
        (
            0,
            vec!["--optics", "wave", "--engine", "spatial"],
            "frequency engine",
        ),
        (
            1,
            vec!["--optics", "wave", "--diffraction"],
            "--diffraction",
        ),
        (
            0,
            vec!["--eye-model", "ideal", "--optics", "geometric"],
            "--eye-model ideal",
        ),
    ] {
        let r = if run == 0 {
            stack(&args)
        } else {
            retina(&args)
        };
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success() && err.trim_end().lines().count() == 1 && err.contains(wants),
            "{args:?}: {err}"
        );
        if wants == "zernike_um.j12" {
            assert!(err.contains(bad_s), "{err}");
        }
        assert!(!out.exists() && !png.exists(), "{args:?} wrote output");
    }
    // A wave run says what it included and what its tables cost.
    let r = stack(&["--eye-model", "ideal", "--json"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let run = &v["runs"][0];
    assert_eq!(run["optics"], "wave");
    assert!(run["otf_tables"].as_u64().unwrap() >= 3 * 3);
    assert!(run["otf_tables_ms"].as_f64().unwrap() > 0.0);
    let effects = run["effects"].to_string();
    assert!(effects.contains("wave optics, eye ideal") && effects.contains("monochromatic 555 nm"));
    // The default is the ideal wave eye; --engine spatial (ray optics only)
    // makes it the disc, and refuses a wave eye named with it.
    let json_of = |r: std::process::Output| -> serde_json::Value {
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        serde_json::from_slice(&r.stdout).unwrap()
    };
    let default = json_of(stack(&["--json"]));
    assert_eq!(default["runs"][0]["optics"], "wave");
    let psnr = |x: &serde_json::Value| -> Vec<serde_json::Value> {
        let states = x["states"].as_array().unwrap();
        states.iter().map(|s| s["psnr_db"].clone()).collect()
    };
    assert_eq!(
        psnr(&default["runs"][0]),
        psnr(run),
        "the default is not the ideal eye"
    );
    let spatial = json_of(stack(&["--engine", "spatial", "--json"]));
    assert_eq!(spatial["runs"][0]["optics"], "geometric");
    let r = stack(&["--engine", "spatial", "--eye-model", "typical"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success()
            && err.trim_end().lines().count() == 1
            && err.contains("frequency engine"),
        "{err}"
    );
    let r = retina(&["--optics", "wave", "--polychromatic", "rgb"]);
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success() && text.contains("effects: ") && text.contains("LCA"),
        "{text}"
    );
    assert!(text.contains("OTF table(s) built in"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An eye without symmetry (astigmatism, coma, trefoil) in two wavelengths
/// on the 2-D path: every bin of every pair's table is the luminance-weighted
/// sum of the pupil function's own OTF (`PupilFunction::otf`, the direct
/// 2-D quadrature of the overlap, not the chord integrals the tables use) at
/// the bin's frequency and orientation, with each wavelength's LCA added to
/// the pair's defocus, within 2e-6 (f32 tables). A sign slip in the
/// orientation, the LCA, or the factoring of the pairs' phasors (the
/// accommodation's and the plane's apart) fails it: coma and trefoil make
/// the OTF complex and odd in angle.
#[test]
fn an_asymmetric_polychromatic_eyes_tables_are_the_pupil_functions_otf() {
    let model = EyeModel::from_toml(
        "name = \"odd\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj5 = 0.15\nj7 = -0.12\nj9 = 0.08\nj12 = 0.05\n",
        "odd.toml",
    )
    .unwrap();
    let g = grid(24, 14, 2.0);
    let plan = Plan::new(g.width, g.height, 4.0);
    let light = Light {
        name: "two",
        samples: vec![(530.0, 0.6), (620.0, 0.4)],
    };
    let eye = WaveEye::new(4.0, model.clone(), light.clone(), 555.0).unwrap();
    assert!(!eye.real_otf());
    let pairs = [
        (2.54, 2.54),
        (1.87, 2.54),
        (2.2, 2.0),
        (1.87, 3.21),
        (3.21, 1.87),
    ];
    let t = OtfTables::build(&plan, &g, &eye, &pairs).unwrap();
    assert_eq!(t.len(), pairs.len());
    let c = model.coefficients_at(4.0).unwrap().unwrap();
    let rad_per_px = g.rad_per_px();
    let (mut worst, mut largest_im) = (0.0f64, 0.0f64);
    for &(d, a) in &pairs {
        let pupils: Vec<(PupilFunction, f64)> = light
            .samples
            .iter()
            .map(|&(nm, w)| {
                let p = PupilFunction::new(4.0, nm, d + lca_defocus_d(nm, 555.0) - a)
                    .unwrap()
                    .with_aberrations(&c)
                    .unwrap();
                (p, w)
            })
            .collect();
        for (v, (fx, fy)) in t.table(d, a).iter().zip(bins(&plan)) {
            let nu = fx.hypot(fy) / rad_per_px;
            let angle = (-fy).atan2(fx);
            let want = pupils.iter().fold(
                rustfft::num_complex::Complex64::new(0.0, 0.0),
                |s, (p, w)| s + *w * p.otf(nu, angle).unwrap(),
            );
            worst = worst
                .max((v.re as f64 - want.re).abs())
                .max((v.im as f64 - want.im).abs());
            largest_im = largest_im.max(want.im.abs());
        }
    }
    assert!(worst < 2e-6, "{worst}");
    // The comparison has something to catch: the OTF is far from real.
    assert!(largest_im > 0.05, "{largest_im}");
}

/// An eye's tables are kept for the next run asking for the same plan,
/// pixel and pairs (a study's rows on one plane set): the same values,
/// reported as reused; another pixel size, padding or set of pairs is built
/// afresh, and what is reused equals a fresh build bin for bin.
#[test]
fn an_eyes_tables_are_reused_only_for_the_same_grid_and_pairs() {
    let model = EyeModel::from_toml(
        "name = \"odd\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj7 = -0.12\n",
        "odd.toml",
    )
    .unwrap();
    let eye = WaveEye::new(4.0, model, Light::monochromatic(555.0).unwrap(), 555.0).unwrap();
    let g = grid(20, 12, 2.0);
    let plan = Plan::new(g.width, g.height, 4.0);
    let pairs = [(2.54, 2.54), (1.87, 2.54)];
    let (a, reused_a) = eye.tables(&plan, &g, &pairs).unwrap();
    assert!(!reused_a);
    // A clone of the eye (the study's rows hold clones) shares them.
    let (b, reused_b) = eye.clone().tables(&plan, &g, &pairs).unwrap();
    assert!(reused_b && std::sync::Arc::ptr_eq(&a, &b));
    let fresh = OtfTables::build(&plan, &g, &eye, &pairs).unwrap();
    for &(d, acc) in &pairs {
        assert_eq!(b.table(d, acc), fresh.table(d, acc));
    }
    let finer = grid(20, 12, 1.0);
    let wider = Plan::new(g.width + 9, g.height, 4.0);
    let (c, reused_c) = eye.tables(&plan, &finer, &pairs).unwrap();
    let (_, reused_d) = eye.tables(&wider, &g, &pairs).unwrap();
    let (e, reused_e) = eye.tables(&plan, &g, &pairs[..1]).unwrap();
    // A clone given another pupil after the fact builds its own.
    let mut other_pupil = eye.clone();
    other_pupil.pupil_mm = 3.0;
    let (_, reused_f) = other_pupil.tables(&plan, &g, &pairs).unwrap();
    assert!(!reused_c && !reused_d && !reused_e && !reused_f);
    assert_ne!(c.table(1.87, 2.54), a.table(1.87, 2.54));
    assert_eq!(e.len(), 1);
}
