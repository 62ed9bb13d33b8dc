//! `dioptra render` as a user runs it: outputs, golden images, stability
//! across lavapipe thread counts, and bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dioptra(args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dioptra"));
    c.args(args)
        .current_dir(std::env::temp_dir())
        .env("DIOPTRA_VALIDATION", "1");
    for (k, v) in envs {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn read_png(path: &Path) -> (png::OutputInfo, Vec<u8>) {
    let decoder = png::Decoder::new(
        std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    );
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn laptop() -> String {
    format!("{}/calibration/laptop.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn render_with_no_options_writes_display_layers_and_timing() {
    let out = temp_dir("defaults");
    let o = dioptra(&["render", "--out", out.to_str().unwrap()], &[]);
    ok(&o);
    let (info, _) = read_png(&out.join("display.png"));
    assert_eq!((info.width, info.height), (3840, 2400));
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    for eye in ["left", "right"] {
        for (plane, w, h) in [("near", 823, 384), ("mid", 1042, 487), ("far", 1418, 662)] {
            let (info, _) = read_png(&out.join(format!("layers/{eye}-{plane}.png")));
            assert_eq!(
                (info.width, info.height, info.bit_depth),
                (w, h, png::BitDepth::Sixteen),
                "{eye}-{plane}"
            );
        }
    }
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("timing.json")).unwrap()).unwrap();
    assert!(
        t["device"].as_str().unwrap().contains("llvmpipe")
            || !t["device"].as_str().unwrap().is_empty()
    );
    assert!(t["median_ms"]["scene"].as_f64().unwrap() > 0.0);
    assert!(t["median_ms"]["present"].as_f64().unwrap() > 0.0);
    assert_eq!(t["per_frame"].as_array().unwrap().len(), 1);
    std::fs::remove_dir_all(&out).ok();
}

/// Golden display images of the built-in scenes (laptop layout, to keep the
/// files small). Tolerance: at most 0.1 % of the channel values may differ,
/// by at most 2 codes (room for a different LLVM's rounding); lavapipe itself
/// is deterministic, and across LP_NUM_THREADS the images must be identical.
/// `DIOPTRA_BLESS=1` rewrites the goldens.
#[test]
fn golden_images_stable_across_thread_counts() {
    for scene in ["default", "fronto"] {
        let mut images = Vec::new();
        for threads in ["1", "2"] {
            let out = temp_dir(&format!("golden-{scene}-{threads}"));
            let o = dioptra(
                &[
                    "render",
                    "--calibration",
                    &laptop(),
                    "--scene",
                    &format!("builtin:{scene}"),
                    "--out",
                    out.to_str().unwrap(),
                ],
                &[("LP_NUM_THREADS", threads)],
            );
            ok(&o);
            images.push(read_png(&out.join("display.png")).1);
            std::fs::remove_dir_all(&out).ok();
        }
        assert!(
            images[0] == images[1],
            "{scene}: LP_NUM_THREADS=1 and 2 differ"
        );
        let golden =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/laptop-{scene}.png"));
        if std::env::var("DIOPTRA_BLESS").as_deref() == Ok("1") {
            let png = dioptra::render::output::png_rgb8(1280, 800, &images[0]).unwrap();
            std::fs::write(&golden, png).unwrap();
        }
        let (info, want) = read_png(&golden);
        assert_eq!((info.width, info.height), (1280, 800));
        assert_eq!(want.len(), images[0].len());
        let mut differ = 0;
        for (a, b) in images[0].iter().zip(&want) {
            let d = (*a as i32 - *b as i32).abs();
            assert!(
                d <= 2,
                "{scene}: a value differs by {d} codes from the golden"
            );
            differ += (d > 0) as usize;
        }
        assert!(
            differ * 1000 <= want.len(),
            "{scene}: {differ} values differ from the golden"
        );
        // The golden is not black: the scene is really there.
        assert!(
            want.iter().filter(|&&v| v > 16).count() > 50_000,
            "{scene}: golden nearly black"
        );
    }
}

/// Exit non-zero, one line on stderr naming the problem, nothing in DIR.
fn fails_cleanly(args: &[&str], out: &Path, parts: &[&str]) {
    let o = dioptra(args, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for p in parts {
        assert!(err.contains(p), "'{err}' lacks '{p}'");
    }
    let left: Vec<_> = std::fs::read_dir(out)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{args:?} left {left:?}");
}

#[test]
fn bad_input_fails_cleanly() {
    let out = temp_dir("bad");
    let o = out.to_str().unwrap();
    let broken_obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/obj/invalid_index.obj");
    fails_cleanly(
        &["render", "--scene", "/no/such/model.obj", "--out", o],
        &out,
        &["/no/such/model.obj", "not found"],
    );
    fails_cleanly(
        &["render", "--scene", "builtin:nonesuch", "--out", o],
        &out,
        &["builtin:nonesuch"],
    );
    // The file must be there: a missing one fails here, it is never skipped.
    assert!(broken_obj.is_file(), "{} is missing", broken_obj.display());
    fails_cleanly(
        &[
            "render",
            "--scene",
            broken_obj.to_str().unwrap(),
            "--out",
            o,
        ],
        &out,
        &["invalid_index.obj", "face vertex index out of bounds"],
    );
    fails_cleanly(
        &["render", "--calibration", "/no/such/cal.toml", "--out", o],
        &out,
        &["/no/such/cal.toml", "cannot read"],
    );
    let bad_cal = std::env::temp_dir().join(format!("dioptra-bad-cal-{}.toml", std::process::id()));
    std::fs::write(
        &bad_cal,
        std::fs::read_to_string(laptop())
            .unwrap()
            .replacen("diopters = 2.54", "diopters = 4.0", 1),
    )
    .unwrap();
    fails_cleanly(
        &[
            "render",
            "--calibration",
            bad_cal.to_str().unwrap(),
            "--out",
            o,
        ],
        &out,
        &["planes[1]", "strictly ordered"],
    );
    std::fs::remove_file(&bad_cal).ok();
    // An existing empty folder stays empty.
    std::fs::create_dir_all(&out).unwrap();
    fails_cleanly(
        &["render", "--scene", "/no/such/model.obj", "--out", o],
        &out,
        &["not found"],
    );
    std::fs::remove_dir_all(&out).ok();
    // An output folder that cannot be made: under a regular file.
    let file = std::env::temp_dir().join(format!("dioptra-regular-{}", std::process::id()));
    std::fs::write(&file, b"x").unwrap();
    let under = file.join("out");
    fails_cleanly(
        &["render", "--out", under.to_str().unwrap()],
        &under,
        &["cannot create"],
    );
    std::fs::remove_file(&file).ok();
    assert!(!out.exists());
}
