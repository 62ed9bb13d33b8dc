//! `dioptra timing check` as a user runs it, on synthetic logs: an onset log
//! as `dioptra run --pattern flash:3 --onsets` writes it, and photodiode
//! edges made from its flash onsets with a known latency, jitter, clock
//! offset and drift, a flash the diode missed and an edge too many.

use std::path::PathBuf;
use std::process::{Command, Output};

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .output()
        .unwrap()
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dioptra-timing-{}-{name}", std::process::id()))
}

/// A deterministic jitter in [-1, 1].
fn wobble(k: usize) -> f64 {
    ((k as f64 * 78.233).sin() * 43758.5453).rem_euclid(1.0) * 2.0 - 1.0
}

/// 600 frames of 25 ms from 5,000 s of CLOCK_MONOTONIC, every 3rd a flash,
/// every 50th a refresh late (onsets are what was shown, not a grid).
fn onset_log() -> (String, Vec<(u64, f64)>) {
    let mut text = String::from(
        "frame,stimulus,target_refresh,intended_onset_monotonic_ns,onset_monotonic_ns,onset_source,missed,plane,flash,present_to_light_ns\n",
    );
    let mut flashes = Vec::new();
    let mut refresh = 0u64;
    for f in 0..600u64 {
        let missed = (f > 0 && f % 50 == 0) as u64;
        refresh += missed;
        let onset = 5_000_000_000_000u64 + refresh * 25_000_000;
        let flash = f % 3 == 0;
        text += &format!(
            "{f},\"builtin:grating?cpd=4&diopters=2.2\",{refresh},{onset},{onset},presentation_time,{missed},,{},0\n",
            flash as u8
        );
        if flash {
            flashes.push((f, onset as f64));
        }
        refresh += 1;
    }
    (text, flashes)
}

fn check(onsets: &str, diode: &str, extra: &[&str]) -> Output {
    // Tests run in parallel: a fresh pair of files per call.
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let (o, d) = (
        temp(&format!("{n}-onsets.csv")),
        temp(&format!("{n}-diode.csv")),
    );
    std::fs::write(&o, onsets).unwrap();
    std::fs::write(&d, diode).unwrap();
    let mut args = vec!["timing", "check", "--onsets", o.to_str().unwrap()];
    args.extend(["--photodiode", d.to_str().unwrap()]);
    args.extend(extra);
    let out = dioptra(&args);
    std::fs::remove_file(&o).ok();
    std::fs::remove_file(&d).ok();
    out
}

fn report(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn same_clock_latency_jitter_a_missed_flash_and_an_extra_edge() {
    let (log, flashes) = onset_log();
    let mut edges: Vec<f64> = Vec::new();
    let mut latencies = Vec::new();
    for (k, &(frame, onset)) in flashes.iter().enumerate() {
        if frame == 90 {
            continue; // the diode missed it
        }
        let l = 14e6 + 0.5e6 * wobble(k);
        latencies.push(l / 1e6);
        edges.push(onset + l);
    }
    // A reflection 30 ms after flash 60's edge.
    let extra = edges[20] + 30e6;
    edges.push(extra);
    edges.sort_by(|a, b| a.total_cmp(b));
    // Seconds, as many acquisition programs write them.
    let mut diode = String::from("time_s,channel\n");
    for e in &edges {
        diode += &format!("{:.9},1\n", e / 1e9);
    }
    let r = report(&check(&log, &diode, &["--same-clock", "--json"]));
    assert_eq!(r["flashes"], 200);
    assert_eq!(r["matched"], 199);
    assert_eq!(r["missed_frames"], serde_json::json!([90]));
    let got_extra = r["extra_edges_ns"][0].as_f64().unwrap();
    assert_eq!(r["extra_edges_ns"].as_array().unwrap().len(), 1);
    assert!((got_extra - extra).abs() < 1.0, "{got_extra} vs {extra}");
    let n = latencies.len() as f64;
    let mean = latencies.iter().sum::<f64>() / n;
    let sd = (latencies.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let max = latencies.iter().copied().fold(f64::MIN, f64::max);
    let l = &r["latency_ms"];
    // Seconds with 9 decimals: 1 ns.
    assert!(
        (l["mean"].as_f64().unwrap() - mean).abs() < 1e-5,
        "{l} vs {mean}"
    );
    assert!((l["sd"].as_f64().unwrap() - sd).abs() < 1e-5, "{l} vs {sd}");
    assert!(
        (l["max"].as_f64().unwrap() - max).abs() < 1e-5,
        "{l} vs {max}"
    );
    // The slope of 200 points with ±0.5 ms jitter over 15 s is known to
    // about 5 ppm (1 SD): within 4 SD of none.
    assert!(r["drift_ppm"].as_f64().unwrap().abs() < 20.0, "{r}");
}

#[test]
fn own_clock_offset_and_drift() {
    let (log, flashes) = onset_log();
    let (offset_us, drift) = (777e6, -120e-6);
    let o0 = flashes[0].1;
    let mut diode = String::from("time_us\n");
    for (k, &(_, onset)) in flashes.iter().enumerate() {
        let t = offset_us * 1e3 + (1.0 + drift) * (onset - o0 + 11e6) + 0.1e6 * wobble(k);
        diode += &format!("{:.3}\n", t / 1e3);
    }
    let r = report(&check(&log, &diode, &["--json"]));
    assert_eq!(r["matched"], 200);
    assert!(r["missed_frames"].as_array().unwrap().is_empty());
    assert!(r["extra_edges_ns"].as_array().unwrap().is_empty());
    assert!(r["latency_ms"].is_null(), "own clock: no mean latency");
    let d = r["drift_ppm"].as_f64().unwrap();
    // Known to about 1 ppm (1 SD) from 200 points of ±0.1 ms over 15 s.
    assert!((d + 120.0).abs() < 5.0, "{d}");
    // ±0.1 ms uniform: SD 0.058 ms.
    let j = r["jitter_sd_ms"].as_f64().unwrap();
    assert!((j - 0.1 / 3f64.sqrt()).abs() < 0.015, "{j}");
    // The jitter's 0.1 ms plus the fitted line's own error at the ends.
    assert!(r["jitter_max_ms"].as_f64().unwrap() <= 0.1 + 0.03, "{r}");

    // The text report says the same.
    let o = check(&log, &diode, &[]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.starts_with("200 flashes, 200 edges: 200 matched, 0 flashes missed, 0 edges extra"),
        "{text}"
    );
}

#[test]
fn bad_inputs_are_one_line_naming_the_file() {
    let (log, _) = onset_log();
    for (diode, problem) in [
        ("t\n1\n", "no column time_ns, time_us, time_ms or time_s"),
        (
            "time_ms\n1\nx\n",
            "line 3: column time_ms: 'x' is not a finite number",
        ),
        ("time_ms\n2\n1\n", "line 3: times go backwards"),
        ("time_ms\n", "no rising edges"),
    ] {
        let o = check(&log, diode, &[]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains("diode.csv: "), "{err}");
        assert!(err.contains(problem), "{err}");
        assert!(o.stdout.is_empty());
    }
    let no_flash = log.replace(",1,0\n", ",0,0\n");
    let o = check(&no_flash, "time_ms\n1\n", &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("onsets.csv: no flash frames"), "{err}");
}
