//! Limits: `calibration check` and `render` agree on the program's own limits
//! (`FILE: KEY: PROBLEM`), and `render` checks the device's limits against
//! the calibration before any work, naming the key and the device's figure.

use dioptra::calibration::{Calibration, CalibrationError, MAX_PLANES};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-limits-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A calibration of `planes` planes, 8x8 tiles side by side, on a
/// `width` x `height` monitor.
fn calibration_text(planes: usize, width: u64, height: u64) -> String {
    let mut s = format!(
        "name = \"many\"\n[monitor]\nwidth_px = {width}\nheight_px = {height}\n\
         pixel_pitch_mm = 0.25\nrefresh_hz = 60.0\nbits_per_channel = 8\n[eyes]\nipd_m = 0.062\n"
    );
    for p in 0..planes {
        s += &format!(
            "[[planes]]\nname = \"p{p}\"\ndistance_m = {}\nfov_deg = [10.0, 10.0]\n",
            0.3 + 0.01 * p as f64
        );
    }
    for (e, eye) in ["left", "right"].iter().enumerate() {
        for p in 0..planes {
            s += &format!(
                "[[tiles]]\neye = \"{eye}\"\nplane = \"p{p}\"\norigin_px = [{}, {}]\nsize_px = [8, 8]\n",
                10 * p,
                10 * e
            );
        }
    }
    s
}

fn write(dir: &Path, text: &str) -> String {
    let p = dir.join("cal.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// `error: FILE: KEY: PROBLEM` on one line: (file, key, problem).
fn file_key_problem(o: &Output) -> (String, String, String) {
    assert!(!o.status.success(), "succeeded");
    assert!(
        o.stdout.is_empty(),
        "wrote {}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    let rest = err
        .trim_end()
        .strip_prefix("error: ")
        .unwrap_or_else(|| panic!("{err}"));
    let mut parts = rest.splitn(3, ": ");
    let (f, k, p) = (parts.next(), parts.next(), parts.next());
    (
        f.unwrap().to_string(),
        k.unwrap_or_else(|| panic!("no key: {err}")).to_string(),
        p.unwrap_or_else(|| panic!("no problem: {err}")).to_string(),
    )
}

#[test]
fn too_many_planes_are_refused_where_the_calibration_is_read() {
    let dir = temp("planes");
    let ok = calibration_text(MAX_PLANES, 1000, 100);
    Calibration::from_toml(&ok, "ok", None).unwrap();
    for n in [MAX_PLANES + 1, 64] {
        let text = calibration_text(n, 1000, 100);
        let e: CalibrationError = Calibration::from_toml(&text, "many", None).unwrap_err();
        assert_eq!(e.key, "planes", "{e}");
        let path = write(&dir, &text);
        // check and render say the same, naming the file and key.
        let check = file_key_problem(&dioptra(&["calibration", "check", &path]));
        let out = dir.join("out");
        let render = file_key_problem(&dioptra(&[
            "render",
            "--calibration",
            &path,
            "--out",
            out.to_str().unwrap(),
        ]));
        assert_eq!(check, render);
        assert_eq!(check.0, path);
        assert_eq!(check.1, "planes");
        assert!(!out.exists(), "render wrote output");
    }
}

#[test]
fn a_monitor_beyond_signed_32_bit_offsets_is_refused_by_check_and_render() {
    let dir = temp("huge");
    let path = write(&dir, &calibration_text(3, 4294967295, 800));
    let check = file_key_problem(&dioptra(&["calibration", "check", &path]));
    let out = dir.join("out");
    let render = file_key_problem(&dioptra(&[
        "render",
        "--calibration",
        &path,
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(check, render);
    assert_eq!(check.1, "monitor.width_px");
    assert!(!out.exists());
}

#[test]
fn a_monitor_wider_than_the_device_allows_fails_before_rendering() {
    let dir = temp("wide");
    let path = write(&dir, &calibration_text(3, 100000, 800));
    // Within the program's limits: check passes.
    let o = dioptra(&["calibration", "check", &path]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("out");
    let (file, key, problem) = file_key_problem(&dioptra(&[
        "render",
        "--calibration",
        &path,
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(file, path);
    assert_eq!(key, "monitor.width_px");
    // The device's own figure (16384 on lavapipe), as `info` reports it.
    let info = String::from_utf8_lossy(&dioptra(&["info"]).stdout).into_owned();
    let figure = problem
        .split("maxImageDimension2D (")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .unwrap_or_else(|| panic!("no device figure: {problem}"));
    let max: u32 = figure.parse().unwrap();
    assert!(max < 100000);
    assert!(
        info.contains(&format!("maxImageDimension2D: {max}")),
        "info does not report {max}: {info}"
    );
    assert!(!out.exists());
}

#[test]
fn views_per_pass_beyond_the_device_or_zero_is_refused() {
    let dir = temp("views");
    let out = dir.join("out");
    for n in ["0", "1000"] {
        let o = dioptra(&[
            "render",
            "--views-per-pass",
            n,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.starts_with(&format!("error: --views-per-pass {n}: must be")),
            "{err}"
        );
        assert!(!out.exists());
    }
}
