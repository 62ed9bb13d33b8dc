//! `dioptra simulate atf-curves` as a user runs it: its points are
//! `simulate atf`'s for the same rule, pupil, frequency and distance, the
//! box rule's are its nearest plane (the contrast of one plane peaks at zero
//! defocus), the tent's follow the simulated distance at 2 cpd and a 3 mm
//! pupil, its summary is the CSV's errors recomputed here, and bad input is
//! one line with nothing written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("dioptra-atf-curves-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

const PLANES: [f64; 3] = [3.21, 2.54, 1.87];

/// curves.csv's rows: (filter, pupil, cpd, simulated, apparent, real object).
type Row = (String, f64, f64, f64, f64, f64);

fn rows(dir: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(dir.join("curves.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("filter,pupil_mm,cpd,simulated_d,apparent_d,real_object_d")
    );
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let n = |i: usize| c[i].parse::<f64>().unwrap();
            (c[0].to_string(), n(1), n(2), n(3), n(4), n(5))
        })
        .collect()
}

#[test]
fn curves_are_simulate_atfs_points_and_the_rules_known_shapes() {
    let out = scratch("ok");
    let o = dioptra(&[
        "simulate",
        "atf-curves",
        "--planes",
        "1.87,3.21,2.54",
        "--filters",
        "tent,box",
        "--cpds",
        "2,8",
        "--pupils-mm",
        "3,6",
        "--optics",
        "wave",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = rows(&out);
    assert_eq!(r.len(), 2 * 2 * 2 * 121);
    assert!(r.iter().all(|x| x.4.is_finite()));
    // The ideal eye in one wavelength is symmetric in defocus: it focuses a
    // real object where it is.
    assert!(r.iter().all(|x| x.5 == x.3), "real object moved");
    // Three points, by hand, as `simulate atf` gives them.
    for &(filter, pupil, cpd, k) in &[
        ("tent", 3.0, 2.0, 40usize),
        ("tent", 6.0, 8.0, 77),
        ("box", 6.0, 8.0, 60),
    ] {
        let row = r
            .iter()
            .filter(|x| x.0 == filter && x.1 == pupil && x.2 == cpd)
            .nth(k)
            .unwrap();
        let by_hand = dioptra(&[
            "simulate",
            "atf",
            "--planes",
            "1.87,3.21,2.54",
            "--filter",
            filter,
            "--pupil-mm",
            &pupil.to_string(),
            "--cpd",
            &cpd.to_string(),
            "--target-d",
            &format!("{:.6}", row.3),
            "--optics",
            "wave",
            "--json",
        ]);
        assert!(
            by_hand.status.success(),
            "{}",
            String::from_utf8_lossy(&by_hand.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&by_hand.stdout).unwrap();
        let a = v["apparent_d"].as_f64().unwrap();
        // The CSV keeps 6 decimals of the distance.
        assert!((a - row.4).abs() < 1e-5, "{row:?}: simulate atf says {a}");
    }
    // Box: all the light on the nearest plane, whose contrast peaks at zero
    // defocus. (Away from the midpoints between planes, where it switches.)
    for x in r.iter().filter(|x| x.0 == "box") {
        let nearest = PLANES
            .iter()
            .copied()
            .min_by(|a, b| (a - x.3).abs().total_cmp(&(b - x.3).abs()))
            .unwrap();
        let to_switch = PLANES
            .windows(2)
            .map(|w| ((w[0] + w[1]) / 2.0 - x.3).abs())
            .fold(f64::INFINITY, f64::min);
        if to_switch > 0.01 {
            assert!(
                (x.4 - nearest).abs() < 2e-3,
                "{x:?}: nearest plane {nearest}"
            );
        }
    }
    // Tent at 2 cpd, 3 mm: the linear rule puts the focus where it should
    // be (within 0.01 D between the planes).
    for x in r
        .iter()
        .filter(|x| x.0 == "tent" && x.1 == 3.0 && x.2 == 2.0)
    {
        if (1.87..=3.21).contains(&x.3) {
            assert!((x.4 - x.3).abs() < 0.01, "{x:?}");
        }
    }
    // The summary's errors, recomputed from the CSV.
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["optics"], "wave");
    let errors = s["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 8);
    for e in errors {
        let (f, p, c) = (
            e["filter"].as_str().unwrap(),
            e["pupil_mm"].as_f64().unwrap(),
            e["cpd"].as_f64().unwrap(),
        );
        let d: Vec<f64> = r
            .iter()
            .filter(|x| {
                x.0 == f && x.1 == p && x.2 == c && x.3 >= 1.87 - 1e-6 && x.3 <= 3.21 + 1e-6
            })
            .map(|x| (x.4 - x.5).abs())
            .collect();
        let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        let worst = d.iter().cloned().fold(0.0, f64::max);
        // The CSV's 6 decimals.
        assert!(
            (rms - e["rms_error_d"].as_f64().unwrap()).abs() < 1e-5,
            "{e}: {rms}"
        );
        assert!(
            (worst - e["worst_error_d"].as_f64().unwrap()).abs() < 1e-5,
            "{e}: {worst}"
        );
    }
    let png = image::open(out.join("curves.png")).unwrap();
    assert!(png.width() > 500 && png.height() > 500);
    let _ = std::fs::remove_dir_all(&out);
}

/// The typical eye focuses a real object away from where it is (its
/// spherical aberration), and the curves say where: each point's reference is
/// `simulate atf --eye typical`'s `real_object_d`, and the summary's errors
/// are against it.
#[test]
fn the_typical_eyes_curves_are_judged_against_its_own_focus() {
    let out = scratch("typical");
    let o = dioptra(&[
        "simulate",
        "atf-curves",
        "--planes",
        "3.21,2.54,1.87",
        "--filters",
        "tent",
        "--cpds",
        "16",
        "--pupils-mm",
        "3",
        "--eye",
        "typical",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = rows(&out);
    assert_eq!(r.len(), 121);
    let moved = r.iter().map(|x| (x.5 - x.3).abs()).fold(0.0, f64::max);
    assert!(
        moved > 0.05,
        "the real object's focus moved at most {moved} D"
    );
    for k in [20usize, 60, 100] {
        let x = &r[k];
        let o = dioptra(&[
            "simulate",
            "atf",
            "--planes",
            "3.21,2.54,1.87",
            "--filter",
            "tent",
            "--pupil-mm",
            "3",
            "--cpd",
            "16",
            "--eye",
            "typical",
            "--target-d",
            &format!("{}", x.3),
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let real = v["real_object_d"].as_f64().unwrap();
        let apparent = v["apparent_d"].as_f64().unwrap();
        // The CSV's 6 decimals (and its simulated distance's).
        assert!((real - x.5).abs() < 2e-5, "{x:?} vs {real}");
        assert!((apparent - x.4).abs() < 2e-5, "{x:?} vs {apparent}");
    }
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["eye"], "typical");
    assert_eq!(s["errors_against"], "real object");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_is_one_line_and_writes_nothing() {
    for (args, key) in [
        (vec!["--planes", "3.21,1.87", "--cpds", "0"], "--cpds"),
        (
            vec!["--planes", "3.21,1.87", "--pupils-mm", "12"],
            "--pupils-mm",
        ),
        (
            vec!["--planes", "3.21,1.87", "--eye", "no-such-eye"],
            "--eye \"no-such-eye\"",
        ),
        (vec!["--planes", "3.21,3.21"], "--planes"),
    ] {
        let out = scratch("bad");
        let mut all = vec!["simulate", "atf-curves"];
        all.extend(&args);
        all.extend(["--out", out.to_str().unwrap()]);
        let o = dioptra(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(key), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}
