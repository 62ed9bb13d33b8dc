//! `dioptra run` under Weston's headless backend, which paces FIFO presents
//! like a real compositor (Xvfb does not: docs/pacing.md). Each test
//! starts its own Weston on its own socket.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod weston_support;
use weston_support::Weston;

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
            "--skip-sync-test",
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
    assert_eq!(s["sync_test"]["skipped"], true);
    assert_eq!(s["sync_test"]["tries"].as_array().unwrap().len(), 0);
    // Lavapipe has VK_EXT_calibrated_timestamps with CLOCK_MONOTONIC: each
    // frame's GPU end is on the pacer's clock, and after its submission.
    assert_eq!(
        s["gpu_clock"]["pairing"], "calibrated",
        "{}",
        s["gpu_clock"]
    );
    for f in s["per_frame"].as_array().unwrap() {
        let end = f["gpu_end_ns"].as_u64().expect("a GPU end for every frame");
        assert!(end >= f["wake_ns"].as_u64().unwrap(), "{f}");
    }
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

/// Weston reports when each frame was shown (wp_presentation). The paced
/// runs, which start each frame as late as they may, must keep the
/// compositor's period as each run measured it at start (pooled median
/// interval within 2 %: the median moves only if over half the intervals
/// are late), be no slower than FIFO alone (`--unpaced`, within 2 %), and
/// their period estimates must agree too. The output is the calibration's
/// monitor size, so the window is that size. All at a set GPU load of 60 %
/// of the refresh (`--gpu-load`), so the load is the same on a fast machine
/// and a slow one, and 40 % of the period is left that a paced frame can
/// start later by. Lavapipe's GPU is the CPU Weston composes on, and a busy
/// shared machine stretches the compositor's cycle now and then whoever
/// drives it: FIFO and paced runs alternate, three of each, and each side's
/// intervals are pooled, so that a slow spell weighs on both alike.
#[test]
fn paced_cadence_matches_the_compositor() {
    let w = Weston::start_sized("cadence", [320, 200]);
    let laptop_str = laptop();
    let run = |paced: bool, frames: &str, i: usize| {
        let path = temp(&format!(
            "cadence-{}-{i}",
            if paced { "paced" } else { "fifo" }
        ));
        let mut args = vec![
            "--skip-sync-test",
            "--calibration",
            &laptop_str,
            "--pattern",
            "flat:128",
            "--gpu-load",
            "60",
            "--frames",
            frames,
            "--stats",
            path.to_str().unwrap(),
        ];
        if !paced {
            args.push("--unpaced");
        }
        let s = stats(&w.run(&args), &path);
        std::fs::remove_file(&path).ok();
        s
    };
    let (mut fifo, mut paced) = (Vec::new(), Vec::new());
    for i in 0..3 {
        fifo.push(run(false, "100", i));
        paced.push(run(true, "120", i));
    }
    let all = || fifo.iter().chain(&paced);
    for s in all() {
        assert_eq!(s["feedback"], "presentation_time");
        // The load is the one asked for only where the frame alone is under
        // it: a machine too slow for that is named as such, not as a pacing fault.
        assert!(
            s["gpu_load"]["spin_ms"].as_f64().unwrap() > 0.0,
            "the frame alone is over the 60 % load here: {}",
            s["gpu_load"]
        );
    }
    let pooled = |runs: &[serde_json::Value]| {
        median(
            runs.iter()
                .flat_map(|s| shown_intervals(s)[10..].to_vec())
                .collect(),
        )
    };
    let (fifo_cadence, cadence) = (pooled(&fifo), pooled(&paced));
    let of_runs = |runs: &[serde_json::Value], key: &str| {
        median(runs.iter().map(|s| s[key].as_f64().unwrap()).collect())
    };
    let estimate = of_runs(&paced, "refresh_period_ms");
    // The compositor's period as the runs measured it before their first
    // frame (one image shown 24 times as fast as FIFO takes it).
    let compositor = median(
        all()
            .map(|s| s["measured_refresh_ms"].as_f64().unwrap())
            .collect(),
    );
    let missed = |runs: &[serde_json::Value]| {
        runs.iter()
            .map(|s| s["missed_frames"].as_u64().unwrap())
            .collect::<Vec<_>>()
    };
    eprintln!(
        "compositor {compositor:.3} ms, paced {cadence:.3} ms, unpaced {fifo_cadence:.3} ms, \
         estimate {estimate:.3} ms; missed {:?} unpaced, {:?} paced",
        missed(&fifo),
        missed(&paced)
    );
    assert!(
        (cadence / compositor - 1.0).abs() < 0.02,
        "paced median interval {cadence} ms vs the compositor's {compositor} ms \
         (unpaced {fifo_cadence} ms)"
    );
    // No slower than FIFO alone. (Not "equal": under load the unpaced run's
    // own median was 25.8 ms once against a 25.2 ms period, its GPU work
    // landing on Weston's repaints; the paced one's was 25.19.)
    assert!(
        cadence <= fifo_cadence * 1.02,
        "paced median interval {cadence} ms vs {fifo_cadence} ms unpaced"
    );
    assert!(
        (estimate / compositor - 1.0).abs() < 0.02,
        "period estimate {estimate} ms vs the compositor's {compositor} ms"
    );
    // Paced frames start later than FIFO alone would make them: the wake-up
    // is closer to the display time.
    let latency = |runs: &[serde_json::Value]| {
        median(
            runs.iter()
                .flat_map(|s| {
                    per_frame(s, "shown_ns")
                        .iter()
                        .zip(per_frame(s, "wake_ns"))
                        .skip(10)
                        .map(|(s, w)| (s - w) / 1e6)
                        .collect::<Vec<_>>()
                })
                .collect(),
        )
    };
    assert!(
        latency(&paced) < latency(&fifo),
        "paced wake-to-shown {} ms, unpaced {} ms",
        latency(&paced),
        latency(&fifo)
    );
}

/// Where the GPU takes 85 % of the refresh (`--gpu-load`; a machine whose
/// tiny frame alone takes more is at its own share, which the run's
/// statistics give), the paced loop keeps the refreshes FIFO alone keeps:
/// it misses no more than an unpaced run of the same frames, but for chance
/// (three standard deviations of the difference of two Poisson counts; the
/// benchmark, tools/bench-pacing, measures the rest over 1000 frames). The first 20 frames learn
/// the compositor's deadline and are left out of both counts. Paced and
/// unpaced runs alternate, three of each, and each side's counts are
/// pooled: on a shared machine the miss rate drifts from run to run (0 to
/// 35 of 280 in one loop here), which a single pair reads as the pacer's.
/// Where the pooled GPU shares differ by 10 % of the period or more, the
/// whole set is run again, once.
#[test]
fn paced_keeps_what_fifo_keeps_at_85_percent_load() {
    let w = Weston::start_sized("load", [320, 200]);
    let cal = laptop();
    let run = |mode: &[&str], name: &str| {
        let path = temp(name);
        let mut args = vec![
            "--skip-sync-test",
            "--calibration",
            &cal,
            "--gpu-load",
            "85",
            "--frames",
            "150",
            "--stats",
            path.to_str().unwrap(),
        ];
        args.extend(mode);
        let s = stats(&w.run(&args), &path);
        std::fs::remove_file(&path).ok();
        s
    };
    let missed = |runs: &[serde_json::Value]| {
        runs.iter()
            .map(|s| per_frame(s, "missed")[20..].iter().sum::<f64>())
            .sum::<f64>()
    };
    let share = |runs: &[serde_json::Value]| {
        median(
            runs.iter()
                .flat_map(|s| {
                    let period = s["refresh_period_ms"].as_f64().unwrap();
                    per_frame(s, "gpu_ms")[20..]
                        .iter()
                        .map(|g| g / period)
                        .collect::<Vec<_>>()
                })
                .collect(),
        )
    };
    // The two sides compare only at the same load: where the machine slowed
    // during one side's runs (a frame alone over the share, which the busy
    // pass cannot take back), the set is run again, once.
    let mut tries = 0;
    let (paced, fifo) = loop {
        tries += 1;
        let (mut paced, mut fifo) = (Vec::new(), Vec::new());
        for i in 0..3 {
            paced.push(run(&[], &format!("load-paced-{i}")));
            fifo.push(run(&["--unpaced"], &format!("load-fifo-{i}")));
        }
        if (share(&paced) - share(&fifo)).abs() < 0.1 || tries == 2 {
            break (paced, fifo);
        }
        eprintln!(
            "GPU share {:.2} paced, {:.2} unpaced: not the same load; again",
            share(&paced),
            share(&fifo)
        );
    };
    eprintln!(
        "GPU share {:.2} paced, {:.2} unpaced; missed {} paced, {} unpaced (of 390 each)",
        share(&paced),
        share(&fifo),
        missed(&paced),
        missed(&fifo)
    );
    // The load took: the frames really kept the GPU busy for most of the period.
    assert!(share(&paced) > 0.7, "GPU share {}", share(&paced));
    // At this load the paced loop starts each frame at the previous one's
    // commit, as FIFO alone does (`START_AT_ONCE_SHARE`): the two counts
    // differ by chance. Misses as Poisson counts of one mean m, the
    // difference of two runs has a standard deviation of sqrt(2 m); 2 m is
    // estimated by the two counts pooled (plus one, for two zeros), and
    // three standard deviations bound it. (Taking m from the unpaced count
    // alone, as this test once did, is biased low where that count happens
    // to be small: 6 paced against 0 unpaced failed it, a split that chance
    // gives 1 time in 64.)
    let pooled = missed(&paced) + missed(&fifo) + 1.0;
    let bound = missed(&fifo) + 3.0 * pooled.sqrt();
    assert!(
        missed(&paced) <= bound,
        "paced missed {}, unpaced {} (bound {bound:.1})",
        missed(&paced),
        missed(&fifo)
    );
}

/// Stalls injected into rendering are counted exactly: frames held until
/// they miss 2 and 3 refreshes (`--inject-stall F:Np`: N - 1/2 periods past
/// their deadline, whatever their render time) are counted as handed over 2
/// and 3 refreshes late (plus any refresh the pacer planned to skip before
/// them), and the viewer saw at least that many repeated refreshes (more
/// only if the compositor was late as well). Every total in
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
                "--skip-sync-test",
                "--calibration",
                &laptop(),
                "--gpu-load",
                "70",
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
        // Refreshes the pacer chose to skip before the target, where a frame
        // takes longer than one refresh can give (a slower machine): they
        // are rendering's too, and the viewer saw them.
        let skipped = at(i, "target_refresh") - at(i - 1, "shown_refresh") - 1;
        assert_eq!(
            at(i, "late_refreshes"),
            n + skipped,
            "{} after {}",
            frames[i],
            frames[i - 1]
        );
        assert!(at(i, "missed") >= n + skipped, "{}", frames[i]);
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
            "--skip-sync-test",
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
            "--skip-sync-test",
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
/// The windowed tests' layout: tests/data/tiny.toml's with a quarter of its
/// pixels, so that the load each test sets is the load it runs under on a
/// slower machine too (the file's header).
fn laptop() -> String {
    format!("{}/tests/data/windowed.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A compositor that dies mid-run: one line naming what happened (not a
/// flood of the Wayland library's own messages), a non-zero exit, and the
/// statistics of the frames shown so far, marked incomplete.
#[test]
fn a_compositor_that_dies_ends_the_run_with_one_line() {
    let mut w = Weston::start_sized("dies", [320, 200]);
    let path = temp("dies");
    let _ = std::fs::remove_file(&path);
    let onsets =
        std::env::temp_dir().join(format!("dioptra-onsets-{}-dies.csv", std::process::id()));
    let child = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(["run", "--skip-sync-test", "--calibration", &laptop()])
        .args(["--frames", "100000"])
        .args(["--stats", path.to_str().unwrap()])
        .args(["--onsets", onsets.to_str().unwrap()])
        .env("XDG_RUNTIME_DIR", &w.runtime)
        .env("WAYLAND_DISPLAY", &w.socket)
        .env_remove("DISPLAY")
        .env("DIOPTRA_VALIDATION", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let it show frames: until the onset log has rows (a slow machine takes
    // longer to start; a fixed sleep would be a bet on its speed).
    let start = Instant::now();
    let rows = || {
        std::fs::read_to_string(&onsets)
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    while rows() < 20 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no frames shown in 120 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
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
    // The onset log, flushed row by row, has every frame up to the end.
    let rows = std::fs::read_to_string(&onsets).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, frames);
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&onsets).ok();
}

/// The compositor's own period (ms): the lower quartile of the intervals
/// between frames it reports shown when they come as fast as FIFO takes
/// them (`--unpaced`, no sync test), the reference the sync test's figures
/// are checked against. Not the median: Weston headless repaints on a
/// timer, and a busy moment on the machine delays repaints, each interval
/// then longer, never shorter (one full run here measured 26.6 ms by the
/// median where the sync test then saw 25.2 ms, SD 0.03, three times).
fn compositor_period_ms(w: &Weston, name: &str) -> f64 {
    let path = temp(name);
    let s = stats(
        &w.run(&[
            "--skip-sync-test",
            "--calibration",
            &laptop(),
            "--unpaced",
            "--frames",
            "80",
            "--stats",
            path.to_str().unwrap(),
        ]),
        &path,
    );
    std::fs::remove_file(&path).ok();
    let mut v = shown_intervals(&s)[10..].to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 4]
}

/// The windowed layout (`laptop`) with its refresh set to `hz` and `extra` appended,
/// written to a temporary file.
fn tiny_with(name: &str, hz: f64, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(laptop()).unwrap();
    assert!(text.contains("refresh_hz = 60.0"));
    let text = text.replacen("refresh_hz = 60.0", &format!("refresh_hz = {hz}"), 1) + extra;
    let path = std::env::temp_dir().join(format!("dioptra-cal-{}-{name}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

/// The tolerances the sync tests pass. Weston's headless output is a timer
/// loop on a machine shared with other builds, not a display's crystal: its
/// valid intervals scatter by 0.2 to 1.3 ms SD per 50 and their mean runs up
/// to 2.5 % over the median (late repaints; BENCHMARKS.md "Start-up sync
/// test"), so the defaults (0.2 ms, 1 %) would test the machine's load, not
/// the sync test. The refusals are tested on figures far from these.
const WESTON_SD_MS: &str = "3.0";
const WESTON_PERIOD_PCT: &str = "5";

fn sync_run(w: &Weston, cal: &str, stats: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--calibration", cal, "--frames", "30"];
    args.extend(["--stats", stats.to_str().unwrap()]);
    args.extend(["--sync-tolerance-ms", WESTON_SD_MS]);
    args.extend(["--sync-period-tolerance-pct", WESTON_PERIOD_PCT]);
    args.extend(extra);
    w.run(&args)
}

/// The start-up sync test under Weston: with the calibration's refresh set to
/// the compositor's own, it passes, and its figures are the display's: at
/// least 50 valid intervals, SD within the tolerance, and a period within
/// the tolerance of the compositor's (measured independently, above) and of
/// the run's own period estimate.
#[test]
fn the_sync_test_passes_under_weston() {
    let w = Weston::start_sized("sync-pass", [320, 200]);
    let period = compositor_period_ms(&w, "sync-pass-ref");
    let cal = tiny_with("sync-pass", 1e3 / period, "");
    let path = temp("sync-pass");
    let s = stats(&sync_run(&w, cal.to_str().unwrap(), &path, &[]), &path);
    let t = &s["sync_test"];
    eprintln!("compositor {period:.3} ms; sync test {t}");
    assert_eq!(t["skipped"], false);
    assert_eq!(t["passed"], true);
    assert_eq!(t["source"], "presentation_time");
    let tries = t["tries"].as_array().unwrap();
    assert!((1..=3).contains(&tries.len()));
    let last = tries.last().unwrap();
    assert!(last["problem"].is_null(), "{last}");
    assert!(last["intervals"].as_u64().unwrap() >= 50, "{last}");
    assert!(last["sd_ms"].as_f64().unwrap() <= 3.0, "{last}");
    let measured = last["period_ms"].as_f64().unwrap();
    assert!(
        (measured / period - 1.0).abs() <= 0.05,
        "{measured} vs {period}"
    );
    let estimate = s["refresh_period_ms"].as_f64().unwrap();
    assert!(
        (estimate / period - 1.0).abs() <= 0.05,
        "{estimate} vs {period}"
    );
    assert_eq!(s["frames"], 30);
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&cal).ok();
}

/// The statistics of a refused run: the sync test failed after three tries,
/// no frame run; the one-line error names the problem of each try.
fn refused(o: &Output, path: &Path) -> (Vec<serde_json::Value>, String) {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "the sync test passed: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("error: sync test failed"), "{err}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    assert_eq!(s["sync_test"]["passed"], false, "{s}");
    assert_eq!(s["complete"], false);
    assert_eq!(s["frames"], 0);
    let tries = s["sync_test"]["tries"].as_array().unwrap().clone();
    assert_eq!(tries.len(), 3, "{s}");
    for t in &tries {
        assert!(err.contains(t["problem"].as_str().unwrap()), "{err}");
    }
    (tries, err)
}

/// The sync test refuses to run, with the figures, when: a stall injected
/// into every try (4 s before the 20th present) leaves fewer than 50 valid
/// intervals within 5 s; the intervals scatter more than the tolerance
/// (1 µs: no compositor keeps that); the calibration's refresh is not the
/// display's (tiny.toml's 60 Hz; Weston's headless output repaints every
/// 25 ms). A refused run begins no onset log.
#[test]
fn the_sync_test_refuses_a_stall_a_scatter_and_a_wrong_refresh() {
    let w = Weston::start_sized("sync-fail", [320, 200]);
    let period = compositor_period_ms(&w, "sync-fail-ref");
    let cal = tiny_with("sync-fail", 1e3 / period, "");
    let cal = cal.to_str().unwrap();
    let path = temp("sync-fail");
    let onsets =
        std::env::temp_dir().join(format!("dioptra-onsets-{}-refused.csv", std::process::id()));
    let _ = std::fs::remove_file(&onsets);
    let o = sync_run(
        &w,
        cal,
        &path,
        &[
            "--inject-stall",
            "sync:20:4000",
            "--onsets",
            onsets.to_str().unwrap(),
        ],
    );
    let (tries, err) = refused(&o, &path);
    for t in &tries {
        let n = t["intervals"].as_u64().unwrap();
        assert!(n < 50, "{t}");
        assert!(t["duration_ms"].as_f64().unwrap() >= 4000.0, "{t}");
        assert!(
            t["problem"].as_str().unwrap().contains("fewer than 50"),
            "{t}"
        );
        assert!(err.contains(&format!("{n} valid intervals")), "{err}");
    }
    assert!(!onsets.exists(), "a refused run began an onset log");

    let o = w.run(&[
        "--calibration",
        cal,
        "--frames",
        "30",
        "--stats",
        path.to_str().unwrap(),
        "--sync-tolerance-ms",
        "0.001",
        "--sync-period-tolerance-pct",
        WESTON_PERIOD_PCT,
    ]);
    let (tries, err) = refused(&o, &path);
    for t in &tries {
        let sd = t["sd_ms"].as_f64().unwrap();
        assert!(sd > 0.001 && t["intervals"].as_u64().unwrap() >= 50, "{t}");
        assert!(t["problem"].as_str().unwrap().starts_with("SD "), "{t}");
        assert!(err.contains(&format!("SD {sd:.3} ms")), "{err}");
    }

    let o = sync_run(&w, &laptop(), &path, &[]);
    let (tries, err) = refused(&o, &path);
    for t in &tries {
        // The display's period, not the calibration's: within the validity
        // window (±20 %) of the compositor's; far from 16.667 ms.
        let p = t["period_ms"].as_f64().unwrap();
        assert!((p / period - 1.0).abs() < 0.2, "{t}");
        assert!(t["problem"].as_str().unwrap().starts_with("period "), "{t}");
    }
    assert!(err.contains("16.667"), "{err}");
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(cal).ok();
}

/// Now on CLOCK_MONOTONIC (ns), as this process sees it.
fn monotonic_now() -> u64 {
    dioptra::display::clock::clock_id_now_ns(dioptra::display::clock::CLOCK_MONOTONIC).unwrap()
}

/// The onset log: one CSV row per frame, the same frames and times as the
/// statistics (shown times moved to CLOCK_MONOTONIC by the clock's origin,
/// plus the calibration's present-to-light delay), every onset between this
/// process's CLOCK_MONOTONIC before and after the run, and taken from the
/// compositor's feedback. In JSON lines, sequential mode names the plane.
#[test]
fn the_onset_log_has_a_row_per_frame_on_clock_monotonic() {
    let w = Weston::start_sized("onsets", [320, 200]);
    let cal = tiny_with("onsets", 60.0, "\n[timing]\npresent_to_light_ms = 5.0\n");
    let path = temp("onsets");
    let csv = std::env::temp_dir().join(format!("dioptra-onsets-{}.csv", std::process::id()));
    let before = monotonic_now();
    let s = stats(
        &w.run(&[
            "--skip-sync-test",
            "--calibration",
            cal.to_str().unwrap(),
            "--frames",
            "40",
            "--stats",
            path.to_str().unwrap(),
            "--onsets",
            csv.to_str().unwrap(),
        ]),
        &path,
    );
    let after = monotonic_now();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(header.contains(&"onset_monotonic_ns"), "{header:?}");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let frames = s["per_frame"].as_array().unwrap();
    assert_eq!(rows.len(), 40);
    assert_eq!(frames.len(), 40);
    let origin = s["clock_origin_monotonic_ns"].as_u64().unwrap();
    let light = 5_000_000u64;
    for (r, f) in rows.iter().zip(frames) {
        let u = |name: &str| r[col(name)].parse::<u64>().unwrap();
        assert_eq!(u("frame"), f["index"].as_u64().unwrap());
        assert_eq!(u("present_to_light_ns"), light);
        let onset = u("onset_monotonic_ns");
        assert_eq!(onset, origin + f["shown_ns"].as_u64().unwrap() + light);
        assert_eq!(
            u("intended_onset_monotonic_ns"),
            origin + f["target_ns"].as_u64().unwrap() + light
        );
        assert_eq!(u("missed"), f["missed"].as_u64().unwrap());
        assert_eq!(u("target_refresh"), f["target_refresh"].as_u64().unwrap());
        assert!(
            before < onset && onset < after + light,
            "{onset} not in {before}..{after}"
        );
        let source = r[col("onset_source")];
        match f["observed"].as_bool().unwrap() {
            true => assert_eq!(source, "presentation_time"),
            false => assert_eq!(source, "predicted"),
        }
        assert!(r[col("stimulus")] == "builtin:spin");
        assert!(r[col("plane")].is_empty());
    }

    let jsonl = std::env::temp_dir().join(format!("dioptra-onsets-{}.jsonl", std::process::id()));
    let s = stats(
        &w.run(&[
            "--skip-sync-test",
            "--calibration",
            &laptop(),
            "--sequential",
            "--frames",
            "12",
            "--stats",
            path.to_str().unwrap(),
            "--onsets",
            jsonl.to_str().unwrap(),
        ]),
        &path,
    );
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 12);
    for (r, f) in rows.iter().zip(s["per_frame"].as_array().unwrap()) {
        let plane = ["near", "mid", "far"][f["plane"].as_u64().unwrap() as usize];
        assert_eq!(r["plane"], plane);
        assert_eq!(r["present_to_light_ns"], 0);
        assert_eq!(
            r["onset_monotonic_ns"].as_u64().unwrap(),
            s["clock_origin_monotonic_ns"].as_u64().unwrap() + f["shown_ns"].as_u64().unwrap()
        );
    }
    for p in [&path, &csv, &jsonl, &cal] {
        std::fs::remove_file(p).ok();
    }
}

/// `--pattern flash:3` end to end: the onset log marks every 3rd frame as a
/// flash, and `dioptra timing check` reads that log back: edges made from
/// its flash onsets (a 7 ms panel, a diode that misses flash frame 30)
/// give that latency and that missed frame.
#[test]
fn flash_frames_are_logged_and_checked_against_a_diode() {
    let w = Weston::start_sized("flash", [320, 200]);
    let path = temp("flash");
    let csv = std::env::temp_dir().join(format!("dioptra-flash-{}.csv", std::process::id()));
    let diode = std::env::temp_dir().join(format!("dioptra-diode-{}.csv", std::process::id()));
    stats(
        &w.run(&[
            "--skip-sync-test",
            "--calibration",
            &laptop(),
            "--pattern",
            "flash:3",
            "--frames",
            "60",
            "--stats",
            path.to_str().unwrap(),
            "--onsets",
            csv.to_str().unwrap(),
        ]),
        &path,
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut edges = String::from("time_ns\n");
    let mut flashes = 0;
    for l in lines {
        let r: Vec<&str> = l.split(',').collect();
        let frame: u64 = r[col("frame")].parse().unwrap();
        assert_eq!(
            r[col("flash")],
            if frame.is_multiple_of(3) { "1" } else { "0" },
            "{l}"
        );
        if frame.is_multiple_of(3) {
            flashes += 1;
            if frame != 30 {
                let onset: u64 = r[col("onset_monotonic_ns")].parse().unwrap();
                edges += &format!("{}\n", onset + 7_000_000);
            }
        }
    }
    assert_eq!(flashes, 20);
    std::fs::write(&diode, edges).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(["timing", "check", "--same-clock", "--json", "--onsets"])
        .arg(&csv)
        .arg("--photodiode")
        .arg(&diode)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["flashes"], 20);
    assert_eq!(r["matched"], 19);
    assert_eq!(r["missed_frames"], serde_json::json!([30]));
    let l = &r["latency_ms"];
    assert!((l["mean"].as_f64().unwrap() - 7.0).abs() < 1e-6, "{l}");
    assert!(l["sd"].as_f64().unwrap() < 1e-6, "{l}");
    for p in [&path, &csv, &diode] {
        std::fs::remove_file(p).ok();
    }
}

/// The events of a `--control -` session: the script written to stdin,
/// JSON lines read from stdout.
fn control_session(w: &Weston, args: &[&str], script: &str) -> (Output, Vec<serde_json::Value>) {
    control_session_logged(w, args, script.as_bytes(), None)
}

/// As `control_session`, with `RUST_LOG` set to `log` (unset where None).
fn control_session_logged(
    w: &Weston,
    args: &[&str],
    script: &[u8],
    log: Option<&str>,
) -> (Output, Vec<serde_json::Value>) {
    use std::io::Write;
    let mut c = Command::new(env!("CARGO_BIN_EXE_dioptra"));
    match log {
        Some(filter) => c.env("RUST_LOG", filter),
        None => c.env_remove("RUST_LOG"),
    };
    let mut child = c
        .args(["run", "--control", "-"])
        .args(args)
        .env("XDG_RUNTIME_DIR", &w.runtime)
        .env("WAYLAND_DISPLAY", &w.socket)
        .env_remove("DISPLAY")
        .env("DIOPTRA_VALIDATION", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(script).unwrap();
    let o = child.wait_with_output().unwrap();
    let events = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    (o, events)
}

/// The grating's distance (D) and contrast, set before each of its shows in turn.
const SETS: [(f64, f64); 2] = [(2.0, 0.5), (3.0, 1.0)];

/// A scripted session of 20 trials (two stimuli built off the frame loop,
/// each shown for 6 refreshes, a blank between, the grating moved and faded
/// in place by a `set` before each of its shows; a wait for a key in trial
/// t10, whose key is replayed): every onset and offset is reported with the
/// compositor's refresh counts, and the length each offset reports is the
/// difference of those counts; every stimulus whose onset and offset frames
/// landed on their target refreshes, with no frame between late (by the
/// onset log), was shown for exactly 6 (a late onset moving its offset is
/// `a_late_onset_keeps_its_refreshes`); the onset log has a row per frame
/// naming what it showed, with the events' onset times; the replayed key arrives in
/// trial t10, at a frame between that trial's start and end; each set is
/// drawn from its show's onset frame on; a bad command or set is an error
/// event naming its key, and the run goes on.
#[test]
fn twenty_trials_under_weston() {
    let w = Weston::start_sized("trials", [320, 200]);
    let path = temp("trials");
    let onsets = std::env::temp_dir().join(format!("dioptra-trials-{}.csv", std::process::id()));
    let keys = std::env::temp_dir().join(format!("dioptra-trials-{}.keys", std::process::id()));
    // Trial t10 starts about 40 + 10 · 10 frames in and waits up to 80.
    std::fs::write(&keys, "# a response in trial t10\n170 Left\n").unwrap();
    let mut script = String::from(
        "{\"cmd\":\"load\",\"stimulus\":\"g\",\"scene\":\"builtin:grating?cpd=4&diopters=2.2\"}\n\
         {\"cmd\":\"load\",\"stimulus\":\"f\",\"scene\":\"builtin:fronto\"}\n\
         {\"cmd\":\"blank\",\"refreshes\":40}\n\
         {\"cmd\":\"dance\"}\n\
         {\"cmd\":\"set\",\"stimulus\":\"g\",\"diopters\":0}\n\
         {\"cmd\":\"set\",\"stimulus\":\"f\",\"contrast\":0.5}\n",
    );
    for t in 0..20 {
        let stim = if t % 2 == 0 { "g" } else { "f" };
        script += &format!("{{\"cmd\":\"trial_start\",\"trial\":\"t{t:02}\"}}\n");
        if t % 2 == 0 {
            // The grating moved and faded in place, trial by trial.
            let (d, c) = SETS[(t / 2) % 2];
            script += &format!(
                "{{\"cmd\":\"set\",\"stimulus\":\"g\",\"diopters\":{d},\"contrast\":{c}}}\n"
            );
        }
        script += &format!("{{\"cmd\":\"show\",\"stimulus\":\"{stim}\",\"refreshes\":6}}\n");
        script += "{\"cmd\":\"blank\",\"refreshes\":4}\n";
        if t == 10 {
            script += "{\"cmd\":\"wait_key\",\"timeout_ms\":2000}\n";
        }
        script += "{\"cmd\":\"trial_end\"}\n";
    }
    script += "{\"cmd\":\"quit\"}\n";
    let (o, ev) = control_session(
        &w,
        &[
            "--skip-sync-test",
            "--calibration",
            &laptop(),
            "--keys",
            keys.to_str().unwrap(),
            "--onsets",
            onsets.to_str().unwrap(),
            "--stats",
            path.to_str().unwrap(),
        ],
        &script,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let of = |kind: &str| -> Vec<&serde_json::Value> {
        ev.iter().filter(|e| e["event"] == kind).collect()
    };
    assert_eq!(of("loaded").len(), 2);
    // Not a command (no key); diopters 0 (refused as read); a set with no
    // object named on fronto's six (refused when reached).
    let errors: Vec<_> = of("error").iter().map(|e| e["key"].clone()).collect();
    assert_eq!(errors.len(), 3, "{ev:?}");
    for key in [serde_json::Value::Null, "diopters".into(), "object".into()] {
        assert!(errors.contains(&key), "{ev:?}");
    }
    let sets = of("set");
    assert_eq!(sets.len(), 10, "{ev:?}");
    // The onset log: a row per frame (checked below), its `missed` the
    // refreshes that showed the frame before it again.
    let text = std::fs::read_to_string(&onsets).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let missed_in = |frames: std::ops::RangeInclusive<u64>| -> u64 {
        frames
            .map(|f| rows[f as usize][6].parse::<u64>().unwrap())
            .sum()
    };
    let (on, off) = (of("onset"), of("offset"));
    assert_eq!(on.len(), 20);
    assert_eq!(off.len(), 20);
    let mut exact = 0;
    for (t, (a, b)) in on.iter().zip(&off).enumerate() {
        let trial = format!("t{t:02}");
        assert_eq!(a["trial"], trial.as_str());
        assert_eq!(b["trial"], trial.as_str());
        assert_eq!(a["stimulus"], if t % 2 == 0 { "g" } else { "f" });
        assert_eq!(b["onset_frame"], a["frame"]);
        if t % 2 == 0 {
            // Reached just before the show: drawn from its onset frame on.
            let set = sets[t / 2];
            assert_eq!(set["trial"], trial.as_str());
            assert_eq!(set["frame"], a["frame"], "{set} {a}");
            let (d, c) = SETS[(t / 2) % 2];
            assert_eq!(
                (set["diopters"].as_f64(), set["contrast"].as_f64()),
                (Some(d), Some(c))
            );
        }
        let (ra, rb) = (
            a["refresh"].as_u64().unwrap(),
            b["refresh"].as_u64().unwrap(),
        );
        assert_eq!(b["refreshes"].as_u64().unwrap(), rb - ra, "{a} {b}");
        let on_time = |e: &serde_json::Value| e["refresh"] == e["target_refresh"];
        // The offset is the first frame planned for the onset's refresh + 6
        // or later: where a frame after the onset was late (the offset
        // itself or one before it), the pacer plans the rest up to that many
        // refreshes further (their `missed`), and the stimulus stays up
        // until the offset shows, on time for its own target.
        if on_time(a) && on_time(b) {
            let (fa, fb) = (a["frame"].as_u64().unwrap(), b["frame"].as_u64().unwrap());
            let late = missed_in(fa + 1..=fb);
            assert_eq!(b["missed"].as_u64().unwrap(), missed_in(fb..=fb));
            assert!((6..=6 + late).contains(&(rb - ra)), "{a} {b}");
            if late == 0 {
                assert_eq!(rb - ra, 6, "{a} {b}");
                exact += 1;
            }
        }
    }
    eprintln!("{exact} of 20 stimuli with both edges on time and none late before its offset");
    // Not vacuous: some were (a run where none is has missed every sixth
    // refresh or more, and fails the pacing tests too). How many depends on
    // the machine's load, so no more is asked.
    assert!(exact >= 1, "no stimulus with both edges on time");

    // The key, in the trial whose frames it arrived among.
    let key = of("key");
    assert_eq!(key.len(), 1, "{ev:?}");
    assert_eq!(key[0]["key"], "Left");
    assert_eq!(key[0]["frame"], 170);
    assert_eq!(key[0]["trial"], "t10");
    let frame_of = |kind: &str| {
        of(kind)
            .iter()
            .find(|e| e["trial"] == "t10")
            .map(|e| e["frame"].as_u64().unwrap())
            .unwrap()
    };
    assert!(frame_of("trial_start") <= 170 && 170 <= frame_of("trial_end"));
    assert!(of("timeout").is_empty(), "the key ended the wait");

    // Every frame has its row, naming what it showed; onsets agree.
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(rows.len() as u64, s["frames"].as_u64().unwrap());
    for e in &on {
        let r = &rows[e["frame"].as_u64().unwrap() as usize];
        assert_eq!(r[1], e["stimulus"].as_str().unwrap());
        assert_eq!(r[10], e["trial"].as_str().unwrap());
        assert_eq!(
            r[4].parse::<u64>().unwrap(),
            e["onset_monotonic_ns"].as_u64().unwrap()
        );
    }
    for e in &off {
        assert_eq!(rows[e["frame"].as_u64().unwrap() as usize][1], "blank");
    }
    for p in [&path, &onsets, &keys] {
        std::fs::remove_file(p).ok();
    }
}

/// `show N` is N refreshes from the one that first showed the stimulus:
/// the first onset held a refresh past its deadline (`--inject-stall
/// onset:1:1p`) is shown late, and its offset moves with it: the offset is
/// the first frame planned for the onset's refresh + 10 or later (by the
/// onset log), so the display counts 10 refreshes between onset and offset
/// where the offset was planned for that refresh and landed on it (more
/// only if it came late, which its event says, or rendering could not make
/// that refresh; never 9, what keeping the offset's planned refresh gave).
/// The second show, not held, likewise. At a set GPU load of 70 %.
#[test]
fn a_late_onset_keeps_its_refreshes() {
    let w = Weston::start_sized("late-onset", [320, 200]);
    let script =
        "{\"cmd\":\"load\",\"stimulus\":\"g\",\"scene\":\"builtin:grating?cpd=4&diopters=2.2\"}\n\
                  {\"cmd\":\"blank\",\"refreshes\":30}\n\
                  {\"cmd\":\"show\",\"stimulus\":\"g\",\"refreshes\":10}\n\
                  {\"cmd\":\"blank\",\"refreshes\":6}\n\
                  {\"cmd\":\"show\",\"stimulus\":\"g\",\"refreshes\":10}\n\
                  {\"cmd\":\"blank\",\"refreshes\":6}\n\
                  {\"cmd\":\"quit\"}\n";
    let refresh = |e: &serde_json::Value, key: &str| e[key].as_u64().unwrap();
    let events = |ev: &[serde_json::Value], kind: &str| -> Vec<serde_json::Value> {
        ev.iter().filter(|e| e["event"] == kind).cloned().collect()
    };
    // The held onset missed its refresh, by the compositor's count. Where
    // the compositor was itself late (its headless cycle stretches on a
    // machine too busy to repaint on time), a frame held past its deadline
    // can still make its refresh: that run is not a test of the offset's
    // move, so it runs again, three times at most.
    let log = scratch("late-onset-onsets.csv");
    let mut tries = 0;
    let (on, off) = loop {
        tries += 1;
        let (o, ev) = control_session(
            &w,
            &[
                "--skip-sync-test",
                "--calibration",
                &laptop(),
                "--gpu-load",
                "70",
                "--inject-stall",
                "onset:1:1p",
                "--onsets",
                log.to_str().unwrap(),
            ],
            script,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (on, off) = (events(&ev, "onset"), events(&ev, "offset"));
        assert_eq!((on.len(), off.len()), (2, 2), "{ev:?}");
        let moved = refresh(&on[0], "refresh") > refresh(&on[0], "target_refresh");
        if moved || tries == 3 {
            assert!(
                moved,
                "the held onset made its refresh {tries} times: {}",
                on[0]
            );
            break (on, off);
        }
        eprintln!("the held onset made its refresh; again");
    };
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    for (a, b) in on.iter().zip(&off) {
        let shown = refresh(b, "refreshes");
        assert_eq!(shown, refresh(b, "refresh") - refresh(a, "refresh"));
        assert!(shown >= 10, "shortened: {a} {b}");
        // The offset is the first frame planned for the refresh the onset
        // moved it to or later, by the run's onset log (each frame's
        // planned refresh): every frame between planned earlier.
        let moved_to = refresh(a, "refresh") + 10;
        let (first, last) = (refresh(a, "frame"), refresh(b, "frame"));
        let planned = |f: u64| -> u64 {
            let row = rows
                .iter()
                .find(|r| r[0].parse::<u64>().unwrap() == f)
                .unwrap_or_else(|| panic!("frame {f} not in the onset log"));
            row[2].parse().unwrap()
        };
        for f in first..last {
            assert!(
                planned(f) < moved_to,
                "frame {f} shows the stimulus at or after refresh {moved_to}: {a} {b}"
            );
        }
        assert!(
            planned(last) >= moved_to,
            "the offset planned before refresh {moved_to}: {a} {b}"
        );
        // Exactly 10 where the offset's frame was planned for that refresh
        // and shown there. (Planned later, because rendering was behind and
        // could not make it, it is the pacer's planned skip: on a slow
        // machine the held onset's frame missed 2 refreshes and the offset
        // was planned for 43 where the onset at 32 moved it to 42.)
        if b["refresh"] == b["target_refresh"] && planned(last) == moved_to {
            assert_eq!(shown, 10, "{a} {b}");
        }
    }
    std::fs::remove_file(&log).ok();
}

/// The Python client and the example experiment (a two-interval depth
/// judgement at three distances, standard library only, one grating moved
/// by `set`): six trials run and write one CSV row each, with both
/// intervals' lengths as the display counted them and the distance each
/// was set to, by the display's `set` events. The lengths are checked
/// against the run's onset log (`--onsets`, its own record of every frame):
/// each interval is as many refreshes as the log shows the grating for, and
/// exactly the 6 asked for unless a frame of it was shown late or a hitch
/// after the one before. The check holds at any load: on a machine where
/// frames miss, the log says which.
#[test]
fn the_python_example_writes_a_row_per_trial() {
    let w = Weston::start_sized("python", [320, 200]);
    let out = std::env::temp_dir().join(format!("dioptra-responses-{}.csv", std::process::id()));
    let onsets = scratch("python-onsets.csv");
    let o = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/depth_judgement.py"
        ))
        .args(["--dioptra", env!("CARGO_BIN_EXE_dioptra"), "--out"])
        .arg(&out)
        .args([
            "--trials-per-distance",
            "2",
            "--refreshes",
            "6",
            "--timeout-ms",
            "100",
        ])
        .args(["--", "--skip-sync-test", "--calibration", &laptop()])
        .args(["--onsets", onsets.to_str().unwrap()])
        .env("XDG_RUNTIME_DIR", &w.runtime)
        .env("WAYLAND_DISPLAY", &w.socket)
        .env_remove("DISPLAY")
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .expect("python3 runs the example");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let log = onset_log(&onsets);
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0][0], "trial");
    assert_eq!(rows.len(), 7, "{text}");
    let mut refs = Vec::new();
    for r in &rows[1..] {
        let (reference, test): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
        assert!(((test - reference).abs() - 0.2).abs() < 1e-9, "{r:?}");
        assert!(r[3] == "1" || r[3] == "2");
        // No key within 100 ms: no response.
        assert_eq!(r[4], "");
        // Both intervals, as long as the display showed them: as the onset
        // log counts them, and 6 where no frame of them missed.
        let n: Vec<u64> = r[8].split(' ').map(|x| x.parse().unwrap()).collect();
        let logged = intervals_in_log(&log, r[0], "g");
        assert_eq!(n.len(), 2, "{r:?}");
        assert_eq!(
            n,
            logged.iter().map(|i| i.refreshes).collect::<Vec<_>>(),
            "{r:?} vs the onset log's {logged:?}"
        );
        for i in &logged {
            if !i.late {
                assert_eq!(i.refreshes, 6, "{r:?}: {logged:?}");
            }
        }
        // The one grating was set to each interval's distance, in order.
        let shown: Vec<f64> = r[9].split(' ').map(|x| x.parse().unwrap()).collect();
        let want = if r[3] == "1" {
            [test, reference]
        } else {
            [reference, test]
        };
        assert_eq!(shown, want, "{r:?}");
        refs.push(reference);
    }
    for d in [2.0, 2.5, 3.0] {
        assert_eq!(refs.iter().filter(|&&r| r == d).count(), 2, "{refs:?}");
    }
    std::fs::remove_file(&out).ok();
    std::fs::remove_file(&onsets).ok();
}

/// One row of an onset log.
struct LogRow {
    stimulus: String,
    /// Refreshes that showed the frame before this one again.
    missed: u64,
    trial: String,
    /// Since the frame before was shown (ns; 0 for the first).
    interval_ns: u64,
}

/// An onset log's rows.
fn onset_log(path: &Path) -> Vec<LogRow> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (stimulus, missed, trial) = (col("stimulus"), col("missed"), col("trial"));
    let onset = col("onset_monotonic_ns");
    let mut last = None;
    r.records()
        .map(|row| {
            let row = row.unwrap();
            let at: u64 = row[onset].parse().unwrap();
            let interval_ns = last.map_or(0, |l| at.saturating_sub(l));
            last = Some(at);
            LogRow {
                stimulus: row[stimulus].to_string(),
                missed: row[missed].parse().unwrap(),
                trial: row[trial].to_string(),
                interval_ns,
            }
        })
        .collect()
}

/// One stretch of a stimulus on screen, from the onset log.
#[derive(Debug)]
struct LoggedInterval {
    /// Refreshes from its first frame's to the next stimulus's first frame's.
    refreshes: u64,
    /// Whether any of its frames, or the frame after its last, was shown
    /// late: a miss moves an end or holds a frame longer.
    late: bool,
}

/// The stretches of `stimulus` within `trial`. A row's `missed` counts the
/// refreshes that showed the frame before it again, so a frame is on
/// screen for 1 + the next row's `missed` refreshes. A stretch is late
/// where a frame of it, or the one after it, missed, or came a hitch after
/// the frame before (over 1.1 of the log's median interval: Weston's
/// headless cycle stretches on a machine too busy to repaint on time, and
/// then fewer repaints than planned fit a stimulus).
fn intervals_in_log(log: &[LogRow], trial: &str, stimulus: &str) -> Vec<LoggedInterval> {
    let period = median(log.iter().skip(1).map(|r| r.interval_ns as f64).collect());
    let mut out: Vec<LoggedInterval> = Vec::new();
    for (i, r) in log.iter().enumerate() {
        if r.trial != trial || r.stimulus != stimulus {
            continue;
        }
        let same = |o: &LogRow| o.stimulus == r.stimulus && o.trial == r.trial;
        if i == 0 || !same(&log[i - 1]) {
            out.push(LoggedInterval {
                refreshes: 0,
                late: false,
            });
        }
        let next = log.get(i + 1);
        let last = out.last_mut().unwrap();
        last.refreshes += 1 + next.map_or(0, |n| n.missed);
        let hitch = |o: &LogRow| o.interval_ns as f64 > 1.1 * period;
        last.late |= r.missed > 0 || hitch(r) || next.is_some_and(|n| n.missed > 0 || hitch(n));
    }
    out
}

/// `--control SOCKET`: the run makes a Unix socket, takes its one client's
/// commands and answers on it; a bad command is an error event there, and
/// the socket is gone after the run.
#[test]
fn trials_over_a_unix_socket() {
    let w = Weston::start_sized("socket", [320, 200]);
    let (o, events, sock) = socket_session(
        &w,
        b"{\"cmd\":\"load\",\"stimulus\":\"g\",\"scene\":\"builtin:grating?cpd=2\"}\n\
          {\"cmd\":\"show\",\"stimulus\":\"nothing\",\"refreshes\":3}\n\
          {\"cmd\":\"trial_start\",\"trial\":\"only\"}\n\
          {\"cmd\":\"show\",\"stimulus\":\"g\",\"refreshes\":3}\n\
          {\"cmd\":\"trial_end\"}\n{\"cmd\":\"quit\"}\n",
    );
    let kinds: Vec<&str> = events
        .iter()
        .map(|e| e["event"].as_str().unwrap())
        .collect();
    for k in [
        "loaded",
        "error",
        "trial_start",
        "onset",
        "offset",
        "trial_end",
    ] {
        assert!(kinds.contains(&k), "{kinds:?}");
    }
    let err = events.iter().find(|e| e["event"] == "error").unwrap();
    assert!(
        err["message"].as_str().unwrap().contains("'nothing'"),
        "{err}"
    );
    let onset = events.iter().find(|e| e["event"] == "onset").unwrap();
    assert_eq!(onset["trial"], "only");
    // Stdout has the summary only: the events went to the socket.
    assert!(String::from_utf8_lossy(&o.stdout).contains("frames"));
    assert!(!sock.exists(), "the socket outlived the run");
}

/// `run --control SOCKET` under `w`: `script` written to the socket, the
/// events read back from it, the run's output, and the socket's path.
fn socket_session(w: &Weston, script: &[u8]) -> (Output, Vec<serde_json::Value>, PathBuf) {
    use std::io::{BufRead, Write};
    let sock = w.runtime.join("trials.sock");
    let child = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args([
            "run",
            "--skip-sync-test",
            "--calibration",
            &laptop(),
            "--control",
        ])
        .arg(&sock)
        .env("XDG_RUNTIME_DIR", &w.runtime)
        .env("WAYLAND_DISPLAY", &w.socket)
        .env_remove("DISPLAY")
        .env("DIOPTRA_VALIDATION", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !sock.exists() {
        assert!(start.elapsed() < Duration::from_secs(20), "no socket");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut s = std::os::unix::net::UnixStream::connect(&sock).unwrap();
    s.write_all(script).unwrap();
    let events: Vec<serde_json::Value> = std::io::BufReader::new(s)
        .lines()
        .map(|l| serde_json::from_str(&l.unwrap()).unwrap())
        .collect();
    let o = child.wait_with_output().unwrap();
    (o, events, sock)
}

/// A command line over the 1 MiB bound and one that is not UTF-8, through
/// stdin and through the socket: each is one `error` event with `key` null
/// echoing only its first bytes (the overlong one with its length), and the
/// commands after them still run (the show's onset and offset arrive).
#[test]
fn an_overlong_or_undecodable_line_is_an_error_and_the_stream_goes_on() {
    let mut script =
        b"{\"cmd\":\"load\",\"stimulus\":\"g\",\"scene\":\"builtin:grating?cpd=2\"}\n".to_vec();
    let long = 3 << 20;
    script.extend(std::iter::repeat_n(b'x', long));
    script.extend_from_slice(b"\n{\"cmd\":\xff\xfe}\n");
    script.extend_from_slice(
        b"{\"cmd\":\"show\",\"stimulus\":\"g\",\"refreshes\":3}\n{\"cmd\":\"quit\"}\n",
    );
    let check = |events: &[serde_json::Value], out_bytes: usize, via: &str| {
        let errors: Vec<&serde_json::Value> =
            events.iter().filter(|e| e["event"] == "error").collect();
        assert_eq!(errors.len(), 2, "{via}: {events:?}");
        assert!(
            errors.iter().all(|e| e["key"].is_null()),
            "{via}: {errors:?}"
        );
        assert_eq!(errors[0]["line_bytes"], long, "{via}");
        assert!(errors[0]["line"].as_str().unwrap().len() <= 64, "{via}");
        assert!(
            errors[1]["message"].as_str().unwrap().contains("not UTF-8"),
            "{via}"
        );
        for kind in ["loaded", "onset", "offset"] {
            assert!(
                events.iter().any(|e| e["event"] == kind),
                "{via}: no {kind}: {events:?}"
            );
        }
        // Nothing echoed the 3 MiB back.
        assert!(out_bytes < 64 << 10, "{via}: {out_bytes} bytes of events");
    };
    let w = Weston::start_sized("abuse", [320, 200]);
    let args = ["--skip-sync-test", "--calibration", &laptop()];
    let (o, events) = control_session_logged(&w, &args, &script, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check(&events, o.stdout.len(), "stdin");
    let (o, events, _) = socket_session(&w, &script);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes: usize = events.iter().map(|e| e.to_string().len() + 1).sum();
    check(&events, bytes, "socket");
}

/// `run --pattern` (src/pattern/): the pattern's layers go through the
/// present pass every frame, with no scene pass, validation clean.
#[test]
fn a_pattern_runs_under_a_compositor() {
    let w = Weston::start("pattern");
    let path = temp("pattern");
    let s = stats(
        &w.run(&[
            "--skip-sync-test",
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
        "--skip-sync-test",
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
        "--skip-sync-test",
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
            "size_px = [24, 11]\n",
            "size_px = [24, 11]\nshift_px = [3.0, 0.0]\n",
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
        "--skip-sync-test",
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
    // The kind and the line, through the library, and the run's one line
    // is that error's, word for word.
    use dioptra::display::keys::{load, KeysError, KeysProblem};
    let want = KeysError {
        file: keys.display().to_string(),
        line: 2,
        problem: KeysProblem::UnknownKey("Sideways".into()),
    };
    assert_eq!(load(&keys).unwrap_err(), want);
    assert_eq!(
        stderr.trim().strip_prefix("error: "),
        Some(want.to_string().as_str())
    );
    assert_eq!(std::fs::read(&cal).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `RUST_LOG=dioptra=debug` shows the pacer's decisions and the control
/// channel's traffic on stderr, while stdout stays the event stream; without
/// it, stderr has none of that.
#[test]
fn rust_log_shows_pacing_and_control_traffic() {
    let w = Weston::start_sized("log", [1280, 800]);
    let script =
        "{\"cmd\":\"load\",\"stimulus\":\"g\",\"scene\":\"builtin:grating?cpd=4&diopters=2.2\"}\n\
                  {\"cmd\":\"show\",\"stimulus\":\"g\",\"refreshes\":5}\n{\"cmd\":\"quit\"}\n";
    let args = ["--skip-sync-test", "--calibration", &laptop()];
    let (o, events) = control_session_logged(&w, &args, script.as_bytes(), Some("dioptra=debug"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(events.iter().any(|e| e["event"] == "onset"), "{events:?}");
    let lines = |what: &str| err.lines().filter(|l| l.contains(what)).count();
    assert!(
        lines("DEBUG dioptra::display::pacer] pacer: frame") >= 5,
        "{err}"
    );
    assert!(lines("control: command {\"cmd\":\"load\"") == 1, "{err}");
    assert!(lines("control: event {\"event\":\"onset\"") == 1, "{err}");
    assert!(
        lines("DEBUG dioptra::gpu::physical_device] device") >= 1,
        "{err}"
    );
    assert!(lines("GPU passes:") >= 5, "{err}");

    let (o, _) = control_session_logged(&w, &args, script.as_bytes(), None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("DEBUG"), "{err}");
    assert!(!err.contains("control: "), "{err}");
}

/// A path in the temporary folder, named as given (nothing made there).
fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dioptra-run-{}-{name}", std::process::id()))
}

/// The monitor pixels the windowed layout's tiles cover.
fn tile_pixels() -> usize {
    let cal = dioptra::calibration::Calibration::load(Path::new(&laptop())).unwrap();
    cal.tiles
        .iter()
        .map(|t| (t.size[0] * t.size[1]) as usize)
        .sum()
}

/// PNG pixels as RGB codes.
fn png_codes(path: &Path) -> Vec<[u16; 3]> {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    img.to_rgb16()
        .pixels()
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// `render --filter optimal` into a folder (the layers it presents are
/// exactly its PNGs), for the tiny layout.
fn optimal_folder(name: &str) -> PathBuf {
    let dir = temp(name);
    let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args([
            "render",
            "--calibration",
            &laptop(),
            "--scene",
            "builtin:occlusion",
        ])
        .args([
            "--filter",
            "optimal",
            "--iterations",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir
}

/// A decomposed folder shown by `run --scene DIR` (issue 25, section 1):
/// the display image the run sent (read back, `--display-out`) is the one
/// `render` wrote, code for code; through the control channel the folder
/// loads and shows, and a `set` on it is an error event with its key.
#[test]
fn a_decomposed_folder_is_shown_as_render_wrote_it() {
    let w = Weston::start("folder");
    let dir = optimal_folder("folder-layers");
    let out = scratch("folder-shown.png");
    let o = w.run(&[
        "--skip-sync-test",
        "--calibration",
        &laptop(),
        "--scene",
        dir.to_str().unwrap(),
        "--frames",
        "20",
        "--display-out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (shown, wrote) = (png_codes(&out), png_codes(&dir.join("display.png")));
    assert_eq!(shown.len(), wrote.len());
    let differing = shown.iter().zip(&wrote).filter(|(a, b)| a != b).count();
    assert_eq!(differing, 0, "{differing} of {} pixels differ", shown.len());
    // Not vacuous: the folder's display is not black (over a tenth of the
    // tiles' pixels lit; the rest of the monitor is outside every tile).
    let lit = wrote.iter().filter(|p| p[0] > 0).count();
    assert!(
        lit > tile_pixels() / 10,
        "{lit} of {} tile pixels lit",
        tile_pixels()
    );

    let script = format!(
        "{{\"cmd\":\"load\",\"stimulus\":\"f\",\"scene\":\"{d}\"}}\n\
         {{\"cmd\":\"set\",\"stimulus\":\"f\",\"diopters\":2.0}}\n\
         {{\"cmd\":\"show\",\"stimulus\":\"f\",\"refreshes\":5}}\n{{\"cmd\":\"quit\"}}\n",
        d = dir.display()
    );
    let args = ["--skip-sync-test", "--calibration", &laptop()];
    let (o, events) = control_session(&w, &args, &script);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let of = |kind: &str| {
        events
            .iter()
            .filter(|e| e["event"] == kind)
            .collect::<Vec<_>>()
    };
    assert!(
        of("loaded").iter().any(|e| e["stimulus"] == "f"),
        "{events:?}"
    );
    assert!(
        of("onset").iter().any(|e| e["stimulus"] == "f"),
        "{events:?}"
    );
    let errors = of("error");
    assert_eq!(errors.len(), 1, "{events:?}");
    assert_eq!(errors[0]["key"], "stimulus", "{events:?}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&out);
}

/// `run --filter optimal:N` (issue 25, section 3): each frame decomposes
/// its own render on the GPU before the present pass. The display image the
/// run sent (read back) is the one `render --filter optimal:N --decompose-on
/// cpu` presents for the same scene, within one code (the GPU-vs-CPU
/// tolerance of the layers, 1e-3 of full scale, is a quarter of an 8-bit
/// code), and not the tent's. Bad input: one line, no window.
#[test]
fn run_decomposes_each_frame_as_render_does() {
    let w = Weston::start("optimal-live");
    let render = |name: &str, filter: &[&str]| -> PathBuf {
        let dir = scratch(name);
        let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
            .args([
                "render",
                "--calibration",
                &laptop(),
                "--scene",
                "builtin:occlusion",
                "--out",
                dir.to_str().unwrap(),
            ])
            .args(filter)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        dir
    };
    let cpu = render(
        "optimal-live-cpu",
        &["--filter", "optimal:2", "--decompose-on", "cpu"],
    );
    let tent = render("optimal-live-tent", &[]);
    let out = scratch("optimal-live.png");
    let o = w.run(&[
        "--skip-sync-test",
        "--calibration",
        &laptop(),
        "--scene",
        "builtin:occlusion",
        "--filter",
        "optimal:2",
        "--frames",
        "3",
        "--display-out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shown = png_codes(&out);
    let tent_codes = png_codes(&tent.join("display.png"));
    // The codes the CPU's layers give, each moved by the tolerance down and
    // up (the present pass's CPU reference; the encoding is monotone, and
    // steep in the dark, where 1e-3 spans several codes).
    let cal = dioptra::calibration::Calibration::load(Path::new(&laptop())).unwrap();
    let layers = dioptra::render::layers_dir::load(&cpu, &cal).unwrap();
    let moved = |by: f32| {
        let mut l = layers.clone();
        for t in &mut l.texels {
            for c in t.iter_mut().take(3) {
                *c = (*c + by).clamp(0.0, 1.0);
            }
        }
        dioptra::render::present_reference::present(&cal, &l)
    };
    let (low, high) = (moved(-1e-3), moved(1e-3));
    assert_eq!(shown.len(), low.len());
    let outside = shown
        .iter()
        .zip(low.iter().zip(&high))
        .filter(|(s, (l, h))| {
            // png_codes widens 8-bit codes to 16 bits (x 257).
            (0..3).any(|c| s[c] / 257 + 1 < l[c] || s[c] / 257 > h[c] + 1)
        })
        .count();
    assert_eq!(
        outside, 0,
        "{outside} pixels of the shown display lie outside render's within 1e-3 of full scale"
    );
    // Not vacuous: the decomposition changed what the tent showed.
    let changed = shown
        .iter()
        .zip(&tent_codes)
        .filter(|(a, b)| (0..3).any(|c| a[c].abs_diff(b[c]) > 2))
        .count();
    assert!(
        changed > tile_pixels() / 100,
        "only {changed} of {} tile pixels differ from the tent's",
        tile_pixels()
    );

    // Bad input, before any window: optimal:0 (clap's error, naming the
    // flag), and a folder's layers (one line).
    let cal = laptop();
    let zero = w.run(&[
        "--skip-sync-test",
        "--calibration",
        cal.as_str(),
        "--filter",
        "optimal:0",
    ]);
    let err = String::from_utf8_lossy(&zero.stderr);
    assert_eq!(zero.status.code(), Some(2), "{err}");
    assert!(
        err.lines().next().unwrap().contains("'--filter <FILTER>'"),
        "{err}"
    );
    let folder = w.run(&[
        "--skip-sync-test",
        "--calibration",
        cal.as_str(),
        "--filter",
        "optimal",
        "--scene",
        tent.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&folder.stderr);
    assert!(!folder.status.success(), "a folder's layers decomposed");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: --filter optimal: "), "{err}");
    for d in [&cpu, &tent] {
        let _ = std::fs::remove_dir_all(d);
    }
    let _ = std::fs::remove_file(&out);
}

/// A folder made for another display, or missing a layer: one line naming
/// the folder and the key, before any window, nothing written.
#[test]
fn a_folder_for_another_display_is_refused_in_one_line() {
    let w = Weston::start("badfolder");
    let dir = scratch("badfolder");
    let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args([
            "render",
            "--calibration",
            &laptop(),
            "--scene",
            "builtin:occlusion",
        ])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The same folder, shown through a display with its far plane moved.
    let text = std::fs::read_to_string(laptop()).unwrap();
    let moved = scratch("badfolder-moved.toml");
    let far = "diopters = 1.87";
    assert!(text.contains(far), "the layout's far plane");
    std::fs::write(&moved, text.replacen(far, "diopters = 1.80", 1)).unwrap();
    let out = scratch("badfolder.png");
    let refused = |cal: &str, key: &str| {
        let o = w.run(&[
            "--skip-sync-test",
            "--calibration",
            cal,
            "--scene",
            dir.to_str().unwrap(),
            "--display-out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "shown");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        let line = err.trim().strip_prefix("error: ").unwrap();
        assert!(
            line.starts_with(&format!("{}: {key}: ", dir.display())),
            "{line}"
        );
        assert!(!out.exists(), "wrote {}", out.display());
    };
    refused(moved.to_str().unwrap(), "planes[2]");
    std::fs::remove_file(dir.join("layers/right-mid.png")).unwrap();
    refused(&laptop(), "layers/right-mid.png");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&moved);
}
