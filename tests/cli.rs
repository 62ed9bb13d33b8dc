//! The `weights` and `calibration check` commands, run as a user would.

use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Failed with a non-zero exit and exactly one line on stderr containing
/// `parts`; usage errors (exit 2) are clap's whole message, which can name
/// the argument below its first line.
fn fails_with(o: &Output, parts: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "succeeded: {}", stdout(o));
    if o.status.code() != Some(2) {
        assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    } else {
        assert!(err.starts_with("error: "), "{err}");
    }
    for p in parts {
        assert!(err.contains(p), "'{err}' lacks '{p}'");
    }
}

fn cal(name: &str) -> String {
    format!("{}/calibration/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn weights_in_given_order() {
    let o = dioptra(&[
        "weights",
        "--planes",
        "1.87,3.21,2.54",
        "--filter",
        "tent",
        "--diopters",
        "3.0",
    ]);
    assert!(o.status.success());
    let w: Vec<f64> = stdout(&o)
        .lines()
        .map(|l| l.split('\t').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(w.len(), 3);
    assert_eq!(w[0], 0.0);
    assert!((w[1] - (3.0 - 2.54) / (3.21 - 2.54)).abs() < 1e-12);
    assert_eq!(w[1] + w[2], 1.0);
}

#[test]
fn weights_json_from_calibration() {
    let o = dioptra(&[
        "weights",
        "--calibration",
        &cal("prototype-2004.toml"),
        "--filter",
        "box",
        "--diopters",
        "2.6",
        "--json",
    ]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let planes: Vec<f64> = serde_json::from_value(v["planes_d"].clone()).unwrap();
    let weights: Vec<f64> = serde_json::from_value(v["weights"].clone()).unwrap();
    assert_eq!(planes.len(), 3);
    assert!((planes[0] - 1.0 / 0.311).abs() < 1e-12);
    assert_eq!(weights, vec![0.0, 1.0, 0.0]);
    // Infinity goes to the far plane.
    let o = dioptra(&[
        "weights",
        "--planes",
        "3.21,2.54,1.87",
        "--diopters",
        "0",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["weights"], serde_json::json!([0.0, 0.0, 1.0]));
}

#[test]
fn weights_bad_input() {
    fails_with(
        &dioptra(&["weights", "--planes", "2,1", "--diopters", "nan"]),
        &["--diopters", "finite"],
    );
    fails_with(
        &dioptra(&["weights", "--planes", "2,1", "--diopters", "-1"]),
        &["--diopters", ">= 0"],
    );
    fails_with(
        &dioptra(&["weights", "--planes", "2,1", "--diopters", "inf"]),
        &["--diopters"],
    );
    fails_with(
        &dioptra(&["weights", "--planes", "2,2", "--diopters", "1"]),
        &["--planes", "strictly ordered"],
    );
    fails_with(
        &dioptra(&["weights", "--planes", "2,x", "--diopters", "1"]),
        &["--planes"],
    );
    fails_with(
        &dioptra(&[
            "weights",
            "--planes",
            "2,1",
            "--filter",
            "cone",
            "--diopters",
            "1",
        ]),
        &["cone"],
    );
    fails_with(&dioptra(&["weights", "--diopters", "1"]), &["required"]);
    fails_with(
        &dioptra(&[
            "weights",
            "--calibration",
            "/no/such.toml",
            "--diopters",
            "1",
        ]),
        &["/no/such.toml", "cannot read"],
    );
}

#[test]
fn calibration_check_summarises() {
    let o = dioptra(&["calibration", "check", &cal("prototype-2004.toml")]);
    assert!(o.status.success());
    let s = stdout(&o);
    for want in [
        "0.3110 m = 3.215 D",
        "0.677 D to the next",
        "823 x 384",
        "1.376 x 1.378 arcmin",
        "1418 x 662",
        "0.798",
    ] {
        assert!(s.contains(want), "summary lacks '{want}':\n{s}");
    }
    let o = dioptra(&["calibration", "check", &cal("laptop.toml")]);
    assert!(o.status.success() && stdout(&o).contains("1280 x 800"));
    let o = dioptra(&["calibration", "check", "builtin"]);
    assert!(o.status.success() && stdout(&o).contains("prototype-2004"));
}

#[test]
fn calibration_check_rejects_broken_file() {
    let dir = std::env::temp_dir().join(format!("dioptra-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.toml");
    let text = std::fs::read_to_string(cal("prototype-2004.toml"))
        .unwrap()
        .replacen("distance_m = 0.536", "distance_m = 0.2", 1);
    std::fs::write(&bad, text).unwrap();
    fails_with(
        &dioptra(&["calibration", "check", bad.to_str().unwrap()]),
        &["broken.toml", "planes[2]", "strictly ordered"],
    );
    std::fs::remove_dir_all(&dir).ok();
    fails_with(
        &dioptra(&["calibration", "check", "/no/such.toml"]),
        &["/no/such.toml"],
    );
}
