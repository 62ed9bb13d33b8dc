//! The decomposition fitted through a wave eye (`decompose --eye-model
//! ideal`, issue 26 item 6): its transfer functions are the defocused
//! pupil's OTF, computed here independently (`optics::wave::defocus_otf`
//! at each bin's frequency); each fit is the better one under the eye it
//! was fitted for, scored by `simulate stack`; an aberrated eye's complex K
//! has its adjoint, and its fit is the better one under that eye; what the
//! solvers cannot take is refused in one line. The GPU's passes solve the
//! same problem (real K only).

#[path = "common/mod.rs"]
mod common;

use dioptra::calibration::Calibration;
use dioptra::decompose::problem::{eye_problem, DecomposeOptions, Method, Processor};
use dioptra::decompose::{gpu, solve};
use dioptra::optics::wave::defocus_otf;
use dioptra::sim::wave_grid::WaveEye;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

fn tiny() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.toml")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "dioptra-decompose-wave-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A tent render of the occlusion scene through the tiny calibration.
fn render(name: &str) -> PathBuf {
    let dir = temp(name);
    ok(&dioptra(&[
        "render",
        "--calibration",
        tiny().to_str().unwrap(),
        "--scene",
        "builtin:occlusion",
        "--filter",
        "tent",
        "--out",
        dir.to_str().unwrap(),
    ]));
    dir
}

fn decompose(from: &Path, out: &Path, eye: &[&str]) {
    let mut args = vec![
        "decompose",
        "--from",
        from.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--iterations",
        "200",
        "--quiet",
    ];
    args.extend(eye);
    ok(&dioptra(&args));
}

/// Two fits (name, folder, the `simulate stack` options of the eye each was
/// fitted for), each scored under both eyes: each has the lower error under
/// its own.
fn each_fit_is_best_under_its_eye(a: (&str, &Path, &[&str]), b: (&str, &Path, &[&str])) {
    for (own, other) in [(a, b), (b, a)] {
        let (mine, theirs) = (stack_mse(own.1, own.2), stack_mse(other.1, own.2));
        println!(
            "under the {} eye: {} fit {mine:.3e}, {} fit {theirs:.3e}",
            own.0, own.0, other.0
        );
        assert!(
            mine < theirs,
            "under the {} eye the {} fit {mine} >= the {} fit {theirs}",
            own.0,
            own.0,
            other.0
        );
    }
}

/// The luminance MSE over `simulate stack`'s 5 states (the fit's own:
/// the same range and count) of `dir`, against its reference, through the
/// optics `eye` names (`--optics wave --eye-model typical`, ...).
fn stack_mse(dir: &Path, eye: &[&str]) -> f64 {
    let mut args = vec![
        "simulate",
        "stack",
        "--from",
        dir.to_str().unwrap(),
        "--states",
        "5",
        "--json",
    ];
    args.extend(eye);
    let o = dioptra(&args);
    ok(&o);
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["runs"][0]["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| 10f64.powf(-s["psnr_db"].as_f64().unwrap() / 10.0))
        .sum::<f64>()
        / 5.0
}

/// Each plane's transfer function at each fit state is the ideal eye's OTF
/// at the bin's radial frequency (the sheared-pupil quadrature, not the
/// tables' interpolation), within 2e-5 (the tables' bound is 1e-5, plus
/// f32), in monochromatic light.
#[test]
fn the_fit_blurs_with_the_defocused_pupils_otf() {
    let dir = render("otf");
    let cal = Calibration::load(&tiny()).unwrap();
    let eye = WaveEye::ideal(4.0, 555.0).unwrap();
    let o = DecomposeOptions {
        iterations: 1,
        eye: Some(Arc::new(eye)),
        ..DecomposeOptions::default()
    };
    let p = eye_problem(&dir, &cal, 0, &o).unwrap();
    let op = &p.op;
    let h = op.otf_values();
    let (pw, ph) = (op.plan.pw, op.plan.ph);
    let rad_per_px = op.grid.rad_per_px();
    let mut checked = 0;
    let mut worst = 0.0f64;
    for (s, &a) in op.states_d.iter().enumerate() {
        for (i, &d) in op.planes_d.iter().enumerate() {
            // Bins in the plan's order: column x of the half spectrum, row y.
            for (b, &v) in h[s][i].iter().enumerate().step_by(97) {
                let (x, y) = (b / ph, b % ph);
                let fy = if 2 * y <= ph {
                    y as f64
                } else {
                    y as f64 - ph as f64
                } / ph as f64;
                let f = (x as f64 / pw as f64).hypot(fy);
                let want = defocus_otf(4e-3, 555e-9, d - a, f / rad_per_px);
                worst = worst.max((v.re as f64 - want).abs()).max(v.im.abs() as f64);
                checked += 1;
            }
        }
    }
    println!("{checked} bins, worst |H - OTF| {worst:.2e}");
    assert!(checked > 100, "{checked}");
    assert!(worst < 2e-5, "worst {worst}");
    // Not the disc's: the geometric fit's transfers differ by far more.
    let g = eye_problem(
        &dir,
        &cal,
        0,
        &DecomposeOptions {
            iterations: 1,
            ..Default::default()
        },
    )
    .unwrap()
    .op
    .otf_values();
    let apart = h
        .iter()
        .flatten()
        .flatten()
        .zip(g.iter().flatten().flatten())
        .fold(0.0f32, |m, (a, b)| m.max((a - b).norm()));
    assert!(apart > 0.05, "wave and disc transfers within {apart}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `decompose --optics wave` and `--optics geometric` (the disc) on one render, each
/// scored by `simulate stack` through both optics at the fit's 5 states:
/// each fit has the lower error under the eye it was fitted for. A fit
/// whose transfers or targets were not the wave eye's would not win under
/// it. Both run 200 iterations, near their optimum: at 20 neither is, and
/// the disc's fit then scored 41.9 dB under the wave eye where the wave
/// fit had reached 41.7 (its closed-form start is the poorer one there).
/// The wave fit's `decompose.json` names its eye.
#[test]
fn each_fit_is_best_under_its_own_eye() {
    let dir = render("fits");
    let (wave, disc) = (temp("fit-wave"), temp("fit-disc"));
    decompose(&dir, &wave, &["--optics", "wave"]);
    decompose(&dir, &disc, &["--optics", "geometric"]);
    let report: Value =
        serde_json::from_slice(&std::fs::read(wave.join("decompose.json")).unwrap()).unwrap();
    assert_eq!(report["fit_optics"], "wave", "{report}");
    assert_eq!(report["eye"], "ideal", "{report}");
    let report: Value =
        serde_json::from_slice(&std::fs::read(disc.join("decompose.json")).unwrap()).unwrap();
    assert_eq!(report["fit_optics"], "geometric", "{report}");
    each_fit_is_best_under_its_eye(
        ("wave", &wave, &["--optics", "wave"]),
        ("disc", &disc, &["--optics", "geometric"]),
    );
    for d in [&dir, &wave, &disc] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The typical eye's K is complex (its aberrations have no symmetry), and
/// the operator's adjoint is its adjoint: ⟨A x, y⟩ = ⟨x, Aᵀ y⟩ for random
/// layers x and retinal images y, within 1e-5 relative (f32 transforms;
/// 9.5e-8 here). An adjoint without the conjugate fails it (tried by hand:
/// 5.9e-2 off).
#[test]
fn an_aberrated_eyes_operator_has_its_adjoint() {
    let dir = render("adjoint");
    let cal = Calibration::load(&tiny()).unwrap();
    let eye = WaveEye::new(
        4.0,
        dioptra::optics::eye_model::EyeModel::typical(),
        dioptra::optics::chromatic::Light::monochromatic(555.0).unwrap(),
        555.0,
    )
    .unwrap();
    // The FISTA method's start: the render's own layers, not the closed form.
    let o = DecomposeOptions {
        iterations: 1,
        method: Method::Fista,
        eye: Some(Arc::new(eye)),
        ..DecomposeOptions::default()
    };
    let p = eye_problem(&dir, &cal, 0, &o).unwrap();
    let op = &p.op;
    assert!(op.complex(), "the typical eye's transfers are real");
    let imag = op
        .otf_values()
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f32, |m, h| m.max(h.im.abs()));
    assert!(imag > 1e-3, "largest imaginary part {imag}");
    let mut seed = 7u64;
    let mut rand = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let x: Vec<Vec<Vec<f32>>> = p
        .start
        .iter()
        .map(|l| {
            l.iter()
                .map(|c| c.iter().map(|_| rand()).collect())
                .collect()
        })
        .collect();
    let y: Vec<Vec<Vec<f32>>> = p
        .targets
        .iter()
        .map(|t| {
            t.iter()
                .map(|c| c.iter().map(|_| rand()).collect())
                .collect()
        })
        .collect();
    let dot = |a: &[Vec<Vec<f32>>], b: &[Vec<Vec<f32>>]| -> f64 {
        a.iter()
            .flatten()
            .flatten()
            .zip(b.iter().flatten().flatten())
            .map(|(&u, &v)| u as f64 * v as f64)
            .sum()
    };
    let (ax_y, x_aty) = (dot(&op.forward(&x), &y), dot(&x, &op.adjoint(&y)));
    let rel = (ax_y - x_aty).abs() / ax_y.abs().max(x_aty.abs());
    println!("<Ax, y> {ax_y:.6e}, <x, A^T y> {x_aty:.6e}: {rel:.2e}");
    assert!(rel < 1e-5, "<Ax, y> {ax_y} against <x, A^T y> {x_aty}");
    // The closed form's Hermitian per-bin solve, from the tent's layers:
    // it fits the typical eye better than they do (2.27e-4 to 1.47e-4
    // here; without the conjugate in the normal matrix it gave NaN).
    let cf = dioptra::decompose::closed_form::closed_form(op, &p.targets, &p.start, &p.bounds);
    let mse =
        |l: &Vec<Vec<Vec<f32>>>| dioptra::decompose::mse(&op.forward(l), &p.targets, &op.weights);
    let (before, after) = (mse(&p.start), mse(&cf));
    println!("closed form: MSE {before:.3e} -> {after:.3e}");
    assert!(after < 0.8 * before, "closed form: MSE {before} -> {after}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `decompose --eye-model typical` (the CPU's solvers, complex K) and
/// `--eye-model ideal` on one render, each scored by `simulate stack`
/// through both eyes: each fit has the lower error under the eye it was
/// fitted for, and the closed form alone, its start, already fits the
/// typical eye better than the ideal eye's closed form does.
#[test]
fn an_aberrated_eyes_fit_is_best_under_that_eye() {
    let dir = render("typical");
    let (typ, ideal) = (temp("fit-typical"), temp("fit-ideal"));
    decompose(&dir, &typ, &["--optics", "wave", "--eye-model", "typical"]);
    decompose(&dir, &ideal, &["--optics", "wave", "--eye-model", "ideal"]);
    let report: Value =
        serde_json::from_slice(&std::fs::read(typ.join("decompose.json")).unwrap()).unwrap();
    assert_eq!(report["fit_optics"], "wave", "{report}");
    assert_eq!(report["eye"], "typical", "{report}");
    each_fit_is_best_under_its_eye(
        (
            "typical",
            &typ,
            &["--optics", "wave", "--eye-model", "typical"],
        ),
        (
            "ideal",
            &ideal,
            &["--optics", "wave", "--eye-model", "ideal"],
        ),
    );
    for d in [&dir, &typ, &ideal] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// An eye the solvers cannot take, or a wave eye with the geometric
/// pupil-sampled reference: one line naming the option, a non-zero exit,
/// nothing written, before any work.
#[test]
fn eyes_the_fit_cannot_take_are_refused_in_one_line() {
    let dir = render("bad");
    let out = temp("bad-out");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    for (extra, key) in [
        (
            vec!["--eye-model", "typical", "--on", "gpu"],
            "--eye-model: ",
        ),
        (
            vec!["--optics", "wave", "--reference", "pupil"],
            "--reference pupil: ",
        ),
        (
            vec!["--optics", "geometric", "--polychromatic", "white"],
            "--polychromatic: ",
        ),
        (
            vec!["--pupil-mm", "7", "--eye-model", "typical"],
            "builtin:typical: pupil_mm",
        ),
    ] {
        let mut args = vec!["decompose", "--from", d, "--out", o];
        args.extend(&extra);
        let r = dioptra(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{extra:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "{extra:?}: {err}");
        let line = err.trim_end().strip_prefix("error: ").unwrap_or(&err);
        assert!(line.starts_with(key), "{extra:?}: {line}");
        assert!(!out.exists(), "{extra:?} wrote {o}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--on gpu` with the wave eye: the GPU passes take the operator's tables
/// as they take the disc's, so after the closed form and 6 iterations the
/// layers are the CPU's within 1e-3 of full scale (issue 25's tolerance), on
/// one padding (powers of two), with validation on.
#[test]
fn the_gpu_fits_through_the_same_eye() {
    let (counter, device) = common::setup(true).unwrap();
    let dir = render("gpu");
    let cal = Calibration::load(&tiny()).unwrap();
    let o = DecomposeOptions {
        on: Processor::Gpu,
        eye: Some(Arc::new(WaveEye::ideal(4.0, 555.0).unwrap())),
        ..DecomposeOptions::default()
    };
    let p = eye_problem(&dir, &cal, 0, &o).unwrap();
    let g = gpu::solve(&device, &p.op, &p.targets, &p.start, &p.bounds, true, 6).unwrap();
    // The CPU from the GPU's own start (the closed form, where it chose it).
    assert!(g.history.length > 0.0, "the closed form was not taken");
    let cf = dioptra::decompose::closed_form::closed_form(&p.op, &p.targets, &p.start, &p.bounds);
    let mut start = cf;
    dioptra::decompose::clamp(&mut start, &p.bounds);
    let (x, _) = solve(&p.op, &p.targets, start, &p.bounds, 6, |_, _| {});
    let worst = g
        .layers
        .iter()
        .flatten()
        .flatten()
        .zip(x.iter().flatten().flatten())
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    println!("GPU - CPU after 6 iterations: max {worst:.2e}");
    assert!(worst <= 1e-3, "max difference {worst:.2e}");
    common::assert_no_validation_errors(&counter);
    let _ = std::fs::remove_dir_all(&dir);
}
