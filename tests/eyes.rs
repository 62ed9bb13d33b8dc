//! Eyes (issue 26, items 2 and 3): the chromatic eye's LCA, the V(λ)
//! luminance sum, named eyes and eye files, and the apparent focus under an
//! aberrated eye. Every figure the tests print is in docs/defocus.md.

use dioptra::optics::chromatic::{chromatic_eye_rx, lca_defocus_d, photopic_v, Light};
use dioptra::optics::eye_model::{EyeFileError, EyeModel};
use dioptra::optics::quadrature::GaussLegendre;
use dioptra::optics::wave::{FixedFrequencyOtf, PupilFunction};
use dioptra::optics::zernike::Coefficients;
use dioptra::optics::{DepthFilter, PlaneStack};
use dioptra::sim::otf::{
    apparent_focus_in, cpd_to_cycles_per_radian, search_range, sweep, Eye, ModelEye, Optics,
    SimError, WeightedPlanes,
};
use std::f64::consts::PI;

const PROTOTYPE: [f64; 3] = [3.21, 2.54, 1.87];

fn illustrative_path() -> String {
    format!(
        "{}/tests/data/eyes/illustrative.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn illustrative() -> EyeModel {
    EyeModel::load(std::path::Path::new(&illustrative_path())).unwrap()
}

fn planes(target: f64) -> WeightedPlanes {
    let stack = PlaneStack::new(PROTOTYPE.to_vec()).unwrap();
    WeightedPlanes::filtered(&stack, DepthFilter::Tent, target).unwrap()
}

#[test]
fn lca_matches_the_chromatic_eyes_published_values() {
    for (nm, want) in [(450.0, -1.00), (555.0, -0.17), (700.0, 0.38), (589.0, 0.0)] {
        let got = chromatic_eye_rx(nm);
        assert!(
            (got - want).abs() < 0.01,
            "{nm} nm: {got} D, published {want}"
        );
    }
    // Referenced to 555 nm: blue is 0.83 D myopic, red 0.55 D hyperopic.
    assert!((lca_defocus_d(450.0, 555.0) + 0.83).abs() < 0.01);
    assert!((lca_defocus_d(700.0, 555.0) - 0.55).abs() < 0.01);
}

#[test]
fn lca_is_exactly_zero_at_the_reference() {
    for nm in [400.0, 450.0, 555.0, 589.0, 633.0, 700.0] {
        assert_eq!(lca_defocus_d(nm, nm), 0.0);
    }
    assert_eq!(
        lca_defocus_d(450.0, 600.0),
        chromatic_eye_rx(450.0) - chromatic_eye_rx(600.0)
    );
}

#[test]
fn v_lambda_and_lights() {
    assert_eq!(photopic_v(555.0), 1.0);
    assert_eq!(photopic_v(450.0), 0.038);
    assert_eq!(photopic_v(650.0), 0.107);
    for l in [Light::white(), Light::narrowband_rgb()] {
        let s: f64 = l.samples.iter().map(|s| s.1).sum();
        assert!((s - 1.0).abs() < 1e-12, "{}", l.name);
    }
    // The white's luminance centroid sits near V(λ)'s peak.
    let w = Light::white();
    let centroid: f64 = w.samples.iter().map(|s| s.0 * s.1).sum();
    assert!((centroid - 560.0).abs() < 5.0, "{centroid}");
}

/// The chromatic path with monochromatic light at the reference is today's
/// wave optics, bit for bit: apparent focus, contrast and the sweep.
#[test]
fn a_monochromatic_run_is_unchanged_by_the_chromatic_path() {
    for (pupil, cpd, target, nm) in [
        (3.0, 16.0, 2.2, 555.0),
        (4.0, 2.0, 2.9, 555.0),
        (6.0, 8.0, 2.0, 600.0),
    ] {
        let p = planes(target);
        let (lo, hi) = search_range(&p, target);
        let mut eye = Eye::new(pupil, cpd).with_optics(Optics::Wave);
        eye.wavelength_m = nm * 1e-9;
        let want = apparent_focus_in(&eye, &p, lo, hi).unwrap();
        let light = Light::monochromatic(nm).unwrap();
        let m = ModelEye::new(&eye, &EyeModel::ideal(), &light, nm, &p, lo, hi).unwrap();
        let got = m.apparent_focus_in(&p, lo, hi).unwrap();
        assert_eq!(got, want, "{pupil} mm {cpd} cpd");
        assert_eq!(m.sweep(&p, lo, hi, 41), sweep(&eye, &p, lo, hi, 41));
    }
}

/// The aberrated eye's OTF, precomputed per frequency, equals the pupil
/// function's own 2-D integral at every defocus (both converged).
#[test]
fn fixed_frequency_otf_matches_the_pupil_functions_integral() {
    let model = illustrative();
    for pupil in [3.0, 6.0] {
        let c = model.coefficients_at(pupil).unwrap().unwrap();
        for cpd in [4.0, 16.0] {
            let nu = cpd_to_cycles_per_radian(cpd);
            let p0 = PupilFunction::new(pupil, 555.0, 0.0)
                .unwrap()
                .with_aberrations(&c)
                .unwrap();
            let f = FixedFrequencyOtf::new(&p0, 0.0, nu, 0.3, 2.0).unwrap();
            for dd in [-2.0, -0.7, 0.0, 0.33, 1.5] {
                let p = PupilFunction::new(pupil, 555.0, dd)
                    .unwrap()
                    .with_aberrations(&c)
                    .unwrap();
                let want = p.otf(nu, 0.3).unwrap();
                let got = f.at(dd).unwrap();
                assert!(
                    (got - want).norm() < 1e-9,
                    "{pupil} mm {cpd} cpd {dd} D: {got} vs {want}"
                );
            }
        }
    }
}

/// RMS from the coefficients, √Σc², against the wavefront's variance
/// integrated over the disc (OSA normalisation), at 6 mm and rescaled.
#[test]
fn rms_is_the_root_sum_of_squares() {
    let model = illustrative();
    let rss = (0.03f64.powi(2) + 0.05f64.powi(2) + 0.04f64.powi(2) + 0.1f64.powi(2)).sqrt();
    assert!((model.rms_um() - rss).abs() < 1e-15, "{}", model.rms_um());
    for pupil in [6.0, 4.0, 2.0] {
        let c = model.coefficients_at(pupil).unwrap().unwrap();
        let (var, mean) = disc_moments(&c);
        let rms = (var - mean * mean).sqrt();
        let rss: f64 = c
            .terms
            .iter()
            .filter(|t| t.0.n > 0)
            .map(|t| t.1 * t.1)
            .sum::<f64>()
            .sqrt();
        assert!((rms - rss).abs() < 1e-10, "{pupil} mm: {rms} vs {rss}");
    }
}

/// (mean of W², mean of W) over the unit disc: Gauss–Legendre in ρ and a
/// uniform rule in θ, both exact for these polynomials.
fn disc_moments(c: &Coefficients) -> (f64, f64) {
    let g = GaussLegendre::new(12);
    let nt = 32;
    let (mut s2, mut s1) = (0.0, 0.0);
    for (rho, w) in g.on(0.0, 1.0) {
        for k in 0..nt {
            let th = 2.0 * PI * k as f64 / nt as f64;
            let v = c.wavefront_um(rho, th);
            let wt = w * rho * 2.0 * PI / nt as f64 / PI;
            s2 += wt * v * v;
            s1 += wt * v;
        }
    }
    (s2, s1)
}

#[test]
fn otf_at_zero_is_one_and_finite_for_pupils_1_to_6_mm() {
    let model = illustrative();
    for rho in [0.0, 0.05] {
        for pupil in [1.0, 2.0, 3.0, 4.5, 6.0] {
            let c = model.coefficients_at(pupil).unwrap().unwrap();
            for nm in [450.0, 555.0, 650.0] {
                let p = PupilFunction::new(pupil, nm, 0.0)
                    .unwrap()
                    .with_aberrations(&c)
                    .unwrap();
                let f0 = FixedFrequencyOtf::new(&p, rho, 0.0, 0.0, 3.0).unwrap();
                for dd in [0.0, 1.0, -3.0] {
                    let v = f0.at(dd).unwrap();
                    assert!(
                        (v.re - 1.0).abs() < 1e-12 && v.im.abs() < 1e-12,
                        "{pupil} mm {rho}: {v}"
                    );
                }
                for cpd in [1.0, 8.0, 30.0] {
                    let f =
                        FixedFrequencyOtf::new(&p, rho, cpd_to_cycles_per_radian(cpd), 0.0, 3.0)
                            .unwrap();
                    for dd in [0.0, 0.4, -3.0] {
                        let v = f.at(dd).unwrap();
                        assert!(
                            v.re.is_finite() && v.im.is_finite() && v.norm() <= 1.0 + 1e-12,
                            "{v}"
                        );
                    }
                }
            }
        }
    }
}

fn key_of(e: &EyeFileError) -> &str {
    match e {
        EyeFileError::Key { key, .. } => key,
        other => panic!("not a key error: {other}"),
    }
}

#[test]
fn bad_eye_files_name_the_file_and_key() {
    let good = "name = \"x\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj12 = 0.1\n";
    assert!(EyeModel::from_toml(good, "x.toml").is_ok());
    let cases = [
        (good.replace("pupil_mm", "pupil"), "pupil"),
        (good.replace("0.1", "nan"), "zernike_um.j12"),
        (good.replace("j12", "j999"), "zernike_um.j999"),
        (good.replace("j12", "z12"), "zernike_um.z12"),
        (good.replace("6.0", "-6.0"), "pupil_mm"),
        (good.replace("555.0", "\"green\""), "wavelength_nm"),
        (
            good.replace("[zernike_um]", "stiles_crawford_rho = -0.05\n[zernike_um]"),
            "stiles_crawford_rho",
        ),
    ];
    for (text, key) in &cases {
        let e = EyeModel::from_toml(text, "bad-eye.toml").unwrap_err();
        assert_eq!(key_of(&e), *key, "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("bad-eye.toml: ") && msg.contains(key) && !msg.contains('\n'),
            "{msg}"
        );
    }
    // A pupil larger than the coefficients' pupil: refused where it is used.
    let m = EyeModel::from_toml(good, "x.toml").unwrap();
    assert_eq!(key_of(&m.coefficients_at(7.0).unwrap_err()), "pupil_mm");
    let p = planes(2.2);
    let (lo, hi) = search_range(&p, 2.2);
    let e = ModelEye::new(&Eye::new(7.0, 8.0), &m, &Light::white(), 555.0, &p, lo, hi).unwrap_err();
    match e {
        SimError::EyeFile(e) => assert_eq!(key_of(&e), "pupil_mm"),
        other => panic!("{other}"),
    }
    assert_eq!(EyeModel::resolve("typical").unwrap(), EyeModel::typical());
    assert!(matches!(
        EyeModel::resolve("nonesuch"),
        Err(EyeFileError::UnknownName(_))
    ));
}

/// Apparent focus of the tent grating at `target` under `model` in `light`.
fn focus(model: &EyeModel, light: &Light, pupil: f64, cpd: f64, target: f64) -> (f64, f64) {
    let p = planes(target);
    let (lo, hi) = search_range(&p, target);
    let m = ModelEye::new(&Eye::new(pupil, cpd), model, light, 555.0, &p, lo, hi).unwrap();
    let f = m.apparent_focus_in(&p, lo, hi).unwrap();
    (f.apparent_d, f.peak_contrast)
}

/// The illustrative aberrated eye against the ideal one, the tent grating at
/// 2.2 D: the apparent focus moves (by how much is printed and recorded in
/// docs/defocus.md). On a plane (2.54 D, one plane lit) the aberrated peak
/// cannot beat the diffraction limit (|OTF| ≤ the aberration-free MTF).
#[test]
fn an_aberrated_eye_moves_the_apparent_focus() {
    let mono = Light::monochromatic(555.0).unwrap();
    let ab = illustrative();
    for (pupil, cpd, at_least) in [(3.0, 8.0, 0.005), (6.0, 8.0, 0.05)] {
        let (di, ci) = focus(&EyeModel::ideal(), &mono, pupil, cpd, 2.2);
        let (da, ca) = focus(&ab, &mono, pupil, cpd, 2.2);
        let (dw, cw) = focus(&ab, &Light::white(), pupil, cpd, 2.2);
        let (dr, cr) = focus(&ab, &Light::narrowband_rgb(), pupil, cpd, 2.2);
        println!(
            "{pupil} mm {cpd} cpd: ideal {di:.4} D ({ci:.4}), illustrative {da:.4} D ({ca:.4}), \
             in white {dw:.4} D ({cw:.4}), in rgb {dr:.4} D ({cr:.4})"
        );
        assert!((da - di).abs() > at_least, "{pupil} mm: {da} vs {di}");
        let (_, c_ideal) = focus(&EyeModel::ideal(), &mono, pupil, cpd, 2.54);
        let (_, c_ab) = focus(&ab, &mono, pupil, cpd, 2.54);
        assert!(c_ab < c_ideal, "{pupil} mm on a plane: {c_ab} vs {c_ideal}");
    }
}

fn cli(args: &[&str]) -> std::process::Output {
    let mut all = vec![
        "simulate",
        "atf",
        "--planes",
        "3.21,2.54,1.87",
        "--target-d",
        "2.2",
    ];
    all.extend_from_slice(args);
    std::process::Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(&all)
        .output()
        .unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut a = args.to_vec();
    a.push("--json");
    let o = cli(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn one_line_error(args: &[&str], wants: &str) {
    let o = cli(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.lines().count() == 1 && err.contains(wants),
        "{args:?}: {err}"
    );
}

#[test]
fn simulate_atf_eyes_and_light() {
    // The ideal eye is --optics wave and the default; the disc is asked
    // for (--optics geometric, --eye geometric, or --diffraction, its
    // approximation of diffraction). 1.955 D against the disc's 1.831 here
    // (3 mm, 16 cpd), so a default left on the disc fails.
    let base = ["--pupil-mm", "3", "--cpd", "16"];
    let wave = json(&[&base[..], &["--optics", "wave"]].concat());
    let ideal = json(&[&base[..], &["--eye", "ideal"]].concat());
    let default = json(&base);
    assert_eq!(wave["apparent_d"], ideal["apparent_d"]);
    assert_eq!(wave["peak_contrast"], ideal["peak_contrast"]);
    assert_eq!(default["apparent_d"], wave["apparent_d"]);
    assert!(default["effects"][0].as_str().unwrap().contains("wave"));
    let geo = json(&[&base[..], &["--optics", "geometric"]].concat());
    let geo2 = json(&[&base[..], &["--eye", "geometric"]].concat());
    assert_eq!(geo["apparent_d"], geo2["apparent_d"]);
    assert_ne!(geo["apparent_d"], wave["apparent_d"]);
    assert!(geo["effects"][0].as_str().unwrap().contains("geometric"));
    let diffraction = json(&[&base[..], &["--diffraction"]].concat());
    assert!(diffraction["effects"][0]
        .as_str()
        .unwrap()
        .contains("geometric"));
    // Monochromatic by default, LCA only when asked; each run says which.
    let eye = illustrative_path();
    let mono = json(&[&base[..], &["--eye", &eye]].concat());
    let poly = json(&[&base[..], &["--eye", &eye, "--polychromatic", "white"]].concat());
    let fx = |v: &serde_json::Value| v["effects"].to_string();
    assert!(
        fx(&mono).contains("no LCA") && fx(&mono).contains("aberrations"),
        "{}",
        fx(&mono)
    );
    assert!(
        fx(&poly).contains("LCA (Thibos 1992") && !fx(&poly).contains("no LCA"),
        "{}",
        fx(&poly)
    );
    assert_ne!(mono["apparent_d"], poly["apparent_d"]);
    // Errors: one line, naming what is wrong.
    one_line_error(
        &["--pupil-mm", "7", "--cpd", "8", "--eye", "typical"],
        "builtin:typical: pupil_mm",
    );
    one_line_error(&[&base[..], &["--eye", "nonesuch"]].concat(), "nonesuch");
    one_line_error(
        &["--pupil-mm", "7", "--cpd", "8", "--eye", &eye],
        "illustrative.toml: pupil_mm",
    );
    one_line_error(
        &[
            &base[..],
            &[
                "--eye",
                "ideal",
                "--polychromatic",
                "white",
                "--wavelength-nm",
                "600",
            ],
        ]
        .concat(),
        "--wavelength-nm",
    );
    one_line_error(
        &[
            &base[..],
            &["--optics", "geometric", "--polychromatic", "white"],
        ]
        .concat(),
        "--polychromatic",
    );
    one_line_error(
        &[
            &base[..],
            &["--eye", "ideal", "--polychromatic", "sunlight"],
        ]
        .concat(),
        "sunlight",
    );
    one_line_error(
        &[&base[..], &["--eye", "ideal", "--optics", "geometric"]].concat(),
        "--eye ideal",
    );
}

/// An independent OTF: the sheared pupils' overlap integral by the midpoint
/// rule on an n × n grid, W = ΔD r²/2 + the Zernike terms, amplitude
/// √(10^(−ρ r²)) (r in mm), normalised by Σ A² on the same grid.
fn brute_otf(
    c: &Coefficients,
    pupil_mm: f64,
    nm: f64,
    dd: f64,
    nu: f64,
    rho: f64,
    n: usize,
) -> (f64, f64) {
    let r_m = 0.5e-3 * pupil_mm;
    let r_mm = 0.5 * pupil_mm;
    let lambda = nm * 1e-9;
    let k = 2.0 * PI / lambda;
    // Half the shear λν, in units of R.
    let sigma = lambda * nu / (2.0 * r_m);
    let w = |x: f64, y: f64| {
        let r2 = x * x + y * y;
        0.5 * dd * r_m * r_m * r2 + 1e-6 * c.wavefront_um(r2.sqrt().min(1.0), y.atan2(x))
    };
    let a = |x: f64, y: f64| 10f64.powf(-0.5 * rho * r_mm * r_mm * (x * x + y * y));
    let h = 2.0 / n as f64;
    let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let x = -1.0 + (i as f64 + 0.5) * h;
        for j in 0..n {
            let y = -1.0 + (j as f64 + 0.5) * h;
            if x * x + y * y <= 1.0 {
                norm += a(x, y).powi(2);
            }
            let (xp, xm) = (x + sigma, x - sigma);
            if xp * xp + y * y <= 1.0 && xm * xm + y * y <= 1.0 {
                let amp = a(xp, y) * a(xm, y);
                let ph = k * (w(xp, y) - w(xm, y));
                re += amp * ph.cos();
                im += amp * ph.sin();
            }
        }
    }
    (re / norm, im / norm)
}

/// The aberrated, apodised OTF against the brute-force grid integral.
#[test]
fn aberrated_and_apodised_otf_against_a_grid_integral() {
    let model = illustrative();
    let pupil = 4.0;
    let c = model.coefficients_at(pupil).unwrap().unwrap();
    let p = PupilFunction::new(pupil, 555.0, 0.0)
        .unwrap()
        .with_aberrations(&c)
        .unwrap();
    for rho in [0.0, 0.05, 0.12] {
        for (cpd, dd) in [(4.0, 0.3), (12.0, -0.4), (20.0, 0.0)] {
            let nu = cpd_to_cycles_per_radian(cpd);
            let got = FixedFrequencyOtf::new(&p, rho, nu, 0.0, 1.0)
                .unwrap()
                .at(dd)
                .unwrap();
            let (re, im) = brute_otf(&c, pupil, 555.0, dd, nu, rho, 500);
            let err = (got.re - re).hypot(got.im - im);
            println!("rho {rho} {cpd} cpd {dd} D: {got:.5} vs grid {re:.5}{im:+.5}i ({err:.1e})");
            assert!(err < 2e-4, "rho {rho} {cpd} cpd {dd} D: {got} vs {re} {im}");
        }
    }
}
