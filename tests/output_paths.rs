//! Every output path is checked before the work starts: a path that cannot
//! be written fails at once, naming the option and the path, before any
//! other input is read, any window opened or any frame rendered.

use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .current_dir(std::env::temp_dir())
        // No display server: a command that got past its output check would
        // fail for that instead.
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("DISPLAY")
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

/// Failed at once with one line `error: OPTION: PATH[/]: cannot ...`.
fn refused(args: &[&str], option: &str, path: &str) {
    let t = std::time::Instant::now();
    let o = dioptra(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "{args:?} succeeded");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    // Folders are named with a trailing slash.
    let want = format!("error: {option}: {path}");
    assert!(
        err.starts_with(&want) && err.contains(": cannot "),
        "{args:?}: '{err}' does not start with '{want}' or says no 'cannot'"
    );
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // No frame was rendered (one would take seconds on lavapipe).
    assert!(
        t.elapsed().as_secs_f64() < 5.0,
        "{args:?} took {:?}",
        t.elapsed()
    );
}

const NOPE: &str = "/proc/nope/out";

#[test]
fn run_checks_stats_and_sync_out_before_the_first_frame() {
    refused(
        &["run", "--stats", "/proc/nope/stats.json", "--frames", "60"],
        "--stats",
        "/proc/nope/stats.json",
    );
    // /proc itself exists but takes no new files.
    refused(
        &["run", "--stats", "/proc/stats.json", "--frames", "60"],
        "--stats",
        "/proc/stats.json",
    );
    refused(
        &[
            "run",
            "--sequential",
            "--sync-out",
            "/proc/nope/sync",
            "--frames",
            "60",
        ],
        "--sync-out",
        "/proc/nope/sync",
    );
    // A folder where the file should be.
    let dir = std::env::temp_dir().to_str().unwrap().to_string();
    refused(&["run", "--stats", &dir, "--frames", "60"], "--stats", &dir);
}

#[test]
fn render_simulate_and_bench_check_their_outputs_first() {
    refused(&["render", "--out", NOPE], "--out", NOPE);
    // Before the (missing) render folder it reads is looked at.
    refused(
        &[
            "simulate",
            "retina",
            "--from",
            "/nonexistent",
            "--eye",
            "left",
            "--accommodation-d",
            "2.5",
            "--out",
            "/proc/nope/retina.png",
        ],
        "--out",
        "/proc/nope/retina.png",
    );
    refused(
        &["simulate", "stack", "--from", "/nonexistent", "--out", NOPE],
        "--out",
        NOPE,
    );
    refused(
        &[
            "simulate",
            "atf",
            "--planes",
            "3.21,2.54,1.87",
            "--filter",
            "tent",
            "--pupil-mm",
            "4",
            "--cpd",
            "8",
            "--target-d",
            "2.2",
            "--plot",
            "/proc/nope/atf.png",
        ],
        "--plot",
        "/proc/nope/atf.png",
    );
    refused(&["bench", "simulate", "--out", NOPE], "--out", NOPE);
    refused(&["bench", "filter", "--out", NOPE], "--out", NOPE);
}
