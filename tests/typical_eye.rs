//! The built-in `typical` eye (issue 26, item 2): the Indiana Aberration
//! Study's mean higher-order aberrations over 6 mm, held to the study's own
//! data file (`tests/data/eyes/ias-means.csv`, written by `tools/ias-means.py`)
//! and to the means the study fitted independently over smaller pupils.

use dioptra::optics::chromatic::Light;
use dioptra::optics::eye_model::EyeModel;
use dioptra::optics::typical_eye::{TYPICAL_6MM_UM, TYPICAL_PUPIL_MM};
use dioptra::sim::otf::{Eye, ModelEye, WeightedPlanes};
use std::collections::BTreeMap;

/// One pupil's rows of the data file: j -> (mean µm, SD µm, eyes).
fn ias(pupil_mm: f64) -> BTreeMap<usize, (f64, f64, f64)> {
    let path = format!(
        "{}/tests/data/eyes/ias-means.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out = BTreeMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        if f[0] == pupil_mm {
            out.insert(f[1] as usize, (f[2], f[3], f[4]));
        }
    }
    assert!(!out.is_empty(), "{path}: no rows at {pupil_mm} mm");
    out
}

fn by_j(model: &EyeModel, pupil_mm: f64) -> BTreeMap<usize, f64> {
    model
        .coefficients_at(pupil_mm)
        .unwrap()
        .unwrap()
        .terms
        .iter()
        .map(|&(mode, c)| (mode.osa(), c))
        .collect()
}

#[test]
fn the_built_in_eye_is_the_studys_6_mm_means_from_order_3() {
    let data = ias(6.0);
    assert_eq!(data.len(), 36);
    assert_eq!(TYPICAL_PUPIL_MM, 6.0);
    let eye = EyeModel::resolve("typical").unwrap();
    assert_eq!(eye.name, "typical");
    let built = by_j(&eye, 6.0);
    // j = 0..5 (piston, tilt, defocus, astigmatism) left out, the rest as
    // the file has them, digit for digit.
    assert_eq!(
        built.keys().copied().collect::<Vec<_>>(),
        (6..=35).collect::<Vec<_>>()
    );
    for (j, c) in &built {
        assert_eq!(*c, data[j].0, "j{j}");
    }
    assert_eq!(TYPICAL_6MM_UM.len(), 30);
    // Spherical aberration is the one mean far from zero (Thibos et al.
    // 2002): over 3 standard errors of the mean from 0; no other term is.
    for (j, &(mean, sd, eyes)) in data.iter().filter(|(j, _)| **j >= 6) {
        let z = mean / (sd / eyes.sqrt());
        assert_eq!(z.abs() > 3.0, *j == 12 || z.abs() > 3.0, "j{j}");
        if *j == 12 {
            assert!(z > 10.0, "SA {mean} um, z {z}");
        }
    }
}

/// The 6 mm means rescaled (`Coefficients::rescaled`, the exact projection)
/// to 4.5 and 3 mm against the means the study fitted over those pupils,
/// from the same eyes: every higher-order coefficient within 3 standard
/// errors of the mean (SD / √200) at that pupil. A rescaling with the wrong
/// power of the pupil ratio, or a misread index order, misses by far more.
#[test]
fn rescaled_to_smaller_pupils_it_agrees_with_the_means_fitted_there() {
    let eye = EyeModel::typical();
    for (pupil, sa_within) in [(4.5, 0.02), (3.0, 0.15)] {
        let data = ias(pupil);
        let got = by_j(&eye, pupil);
        let mut worst: f64 = 0.0;
        for (j, &(mean, sd, eyes)) in data.iter().filter(|(j, _)| **j >= 6) {
            let c = got.get(j).copied().unwrap_or(0.0);
            let z = (c - mean) / (sd / eyes.sqrt());
            worst = worst.max(z.abs());
            assert!(
                z.abs() < 3.0,
                "{pupil} mm j{j}: rescaled {c} um, fitted {mean} um (z {z:.2})"
            );
        }
        let (sa, _, _) = data[&12];
        let rel = (got[&12] - sa).abs() / sa;
        println!(
            "{pupil} mm: worst |z| {worst:.2}; SA rescaled {:.5} vs fitted {sa:.5} um",
            got[&12]
        );
        assert!(rel < sa_within, "{pupil} mm SA: {} vs {sa}", got[&12]);
    }
    // Larger than measured: refused, naming the key.
    let e = eye.coefficients_at(7.0).unwrap_err();
    assert!(e.to_string().contains("builtin:typical: pupil_mm"), "{e}");
}

/// No aberration can lift |OTF| above the aberration-free OTF of the same
/// pupil (Goodman, Introduction to Fourier Optics, §6.4: the Schwarz
/// inequality on the autocorrelation). The typical eye, at its best
/// accommodation for each frequency, stays under the ideal eye in focus, and
/// falls further under it as the pupil opens (its aberrations, spherical
/// above all, grow as a power of the pupil).
#[test]
fn the_typical_eye_is_bounded_by_the_ideal_one() {
    let mono = Light::monochromatic(555.0).unwrap();
    let plane = WeightedPlanes {
        diopters: vec![2.0],
        weights: vec![1.0],
    };
    let (lo, hi) = (1.0, 3.0);
    let ratio = |pupil: f64, cpd: f64| {
        let eye = Eye::new(pupil, cpd);
        let ideal = ModelEye::new(&eye, &EyeModel::ideal(), &mono, 555.0, &plane, lo, hi).unwrap();
        let typical =
            ModelEye::new(&eye, &EyeModel::typical(), &mono, 555.0, &plane, lo, hi).unwrap();
        let best = typical.apparent_focus_in(&plane, lo, hi).unwrap();
        let bound = ideal.response(&plane, 2.0).contrast;
        println!(
            "{pupil} mm {cpd} cpd: typical peak {:.4} at {:.4} D, ideal {bound:.4} (ratio {:.3})",
            best.peak_contrast,
            best.apparent_d,
            best.peak_contrast / bound
        );
        assert!(best.apparent_d.is_finite() && best.peak_contrast.is_finite());
        assert!(
            best.peak_contrast <= bound * (1.0 + 1e-9),
            "{pupil} mm {cpd} cpd"
        );
        best.peak_contrast / bound
    };
    for cpd in [4.0, 30.0] {
        assert!(ratio(6.0, cpd) < 1.0);
    }
    let by_pupil: Vec<f64> = [2.0, 3.0, 4.5, 6.0]
        .iter()
        .map(|&p| ratio(p, 16.0))
        .collect();
    assert!(
        by_pupil.windows(2).all(|w| w[1] < w[0]),
        "16 cpd, 2 to 6 mm: {by_pupil:?}"
    );
}

/// The reference an apparent focus is judged against: where the same eye
/// focuses a real object. A pure Z(2,0) term c20 is a defocus ΔD =
/// 4√3·c20/r² (tests/wave_optics.rs), so an eye made of it alone focuses
/// every real object ΔD off, at any pupil (the term rescales with the pupil
/// but stays the same ΔD), and a rule's error against that reference is the
/// ideal eye's error against the true distance.
#[test]
fn the_real_object_reference_absorbs_a_pure_defocus() {
    use dioptra::optics::{DepthFilter, PlaneStack};
    use dioptra::sim::atf_curves::analytic_apparent_d;
    use dioptra::sim::eye_optics::EyeOptics;
    use dioptra::sim::wave_grid::WaveEye;
    let dd = 0.15;
    let c20 = dd * 9.0 / (4.0 * 3f64.sqrt());
    let text = format!(
        "name = \"defocused\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj4 = {c20}\n"
    );
    let defocused = EyeModel::from_toml(&text, "defocused.toml").unwrap();
    let mono = Light::monochromatic(555.0).unwrap();
    let stack = PlaneStack::new(vec![3.21, 2.54, 1.87]).unwrap();
    for pupil in [3.0, 6.0] {
        let wave = |m: &EyeModel| {
            EyeOptics::Wave(Box::new(
                WaveEye::new(pupil, m.clone(), mono.clone(), 555.0).unwrap(),
            ))
        };
        let (ideal, shifted) = (wave(&EyeModel::ideal()), wave(&defocused));
        assert!(ideal.is_symmetric() && !shifted.is_symmetric());
        assert!(!wave(&EyeModel::typical()).is_symmetric());
        for (cpd, target) in [(4.0, 2.2), (12.0, 2.9), (8.0, 2.54)] {
            assert_eq!(ideal.real_object_d(pupil, cpd, target).unwrap(), target);
            let real = shifted.real_object_d(pupil, cpd, target).unwrap();
            assert!(
                (real - (target + dd)).abs() < 1e-4,
                "{pupil} mm {cpd} cpd: {real}"
            );
            let e_ideal =
                analytic_apparent_d(&stack, DepthFilter::Tent, pupil, cpd, target, &ideal).unwrap()
                    - target;
            let e_shifted =
                analytic_apparent_d(&stack, DepthFilter::Tent, pupil, cpd, target, &shifted)
                    .unwrap()
                    - real;
            assert!(
                (e_ideal - e_shifted).abs() < 2e-4,
                "{pupil} mm {cpd} cpd at {target} D: {e_ideal} vs {e_shifted}"
            );
        }
    }
}

/// The study's ATF error (`study::atf::analytic_worst`, which builds an
/// asymmetric eye once for all depths) under the typical eye is
/// `simulate atf --eye typical`'s |apparent − real_object_d| (one eye per
/// call), to the search's precision. (The study itself under the typical eye
/// is not run here: its focal stacks' exact aberrated tables take minutes
/// even on a small grid, BENCHMARKS.md "The typical eye".)
#[test]
fn the_studys_atf_error_under_the_typical_eye_is_simulate_atfs() {
    use dioptra::optics::{DepthFilter, PlaneStack};
    use dioptra::sim::eye_optics::EyeOptics;
    use dioptra::sim::wave_grid::WaveEye;
    use dioptra::study::atf::analytic_worst;
    let mono = Light::monochromatic(555.0).unwrap();
    let eye = EyeOptics::Wave(Box::new(
        WaveEye::new(4.0, EyeModel::typical(), mono, 555.0).unwrap(),
    ));
    let stack = PlaneStack::new(vec![3.21, 2.54, 1.87]).unwrap();
    let depths = [1.9, 2.2, 2.8, 3.1];
    let (worst, at) = analytic_worst(&stack, DepthFilter::Tent, 4.0, 8.0, &depths, &eye).unwrap();
    let by_hand = |d: f64| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_dioptra"))
            .args([
                "simulate",
                "atf",
                "--planes",
                "3.21,2.54,1.87",
                "--filter",
                "tent",
                "--cpd",
                "8",
                "--pupil-mm",
                "4",
                "--eye",
                "typical",
                "--json",
                "--target-d",
            ])
            .arg(format!("{d}"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let real = v["real_object_d"].as_f64().unwrap();
        assert!(
            (real - d).abs() > 1e-3,
            "the typical eye focused {d} D at {real} D"
        );
        v["apparent_d"].as_f64().unwrap() - real
    };
    let errors: Vec<f64> = depths.iter().map(|&d| by_hand(d)).collect();
    let k = (0..depths.len())
        .max_by(|&a, &b| errors[a].abs().total_cmp(&errors[b].abs()))
        .unwrap();
    assert_eq!(at, depths[k]);
    assert!(
        (worst - errors[k]).abs() < 1e-6,
        "study {worst} D, simulate atf {} D",
        errors[k]
    );
}
