//! `dioptra study`'s timer against `bench filter`'s, in a test binary of its
//! own so that no other test of the suite loads the machine while the two
//! are measured one after the other (cargo runs test binaries in turn).

mod study_support;
use study_support::{dioptra, f, json, ok, tmp};

#[test]
fn study_times_agree_with_bench_filter() {
    // Both validation off, as `bench filter` always runs.
    let env = [("DIOPTRA_VALIDATION", "0")];
    let (bench, study) = (tmp("bench"), tmp("timed"));
    ok(&dioptra(
        &[
            "bench",
            "filter",
            "--max-planes",
            "3",
            "--frames",
            "10",
            "--out",
            bench.to_str().unwrap(),
        ],
        &env,
    ));
    ok(&dioptra(
        &[
            "study",
            "--scenes",
            "builtin:default",
            "--filters",
            "tent",
            "--planes",
            "3",
            "--outputs",
            "dither8",
            "--resolutions",
            "native",
            "--states",
            "1",
            "--out",
            study.to_str().unwrap(),
        ],
        &env,
    ));
    let b = json(&bench.join("bench.json"));
    let row = b["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["planes"] == 3 && r["filter"] == "tent")
        .unwrap();
    // The fused placement, as the study renders.
    let bench_ms = f(row, "fused_scene_ms") + f(row, "fused_present_ms");
    let s = json(&study.join("study.json"));
    let r = &s["rows"][0];
    let study_ms = f(r, "gpu_ms");
    // The noise of one run on a shared machine: the study's own frames
    // spread, and a third either way between two runs of the same frames.
    let (lo, hi) = (
        r["gpu_ms_range"][0].as_f64().unwrap(),
        r["gpu_ms_range"][1].as_f64().unwrap(),
    );
    let ratio = study_ms / bench_ms;
    assert!(
        (lo / 1.33..=hi * 1.33).contains(&bench_ms) && (0.75..=1.33).contains(&ratio),
        "study {study_ms} ms (frames {lo}..{hi}), bench filter {bench_ms} ms"
    );
    for d in [bench, study] {
        let _ = std::fs::remove_dir_all(d);
    }
}
