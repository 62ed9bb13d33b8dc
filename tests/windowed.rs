//! `dioptra run` under Weston's headless backend, which paces FIFO presents
//! like a real compositor (Xvfb does not: docs/pacing.md). Each test
//! starts its own Weston on its own socket.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

struct Weston {
    _serial: std::sync::MutexGuard<'static, ()>,
    child: Child,
    runtime: PathBuf,
    socket: String,
}

/// One compositor and one client at a time: timing tests must not compete.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Weston {
    fn start(name: &str) -> Weston {
        Weston::start_sized(name, [1920, 1200])
    }

    /// A compositor whose one output is `size` pixels.
    fn start_sized(name: &str, size: [u32; 2]) -> Weston {
        let serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let runtime =
            std::env::temp_dir().join(format!("dioptra-xdg-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&runtime);
        std::fs::create_dir_all(&runtime).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
        let socket = format!("dioptra-{name}");
        let child = Command::new("weston")
            .args([
                "--backend=headless-backend.so",
                &format!("--width={}", size[0]),
                &format!("--height={}", size[1]),
                &format!("--socket={socket}"),
                "--idle-time=0",
                "--no-config",
            ])
            .env("XDG_RUNTIME_DIR", &runtime)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("weston is needed for the windowed tests (Debian package weston; tools/deps installs it)");
        let path = runtime.join(&socket);
        let start = Instant::now();
        while !path.exists() {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "weston did not create {}",
                path.display()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Weston {
            _serial: serial,
            child,
            runtime,
            socket,
        }
    }

    fn run(&self, args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_dioptra"))
            .arg("run")
            .args(args)
            .env("XDG_RUNTIME_DIR", &self.runtime)
            .env("WAYLAND_DISPLAY", &self.socket)
            .env_remove("DISPLAY")
            .env("DIOPTRA_VALIDATION", "1")
            .output()
            .unwrap()
    }
}

impl Drop for Weston {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.runtime);
    }
}

fn stats(o: &Output, path: &Path) -> serde_json::Value {
    assert!(
        o.status.success(),
        "dioptra run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dioptra-run-{}-{name}.json", std::process::id()))
}

/// Frames presented with zero validation errors under a real compositor,
/// with FIFO: the statistics cover every frame, and presents are throttled
/// (an unthrottled loop of this tiny layout would run at hundreds of Hz).
#[test]
fn presents_frames_with_fifo_and_no_validation_error() {
    let w = Weston::start("paced");
    let path = temp("paced");
    let s = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--frames",
            "60",
            "--stats",
            path.to_str().unwrap(),
        ]),
        &path,
    );
    assert_eq!(s["frames"], 60);
    assert_eq!(s["per_frame"].as_array().unwrap().len(), 60);
    let first = s["per_frame"][0]["submit_ns"].as_f64().unwrap();
    let last = s["per_frame"][59]["submit_ns"].as_f64().unwrap();
    let per_frame_ms = (last - first) / 59.0 / 1e6;
    assert!(
        per_frame_ms > 10.0,
        "not throttled: {per_frame_ms} ms per frame"
    );
    std::fs::remove_file(&path).ok();
}

fn per_frame(s: &serde_json::Value, key: &str) -> Vec<f64> {
    s["per_frame"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f[key].as_f64().unwrap())
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Intervals between the times the compositor says frames were shown (ms).
fn shown_intervals(s: &serde_json::Value) -> Vec<f64> {
    per_frame(s, "shown_ns")
        .windows(2)
        .map(|w| (w[1] - w[0]) / 1e6)
        .collect()
}

/// Weston reports when each frame was shown (wp_presentation). The
/// compositor's own period is what FIFO gives a client that hands over
/// frames as fast as it takes them (`--unpaced`); the paced run, which
/// starts each frame as late as it may, must keep that cadence (median
/// interval within 2 %), and its period estimate must agree too. The output
/// is the calibration's monitor size, so the window is that size.
#[test]
fn paced_cadence_matches_the_compositor() {
    let w = Weston::start_sized("cadence", [320, 200]);
    let fifo = temp("cadence-fifo");
    let paced = temp("cadence-paced");
    let f = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--unpaced",
            "--frames",
            "150",
            "--stats",
            fifo.to_str().unwrap(),
        ]),
        &fifo,
    );
    let p = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--frames",
            "200",
            "--stats",
            paced.to_str().unwrap(),
        ]),
        &paced,
    );
    assert_eq!(f["feedback"], "presentation_time");
    assert_eq!(p["feedback"], "presentation_time");
    let compositor = median(shown_intervals(&f)[10..].to_vec());
    let cadence = median(shown_intervals(&p)[10..].to_vec());
    let estimate = p["refresh_period_ms"].as_f64().unwrap();
    eprintln!(
        "compositor {compositor:.3} ms, paced {cadence:.3} ms, estimate {estimate:.3} ms; missed {} / {}",
        f["missed_frames"], p["missed_frames"]
    );
    assert!(
        (cadence / compositor - 1.0).abs() < 0.02,
        "paced median interval {cadence} ms vs the compositor's {compositor} ms"
    );
    assert!(
        (estimate / compositor - 1.0).abs() < 0.02,
        "period estimate {estimate} ms vs the compositor's {compositor} ms"
    );
    // Paced frames start later than FIFO alone would make them: the wake-up
    // is closer to the display time.
    let latency = |s: &serde_json::Value| {
        median(
            per_frame(s, "shown_ns")
                .iter()
                .zip(per_frame(s, "wake_ns"))
                .skip(10)
                .map(|(s, w)| (s - w) / 1e6)
                .collect(),
        )
    };
    assert!(
        latency(&p) < latency(&f),
        "paced wake-to-shown {} ms, unpaced {} ms",
        latency(&p),
        latency(&f)
    );
    std::fs::remove_file(&fifo).ok();
    std::fs::remove_file(&paced).ok();
}

/// Stalls injected into rendering are counted exactly: frames held until
/// they miss 2 and 3 refreshes (`--inject-stall F:Np`: N - 1/2 periods past
/// their deadline, whatever their render time) are counted as handed over 2
/// and 3 refreshes late, and the viewer saw at least that many repeated
/// refreshes (more only if the compositor was late as well). Every total in
/// the statistics is the sum of the per-frame records.
#[test]
fn injected_stalls_are_counted_exactly() {
    let w = Weston::start_sized("stalls", [320, 200]);
    let path = temp("stalls");
    let stalls = [(70usize, 2u64), (140, 3)];
    // The hold sets the lateness only if rendering itself finished before
    // the hold ended; a frame whose rendering took longer (this machine
    // stalls for 100 ms now and then) is not a test of the count: run again.
    let mut tries = 0;
    let s = loop {
        tries += 1;
        let s = stats(
            &w.run(&[
                "--calibration",
                &laptop(),
                "--frames",
                "200",
                "--inject-stall",
                "70:2p",
                "--inject-stall",
                "140:3p",
                "--stats",
                path.to_str().unwrap(),
            ]),
            &path,
        );
        let period = s["refresh_period_ms"].as_f64().unwrap() * 1e6;
        let held = stalls.iter().all(|&(i, n)| {
            let f = &s["per_frame"][i];
            let hold_end = f["deadline_ns"].as_f64().unwrap() + (n as f64 - 0.5) * period;
            f["submit_ns"].as_f64().unwrap() < hold_end + 0.25 * period
        });
        if held || tries == 3 {
            break s;
        }
        eprintln!("rendering outlasted a hold; again");
    };
    let frames = s["per_frame"].as_array().unwrap();
    let at = |i: usize, key: &str| frames[i][key].as_u64().unwrap();
    for (i, n) in stalls {
        assert_eq!(at(i, "index"), i as u64);
        assert_eq!(at(i, "late_refreshes"), n, "{}", frames[i]);
        assert!(at(i, "missed") >= n, "{}", frames[i]);
    }
    let sum = |key: &str| frames.iter().map(|f| f[key].as_u64().unwrap()).sum::<u64>();
    assert_eq!(s["missed_frames"].as_u64().unwrap(), sum("missed"));
    assert_eq!(
        s["missed_by_render"].as_u64().unwrap(),
        sum("late_refreshes")
    );
    eprintln!(
        "missed {} ({} by rendering), injected 5, {tries} run(s)",
        s["missed_frames"], s["missed_by_render"]
    );
    std::fs::remove_file(&path).ok();
}

/// A storm of resizes (the window changes size on each of 60 frames): the
/// swapchain is recreated as needed, no validation error, a clean exit.
#[test]
fn survives_a_resize_storm() {
    let w = Weston::start("resize");
    let path = temp("resize");
    let s = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--windowed",
            "--resize-storm",
            "60",
            "--frames",
            "90",
            "--stats",
            path.to_str().unwrap(),
        ]),
        &path,
    );
    assert_eq!(s["frames"], 90);
    assert!(
        s["swapchains"].as_u64().unwrap() >= 20,
        "only {} swapchains for 60 resizes",
        s["swapchains"]
    );
    std::fs::remove_file(&path).ok();
}

/// Sequential mode: every frame names one plane, and a sync line per frame
/// goes out for the lens driver. (That the plane follows the refresh count,
/// and is re-phased after a miss, is tested against a simulated display in
/// tests/pacer.rs. Weston has no timed presents: a frame lands at the
/// refresh its hand-over falls in, which the pacer can place one off;
/// `phase_slips` counts the frames shown at another refresh than planned.)
#[test]
fn sequential_mode_writes_a_sync_line_per_frame() {
    let w = Weston::start("seq");
    let path = temp("seq");
    let sync = std::env::temp_dir().join(format!("dioptra-sync-{}.txt", std::process::id()));
    let _ = std::fs::remove_file(&sync);
    let s = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--sequential",
            "--frames",
            "30",
            "--stats",
            path.to_str().unwrap(),
            "--sync-out",
            sync.to_str().unwrap(),
        ]),
        &path,
    );
    let lines: Vec<String> = std::fs::read_to_string(&sync)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    // A line for every frame handed over, the ones still in flight at exit too.
    assert!(lines.len() >= 30, "{} lines", lines.len());
    for (line, f) in lines.iter().zip(s["per_frame"].as_array().unwrap()) {
        let plane = f["plane"].as_u64().expect("a plane per frame");
        let name = ["near", "mid", "far"][plane as usize];
        assert!(line.ends_with(&format!("plane {plane} {name}")), "{line}");
        let refresh = &f["target_refresh"];
        assert!(
            line.starts_with(&format!("frame {} refresh {refresh} ", f["index"])),
            "{line}"
        );
    }
    let slips = s["phase_slips"].as_u64().unwrap();
    let off = s["per_frame"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["shown_refresh"] != f["target_refresh"])
        .count() as u64;
    assert_eq!(slips, off);
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&sync).ok();
}

/// Tiles of about 100 pixels: a frame costs a fraction of a refresh on lavapipe.
fn laptop() -> String {
    format!("{}/tests/data/tiny.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A compositor that dies mid-run: one line naming what happened (not a
/// flood of the Wayland library's own messages), a non-zero exit, and the
/// statistics of the frames shown so far, marked incomplete.
#[test]
fn a_compositor_that_dies_ends_the_run_with_one_line() {
    let mut w = Weston::start_sized("dies", [320, 200]);
    let path = temp("dies");
    let _ = std::fs::remove_file(&path);
    let child = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(["run", "--calibration", &laptop(), "--frames", "100000"])
        .args(["--stats", path.to_str().unwrap()])
        .env("XDG_RUNTIME_DIR", &w.runtime)
        .env("WAYLAND_DISPLAY", &w.socket)
        .env_remove("DISPLAY")
        .env("DIOPTRA_VALIDATION", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let it show frames (the refresh measurement takes about a second).
    std::thread::sleep(Duration::from_secs(4));
    w.child.kill().unwrap();
    w.child.wait().unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "exit 0 after the compositor died");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "not one line: {err:.2000}"
    );
    // Whichever notices first: the Wayland connection, or Vulkan's surface.
    let named =
        |m: &str| m.contains("lost the compositor") || m.contains("lost the window's surface");
    assert!(named(&err), "{err}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(s["complete"], false);
    assert!(named(s["error"].as_str().unwrap()), "{}", s["error"]);
    let frames = s["frames"].as_u64().unwrap();
    assert!(frames > 0 && frames < 100_000, "{frames} frames");
    assert_eq!(s["per_frame"].as_array().unwrap().len() as u64, frames);
    std::fs::remove_file(&path).ok();
}

/// `run --pattern` (src/pattern/): the pattern's layers go through the
/// present pass every frame, with no scene pass, validation clean.
#[test]
fn a_pattern_runs_under_a_compositor() {
    let w = Weston::start("pattern");
    let path = temp("pattern");
    let s = stats(
        &w.run(&[
            "--calibration",
            &laptop(),
            "--pattern",
            "grid?line_arcmin=10",
            "--frames",
            "30",
            "--stats",
            path.to_str().unwrap(),
        ]),
        &path,
    );
    assert_eq!(s["frames"], 30);
    std::fs::remove_file(&path).ok();
}

/// `run --pattern flat --levels ... --log`: one row per level, in order,
/// each held for the hold from when it was first shown (the compositor's
/// times), so photometer readings can be matched to the codes. Checked
/// against the run's own statistics: each row is its frame's record, and
/// no level's first frame was started before the previous level had been
/// on screen for the whole hold (how much longer the switch takes is the
/// frames in flight and the machine's load: 3 to 4 of Weston's 25 ms
/// refreshes on a quiet machine, not a property to test).
#[test]
fn levels_are_logged_with_when_each_was_shown() {
    let w = Weston::start("levels");
    let log = temp("levels").with_extension("csv");
    let stats_path = temp("levels-stats");
    let o = w.run(&[
        "--calibration",
        &laptop(),
        "--pattern",
        "flat:0?eye=left&plane=mid",
        "--levels",
        "0:255:85",
        "--hold-ms",
        "200",
        "--log",
        log.to_str().unwrap(),
        "--stats",
        stats_path.to_str().unwrap(),
    ]);
    let s = stats(&o, &stats_path);
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let codes: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(codes, ["0", "85", "170", "255"], "{text}");
    let frames: Vec<usize> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
    let shown_ns: Vec<u64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
    let per_frame = s["per_frame"].as_array().unwrap();
    for (i, &f) in frames.iter().enumerate() {
        let rec = &per_frame[f];
        assert_eq!(rec["index"].as_u64(), Some(f as u64));
        assert_eq!(rec["shown_ns"].as_u64(), Some(shown_ns[i]), "{text}");
        assert_eq!(rec["observed"].as_bool(), Some(true), "{text}");
        assert_eq!(rows[i][4], "true");
        if i > 0 {
            assert!(f > frames[i - 1], "{text}");
            let held_until = shown_ns[i - 1] + 200_000_000;
            assert!(
                rec["wake_ns"].as_u64().unwrap() >= held_until,
                "level {i}'s frame started {} ms into the previous level's hold: {text}",
                (rec["wake_ns"].as_u64().unwrap() as f64 - shown_ns[i - 1] as f64) / 1e6
            );
        }
    }
    std::fs::remove_file(&log).ok();
    std::fs::remove_file(&stats_path).ok();
}

/// `run --align --keys FILE`: a replayed session that shifts the left near
/// tile by 3 px (with a fine step there and back) and saves writes a file
/// that `calibration check` accepts, keeps its comments, and renders exactly
/// as the same shift written by hand.
#[test]
fn a_replayed_alignment_saves_what_a_hand_edit_would() {
    let w = Weston::start("align");
    let dir = std::env::temp_dir().join(format!("dioptra-run-{}-align", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let tiny = std::fs::read_to_string(laptop()).unwrap();
    let cal = dir.join("display.toml");
    std::fs::write(&cal, format!("# my display, aligned by keys\n{tiny}")).unwrap();
    let keys = dir.join("keys.txt");
    std::fs::write(
        &keys,
        "# left near: 3 px right, save, quit\n0 Right\n1 Right\n2 Shift+Right\n2 Shift+Left\n3 Right\n5 s\n6 q\n",
    )
    .unwrap();
    let o = w.run(&[
        "--calibration",
        cal.to_str().unwrap(),
        "--align",
        "--keys",
        keys.to_str().unwrap(),
        "--frames",
        "300",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("left near: shift (+3.0, +0.0) px"),
        "{stderr}"
    );
    let saved = std::fs::read_to_string(&cal).unwrap();
    assert!(
        saved.starts_with("# my display, aligned by keys\n# A tiny layout"),
        "{saved}"
    );
    let check = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(["calibration", "check", cal.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );

    let hand = dir.join("hand.toml");
    std::fs::write(
        &hand,
        tiny.replacen(
            "size_px = [94, 44]\n",
            "size_px = [94, 44]\nshift_px = [3.0, 0.0]\n",
            1,
        ),
    )
    .unwrap();
    let render = |c: &Path, out: &str| {
        let out = dir.join(out);
        let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
            .args([
                "render",
                "--calibration",
                c.to_str().unwrap(),
                "--pattern",
                "grid",
                "--out",
                out.to_str().unwrap(),
            ])
            .env("DIOPTRA_VALIDATION", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out.join("display.png")).unwrap()
    };
    let (a, b) = (render(&cal, "by-keys"), render(&hand, "by-hand"));
    assert!(
        a == b,
        "the saved alignment renders differently from the hand edit"
    );
    let unchanged = render(&laptop_path(), "unchanged");
    assert!(a != unchanged, "the shift changed nothing");
    let _ = std::fs::remove_dir_all(&dir);
}

fn laptop_path() -> PathBuf {
    PathBuf::from(laptop())
}

/// `run --align` with a bad keys file: one line naming the file and line,
/// before any window, and the calibration as it was.
#[test]
fn a_bad_keys_file_is_one_line_and_changes_nothing() {
    let w = Weston::start("badkeys");
    let dir = std::env::temp_dir().join(format!("dioptra-run-{}-badkeys", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cal = dir.join("display.toml");
    std::fs::copy(laptop(), &cal).unwrap();
    let before = std::fs::read(&cal).unwrap();
    let keys = dir.join("keys.txt");
    std::fs::write(&keys, "0 Right\n1 Sideways\n").unwrap();
    let o = w.run(&[
        "--calibration",
        cal.to_str().unwrap(),
        "--align",
        "--keys",
        keys.to_str().unwrap(),
        "--frames",
        "50",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains(keys.to_str().unwrap()), "{stderr}");
    assert_eq!(std::fs::read(&cal).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}
