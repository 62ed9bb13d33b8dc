//! `dioptra run`'s experiment options refused before any window: one line
//! naming the option and the problem, a non-zero exit, and no output file.
//! (No compositor is needed: these are checked first.)

use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("DISPLAY")
        .output()
        .unwrap()
}

fn refused(args: &[&str], parts: &[&str]) {
    let o = dioptra(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} ran");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    for p in parts {
        assert!(err.contains(p), "{args:?}: '{err}' lacks '{p}'");
    }
    // Refused for the option, not for the missing display server.
    assert!(!err.contains("display server"), "{args:?}: {err}");
}

#[test]
fn bad_experiment_options_are_one_line_each() {
    let dir = std::env::temp_dir().join(format!("dioptra-run-args-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let txt = dir.join("onsets.txt");
    refused(
        &["run", "--onsets", txt.to_str().unwrap()],
        &["--onsets", ".csv or .jsonl"],
    );
    assert!(!txt.exists());
    let missing = dir.join("no-such-folder").join("onsets.csv");
    refused(
        &["run", "--onsets", missing.to_str().unwrap()],
        &["--onsets", "no such folder"],
    );
    refused(
        &["run", "--sync-tolerance-ms", "0"],
        &["--sync-tolerance-ms", "> 0"],
    );
    refused(
        &["run", "--sync-tolerance-ms", "nan"],
        &["--sync-tolerance-ms"],
    );
    refused(
        &["run", "--sync-period-tolerance-pct=-1"],
        &["--sync-period-tolerance-pct", "> 0"],
    );
    refused(&["run", "--pattern", "flash:1"], &["flash:K", "from 2"]);
    refused(
        &["run", "--pattern", "nosuch"],
        &["--pattern", "unknown pattern 'nosuch'"],
    );
    // The built-in prototype is 3840x2400.
    refused(
        &[
            "run",
            "--pattern",
            "flash:2",
            "--flash-at",
            "3830,0",
            "--flash-size",
            "32",
        ],
        &["--flash-at 3830,0", "leaves the 3840x2400 monitor"],
    );
    // clap's own message: its usage lines follow the one naming the problem.
    let o = dioptra(&["run", "--inject-stall", "sync:3:2p"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    let first = err.lines().next().unwrap();
    assert!(first.contains("--inject-stall"), "{err}");
    assert!(first.contains("sync:N:MS takes milliseconds"), "{err}");
    let keys = dir.join("keys.txt");
    std::fs::write(&keys, "0 Left\n").unwrap();
    refused(
        &["run", "--keys", keys.to_str().unwrap()],
        &["--keys", "--control"],
    );
    std::fs::write(&keys, "0 Left\n3 Lefty\n").unwrap();
    refused(
        &["run", "--control", "-", "--keys", keys.to_str().unwrap()],
        &["keys.txt: line 2: unknown key 'Lefty'"],
    );
    refused(
        &["run", "--control", "-", "--sequential", "--sync-out", "-"],
        &["--sync-out - and --control -"],
    );
    // A socket path that is taken is refused, and left alone.
    refused(
        &["run", "--control", keys.to_str().unwrap()],
        &["--control", "already there"],
    );
    assert!(keys.exists());
    std::fs::remove_dir_all(&dir).ok();
}
