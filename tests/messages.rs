//! Error and warning messages: calibration type errors name the key, usage
//! errors are printed whole, counts of 0 are refused, a broken texture is
//! warned about once per file, and a missing compositor says what to do.

use dioptra::calibration::Calibration;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("DISPLAY")
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-messages-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn prototype() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/prototype-2004.toml"),
    )
    .unwrap()
}

#[test]
fn calibration_type_errors_name_the_key() {
    let text = prototype();
    for (from, to, key) in [
        (
            "distance_m = 0.311",
            "distance_m = \"0.311\"",
            "planes[0].distance_m",
        ),
        ("width_px = 3840", "width_px = -3840", "monitor.width_px"),
        ("ipd_m = 0.062", "ipd_m = [0.062]", "eyes.ipd_m"),
        ("dither = true", "dither = 1", "intensity.dither"),
        (
            "origin_px = [548, 38]",
            "origin_px = [548, \"38\"]",
            "tiles[0].origin_px[1]",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let broken = text.replacen(from, to, 1);
        let e = Calibration::from_toml(&broken, "cal.toml", None).unwrap_err();
        assert_eq!(e.key, key, "{e}");
        assert_eq!(e.file, "cal.toml");
        // Still says where.
        assert!(e.problem.starts_with("line "), "{e}");
    }
    // Inside an inline table.
    let broken = text.replacen("{ gamma = 2.2 }", "{ gamma = \"2.2\" }", 1);
    assert_ne!(broken, text);
    let e = Calibration::from_toml(&broken, "cal.toml", None).unwrap_err();
    assert_eq!(e.key, "planes[0].transfer.gamma", "{e}");
}

#[test]
fn a_missing_required_argument_is_named() {
    let o = dioptra(&["render"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.starts_with("error: the following required arguments were not provided"),
        "{err}"
    );
    // The argument's name is on a later line: printed too.
    assert!(err.contains("--out <OUT>"), "{err}");
}

#[test]
fn zero_frames_and_zero_views_per_pass_are_refused() {
    let dir = temp("zero");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["render", "--frames", "0", "--out", out],
            "error: --frames 0: must be at least 1",
        ),
        (
            vec!["render", "--views-per-pass", "0", "--out", out],
            "error: --views-per-pass 0: must be at least 1",
        ),
        (
            vec!["run", "--frames", "0"],
            "error: --frames 0: must be at least 1",
        ),
    ] {
        let o = dioptra(&args);
        assert!(!o.status.success(), "{args:?}");
        assert_eq!(stderr(&o).trim_end(), want, "{args:?}");
        assert!(!Path::new(out).exists());
    }
}

#[test]
fn a_broken_texture_is_warned_about_once_per_file() {
    let dir = temp("texture");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/textured-planes.toml"),
    )
    .unwrap();
    // Four objects name the map; it is not there.
    assert_eq!(text.matches("texture = \"tiles.png\"").count(), 4);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    // `run` loads the scene before it looks for a display server.
    let o = dioptra(&["run", "--scene", scene.to_str().unwrap(), "--frames", "1"]);
    let err = stderr(&o);
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: ")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(
        warnings[0].contains("objects[0].material.texture"),
        "{}",
        warnings[0]
    );
}

#[test]
fn a_missing_compositor_says_what_to_do() {
    let o = dioptra(&["run", "--frames", "1"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: no display server"), "{err}");
    // No source location of a dependency.
    assert!(!err.contains(".rs:") && !err.contains(".cargo"), "{err}");
    assert!(
        err.contains("WAYLAND_DISPLAY") && err.contains("dioptra render"),
        "{err}"
    );
}
