//! `dioptra study` as a user runs it: the quick grid end to end with the
//! orderings the optics guarantees, its scores against `simulate stack` run
//! by hand, and bad input. The study and `simulate stack` share their
//! scoring code (`sim::stack`), so that comparison is a wiring check (the
//! study renders, places and scores what a user would by hand), not an
//! independent reference for the scores; the optics under them are checked
//! apart (tests/sim_exact_disc.rs, tests/sim_pupil.rs). The study's timer
//! against `bench filter`'s is a benchmark: tools/bench-study-timer.

use serde_json::Value;
use std::path::Path;

mod study_support;
use study_support::{dioptra, f, json, ok, tmp};

fn rows<'a>(v: &'a Value, scene: &str) -> Vec<&'a Value> {
    v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["scene"] == scene)
        .collect()
}

fn find<'a>(rows: &[&'a Value], config: &str) -> &'a Value {
    rows.iter()
        .find(|r| r["config"] == config)
        .unwrap_or_else(|| panic!("no row {config}"))
}

/// Every number in the report is finite (JSON has no NaN: serde writes null).
fn no_nan(v: &Value, path: &str) {
    match v {
        Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{path}"),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| no_nan(x, &format!("{path}[{i}]"))),
        Value::Object(o) => o
            .iter()
            .for_each(|(k, x)| no_nan(x, &format!("{path}.{k}"))),
        _ => {}
    }
}

#[test]
fn quick_study_runs_end_to_end_and_its_orderings_hold() {
    let out = tmp("quick");
    let o = dioptra(&["study", "--quick", "--out", out.to_str().unwrap()], &[]);
    ok(&o);
    for f in ["study.csv", "study.json", "study.md"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    for f in ["pareto.png", "atf.png"] {
        let b = std::fs::read(out.join(f)).unwrap();
        assert_eq!(&b[..4], b"\x89PNG", "{f}");
    }
    let v = json(&out.join("study.json"));
    // The default eye: the ideal wave eye, which the decomposition fits with.
    assert_eq!(v["optics"], "wave");
    assert_eq!(v["eye"], "ideal");
    assert_eq!(v["fit_optics"], "wave");
    // Quick grid: box, tent, optimal:1, optimal:4 on the calibration; box
    // and tent on 2 and 4 even planes; nearest8 and half resolution with the
    // tent: 10 per scene.
    assert_eq!(v["rows"].as_array().unwrap().len(), 10 * 3, "{}", v["rows"]);
    let csv = std::fs::read_to_string(out.join("study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 10 * 3);
    // Nulls are only where a figure does not apply: the optimal rows' ATF.
    for r in v["rows"].as_array().unwrap() {
        let optimal = r["filter"].as_str().unwrap().starts_with("optimal");
        for e in r["atf_error_d"].as_array().unwrap() {
            assert_eq!(e.is_null(), optimal, "{r}");
        }
        assert!(f(r, "gpu_ms") > 0.0 && f(r, "scene_ms") > 0.0);
        assert!(f(r, "psnr_worst_db") <= f(r, "psnr_mean_db"));
        assert!(f(r, "intensity_max") >= f(r, "intensity_rms"));
    }
    no_nan(&v, "study");

    // Tent at least as accurate as box on the ramp at the worst state.
    let ramp = rows(&v, "builtin:ramp");
    let (tent, bx) = (
        find(&ramp, "tent cal dither8"),
        find(&ramp, "box cal dither8"),
    );
    assert!(
        f(tent, "psnr_worst_db") >= f(bx, "psnr_worst_db"),
        "tent {} dB, box {} dB",
        tent["psnr_worst_db"],
        bx["psnr_worst_db"]
    );
    for scene in [
        "builtin:ramp",
        "builtin:occlusion",
        "builtin:grating?cpd=4&diopters=2.2",
    ] {
        let rs = rows(&v, scene);
        // More planes over the same span never make the tent's ATF worse.
        let (two, four) = (find(&rs, "tent 2p dither8"), find(&rs, "tent 4p dither8"));
        for k in 0..3 {
            let (a, b) = (
                two["atf_error_d"][k].as_f64().unwrap(),
                four["atf_error_d"][k].as_f64().unwrap(),
            );
            assert!(
                b <= a + 1e-9,
                "{scene}: ATF error {b} D at 4 planes > {a} D at 2 ({k})"
            );
        }
        // The decomposition at more iterations fits its states at least as well,
        // and both at least as well as the tent layers it starts from.
        let (o1, o4) = (
            find(&rs, "optimal:1 cal dither8"),
            find(&rs, "optimal:4 cal dither8"),
        );
        // (Their CPU times, like every cost, are benchmarks: BENCHMARKS.md.)
        assert!(f(o4, "fit_psnr_db") >= f(o1, "fit_psnr_db"), "{scene}");
        // Nearest codes err more than the dither along visual lines (the
        // dither's block mean is within a fraction of a code; docs/intensity.md).
        let (d8, n8) = (
            find(&rs, "tent cal dither8"),
            find(&rs, "tent cal nearest8"),
        );
        assert!(f(n8, "intensity_rms") > f(d8, "intensity_rms"), "{scene}");
        // Half-resolution layers, against the native render's reference, lose
        // detail (what they save in time is a benchmark's: BENCHMARKS.md).
        let half = find(&rs, "tent cal dither8 half");
        assert!(f(half, "psnr_mean_db") < f(d8, "psnr_mean_db"), "{scene}");
    }
    // The grating's measured apparent distance under the tent agrees with the
    // analytic ATF of the tent's weights (docs/depth-filter.md).
    let g = find(
        &rows(&v, "builtin:grating?cpd=4&diopters=2.2"),
        "tent cal dither8",
    );
    let measured = 2.2 + f(g, "grating_error_d");
    let analytic = {
        let o = dioptra(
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
                "4",
                "--target-d",
                "2.2",
                "--json",
            ],
            &[],
        );
        ok(&o);
        let a: Value = serde_json::from_slice(&o.stdout).unwrap();
        a["apparent_d"].as_f64().unwrap()
    };
    assert!(
        (measured - analytic).abs() < 0.05,
        "measured {measured} D, analytic {analytic} D"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn study_accuracy_agrees_with_simulate_stack_by_hand() {
    let (render, stack, study) = (tmp("render"), tmp("stack"), tmp("one"));
    ok(&dioptra(
        &[
            "render",
            "--scene",
            "builtin:occlusion",
            "--out",
            render.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&dioptra(
        &[
            "simulate",
            "stack",
            "--from",
            render.to_str().unwrap(),
            "--states",
            "5",
            "--out",
            stack.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&dioptra(
        &[
            "study",
            "--scenes",
            "builtin:occlusion",
            "--filters",
            "tent",
            "--planes",
            "cal",
            "--outputs",
            "dither8",
            "--resolutions",
            "native",
            "--states",
            "5",
            "--out",
            study.to_str().unwrap(),
        ],
        &[],
    ));
    let by_hand = json(&stack.join("stack.json"));
    let s = json(&study.join("study.json"));
    assert_eq!(s["rows"].as_array().unwrap().len(), 1);
    let left = &s["rows"][0]["eyes"][0];
    let states = by_hand["runs"][0]["states"].as_array().unwrap();
    assert_eq!(states.len(), 5);
    for (i, st) in states.iter().enumerate() {
        let (a, b) = (f(st, "psnr_db"), left["psnr_db"][i].as_f64().unwrap());
        assert!(
            (a - b).abs() < 1e-9,
            "state {i}: simulate stack {a} dB, study {b} dB"
        );
        assert!((f(st, "accommodation_d") - left["states_d"][i].as_f64().unwrap()).abs() < 1e-12);
    }
    // The CSF-weighted error: the worst of the states simulate stack gives.
    let worst = states.iter().map(|s| f(s, "csf_error")).fold(0.0, f64::max);
    assert!(worst > 0.0);
    assert!((f(left, "csf_error_worst") - worst).abs() < 1e-12, "{left}");
    for d in [render, stack, study] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `--reference pupil`: the study's scores are those `simulate stack
/// --reference pupil` gives the same render by hand (same scene, states, K
/// rule), and not the layered reference's.
#[test]
fn study_against_the_pupil_reference_agrees_with_simulate_stack() {
    let (render, stack, study) = (tmp("p-render"), tmp("p-stack"), tmp("p-one"));
    let laptop = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/laptop.toml");
    ok(&dioptra(
        &[
            "render",
            "--calibration",
            laptop,
            "--scene",
            "builtin:occlusion",
            "--out",
            render.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&dioptra(
        &[
            "simulate",
            "stack",
            "--from",
            render.to_str().unwrap(),
            "--reference",
            "pupil",
            "--states",
            "3",
            "--out",
            stack.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&dioptra(
        &[
            "study",
            "--quick",
            "--scenes",
            "builtin:occlusion",
            "--filters",
            "tent",
            "--planes",
            "cal",
            "--outputs",
            "dither8",
            "--resolutions",
            "native",
            "--states",
            "3",
            "--reference",
            "pupil",
            "--out",
            study.to_str().unwrap(),
        ],
        &[],
    ));
    let by_hand = json(&stack.join("stack.json"));
    let s = json(&study.join("study.json"));
    assert!(
        s["reference"].as_str().unwrap().starts_with("pupil"),
        "{}",
        s["reference"]
    );
    let left = &s["rows"][0]["eyes"][0];
    let run = &by_hand["runs"][0];
    assert_eq!(run["reference"], "pupil");
    for (i, st) in run["states"].as_array().unwrap().iter().enumerate() {
        let (a, b) = (f(st, "psnr_db"), left["psnr_db"][i].as_f64().unwrap());
        assert!(
            (a - b).abs() < 1e-6,
            "state {i}: simulate stack {a} dB, study {b} dB"
        );
    }
    for d in [render, stack, study] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `--optics wave`: the study's focal-stack scores are those `simulate stack
/// --optics wave` gives the same render by hand, its analytic apparent focus
/// is `simulate atf --optics wave`'s, and both differ from the geometric
/// eye's (the disc), which a study without the flag still uses. The report
/// names the eye and that the decomposition fits with the disc.
#[test]
fn a_wave_eye_scores_as_simulate_stack_and_atf_do() {
    let (render, stack, wave, disc) =
        (tmp("w-render"), tmp("w-stack"), tmp("w-one"), tmp("w-disc"));
    let laptop = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/laptop.toml");
    let scene = "builtin:grating?cpd=4&diopters=2.2";
    ok(&dioptra(
        &[
            "render",
            "--calibration",
            laptop,
            "--scene",
            scene,
            "--out",
            render.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&dioptra(
        &[
            "simulate",
            "stack",
            "--from",
            render.to_str().unwrap(),
            "--optics",
            "wave",
            "--states",
            "3",
            "--out",
            stack.to_str().unwrap(),
        ],
        &[],
    ));
    let study = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "study",
            "--quick",
            "--scenes",
            scene,
            "--filters",
            "tent",
            "--planes",
            "cal",
            "--outputs",
            "dither8",
            "--resolutions",
            "native",
            "--states",
            "3",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        ok(&dioptra(&args, &[]));
        json(&out.join("study.json"))
    };
    let w = study(&wave, &["--optics", "wave"]);
    let g = study(&disc, &["--optics", "geometric"]);
    assert_eq!(w["optics"], "wave");
    assert_eq!(w["eye"], "ideal");
    // The ideal eye's OTF is real: the decomposition fits with it too.
    assert_eq!(w["fit_optics"], "wave");
    assert_eq!(g["optics"], "geometric");
    assert_ne!(
        w["grid"]["eye"], g["grid"]["eye"],
        "shards of the two must not merge"
    );
    let md = std::fs::read_to_string(wave.join("study.md")).unwrap();
    assert!(md.contains("Eye: ideal (wave optics)"), "{md}");
    let by_hand = &json(&stack.join("stack.json"))["runs"][0];
    for (i, st) in by_hand["states"].as_array().unwrap().iter().enumerate() {
        let a = f(st, "psnr_db");
        let b = w["rows"][0]["eyes"][0]["psnr_db"][i].as_f64().unwrap();
        assert!(
            (a - b).abs() < 1e-9,
            "state {i}: simulate stack {a} dB, study {b} dB"
        );
        let c = g["rows"][0]["eyes"][0]["psnr_db"][i].as_f64().unwrap();
        assert!((b - c).abs() > 1e-3, "state {i}: wave {b} dB, disc {c} dB");
    }
    // The analytic apparent focus at 8 cpd (the study's third frequency,
    // where the two optics part most) of the scene's one depth, 2.2 D.
    let atf = |extra: &[&str]| -> f64 {
        let mut args = vec![
            "simulate",
            "atf",
            "--calibration",
            laptop,
            "--cpd",
            "8",
            "--target-d",
            "2.2",
            "--pupil-mm",
            "4",
            "--json",
        ];
        args.extend(extra);
        let o = dioptra(&args, &[]);
        ok(&o);
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        f(&v, "apparent_d")
    };
    for (report, optics) in [(&w, "wave"), (&g, "geometric")] {
        let by_hand = (atf(&["--optics", optics]) - 2.2).abs();
        let row = report["rows"][0]["atf_error_d"][2].as_f64().unwrap();
        assert!(
            (row - by_hand).abs() < 1e-9,
            "{optics}: study {row} D, simulate atf {by_hand} D"
        );
    }
    let (aw, ag) = (
        w["rows"][0]["atf_error_d"][2].as_f64().unwrap(),
        g["rows"][0]["atf_error_d"][2].as_f64().unwrap(),
    );
    assert!((aw - ag).abs() > 1e-4, "wave {aw} D, disc {ag} D");
    // atf.png's curves are the run's eye's.
    let curve = |r: &Value| r["atf_curves"][0]["apparent_d"].clone();
    assert_ne!(curve(&w), curve(&g));
    for d in [render, stack, wave, disc] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// One line on stderr, non-zero exit, nothing written.
fn refused(args: &[&str], out: &Path, key: &str) {
    let o = dioptra(args, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(key), "{args:?}: {err}");
    assert!(
        !out.exists() || std::fs::read_dir(out).unwrap().next().is_none(),
        "{args:?} wrote into {}",
        out.display()
    );
}

#[test]
fn bad_input_is_one_line_and_writes_nothing() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    refused(
        &["study", "--scenes", "builtin:nope", "--out", o],
        &out,
        "no such built-in scene 'nope'",
    );
    refused(
        &[
            "study",
            "--optics",
            "wave",
            "--reference",
            "pupil",
            "--out",
            o,
        ],
        &out,
        "--reference pupil: geometric optics only",
    );
    refused(
        &["study", "--eye-model", "no-such-eye", "--out", o],
        &out,
        "--eye-model \"no-such-eye\"",
    );
    refused(
        &["study", "--scenes", "missing.obj", "--out", o],
        &out,
        "missing.obj: scene file not found",
    );
    refused(
        &["study", "--filters", "tent,gauss", "--out", o],
        &out,
        "--filters: unknown filter 'gauss'",
    );
    refused(
        &["study", "--planes", "1", "--out", o],
        &out,
        "--planes: '1'",
    );
    refused(
        &["study", "--outputs", "10bit", "--out", o],
        &out,
        "--outputs: unknown output '10bit'",
    );
    refused(
        &["study", "--resolutions", "quarter", "--out", o],
        &out,
        "--resolutions: unknown resolution 'quarter'",
    );
    refused(
        &["study", "--filters", ",", "--out", o],
        &out,
        "--filters: empty",
    );
    refused(
        &["study", "--scenes", ",", "--out", o],
        &out,
        "--scenes: empty",
    );
    // A file where the folder should be.
    let file = tmp("file");
    std::fs::write(&file, b"x").unwrap();
    // The kind through the library, and the study's line is that error's
    // under its option.
    use dioptra::render::output::{check_writable, OutputError, OutputProblem};
    let want = check_writable(&file.join("sub")).unwrap_err();
    let typed = want.downcast_ref::<OutputError>().expect("an OutputError");
    assert_eq!(
        (typed.kind, typed.path.as_str()),
        (
            OutputProblem::CannotCreate,
            format!("{}/", file.join("sub").display()).as_str()
        )
    );
    refused(
        &[
            "study",
            "--quick",
            "--out",
            file.join("sub").to_str().unwrap(),
        ],
        &file.join("sub"),
        &format!("error: --out: {want}"),
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    let _ = std::fs::remove_file(&file);
}

/// `--optimal-gpu on`: each optimal row also gets its decomposition's GPU
/// time inside the frame (render/optimal_stage.rs), the other rows none;
/// the report's table has the column. (On lavapipe `auto` leaves it off.)
#[test]
fn optimal_rows_gain_the_gpu_cost_inside_the_frame() {
    let out = tmp("optimal-gpu");
    let o = dioptra(
        &[
            "study",
            "--quick",
            "--calibration",
            "tests/data/tiny.toml",
            "--scenes",
            "builtin:occlusion",
            "--filters",
            "tent,optimal:1",
            "--warmup",
            "0",
            "--frames",
            "1",
            "--optimal-gpu",
            "on",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    ok(&o);
    let v = json(&out.join("study.json"));
    let rows = v["rows"].as_array().unwrap();
    assert!(rows.iter().any(|r| r["filter"] == "optimal:1"), "{v}");
    for r in rows {
        let optimal = r["filter"].as_str().unwrap().starts_with("optimal");
        match optimal {
            true => assert!(f(r, "decompose_gpu_ms") > 0.0, "{r}"),
            false => assert!(r["decompose_gpu_ms"].is_null(), "{r}"),
        }
    }
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    assert!(md.contains("| decomposition GPU ms |"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

/// An aberrated eye (coma and trefoil: a complex OTF) through the study: the
/// decomposition fits with that eye (`fit_optics: wave`, the CPU solvers'
/// complex path) and its row beats the tent under it, with no NaN anywhere.
/// A fit whose adjoint missed the conjugate would not converge (the closed
/// form's normal matrix gave NaN, BENCHMARKS.md "The decomposition through
/// an aberrated eye"); one that fell back on the disc would say
/// `geometric`.
#[test]
fn an_aberrated_eye_fits_and_scores_through_itself() {
    let out = tmp("aberrated");
    std::fs::create_dir_all(&out).unwrap();
    let eye = out.join("coma.toml");
    std::fs::write(
        &eye,
        "name = \"coma\"\npupil_mm = 6.0\nwavelength_nm = 555.0\n[zernike_um]\nj7 = 0.2\nj9 = -0.1\n",
    )
    .unwrap();
    let report = out.join("study");
    let tiny = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny.toml");
    ok(&dioptra(
        &[
            "study",
            "--quiet",
            "--calibration",
            tiny,
            "--scenes",
            "builtin:occlusion",
            "--filters",
            "tent,optimal:2",
            "--planes",
            "cal",
            "--outputs",
            "dither8",
            "--resolutions",
            "native",
            "--states",
            "3",
            "--eye-model",
            eye.to_str().unwrap(),
            "--out",
            report.to_str().unwrap(),
        ],
        &[],
    ));
    let v = json(&report.join("study.json"));
    no_nan(&v, "");
    assert_eq!(v["eye"], "coma");
    assert_eq!(v["fit_optics"], "wave");
    let r = rows(&v, "builtin:occlusion");
    let (tent, opt) = (
        find(&r, "tent cal dither8"),
        find(&r, "optimal:2 cal dither8"),
    );
    assert!(
        f(opt, "psnr_worst_db") > f(tent, "psnr_worst_db") + 1.0,
        "optimal:2 {} dB, tent {} dB",
        f(opt, "psnr_worst_db"),
        f(tent, "psnr_worst_db")
    );
    let _ = std::fs::remove_dir_all(&out);
}
