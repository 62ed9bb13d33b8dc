//! Fuzzing of the parsers that take user files: calibration TOML and its CSV
//! transfer tables, scene TOML, OBJ (with its MTL) and texture maps. Each
//! target mutates the shipped files (calibration/, assets/, tests/data/)
//! with proptest-generated edits and checks that the loader never panics,
//! that an error is one line, and that what it accepts holds no NaN or
//! infinity and meets its documented limits. Inputs that once failed are
//! kept under tests/data/fuzz/<target>/ and run first, every time.
//!
//! In the suite each target runs 64 cases (about a second; `DIOPTRA_FUZZ_CASES`
//! changes it); `tools/fuzz` runs each for `DIOPTRA_FUZZ_SECONDS` with a fresh
//! seed (`DIOPTRA_FUZZ_SEED`) and reports executions and how many inputs the
//! loader accepted (the rest it refused with a one-line error).

use dioptra::calibration::{Calibration, MAX_PLANES};
use dioptra::render::device_limits::{self, DeviceLimits};
use dioptra::render::renderer::RenderOptions;
use dioptra::scene::texture::{Texture, MAX_SIZE};
use dioptra::scene::{obj, Mesh, Scene};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One edit of a seed file.
#[derive(Clone, Debug)]
enum Edit {
    /// Remove `len` bytes at `at` (modulo the length).
    Delete(usize, usize),
    /// Insert dictionary token `t` at `at`.
    Token(usize, usize),
    /// Insert raw bytes.
    Bytes(usize, Vec<u8>),
    /// Replace what follows the n-th `=` (or the n-th number, for OBJ) on its line with token `t`.
    Value(usize, usize),
    /// Copy line a (and the `n` after it) to before line b: repeated blocks.
    CopyLines(usize, usize, usize),
    DropLine(usize),
    /// Flip one bit (binary formats).
    Flip(usize, u8),
    Truncate(usize),
}

/// Small byte-level edits for binary formats (line copies would dominate).
fn binary_edits() -> BoxedStrategy<Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), 0..8u8).prop_map(|(a, b)| Edit::Flip(a, b)),
            (any::<usize>(), prop::collection::vec(any::<u8>(), 1..4))
                .prop_map(|(a, b)| Edit::Bytes(a, b)),
            (any::<usize>(), 1..4usize).prop_map(|(a, l)| Edit::Delete(a, l)),
            any::<usize>().prop_map(Edit::Truncate),
        ],
        1..3,
    )
    .boxed()
}

fn edits(tokens: usize) -> BoxedStrategy<Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), 1..24usize).prop_map(|(a, l)| Edit::Delete(a, l)),
            (any::<usize>(), 0..tokens).prop_map(|(a, t)| Edit::Token(a, t)),
            (any::<usize>(), prop::collection::vec(any::<u8>(), 1..6))
                .prop_map(|(a, b)| Edit::Bytes(a, b)),
            (any::<usize>(), 0..tokens).prop_map(|(n, t)| Edit::Value(n, t)),
            (any::<usize>(), any::<usize>(), 0..40usize)
                .prop_map(|(a, b, n)| Edit::CopyLines(a, b, n)),
            any::<usize>().prop_map(Edit::DropLine),
            (any::<usize>(), 0..8u8).prop_map(|(a, b)| Edit::Flip(a, b)),
            any::<usize>().prop_map(Edit::Truncate),
        ],
        // Few edits, so that many inputs still get past the parser.
        1..4,
    )
    .boxed()
}

fn line_starts(b: &[u8]) -> Vec<usize> {
    std::iter::once(0)
        .chain(
            b.iter()
                .enumerate()
                .filter(|(_, &c)| c == b'\n')
                .map(|(i, _)| i + 1),
        )
        .filter(|&i| i <= b.len())
        .collect()
}

fn apply(seed: &[u8], edits: &[Edit], tokens: &[&str], numbers: bool) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let n = b.len().max(1);
        match e {
            Edit::Delete(at, len) => {
                let at = at % n;
                let end = (at + len).min(b.len());
                if at < end {
                    b.drain(at..end);
                }
            }
            Edit::Token(at, t) => {
                let at = at % (b.len() + 1);
                b.splice(at..at, tokens[*t].bytes());
            }
            Edit::Bytes(at, bytes) => {
                let at = at % (b.len() + 1);
                b.splice(at..at, bytes.iter().copied());
            }
            Edit::Value(k, t) => {
                // Positions where a value starts: after '=' (TOML) or at a number (OBJ).
                let starts: Vec<usize> = if numbers {
                    (0..b.len())
                        .filter(|&i| {
                            (b[i].is_ascii_digit() || b[i] == b'-')
                                && (i == 0 || b[i - 1] == b' ' || b[i - 1] == b'/')
                        })
                        .collect()
                } else {
                    (0..b.len())
                        .filter(|&i| b[i] == b'=')
                        .map(|i| i + 1)
                        .collect()
                };
                if starts.is_empty() {
                    continue;
                }
                let at = starts[k % starts.len()];
                let end = (at..b.len())
                    .find(|&i| b[i] == b'\n' || (numbers && (b[i] == b' ' || b[i] == b'/')))
                    .unwrap_or(b.len());
                let token = if numbers {
                    tokens[*t].to_string()
                } else {
                    format!(" {}", tokens[*t])
                };
                b.splice(at..end, token.bytes());
            }
            Edit::CopyLines(a, to, count) => {
                let starts = line_starts(&b);
                let a = starts[a % starts.len()];
                let end = starts
                    .iter()
                    .copied()
                    .filter(|&s| s > a)
                    .nth(*count)
                    .unwrap_or(b.len());
                let block = b[a..end].to_vec();
                let to = starts[to % starts.len()];
                b.splice(to..to, block);
            }
            Edit::DropLine(l) => {
                let starts = line_starts(&b);
                let a = starts[l % starts.len()];
                let end = starts.iter().copied().find(|&s| s > a).unwrap_or(b.len());
                b.drain(a..end);
            }
            Edit::Flip(at, bit) => {
                if !b.is_empty() {
                    let at = at % b.len();
                    b[at] ^= 1 << bit;
                }
            }
            Edit::Truncate(at) => {
                // Rarely, and never to nothing most of the time.
                if at % 8 == 0 {
                    let keep = at % n;
                    b.truncate(keep);
                }
            }
        }
    }
    b
}

const TOML_TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "0.0",
    "-0.0",
    "1",
    "2",
    "90",
    "180",
    "1e309",
    "1e-320",
    "4294967295",
    "4294967296",
    "2147483648",
    "9223372036854775807",
    "16384",
    "65536",
    "\"\"",
    "\"x\"",
    "\"left\"",
    "\"right\"",
    "\"near\"",
    "\"far\"",
    "[]",
    "[[]]",
    "{}",
    "[0.0, 0.0]",
    "[1, 2, 3]",
    "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]",
    "{ gamma = 0.0 }",
    "{ table = \"t.csv\" }",
    "{ table = \"/\" }",
    "true",
    "false",
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    "\"",
    "'",
    "#",
    "\n",
    "\n[[planes]]\n",
    "\n[[tiles]]\n",
    "\n[monitor]\n",
    "\n[eyes]\n",
    "\n[[objects]]\n",
    "\n[light]\n",
    "é",
    "\u{0}",
    "\"\\u0000\"",
    "1979-05-27",
    "0x10",
    "1_000",
    "+1",
    ".5",
    "5.",
    "\"sphere\"",
    "\"cube\"",
    "\"quad\"",
    "\"../x.obj\"",
    "\"tiles.png\"",
    "\"/dev/zero\"",
    "\"/\"",
];

const CSV_TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-1",
    "0",
    "255",
    "256",
    "1e309",
    "-0",
    ",",
    ",,",
    "\n",
    "\r\n",
    "#",
    "\"",
    "code,luminance\n",
    "0,0\n",
    "255,100\n",
    "1e-320",
    " ",
    "x",
    "é",
];

const OBJ_TOKENS: &[&str] = &[
    "0",
    "1",
    "2",
    "3",
    "-1",
    "-2",
    "-4",
    "9",
    "99999999",
    "4294967296",
    "nan",
    "inf",
    "-inf",
    "1e38",
    "1e39",
    "1e-45",
    "0.5",
    "1/",
    "//",
    "/",
    "\nv 0 0 0\n",
    "\nvt 0 0\n",
    "\nvn 0 0 0\n",
    "\nvn 0 0 1\n",
    "\nf 1 2 3\n",
    "\nf 1/1/1 2/2/2 3/3/3\n",
    "\nf 1//1 2//2 3//3\n",
    "\nf -1 -2 -3\n",
    "\nf 1 1 1\n",
    "\nf 1 2\n",
    "\nf 1 2 3 4 5 6 7 8\n",
    "\nl 1 2\n",
    "\np 1\n",
    "\no part\n",
    "\ng group\n",
    "\ns off\n",
    "\nusemtl m\n",
    "\nusemtl nope\n",
    "\nmtllib m.mtl\n",
    "\nmtllib missing.mtl\n",
    "\nmtllib /dev/zero\n",
    "\n#",
    " ",
    "\n",
    "\\\n",
    "é",
    "\u{0}",
];

const MTL_TOKENS: &[&str] = &[
    "0",
    "1",
    "-1",
    "nan",
    "inf",
    "1e39",
    "\nnewmtl m\n",
    "\nKd 1 0 0\n",
    "\nKd nan 0 0\n",
    "\nKs 1 1 1\n",
    "\nNs 0\n",
    "\nNs -5\n",
    "\nNs nan\n",
    "\nmap_Kd tiles.png\n",
    "\nmap_Kd missing.png\n",
    "\nmap_Kd /dev/zero\n",
    "\nmap_Kd .\n",
    "\nd 0.5\n",
    " ",
    "\n",
    "é",
];

/// How long and how hard: (cases, seconds) from the environment.
fn budget() -> (u32, Option<Duration>) {
    let cases = std::env::var("DIOPTRA_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64);
    let seconds = std::env::var("DIOPTRA_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .map(Duration::from_secs_f64);
    (cases, seconds)
}

fn runner(seed: u64, cases: u32) -> TestRunner {
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            max_shrink_iters: 4096,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &bytes),
    )
}

/// Runs `check` on the kept regression inputs, then on mutations of the
/// seeds, for the budget; prints the executions.
fn fuzz(
    target: &str,
    seeds: &[Vec<u8>],
    tokens: &[&str],
    numbers: bool,
    check: impl Fn(&[u8]) -> Result<(), String>,
) {
    // Whether the loader accepted the input is told by `check` through this.
    ACCEPTED.with(|a| a.set(0));
    assert!(!seeds.is_empty(), "{target}: no seeds");
    // Every target has its kept inputs; a missing folder fails, never skips.
    let kept = root().join("tests/data/fuzz").join(target);
    let dir = std::fs::read_dir(&kept)
        .unwrap_or_else(|e| panic!("{target}: regression folder {}: {e}", kept.display()));
    let mut files: Vec<_> = dir.flatten().map(|e| e.path()).collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "{target}: no regression input in {}",
        kept.display()
    );
    let mut regressions = 0;
    for f in files {
        let input = std::fs::read(&f).unwrap();
        if let Err(e) = check(&input) {
            panic!("{target}: regression {}: {e}", f.display());
        }
        regressions += 1;
    }
    let accepted_before = ACCEPTED.with(|a| a.get());
    let (cases, seconds) = budget();
    let base_seed: u64 = std::env::var("DIOPTRA_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(13);
    let start = Instant::now();
    let execs = std::cell::Cell::new(0u64);
    let strategy = (
        0..seeds.len(),
        if tokens.is_empty() {
            binary_edits()
        } else {
            edits(tokens.len())
        },
    );
    let mut round = 0u64;
    loop {
        let mut r = runner(base_seed.wrapping_mul(1_000_003).wrapping_add(round), cases);
        let result = r.run(&strategy, |(s, e)| {
            let input = apply(&seeds[s], &e, tokens, numbers);
            execs.set(execs.get() + 1);
            check(&input).map_err(TestCaseError::fail)
        });
        if let Err(e) = result {
            panic!("{target}: {e}");
        }
        round += 1;
        match seconds {
            Some(t) if start.elapsed() < t => continue,
            _ => break,
        }
    }
    // On a line of its own (the harness's "test ... " has no newline yet).
    let accepted = ACCEPTED.with(|a| a.get()) - accepted_before;
    println!(
        "\nfuzz {target}: {} executions in {:.1} s, {accepted} accepted ({regressions} regression inputs first), seed {base_seed}, no failure",
        execs.get(),
        start.elapsed().as_secs_f64(),
    );
    // Mutations the loader takes exercise the checks after loading; a target
    // whose mutants it all refuses tests only its error path. Each minimum is
    // half the share its long runs accepted (BENCHMARKS.md, "Fuzzing").
    let share = min_accepted_share(target);
    assert!(
        accepted as f64 >= share * execs.get() as f64,
        "{target}: {accepted} of {} mutated inputs accepted, under {:.0} %",
        execs.get(),
        100.0 * share
    );
}

/// The least share of mutated inputs a target's loader must accept.
fn min_accepted_share(target: &str) -> f64 {
    match target {
        // Long runs: 12 %, 21 %, 15 %, 26 %, 99 %; maps 38 % with their CRCs
        // always fixed, about half that now half keep the mutated CRCs.
        "calibration" => 0.05,
        "csv" => 0.10,
        "scene" => 0.07,
        "obj" => 0.12,
        "mtl" => 0.50,
        "texture" => 0.08,
        other => panic!("{other}: no minimum share of accepted inputs"),
    }
}

thread_local! {
    /// Inputs the loader accepted in this thread's target (the rest it refused).
    static ACCEPTED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

fn accepted() {
    ACCEPTED.with(|a| a.set(a.get() + 1));
}

/// The folder one target's executions write their files into: made once
/// (with the assets' models and maps next to them, when asked), then each
/// execution overwrites the files it names.
fn scratch(target: &str, assets: bool) -> PathBuf {
    thread_local! {
        static MADE: std::cell::RefCell<Vec<String>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let d = std::env::temp_dir().join(format!("dioptra-fuzz-{}-{target}", std::process::id()));
    MADE.with(|m| {
        if !m.borrow().iter().any(|t| t == target) {
            let _ = std::fs::remove_dir_all(&d);
            std::fs::create_dir_all(&d).unwrap();
            if assets {
                copy_assets(&d);
            }
            m.borrow_mut().push(target.to_string());
        }
    });
    d
}

fn one_line(target: &str, e: &anyhow::Error) -> Result<(), String> {
    let s = format!("{e:#}");
    if s.contains('\n') {
        return Err(format!("{target}: error on more than one line: {s:?}"));
    }
    Ok(())
}

fn finite(what: &str, v: &[f32]) -> Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("{what}: non-finite value accepted: {v:?}"))
    }
}

fn lavapipe_limits() -> DeviceLimits {
    DeviceLimits {
        device_name: "llvmpipe".into(),
        max_image_dimension_2d: 16384,
        max_image_array_layers: 2048,
        max_framebuffer: [16384, 16384],
        max_viewport: [16384, 16384],
        max_multiview_view_count: 6,
        max_storage_buffer_range: 1 << 27,
        max_compute_work_group_count: [65535; 3],
        device_local_heap_bytes: 8 << 30,
    }
}

/// What an accepted calibration promises everything downstream.
fn check_calibration(cal: &Calibration) -> Result<(), String> {
    if cal.planes.is_empty() || cal.planes.len() > MAX_PLANES {
        return Err(format!("{} planes accepted", cal.planes.len()));
    }
    if cal.tiles.len() != 2 * cal.planes.len() {
        return Err(format!(
            "{} tiles for {} planes",
            cal.tiles.len(),
            cal.planes.len()
        ));
    }
    for p in &cal.planes {
        let r = p.rect;
        let v = [
            p.distance_m,
            p.gain,
            r.lower_left.x,
            r.lower_left.y,
            r.lower_left.z,
            r.lower_right.x,
            r.upper_left.y,
        ];
        if !v.iter().all(|x| x.is_finite()) || p.distance_m <= 0.0 || p.gain <= 0.0 {
            return Err(format!("plane '{}' accepted with {v:?}", p.name));
        }
    }
    for t in &cal.tiles {
        let end = [
            t.origin[0] as u64 + t.size[0] as u64,
            t.origin[1] as u64 + t.size[1] as u64,
        ];
        if end[0] > cal.monitor.width_px as u64 || end[1] > cal.monitor.height_px as u64 {
            return Err(format!("tile {t:?} leaves the monitor"));
        }
    }
    // What `calibration check` and the renderer do with it, short of the GPU.
    let _ = dioptra::calibration::summary::summary(cal);
    let max = (1u32 << cal.monitor.bits_per_channel) - 1;
    for plane in 0..cal.planes.len() {
        let enc = cal.encoder(plane);
        for l in [
            0.0,
            1e-9,
            0.25,
            0.5,
            1.0,
            7.0,
            f64::NAN,
            f64::INFINITY,
            -1.0,
        ] {
            let c = enc.encode(l, 1.0, 3, 5);
            if c > max {
                return Err(format!("plane {plane}: {l} encodes as {c} > {max}"));
            }
        }
    }
    for view in cal.views() {
        finite(
            "view matrix",
            &view.frustum.matrix().as_mat4().to_cols_array(),
        )?;
    }
    let o = RenderOptions::default();
    if device_limits::check(cal, &lavapipe_limits(), &o).is_ok() {
        let layout = dioptra::frame_plan::ViewLayout::new(cal, 6, [16384, 16384]);
        for v in &layout.views {
            finite("layout matrix", &v.matrix.to_cols_array())?;
        }
        if cal.monitor.bits_per_channel <= 12 {
            let lut = dioptra::render::present_reference::transfer_lut(cal);
            finite("transfer LUT", &lut)?;
            let _ = dioptra::render::present_reference::tile_params(cal);
        }
    }
    Ok(())
}

fn read_seeds(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths
        .iter()
        .map(|p| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .collect()
}

/// Files under `dir` (recursively) whose names end with one of `exts`.
fn files_under(dir: &Path, exts: &[&str]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if !p.ends_with("fuzz") {
                out.extend(files_under(&p, exts));
            }
        } else if exts
            .iter()
            .any(|x| p.extension().is_some_and(|e| e.eq_ignore_ascii_case(x)))
        {
            out.push(p);
        }
    }
    out.sort();
    out
}

#[test]
fn fuzz_calibration_toml() {
    let mut paths = files_under(&root().join("calibration"), &["toml"]);
    paths.extend(
        files_under(&root().join("tests/data"), &["toml"])
            .into_iter()
            .filter(|p| std::fs::read_to_string(p).is_ok_and(|t| t.contains("[monitor]"))),
    );
    let seeds = read_seeds(&paths);
    fuzz("calibration", &seeds, TOML_TOKENS, false, |input| {
        let dir = scratch("calibration", false);
        // A table it may name (the seeds use gamma; the tokens name t.csv).
        std::fs::write(
            dir.join("t.csv"),
            "code,luminance\n0,0.5\n128,20\n255,100\n",
        )
        .unwrap();
        let path = dir.join("cal.toml");
        std::fs::write(&path, input).unwrap();
        match Calibration::load(&path) {
            Ok(cal) => {
                accepted();
                check_calibration(&cal)
            }
            Err(e) => {
                let s = e.to_string();
                if s.contains('\n') || !s.starts_with(&path.display().to_string()) {
                    return Err(format!("not one line naming the file: {s:?}"));
                }
                Ok(())
            }
        }
    });
}

#[test]
fn fuzz_calibration_csv_table() {
    let cal = std::fs::read_to_string(root().join("calibration/laptop.toml"))
        .unwrap()
        .replacen(
            "gain = 1.0",
            "gain = 1.0\ntransfer = { table = \"near.csv\" }",
            1,
        );
    assert!(cal.contains("near.csv"));
    let mut seeds =
        vec![b"code,luminance\n0,0.21\n64,3.9\n128,17.5\n192,43.0\n255,81.2\n".to_vec()];
    seeds.push(
        (0..=255)
            .map(|c| format!("{c},{}\n", (c as f64 / 255.0).powf(2.2) * 100.0 + 0.1))
            .collect::<String>()
            .into_bytes(),
    );
    // Every transfer table the tests hold; not the eye statistics of
    // tests/data/eyes, a CSV of another kind.
    let tables: Vec<PathBuf> = files_under(&root().join("tests/data"), &["csv"])
        .into_iter()
        .filter(|p| !p.starts_with(root().join("tests/data/eyes")))
        .collect();
    seeds.extend(read_seeds(&tables));
    fuzz("csv", &seeds, CSV_TOKENS, true, |input| {
        let dir = scratch("csv", false);
        std::fs::write(dir.join("near.csv"), input).unwrap();
        let path = dir.join("cal.toml");
        std::fs::write(&path, &cal).unwrap();
        match Calibration::load(&path) {
            Ok(cal) => {
                accepted();
                check_calibration(&cal)
            }
            Err(e) => {
                let s = e.to_string();
                if s.contains('\n') || e.key != "planes[0].transfer.table" {
                    return Err(format!("not one line naming the table's key: {s:?}"));
                }
                Ok(())
            }
        }
    });
}

fn check_mesh(what: &str, m: &Mesh) -> Result<(), String> {
    for v in &m.vertices {
        finite(what, &v.position)?;
        finite(what, &v.normal)?;
        finite(what, &v.colour)?;
        finite(what, &v.uv)?;
    }
    if !m.indices.len().is_multiple_of(3) {
        return Err(format!("{what}: {} indices", m.indices.len()));
    }
    if let Some(i) = m.indices.iter().find(|&&i| i as usize >= m.vertices.len()) {
        return Err(format!(
            "{what}: index {i} of {} vertices",
            m.vertices.len()
        ));
    }
    Ok(())
}

fn check_scene(s: &Scene) -> Result<(), String> {
    for (i, m) in s.meshes.iter().enumerate() {
        check_mesh(&format!("mesh {i}"), m)?;
    }
    for o in &s.objects {
        if o.mesh >= s.meshes.len() {
            return Err(format!("object names mesh {}", o.mesh));
        }
        finite("model matrix", &o.model.to_cols_array())?;
        let m = &o.material;
        finite(
            "material",
            &[m.colour.x, m.colour.y, m.colour.z, m.checker, m.shininess],
        )?;
        finite("material", &m.specular.to_array())?;
        if m.texture.is_some_and(|t| t >= s.textures.len()) {
            return Err("material names a missing texture".into());
        }
    }
    finite("light", &[s.light_dir.x, s.light_dir.y, s.light_dir.z])?;
    finite("light", &s.light.to_array())?;
    finite("ambient", &s.ambient.to_array())?;
    finite("background", &s.background.to_array())?;
    for sp in &s.spins {
        finite("spin", &[sp.axis.x, sp.axis.y, sp.axis.z, sp.rad_per_s])?;
    }
    for t in &s.translations {
        finite("translation", &[t.amplitude_m, t.period_s])?;
        finite("translation", &t.direction.to_array())?;
        finite("translation at 1.3 s", &t.offset(1.3).to_array())?;
    }
    Ok(())
}

/// The assets folder's model and texture files, next to the scene under test.
fn copy_assets(dir: &Path) {
    for f in files_under(&root().join("assets"), &["png", "jpg", "obj", "mtl"]) {
        std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
    }
    for f in files_under(&root().join("tests/data"), &["obj", "mtl", "png"]) {
        let _ = std::fs::copy(&f, dir.join(f.file_name().unwrap()));
    }
}

#[test]
fn fuzz_scene_toml() {
    let seeds = read_seeds(&files_under(&root().join("assets"), &["toml"]));
    fuzz("scene", &seeds, TOML_TOKENS, false, |input| {
        let dir = scratch("scene", true);
        let path = dir.join("scene.toml");
        std::fs::write(&path, input).unwrap();
        match dioptra::scene::file::load(&path) {
            Ok(s) => {
                accepted();
                check_scene(&s)
            }
            Err(e) => one_line("scene", &e),
        }
    });
}

#[test]
fn fuzz_obj_model() {
    let mut seeds = read_seeds(&files_under(&root().join("tests/data"), &["obj"]));
    seeds.push(
        b"mtllib m.mtl\no quad\nv -1 -1 -3\nv 1 -1 -3\nv 1 1 -3\nv -1 1 -3\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl m\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
            .to_vec(),
    );
    let mtl = b"newmtl m\nKd 0.8 0.6 0.4\nKs 0.2 0.2 0.2\nNs 20\nmap_Kd tiles.png\n";
    fuzz("obj", &seeds, OBJ_TOKENS, true, |input| {
        let dir = scratch("obj", true);
        std::fs::write(dir.join("m.mtl"), mtl).unwrap();
        let path = dir.join("model.obj");
        std::fs::write(&path, input).unwrap();
        match obj::load_model(&path) {
            Ok(m) => {
                accepted();
                if m.parts.is_empty() {
                    return Err("a model with no parts accepted".into());
                }
                for p in &m.parts {
                    check_mesh(&p.name, &p.mesh)?;
                    if p.texture.is_some_and(|t| t >= m.textures.len()) {
                        return Err("part names a missing texture".into());
                    }
                }
                Ok(())
            }
            Err(e) => one_line("obj", &e),
        }
    });
}

#[test]
fn fuzz_mtl_library() {
    let obj_text = b"mtllib m.mtl\no quad\nv -1 -1 -3\nv 1 -1 -3\nv 1 1 -3\nvt 0 0\nvt 1 0\nvt 1 1\nusemtl m\nf 1/1 2/2 3/3\n";
    let mut seeds = read_seeds(&files_under(&root().join("tests/data"), &["mtl"]));
    seeds.push(b"newmtl m\nKd 0.8 0.6 0.4\nKs 0.2 0.2 0.2\nNs 20\nmap_Kd tiles.png\n".to_vec());
    fuzz("mtl", &seeds, MTL_TOKENS, true, |input| {
        let dir = scratch("mtl", true);
        std::fs::write(dir.join("m.mtl"), input).unwrap();
        let path = dir.join("model.obj");
        std::fs::write(&path, obj_text).unwrap();
        match obj::load_model(&path) {
            Ok(m) => {
                accepted();
                for p in &m.parts {
                    check_mesh(&p.name, &p.mesh)?;
                    if let Some(d) = p.diffuse {
                        finite("Kd", &d.to_array())?;
                    }
                    if let Some(k) = p.specular {
                        finite("Ks", &k.to_array())?;
                    }
                    if let Some(n) = p.shininess {
                        finite("Ns", &[n])?;
                    }
                }
                Ok(())
            }
            Err(e) => one_line("mtl", &e),
        }
    });
}

/// 64-bit FNV-1a of `b`.
fn fnv1a(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// PNG chunks carry CRCs: most mutations would stop at the first. Half the
/// time the CRCs are recomputed so the decoder sees the mutated contents.
fn fix_png_crcs(b: &mut [u8]) {
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &x in data {
            c ^= x as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut at = 8;
    while at + 12 <= b.len() {
        let len = u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as usize;
        let end = at + 8 + len;
        if end + 4 > b.len() {
            break;
        }
        let crc = crc32(&b[at + 4..end]);
        b[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// Small maps in the formats and depths a user may give: 8- and 16-bit,
/// grey, grey + alpha, RGB, RGBA, palette; and a JPEG.
fn texture_seeds() -> Vec<Vec<u8>> {
    let mut seeds = read_seeds(&files_under(
        &root().join("assets"),
        &["png", "jpg", "jpeg"],
    ));
    for (colour, depth, channels) in [
        (png::ColorType::Grayscale, png::BitDepth::Eight, 1),
        (png::ColorType::GrayscaleAlpha, png::BitDepth::Eight, 2),
        (png::ColorType::Rgb, png::BitDepth::Sixteen, 6),
        (png::ColorType::Rgba, png::BitDepth::Eight, 4),
        (png::ColorType::Indexed, png::BitDepth::Eight, 1),
    ] {
        let (w, h) = (5u32, 3u32);
        let data: Vec<u8> = (0..w * h * channels)
            .map(|i| (i * 37 % 251) as u8)
            .collect();
        let mut out = Vec::new();
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(colour);
        e.set_depth(depth);
        if colour == png::ColorType::Indexed {
            e.set_palette(
                (0..=255u8)
                    .flat_map(|i| [i, 255 - i, i / 2])
                    .collect::<Vec<u8>>(),
            );
        }
        let mut wr = e.write_header().unwrap();
        wr.write_image_data(&data).unwrap();
        wr.finish().unwrap();
        seeds.push(out);
    }
    let mut jpeg = Vec::new();
    let rgb: Vec<u8> = (0..8 * 8 * 3).map(|i| (i * 13 % 256) as u8).collect();
    image::codecs::jpeg::JpegEncoder::new(&mut jpeg)
        .encode(&rgb, 8, 8, image::ColorType::Rgb8)
        .unwrap();
    seeds.push(jpeg);
    seeds
}

#[test]
fn fuzz_texture() {
    fuzz("texture", &texture_seeds(), &[], false, |input| {
        let dir = scratch("texture", false);
        let mut bytes = input.to_vec();
        // Half the inputs (by a hash of their bytes, so a failure replays)
        // keep their mutated CRCs: the decoder's CRC checks are fuzzed too.
        if bytes.starts_with(b"\x89PNG") && fnv1a(&bytes) % 2 == 0 {
            fix_png_crcs(&mut bytes);
        }
        let path = dir.join("map.png");
        std::fs::write(&path, &bytes).unwrap();
        match Texture::load(&path) {
            Ok(t) => {
                accepted();
                if t.width == 0 || t.height == 0 || t.width > MAX_SIZE || t.height > MAX_SIZE {
                    return Err(format!("{} x {} accepted", t.width, t.height));
                }
                if t.rgba.len() != 4 * t.width as usize * t.height as usize {
                    return Err(format!(
                        "{} bytes for {} x {}",
                        t.rgba.len(),
                        t.width,
                        t.height
                    ));
                }
                Ok(())
            }
            Err(e) => one_line("texture", &e),
        }
    });
}
