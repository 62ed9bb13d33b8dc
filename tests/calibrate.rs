//! `dioptra calibrate transfer` and `calibrate gains`: synthetic photometer
//! readings from a known power law with a black level and noise give the
//! parameters back; the written table passes `calibration check` and keeps
//! intensity constant through the real pipeline; bad readings are one typed
//! error each and leave every file as it was.

use dioptra::calibration::readings::{read_code_readings, ReadingsProblem};
use dioptra::calibration::transfer_fit::{fit, PowerLaw};
use dioptra::calibration::{Calibration, PROTOTYPE_2004};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A deterministic normal deviate stream (xorshift64*, Box–Muller).
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Readings of `law` at codes 0, 17, ..., 255 (Psychtoolbox-like steps),
/// `repeats` each, with noise of 0.3 % of the reading plus 0.02 (photometer
/// digits and drift).
fn synthetic(law: PowerLaw, repeats: usize, seed: u64) -> Vec<(u32, f64)> {
    let mut n = Noise(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1);
    let mut out = Vec::new();
    for c in (0..=255).step_by(17) {
        for _ in 0..repeats {
            let l = law.luminance(c as f64, 255);
            out.push((c, l + (0.003 * l + 0.02) * n.normal()));
        }
    }
    out
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-calibrate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn write_csv(path: &Path, rows: &[(u32, f64)]) {
    let mut s = String::from("code,luminance\n");
    for (c, l) in rows {
        s.push_str(&format!("{c},{l}\n"));
    }
    std::fs::write(path, s).unwrap();
}

/// Known gamma and black level back within stated tolerances, over 20
/// noise draws and three laws: gamma ± 0.03, black ± 0.06 (cd/m²), white ±
/// 0.5 %. (With 16 codes × 3 readings at this noise the worst of the 60
/// fits was gamma 0.007, black 0.026, white 0.29 % off.)
#[test]
fn power_law_parameters_come_back_from_noisy_readings() {
    let laws = [
        PowerLaw {
            gamma: 2.2,
            black: 0.5,
            white: 180.0,
        },
        PowerLaw {
            gamma: 2.6,
            black: 0.1,
            white: 95.0,
        },
        PowerLaw {
            gamma: 1.8,
            black: 1.5,
            white: 250.0,
        },
    ];
    let mut worst = [0.0f64; 3];
    for law in laws {
        for seed in 0..20 {
            let readings = synthetic(law, 3, seed);
            let f = fit("synthetic", &readings, 255).unwrap();
            let p = f.power_law;
            let e = [
                (p.gamma - law.gamma).abs(),
                (p.black - law.black).abs(),
                (p.white / law.white - 1.0).abs(),
            ];
            for k in 0..3 {
                worst[k] = worst[k].max(e[k]);
            }
            assert!(
                e[0] < 0.03 && e[1] < 0.06 && e[2] < 0.005,
                "{law:?}, seed {seed}: fitted {p:?}"
            );
            // The table: every code, monotone, through the readings' means.
            assert_eq!(f.table.len(), 256);
            assert!(f.table.windows(2).all(|w| w[1] >= w[0]));
            assert_eq!(f.noise_from, "repeated readings");
            for m in &f.codes {
                assert!((f.table[m.code as usize] - m.monotone).abs() < 1e-9);
            }
            assert!(f.table.iter().all(|v| v.is_finite()));
        }
    }
    eprintln!(
        "worst errors: gamma {:.4}, black {:.4}, white {:.4} %",
        worst[0],
        worst[1],
        100.0 * worst[2]
    );
}

/// Without repeats the noise comes from the power law's residuals, and the
/// parameters still come back.
#[test]
fn single_readings_fit_too() {
    let law = PowerLaw {
        gamma: 2.4,
        black: 0.3,
        white: 120.0,
    };
    let f = fit("synthetic", &synthetic(law, 1, 7), 255).unwrap();
    assert_eq!(f.noise_from, "power-law residuals");
    assert!((f.power_law.gamma - 2.4).abs() < 0.05, "{:?}", f.power_law);
}

/// Readings whose means cross within the noise (dark codes close together)
/// are accepted and made monotone; a dip far beyond it is an error naming
/// the code.
#[test]
fn non_monotone_within_noise_is_smoothed_beyond_it_is_an_error() {
    let law = PowerLaw {
        gamma: 2.2,
        black: 0.5,
        white: 180.0,
    };
    let mut r = synthetic(law, 3, 3);
    // Codes 1 and 2: the panel's light there is under the noise.
    r.extend([(1, 0.52), (1, 0.49), (2, 0.47), (2, 0.50)]);
    let f = fit("r.csv", &r, 255).unwrap();
    assert!(f.table.windows(2).all(|w| w[1] >= w[0]));

    let mut bad = synthetic(law, 3, 3);
    for row in bad.iter_mut().filter(|row| row.0 == 136) {
        row.1 *= 0.6; // 40 % low, under code 119: a reading of the wrong patch
    }
    let e = fit("r.csv", &bad, 255).unwrap_err();
    assert_eq!(
        (e.kind, e.key.as_str()),
        (ReadingsProblem::NonMonotone, "code 136"),
        "{e}"
    );
}

#[test]
fn too_few_readings_and_missing_ends_are_errors() {
    let law = PowerLaw {
        gamma: 2.2,
        black: 0.5,
        white: 180.0,
    };
    let four: Vec<(u32, f64)> = [0, 85, 170, 255]
        .iter()
        .map(|&c| (c, law.luminance(c as f64, 255)))
        .collect();
    assert_eq!(
        fit("r.csv", &four, 255).unwrap_err().kind,
        ReadingsProblem::TooFew
    );
    // Five readings at four codes: still too few.
    let mut five = four.clone();
    five.push((85, 20.0));
    assert_eq!(
        fit("r.csv", &five, 255).unwrap_err().kind,
        ReadingsProblem::TooFew
    );
    let no_white: Vec<(u32, f64)> = (0..6)
        .map(|i| (i * 40, law.luminance((i * 40) as f64, 255)))
        .collect();
    assert_eq!(
        fit("r.csv", &no_white, 255).unwrap_err().kind,
        ReadingsProblem::MissingEnd
    );
}

#[test]
fn nan_and_bad_codes_are_errors_naming_the_line() {
    let d = temp("nan");
    for (text, kind, key) in [
        (
            "code,luminance\n0,0.5\n17,nan\n",
            ReadingsProblem::NotFinite,
            "line 3",
        ),
        ("0,0.5\n17,inf\n", ReadingsProblem::NotFinite, "line 2"),
        ("0,0.5\n17.5,3\n", ReadingsProblem::BadCode, "line 2"),
        ("0,0.5\n256,3\n", ReadingsProblem::BadCode, "line 2"),
        ("0,0.5\nNaN,3\n", ReadingsProblem::BadCode, "line 2"),
        ("0,0.5\n17,bright\n", ReadingsProblem::BadRow, "line 2"),
        ("0,0.5\n17,3,4\n", ReadingsProblem::BadRow, "line 2"),
    ] {
        let p = d.join("r.csv");
        std::fs::write(&p, text).unwrap();
        let e = read_code_readings(&p, 255).unwrap_err();
        assert_eq!((e.kind, e.key.as_str()), (kind, key), "{text:?}: {e}");
        assert_eq!(e.file, p.display().to_string());
    }
}

/// The CLI writes a table that `calibration check` accepts (as the plane's
/// `transfer = { table = ... }`) and a plot; with `--calibration` it sets
/// the plane's table itself, keeping the file's comments.
#[test]
fn the_written_table_passes_calibration_check() {
    let d = temp("cli");
    let law = PowerLaw {
        gamma: 2.4,
        black: 0.4,
        white: 150.0,
    };
    write_csv(&d.join("readings.csv"), &synthetic(law, 2, 11));
    let out = ok(&dioptra(&[
        "calibrate",
        "transfer",
        "--readings",
        d.join("readings.csv").to_str().unwrap(),
        "--out",
        d.join("near.csv").to_str().unwrap(),
        "--plot",
        d.join("near.png").to_str().unwrap(),
        "--json",
    ]));
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    let gamma = report["power_law"]["gamma"].as_f64().unwrap();
    assert!((gamma - 2.4).abs() < 0.03, "{out}");
    assert_eq!(report["table"].as_array().unwrap().len(), 256);
    let png = std::fs::read(d.join("near.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");

    let cal_text = format!(
        "# my display\n{}",
        std::fs::read_to_string(format!(
            "{}/tests/data/tiny.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    );
    let cal_path = d.join("display.toml");
    std::fs::write(
        &cal_path,
        cal_text.replacen(
            "fov_deg = [18.7, 8.8]\n",
            "fov_deg = [18.7, 8.8]\ntransfer = { table = \"near.csv\" }\n",
            1,
        ),
    )
    .unwrap();
    ok(&dioptra(&[
        "calibration",
        "check",
        cal_path.to_str().unwrap(),
    ]));
    let cal = Calibration::load(&cal_path).unwrap();
    // Relative to black and white: code 128 of gamma 2.4 is (128/255)^2.4.
    let l = cal.planes[0].transfer.luminance(128);
    assert!((l - (128.0f64 / 255.0).powf(2.4)).abs() < 0.004, "{l}");

    // --calibration --plane: the tool sets the table itself.
    std::fs::write(&cal_path, &cal_text).unwrap();
    ok(&dioptra(&[
        "calibrate",
        "transfer",
        "--readings",
        d.join("readings.csv").to_str().unwrap(),
        "--out",
        d.join("far.csv").to_str().unwrap(),
        "--calibration",
        cal_path.to_str().unwrap(),
        "--plane",
        "far",
    ]));
    let edited = std::fs::read_to_string(&cal_path).unwrap();
    assert!(
        edited.starts_with("# my display\n# A tiny layout"),
        "{edited}"
    );
    let cal = Calibration::load(&cal_path).unwrap();
    assert_eq!(
        cal.planes[2].transfer_source,
        dioptra::calibration::TransferSource::Table(d.join("far.csv"))
    );
    ok(&dioptra(&[
        "calibration",
        "check",
        cal_path.to_str().unwrap(),
    ]));
}

/// Bad readings through the CLI: one line, non-zero exit, no table, and
/// the calibration byte for byte as it was.
#[test]
fn bad_readings_leave_everything_untouched() {
    let d = temp("bad");
    let cal_path = d.join("display.toml");
    std::fs::copy(
        format!("{}/tests/data/tiny.toml", env!("CARGO_MANIFEST_DIR")),
        &cal_path,
    )
    .unwrap();
    let before = std::fs::read(&cal_path).unwrap();
    use dioptra::calibration::readings::{read_code_readings, ReadingsProblem as P};
    use dioptra::calibration::transfer_fit;
    for (name, text, kind, key) in [
        ("nan.csv", "0,0.5\n17,NaN\n34,2\n51,5\n255,100\n", P::NotFinite, "line 2"),
        ("few.csv", "0,0.5\n128,30\n255,100\n", P::TooFew, "readings"),
        // Repeats agree within 0.1; code 153 reads a quarter of its neighbours' trend.
        ("dip.csv", "0,0.5\n0,0.52\n51,5\n51,5.1\n102,20\n102,20.1\n153,8\n153,8.1\n204,60\n204,60.1\n255,100\n255,100.1\n", P::NonMonotone, "code 153"),
    ] {
        let r = d.join(name);
        std::fs::write(&r, text).unwrap();
        // The kind and key, through the library, for the file the CLI refuses.
        let file = r.display().to_string();
        let e = read_code_readings(&r, 255)
            .and_then(|rows| transfer_fit::fit(&file, &rows, 255))
            .err()
            .unwrap_or_else(|| panic!("{name}: fitted"));
        assert_eq!((e.kind, e.key.as_str(), e.file.as_str()), (kind, key, file.as_str()), "{e}");
        let table = d.join("out.csv");
        let o = dioptra(&[
            "calibrate",
            "transfer",
            "--readings",
            r.to_str().unwrap(),
            "--out",
            table.to_str().unwrap(),
            "--plot",
            d.join("out.png").to_str().unwrap(),
            "--calibration",
            cal_path.to_str().unwrap(),
            "--plane",
            "near",
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}");
        assert_eq!(stderr.trim().lines().count(), 1, "{name}: {stderr}");
        // The CLI's line is that error's, word for word.
        assert_eq!(stderr.trim().strip_prefix("error: "), Some(e.to_string().as_str()), "{name}");
        assert!(!table.exists() && !d.join("out.png").exists(), "{name}: wrote output");
        assert_eq!(std::fs::read(&cal_path).unwrap(), before, "{name}: calibration changed");
    }
}

/// The gains: white-field readings through each path, averaged, the
/// brightest path 1; written into the calibration with its comments; an
/// unknown plane changes nothing.
#[test]
fn gains_are_written_into_the_calibration() {
    let d = temp("gains");
    let cal_path = d.join("display.toml");
    std::fs::copy(
        format!("{}/tests/data/tiny.toml", env!("CARGO_MANIFEST_DIR")),
        &cal_path,
    )
    .unwrap();
    let r = d.join("gains.csv");
    std::fs::write(
        &r,
        "plane,luminance\nnear,90.0\nnear,92.0\nmid,45.5\nfar,46.0\nfar,45.0\n",
    )
    .unwrap();
    ok(&dioptra(&[
        "calibrate",
        "gains",
        "--readings",
        r.to_str().unwrap(),
        "--calibration",
        cal_path.to_str().unwrap(),
    ]));
    let cal = Calibration::load(&cal_path).unwrap();
    let g: Vec<f64> = cal.planes.iter().map(|p| p.gain).collect();
    for (got, want) in g.iter().zip([1.0, 45.5 / 91.0, 45.5 / 91.0]) {
        assert!((got - want).abs() < 1e-9, "{g:?}");
    }
    let text = std::fs::read_to_string(&cal_path).unwrap();
    assert!(
        text.starts_with("# A tiny layout for windowed tests"),
        "{text}"
    );
    ok(&dioptra(&[
        "calibration",
        "check",
        cal_path.to_str().unwrap(),
    ]));

    let before = std::fs::read(&cal_path).unwrap();
    use dioptra::calibration::readings::{read_rows, ReadingsProblem as P};
    let cal = Calibration::load(&cal_path).unwrap();
    for (bad, kind, key) in [
        ("near,90\nmiddle,45\nfar,46\n", P::UnknownPlane, "line 2"),
        ("near,90\nfar,46\n", P::MissingPlane, "readings"),
        ("near,90\nmid,0\nfar,46\n", P::NotPositive, "line 2"),
    ] {
        std::fs::write(&r, bad).unwrap();
        let file = r.display().to_string();
        let e = read_rows(&r)
            .and_then(|rows| dioptra::calibration::gains::gains(&file, &rows, &cal))
            .err()
            .unwrap_or_else(|| panic!("{bad:?}: accepted"));
        assert_eq!((e.kind, e.key.as_str()), (kind, key), "{e}");
        let o = dioptra(&[
            "calibrate",
            "gains",
            "--readings",
            r.to_str().unwrap(),
            "--calibration",
            cal_path.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(stderr.trim().lines().count(), 1);
        assert_eq!(
            stderr.trim().strip_prefix("error: "),
            Some(e.to_string().as_str()),
            "{bad:?}"
        );
        assert_eq!(std::fs::read(&cal_path).unwrap(), before, "{bad:?}");
    }
}

/// The conformance core's intensity-constancy check (tests/conformance.rs,
/// `dioptra selftest`) passes on the prototype with tables fitted from
/// noisy readings of three different panels, one per plane.
#[test]
fn intensity_is_constant_with_fitted_tables() {
    let d = temp("intensity");
    let laws = [
        PowerLaw {
            gamma: 2.2,
            black: 0.5,
            white: 180.0,
        },
        PowerLaw {
            gamma: 2.6,
            black: 0.1,
            white: 95.0,
        },
        PowerLaw {
            gamma: 1.9,
            black: 1.0,
            white: 140.0,
        },
    ];
    let mut text = PROTOTYPE_2004.to_string();
    for (i, (law, name)) in laws.iter().zip(["near", "mid", "far"]).enumerate() {
        let f = fit("synthetic", &synthetic(*law, 3, 40 + i as u64), 255).unwrap();
        std::fs::write(d.join(format!("{name}.csv")), f.csv()).unwrap();
        let tables = text.matches("transfer = ").count();
        assert!(tables >= 3, "the prototype names each plane's transfer");
        let at = text.match_indices("transfer = ").nth(i).unwrap().0;
        let end = at + text[at..].find('\n').unwrap();
        text.replace_range(at..end, &format!("transfer = {{ table = \"{name}.csv\" }}"));
    }
    let cal_path = d.join("prototype-fitted.toml");
    std::fs::write(&cal_path, &text).unwrap();
    let cal = Calibration::load(&cal_path).unwrap();
    for p in &cal.planes {
        assert!(matches!(
            p.transfer_source,
            dioptra::calibration::TransferSource::Table(_)
        ));
    }
    let c =
        dioptra::selftest::intensity::check(&mut dioptra::selftest::Gpu::new(None).unwrap(), &cal);
    assert!(c.passed, "{c}");
}
