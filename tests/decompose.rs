//! The optimal decomposition (src/decompose/) on hand-made render outputs
//! (tests/data/tiny.toml): a known answer, monotone objective and exact
//! bounds, a surface on a plane, bad input.

use dioptra::calibration::{Calibration, EYE_NAMES};
use dioptra::decompose::operator::Images;
use dioptra::decompose::problem::{
    check, decompose_dir, eye_problem, write_dir, DecomposeError, DecomposeOptions,
};
use dioptra::decompose::solve;
use dioptra::render::headless::{millidiopters, png_gray16};
use dioptra::render::output::png_rgb16;
use dioptra::sim::stack::psnr;
use std::path::{Path, PathBuf};
use std::process::Command;

fn tiny() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.toml")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-decompose-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A render-shaped folder: layer (eye, plane, x, y) -> RGB and depth (D).
fn make_dir(
    name: &str,
    layer: impl Fn(usize, usize, u32, u32) -> [f32; 3],
    depth: impl Fn(usize, usize, u32, u32) -> f64,
    with_depth: bool,
) -> (PathBuf, Calibration) {
    let dir = temp(name);
    std::fs::create_dir_all(dir.join("layers")).unwrap();
    let cal = Calibration::load(&tiny()).unwrap();
    for eye in 0..2 {
        for (pi, p) in cal.planes.iter().enumerate() {
            let [w, h] = cal.tile(eye, pi).layer_size();
            let mut rgb = Vec::new();
            let mut d = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    rgb.extend(
                        layer(eye, pi, x, y).map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16),
                    );
                    d.push(millidiopters(depth(eye, pi, x, y)));
                }
            }
            let base = format!("{}-{}", EYE_NAMES[eye], p.name);
            std::fs::write(
                dir.join(format!("layers/{base}.png")),
                png_rgb16(w, h, &rgb).unwrap(),
            )
            .unwrap();
            if with_depth {
                std::fs::write(
                    dir.join(format!("layers/{base}-depth.png")),
                    png_gray16(w, h, &d).unwrap(),
                )
                .unwrap();
            }
        }
    }
    let timing = serde_json::json!({"calibration": tiny().display().to_string(), "filter": "tent"});
    std::fs::write(dir.join("timing.json"), timing.to_string()).unwrap();
    (dir, cal)
}

fn check_lum(x: u32, y: u32, size: u32) -> f32 {
    if (x / size + y / size).is_multiple_of(2) {
        0.8
    } else {
        0.1
    }
}

/// A checkerboard at 2.2 D split by the tent between mid (2.54) and far (1.87).
fn tent_scene(name: &str) -> (PathBuf, Calibration) {
    let wmid = ((2.2 - 1.87) / (2.54 - 1.87)) as f32;
    make_dir(
        name,
        |_, p, x, y| {
            let v = check_lum(x, y, 5);
            let w = match p {
                1 => wmid,
                2 => 1.0 - wmid,
                _ => 0.0,
            };
            [v * w, 0.7 * v * w, 0.4 * v * w]
        },
        |_, p, _, _| if p == 0 { 0.0 } else { 2.2 },
        true,
    )
}

fn y_of(img: &[Vec<f32>]) -> Vec<f64> {
    (0..img[0].len())
        .map(|i| 0.2126 * img[0][i] as f64 + 0.7152 * img[1][i] as f64 + 0.0722 * img[2][i] as f64)
        .collect()
}

fn opts(iterations: usize) -> DecomposeOptions {
    DecomposeOptions {
        iterations,
        ..DecomposeOptions::default()
    }
}

/// Targets made from a known non-negative layer set are recovered: the
/// retinal images (luminance) match to >= 50 dB at every fit state.
#[test]
fn known_answer_is_recovered_to_50_db() {
    let (dir, cal) = tent_scene("known");
    let mut p = eye_problem(&dir, &cal, 0, &opts(1)).unwrap();
    // The known set: other content on all three planes, inside the bounds.
    let known: Images = p
        .layer_sizes
        .iter()
        .enumerate()
        .map(|(pi, &[w, h])| {
            (0..3)
                .map(|c| {
                    (0..w * h)
                        .map(|i| {
                            let (x, y) = ((i % w) as u32, (i / w) as u32);
                            0.05 + 0.3
                                * check_lum(x + pi as u32, y, 3 + pi as u32)
                                * (1.0 - 0.2 * c as f32)
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    p.targets = p.op.forward(&known);
    let (x, history) = solve(
        &p.op,
        &p.targets,
        p.start.clone(),
        &p.bounds,
        300,
        |_, _| {},
    );
    let model = p.op.forward(&x);
    for (s, (m, t)) in model.iter().zip(&p.targets).enumerate() {
        let db = psnr(&y_of(m), &y_of(t));
        println!("state {s} ({:.3} D): {db:.1} dB", p.op.states_d[s]);
        assert!(db >= 50.0, "state {s}: {db} dB");
    }
    println!(
        "start {:.2} dB, end {:.2} dB",
        history[0].psnr_db,
        history.last().unwrap().psnr_db
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The objective never increases, and every output pixel is within its
/// plane's bounds, in memory and in the written PNGs.
#[test]
fn objective_never_increases_and_bounds_hold() {
    let (dir, cal) = tent_scene("monotone");
    let o = opts(25);
    let (layers, report) = decompose_dir(&dir, &cal, &o, |_, _| {}).unwrap();
    for e in &report.eyes {
        for w in e.iterations.windows(2) {
            assert!(w[1].mse <= w[0].mse, "{} eye: {:?}", e.eye, w);
        }
        let (a, b) = (&e.iterations[0], e.iterations.last().unwrap());
        assert!(
            b.mse < a.mse,
            "{} eye: no progress {} -> {}",
            e.eye,
            a.mse,
            b.mse
        );
    }
    for (x, _) in &layers {
        for (pi, plane) in x.iter().enumerate() {
            let hi = report.bounds[pi];
            for c in plane {
                assert!(c.iter().all(|&v| (0.0..=hi).contains(&v)), "plane {pi}");
            }
        }
    }
    let out = temp("monotone-out");
    write_dir(&out, &dir, &cal, &layers, &report).unwrap();
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("timing.json")).unwrap()).unwrap();
    assert_eq!(t["filter"], "optimal");
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("decompose.json")).unwrap()).unwrap();
    assert_eq!(j["eyes"][0]["iterations"].as_array().unwrap().len(), 26);
    for eye in 0..2 {
        for p in &cal.planes {
            let base = format!("layers/{}-{}", EYE_NAMES[eye], p.name);
            assert!(out.join(format!("{base}-depth.png")).is_file());
            let img =
                dioptra::sim::eye_stack::read_png_linear(&out.join(format!("{base}.png"))).unwrap();
            assert!(img
                .px
                .iter()
                .all(|q| q.iter().all(|v| (0.0..=1.0).contains(v))));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&out);
}

/// A fronto-parallel surface exactly on the mid plane: the tent already
/// puts it there, the optimum keeps it there.
#[test]
fn a_surface_on_a_plane_stays_on_that_plane() {
    let (dir, cal) = make_dir(
        "onplane",
        |_, p, x, y| {
            if p == 1 {
                [check_lum(x, y, 4); 3]
            } else {
                [0.0; 3]
            }
        },
        |_, p, _, _| if p == 1 { 2.54 } else { 0.0 },
        true,
    );
    let p = eye_problem(&dir, &cal, 0, &opts(1)).unwrap();
    let (x, history) = solve(&p.op, &p.targets, p.start.clone(), &p.bounds, 20, |_, _| {});
    println!(
        "fit {:.1} dB -> {:.1} dB",
        history[0].psnr_db,
        history.last().unwrap().psnr_db
    );
    let mut worst = 0.0f32;
    for (a, b) in x.iter().zip(&p.start) {
        for (ca, cb) in a.iter().zip(b) {
            for (u, v) in ca.iter().zip(cb) {
                worst = worst.max((u - v).abs());
            }
        }
    }
    println!("largest change from the tent: {worst:.2e}");
    assert!(worst < 1e-4, "{worst}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn expect_bad(r: anyhow::Result<()>, want_key: &str) {
    let e = r.expect_err("should fail");
    let d = e
        .downcast_ref::<DecomposeError>()
        .unwrap_or_else(|| panic!("not a DecomposeError: {e:#}"));
    match d {
        DecomposeError::BadOption { key, .. } => assert_eq!(key, want_key),
        DecomposeError::MissingFile { path, .. } => {
            assert!(path.ends_with(want_key), "{path:?} vs {want_key}")
        }
    }
}

#[test]
fn bad_input_is_named() {
    let (dir, cal) = tent_scene("bad");
    let (nodepth, _) = make_dir("nodepth", |_, _, _, _| [0.5; 3], |_, _, _, _| 2.0, false);
    expect_bad(
        check(&nodepth, &cal, &opts(5)),
        "layers/left-near-depth.png",
    );
    let mut o = opts(5);
    o.states = 0;
    expect_bad(check(&dir, &cal, &o), "--states");
    expect_bad(check(&dir, &cal, &opts(0)), "--iterations");
    let mut o = opts(5);
    o.range_d = Some((0.5, 1.0));
    expect_bad(check(&dir, &cal, &o), "--range");
    o.range_d = Some((2.9, 2.2));
    expect_bad(check(&dir, &cal, &o), "--range");
    o.range_d = Some((2.0, 3.0));
    check(&dir, &cal, &o).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&nodepth);
}

fn dioptra(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .output()
        .unwrap()
}

/// The command: one-line errors, exit non-zero, no output folder.
#[test]
fn cli_errors_are_one_line_and_write_nothing() {
    let (dir, _) = tent_scene("cli");
    let (nodepth, _) = make_dir(
        "cli-nodepth",
        |_, _, _, _| [0.5; 3],
        |_, _, _, _| 2.0,
        false,
    );
    let out = temp("cli-out");
    let d = dir.to_str().unwrap();
    let o = out.to_str().unwrap();
    for (args, key) in [
        (vec!["--from", d, "--out", o, "--states", "0"], "--states"),
        (
            vec!["--from", d, "--out", o, "--iterations", "0"],
            "--iterations",
        ),
        (
            vec!["--from", d, "--out", o, "--range", "0.2:0.9"],
            "--range",
        ),
        (vec!["--from", d, "--out", o, "--range", "x"], "--range"),
        (vec!["--from", nodepth.to_str().unwrap(), "--out", o], ""),
    ] {
        let mut a = vec!["decompose"];
        a.extend(args);
        let r = dioptra(&a);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{a:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        let line = err.trim_end().strip_prefix("error: ").unwrap_or(&err);
        if key.is_empty() {
            // The missing depth PNG: word for word the library's error,
            // which bad_input_is_named checks by kind and path.
            let cal = dioptra::sim::eye_stack::render_calibration(&nodepth).unwrap();
            let want = check(&nodepth, &cal, &DecomposeOptions::default()).unwrap_err();
            assert!(
                matches!(want.downcast_ref(), Some(DecomposeError::MissingFile { path, .. })
                    if path.ends_with("layers/left-near-depth.png")),
                "{want}"
            );
            assert_eq!(line, want.to_string());
        } else {
            // An option's error opens with the option (DecomposeError::BadOption).
            assert!(line.starts_with(&format!("{key}: ")), "{err}");
        }
        assert!(!out.exists(), "{a:?} wrote {}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&nodepth);
}

/// `decompose` then `simulate stack` on a scene rendered through the tiny
/// calibration (lavapipe), both scored against the tent render's reference
/// (the decomposed folder keeps it, `reference/`): the luminance MSE over the
/// 5 fit states, which the solver lowers (in RGB), is lower than the tent's,
/// and so is the MSE over the 4 states between them, which the fit never
/// sees (9 evaluated; per-state PSNR and SSIM printed). Not every state gains:
/// where the content sits on a plane the tent is already near exact.
fn optimal_lowers_the_error(scene: &str, name: &str, iterations: usize) {
    let render = temp(&format!("{name}-render"));
    let opt = temp(&format!("{name}-optimal"));
    let r = dioptra(&[
        "render",
        "--calibration",
        tiny().to_str().unwrap(),
        "--scene",
        scene,
        "--filter",
        "tent",
        "--out",
        render.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = dioptra(&[
        "decompose",
        "--from",
        render.to_str().unwrap(),
        "--out",
        opt.to_str().unwrap(),
        "--states",
        "5",
        "--iterations",
        &iterations.to_string(),
        "--quiet",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = dioptra(&[
        "simulate",
        "stack",
        "--from",
        render.to_str().unwrap(),
        "--compare",
        opt.to_str().unwrap(),
        "--states",
        "9",
        "--json",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let runs = v["runs"].as_array().unwrap();
    // The text report: one table with both filters side by side.
    let text = dioptra(&[
        "simulate",
        "stack",
        "--from",
        render.to_str().unwrap(),
        "--compare",
        opt.to_str().unwrap(),
        "--states",
        "9",
    ]);
    let text = String::from_utf8_lossy(&text.stdout).to_string();
    let header = text
        .lines()
        .find(|l| l.contains("PSNR_dB"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        header.contains("tent") && header.contains("optimal"),
        "{header}"
    );
    assert!(text.contains("decomposition:"), "{text}");
    assert_eq!(runs[0]["filter"], "tent");
    assert_eq!(runs[1]["filter"], "optimal");
    let (t, o) = (
        runs[0]["states"].as_array().unwrap(),
        runs[1]["states"].as_array().unwrap(),
    );
    assert_eq!(t.len(), 9);
    let mse = |db: f64| 10f64.powf(-db / 10.0);
    let mut sums = [[0.0f64; 2]; 2];
    for (k, (a, b)) in t.iter().zip(o).enumerate() {
        let (pa, pb) = (
            a["psnr_db"].as_f64().unwrap(),
            b["psnr_db"].as_f64().unwrap(),
        );
        let (sa, sb) = (a["ssim"].as_f64().unwrap(), b["ssim"].as_f64().unwrap());
        let fit = if k % 2 == 0 { "fit" } else { "between" };
        println!(
            "{scene} {:.3} D ({fit}): PSNR tent {pa:.2} optimal {pb:.2} (+{:.2} dB), SSIM {sa:.4} -> {sb:.4}",
            a["accommodation_d"].as_f64().unwrap(),
            pb - pa
        );
        sums[k % 2][0] += mse(pa);
        sums[k % 2][1] += mse(pb);
    }
    for (i, which) in ["fit", "between"].iter().enumerate() {
        assert!(
            sums[i][1] < sums[i][0],
            "{scene}: mean MSE over the {which} states: optimal {} >= tent {}",
            sums[i][1],
            sums[i][0]
        );
    }
    let _ = std::fs::remove_dir_all(&render);
    let _ = std::fs::remove_dir_all(&opt);
}

#[test]
fn optimal_lowers_the_error_on_occlusion() {
    optimal_lowers_the_error("builtin:occlusion", "occlusion", 40);
}

/// A real OBJ model: the Cornell box (tests/data/obj, from main).
#[test]
fn optimal_lowers_the_error_on_the_cornell_box() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/obj/cornell_box.obj");
    assert!(p.is_file(), "{}: missing (merge main)", p.display());
    // At the far end (1.57 D) the tent is already good and the fit gains
    // there only after about 100 iterations (40: -0.1 dB, 150: +0.05 dB).
    optimal_lowers_the_error(p.to_str().unwrap(), "cornell", 150);
}

/// `render --filter optimal`: the decomposed layers go through the present
/// pass: display.png matches the CPU reference of the present pass applied
/// to the written layers (codes within 1: f16 layers on the GPU, 16-bit
/// PNGs here), and differs from the tent's display.
#[test]
fn render_optimal_presents_the_decomposed_layers() {
    use dioptra::render::present_reference::{present, Layers};
    let out = temp("render-optimal");
    let tent = temp("render-tent");
    for (dir, filter) in [(&out, "optimal"), (&tent, "tent")] {
        let r = dioptra(&[
            "render",
            "--calibration",
            tiny().to_str().unwrap(),
            "--scene",
            "builtin:occlusion",
            "--filter",
            filter,
            "--iterations",
            "10",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let cal = Calibration::load(&tiny()).unwrap();
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("timing.json")).unwrap()).unwrap();
    assert_eq!(t["filter"], "optimal");
    assert!(out.join("decompose.json").is_file());
    let planes = cal.planes.len();
    let sizes: Vec<[u32; 2]> = (0..2 * planes)
        .map(|l| cal.tile(l / planes, l % planes).layer_size())
        .collect();
    let extent = [
        sizes.iter().map(|s| s[0]).max().unwrap(),
        sizes.iter().map(|s| s[1]).max().unwrap(),
    ];
    let mut layers = Layers::filled(extent, 2 * planes, [0.0; 4]);
    for (l, s) in sizes.iter().enumerate() {
        let path = out.join(format!(
            "layers/{}-{}.png",
            EYE_NAMES[l / planes],
            cal.planes[l % planes].name
        ));
        let img = dioptra::sim::eye_stack::read_png_linear(&path).unwrap();
        for y in 0..s[1] {
            for x in 0..s[0] {
                let p = img.get(x as usize, y as usize);
                layers.set(l, x, y, [p[0], p[1], p[2], 1.0]);
            }
        }
    }
    let want = present(&cal, &layers);
    let read = |dir: &Path| {
        let img = image::open(dir.join("display.png")).unwrap().to_rgb8();
        img.pixels().map(|p| p.0).collect::<Vec<[u8; 3]>>()
    };
    let (got, tent_display) = (read(&out), read(&tent));
    assert_eq!(got.len(), want.len());
    let mut differ_from_tent = 0;
    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
        for c in 0..3 {
            let d = (a[c] as i32 - b[c] as i32).abs();
            assert!(
                d <= 1,
                "pixel {i} channel {c}: display {} vs reference {}",
                a[c],
                b[c]
            );
        }
        if *a != tent_display[i] {
            differ_from_tent += 1;
        }
    }
    assert!(
        differ_from_tent > 100,
        "{differ_from_tent} pixels differ from the tent's display"
    );
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&tent);
}

fn dot(a: &Images, b: &Images) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y))
        .flat_map(|(x, y)| x.iter().zip(y))
        .map(|(&u, &v)| u as f64 * v as f64)
        .sum()
}

/// Layer `v` (w x h) on grid `g` as the geometry says, written here apart
/// from `sim::resampler`: each grid pixel's ray from the nodal point meets
/// the plane's rectangle (relative to the nodal point) at (u, v) in [0, 1]²,
/// and the layer is sampled there bilinearly, pixel centres at +0.5, clamped
/// at the border; rays off the rectangle get nothing. None where the ray
/// lands within 1e-9 of the rectangle's edge (either side may round it in).
fn bilinear_on_grid(
    cal: &Calibration,
    plane: usize,
    g: &dioptra::sim::eye_stack::AngularGrid,
    layer: &[f32],
    [w, h]: [usize; 2],
) -> Vec<Option<f32>> {
    let r = cal.planes[plane].rect;
    let (right, down) = (r.lower_right - r.lower_left, r.lower_left - r.upper_left);
    let normal = right.cross(down);
    let mut out = Vec::new();
    for j in 0..g.height {
        for i in 0..g.width {
            let rad = g.arcmin_per_px / 60.0 * std::f64::consts::PI / 180.0;
            let (tx, ty) = (
                g.left_rad + (i as f64 + 0.5) * rad,
                g.top_rad - (j as f64 + 0.5) * rad,
            );
            let ray = glam::DVec3::new(tx.tan(), ty.tan(), -1.0);
            let q = ray * (normal.dot(r.upper_left) / normal.dot(ray)) - r.upper_left;
            let (u, v) = (
                q.dot(right) / right.length_squared(),
                q.dot(down) / down.length_squared(),
            );
            let edge = [u, 1.0 - u, v, 1.0 - v].iter().any(|e| e.abs() < 1e-9);
            if edge {
                out.push(None);
                continue;
            }
            if !(0.0..=1.0).contains(&u) || !(0.0..=1.0).contains(&v) {
                out.push(Some(0.0));
                continue;
            }
            let x = (u * w as f64 - 0.5).clamp(0.0, (w - 1) as f64);
            let y = (v * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let at = |x: usize, y: usize| layer[y * w + x] as f64;
            let s = at(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + at(x1, y0) * fx * (1.0 - fy)
                + at(x0, y1) * (1.0 - fx) * fy
                + at(x1, y1) * fx * fy;
            out.push(Some(s as f32));
        }
    }
    out
}

/// The resampler is the geometry's bilinear map (written apart above), and
/// the operator's adjoint is its transpose: <A x, r> = <x, A^T r> for
/// arbitrary x and r.
#[test]
fn resampler_and_adjoint_are_consistent() {
    let (dir, cal) = tent_scene("adjoint");
    let p = eye_problem(&dir, &cal, 0, &opts(1)).unwrap();
    let g = p.op.grid;
    let noise = |n: usize, seed: u64| -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 40) as f32 / (1u64 << 24) as f32
            })
            .collect()
    };
    for (pi, r) in p.op.resamplers.iter().enumerate() {
        let [w, h] = p.layer_sizes[pi];
        let v = noise(w * h, pi as u64 + 1);
        let want = bilinear_on_grid(&cal, pi, &g, &v, [w, h]);
        let (mut on, mut compared) = (0, 0);
        for (a, b) in r.apply(&v).iter().zip(&want) {
            let Some(b) = b else { continue };
            // f32 taps against f64 ones, of values in [0, 1].
            assert!((a - b).abs() < 1e-5, "plane {pi}: {a} vs {b}");
            compared += 1;
            on += (*b != 0.0) as usize;
        }
        // Most of the grid compared, and much of it on the plane.
        assert!(
            compared > want.len() * 9 / 10 && on > compared / 4,
            "{on} of {compared}"
        );
    }
    let x: Images = p
        .layer_sizes
        .iter()
        .enumerate()
        .map(|(i, &[w, h])| {
            (0..3)
                .map(|c| noise(w * h, 10 + 3 * i as u64 + c))
                .collect()
        })
        .collect();
    let r: Images = (0..p.op.states_d.len())
        .map(|s| {
            (0..3)
                .map(|c| noise(g.width * g.height, 100 + 3 * s as u64 + c))
                .collect()
        })
        .collect();
    let (ax, atr) = (p.op.forward(&x), p.op.adjoint(&r));
    let (lhs, rhs) = (dot(&ax, &r), dot(&x, &atr));
    assert!(
        (lhs - rhs).abs() < 1e-5 * lhs.abs(),
        "<Ax, r> {lhs} vs <x, A^T r> {rhs}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
