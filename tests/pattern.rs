//! Calibration patterns through the real pipeline (`dioptra render --pattern`,
//! lavapipe, validation on), checked on `display.png` against the
//! calibration's own projection computed here independently: a visual
//! direction's ray meets the plane's rectangle, and the point's layer
//! coordinates go through the tile's flips and its shift, scale and roll
//! about the tile centre as the test reads them from the file itself
//! (docs/calibration-file.md), not through `Tile::layer_to_monitor`. The test
//! calibration (tests/data/pattern/misaligned.toml) shifts one tile, mirrors
//! one, rolls and scales one and gives the planes unequal gains.

use dioptra::calibration::Calibration;
use dioptra::pattern::{Pattern, PatternKind};
use glam::{DVec2, DVec3};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn misaligned() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/pattern/misaligned.toml")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-pattern-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .unwrap()
}

/// Renders `pattern` through `cal` and returns display.png's RGB codes.
fn render(cal: &Path, pattern: &str, name: &str) -> Vec<[u8; 3]> {
    let out = temp_dir(name);
    let o = dioptra(&[
        "render",
        "--calibration",
        cal.to_str().unwrap(),
        "--pattern",
        pattern,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "{pattern}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let decoder = png::Decoder::new(std::fs::File::open(out.join("display.png")).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let _ = std::fs::remove_dir_all(&out);
    buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Where direction (azimuth, elevation) of eye `eye` lands on plane
/// `plane`'s tile, in monitor pixels (continuous, pixel centres at +0.5).
fn monitor_point(cal: &Calibration, eye: usize, plane: usize, az: f64, el: f64) -> DVec2 {
    let r = cal.planes[plane].rect; // relative to the eye's nodal point
    let ray = DVec3::new(az.to_radians().tan(), el.to_radians().tan(), -1.0);
    let (right, down) = (r.lower_right - r.lower_left, r.lower_left - r.upper_left);
    let normal = right.cross(down);
    let t = normal.dot(r.upper_left) / normal.dot(ray);
    let q = ray * t - r.upper_left;
    let t = FileTile::of(eye, plane);
    let [w, h] = t.size;
    let (x, y) = (
        q.dot(right) / right.length_squared() * w,
        q.dot(down) / down.length_squared() * h,
    );
    // Mirrored within the tile, then the similarity about its centre.
    let u = if t.flip_x { w - x } else { x };
    let v = if t.flip_y { h - y } else { y };
    let (cx, cy) = (w / 2.0, h / 2.0);
    let (s, c) = t.roll_deg.to_radians().sin_cos();
    let (dx, dy) = (t.scale * (u - cx), t.scale * (v - cy));
    DVec2::new(
        t.origin[0] + cx + t.shift[0] + c * dx - s * dy,
        t.origin[1] + cy + t.shift[1] + s * dx + c * dy,
    )
}

/// A tile as tests/data/pattern/misaligned.toml writes it.
struct FileTile {
    origin: [f64; 2],
    size: [f64; 2],
    flip_x: bool,
    flip_y: bool,
    shift: [f64; 2],
    scale: f64,
    roll_deg: f64,
}

impl FileTile {
    fn of(eye: usize, plane: usize) -> FileTile {
        let text = std::fs::read_to_string(misaligned()).unwrap();
        let file: toml::Value = toml::from_str(&text).unwrap();
        let (eye, plane) = (["left", "right"][eye], ["near", "mid", "far"][plane]);
        let t = file["tiles"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["eye"].as_str() == Some(eye) && t["plane"].as_str() == Some(plane))
            .unwrap();
        // What this reading covers: no quarter turns, warps or divisors.
        for key in ["rotate_deg", "homography", "layer_divisor"] {
            assert!(
                t.get(key).is_none(),
                "{eye} {plane}: {key} is not read here"
            );
        }
        let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap();
        let pair = |k: &str, d: [f64; 2]| {
            t.get(k).map_or(d, |v| {
                [
                    num(&v.as_array().unwrap()[0]),
                    num(&v.as_array().unwrap()[1]),
                ]
            })
        };
        FileTile {
            origin: pair("origin_px", [0.0; 2]),
            size: pair("size_px", [0.0; 2]),
            flip_x: t.get("flip_x").is_some_and(|v| v.as_bool().unwrap()),
            flip_y: t.get("flip_y").is_some_and(|v| v.as_bool().unwrap()),
            shift: pair("shift_px", [0.0; 2]),
            scale: t.get("scale").map_or(1.0, num),
            roll_deg: t.get("roll_deg").map_or(0.0, num),
        }
    }
}

fn inside_tile(cal: &Calibration, eye: usize, plane: usize, m: DVec2, margin: f64) -> bool {
    let t = cal.tile(eye, plane);
    let (o, s) = (
        DVec2::new(t.origin[0] as f64, t.origin[1] as f64),
        DVec2::new(t.size[0] as f64, t.size[1] as f64),
    );
    m.x >= o.x + margin
        && m.y >= o.y + margin
        && m.x <= o.x + s.x - margin
        && m.y <= o.y + s.y - margin
}

/// Linear light of channel `ch` of monitor pixel (x, y), as plane `plane` sends it.
fn light(cal: &Calibration, img: &[[u8; 3]], plane: usize, x: i64, y: i64, ch: usize) -> f64 {
    let w = cal.monitor.width_px as i64;
    cal.planes[plane]
        .transfer
        .luminance(img[(y * w + x) as usize][ch] as u32)
}

/// Every plane shows its grid lines where the eye's visual directions land:
/// the same directions on every plane, each plane in its own colour.
#[test]
fn grid_lines_land_on_their_visual_directions_on_every_plane() {
    let cal = Calibration::load(&misaligned()).unwrap();
    let spacing = 2.0;
    let img = render(
        &misaligned(),
        &format!("grid?spacing_deg={spacing}&line_arcmin=6"),
        "grid",
    );
    let mut errors = Vec::new();
    for eye in 0..2 {
        for plane in 0..3 {
            let mut lines_seen = 0;
            for k in -6..=6 {
                let az = k as f64 * spacing;
                for j in -2..2 {
                    // Between two horizontal lines.
                    let el = (j as f64 + 0.5) * spacing;
                    let m = monitor_point(&cal, eye, plane, az, el);
                    if !inside_tile(&cal, eye, plane, m, 8.0) {
                        continue;
                    }
                    // The line's slope on the monitor, from a second point on it.
                    let m2 = monitor_point(&cal, eye, plane, az, el + 0.2);
                    let yc = m.y.floor() + 0.5;
                    let x_exp = m.x + (yc - m.y) * (m2.x - m.x) / (m2.y - m.y);
                    let row = yc.floor() as i64;
                    let (mut sum, mut moment) = (0.0, 0.0);
                    for x in (x_exp.round() as i64 - 5)..=(x_exp.round() as i64 + 5) {
                        let l = light(&cal, &img, plane, x, row, plane);
                        sum += l;
                        moment += l * (x as f64 + 0.5);
                        // Each plane in its own colour: the other channels dark.
                        for other in (0..3).filter(|&c| c != plane) {
                            assert_eq!(
                                img[(row * cal.monitor.width_px as i64 + x) as usize][other],
                                0,
                                "eye {eye} plane {plane}: channel {other} lit at ({x}, {row})"
                            );
                        }
                    }
                    assert!(sum > 0.0, "eye {eye} plane {plane} line {az} deg: nothing at row {row} near x = {x_exp:.2}");
                    errors.push((moment / sum - x_exp).abs());
                    lines_seen += 1;
                }
            }
            assert!(
                lines_seen >= 12,
                "eye {eye} plane {plane}: {lines_seen} line crossings measured"
            );
        }
    }
    let max = errors.iter().cloned().fold(0.0, f64::max);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    eprintln!(
        "grid: {} crossings, centroid error rms {rms:.4} px, max {max:.4} px",
        errors.len()
    );
    assert!(
        max < 0.1,
        "grid line centroid off by up to {max:.4} px (rms {rms:.4})"
    );
}

/// The dots' centroids on the display are their directions' places; the
/// dot on the line of sight is twice as wide (four times the light).
#[test]
fn dot_centroids_land_on_their_visual_directions() {
    let cal = Calibration::load(&misaligned()).unwrap();
    let (spacing, dot_arcmin) = (2.0, 20.0);
    let img = render(
        &misaligned(),
        &format!("dots?spacing_deg={spacing}&dot_arcmin={dot_arcmin}"),
        "dots",
    );
    let mut errors = Vec::new();
    for eye in 0..2 {
        for plane in 0..3 {
            let (mut anchor, mut others) = (None, Vec::new());
            for j in -2..=2 {
                for i in -5..=5 {
                    let (az, el) = (i as f64 * spacing, j as f64 * spacing);
                    let m = monitor_point(&cal, eye, plane, az, el);
                    // Twice the anchor's radius, in pixels, and a margin.
                    let px_per_deg = cal.tile(eye, plane).size[0] as f64 / 18.7;
                    let r = (2.0 * dot_arcmin / 60.0 * px_per_deg).ceil() as i64 + 3;
                    if !inside_tile(&cal, eye, plane, m, r as f64 + 4.0) {
                        continue;
                    }
                    let (mut sum, mut moment) = (0.0, DVec2::ZERO);
                    for y in (m.y as i64 - r)..=(m.y as i64 + r) {
                        for x in (m.x as i64 - r)..=(m.x as i64 + r) {
                            let l = light(&cal, &img, plane, x, y, 0);
                            sum += l;
                            moment += DVec2::new(x as f64 + 0.5, y as f64 + 0.5) * l;
                        }
                    }
                    assert!(sum > 0.0, "eye {eye} plane {plane}: no dot at {m}");
                    errors.push((moment / sum - m).length());
                    if i == 0 && j == 0 {
                        anchor = Some(sum);
                    } else {
                        others.push(sum);
                    }
                }
            }
            let anchor = anchor.expect("the line of sight is on every tile");
            let typical = others.iter().sum::<f64>() / others.len() as f64;
            let ratio = anchor / typical;
            assert!(
                (ratio - 4.0).abs() < 0.3,
                "eye {eye} plane {plane}: anchor dot has {ratio:.2} times a dot's light"
            );
        }
    }
    let max = errors.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "dots: {} dots, centroid error max {max:.4} px",
        errors.len()
    );
    assert!(max < 0.1, "dot centroid off by up to {max:.4} px");
}

/// `flat:CODE` shows exactly CODE on the chosen tile, whatever its gain and
/// warp (bar the pixels the warp moves off the layer), and black elsewhere.
#[test]
fn flat_shows_exactly_its_code_on_one_tile() {
    let cal = Calibration::load(&misaligned()).unwrap();
    for (code, eye, plane) in [
        (100u8, "left", 0usize),
        (37, "right", 1),
        (255, "left", 2),
        (1, "right", 0),
    ] {
        let e = if eye == "left" { 0 } else { 1 };
        let img = render(
            &misaligned(),
            &format!("flat:{code}?eye={eye}&plane={}", cal.planes[plane].name),
            &format!("flat-{code}"),
        );
        let w = cal.monitor.width_px as usize;
        let tile = cal.tile(e, plane);
        let (mut inside, mut wrong) = (0, 0);
        for (i, px) in img.iter().enumerate() {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            let m = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            // The far tile's roll and scale move up to 7 px of its corners off the layer.
            if inside_tile(&cal, e, plane, m, 8.0) {
                inside += 1;
                wrong += (*px != [code; 3]) as usize;
            } else if !tile.contains(x, y) {
                assert_eq!(
                    *px, [0; 3],
                    "flat:{code}: pixel ({x}, {y}) outside the tile is lit"
                );
            }
        }
        assert!(inside > 10_000);
        assert_eq!(
            wrong, 0,
            "flat:{code} on {eye} {}: {wrong} of {inside} pixels not {code}",
            cal.planes[plane].name
        );
    }
}

/// `plane-id`: each tile at its own grey (equal light at the eye whatever
/// the plane's gain), with a label brighter than it.
#[test]
fn plane_id_gives_each_tile_its_own_grey_and_a_label() {
    let cal = Calibration::load(&misaligned()).unwrap();
    let img = render(&misaligned(), "plane-id", "plane-id");
    let w = cal.monitor.width_px as usize;
    let g_ref = cal.reference_gain();
    for eye in 0..2 {
        for plane in 0..3 {
            let view = eye * 3 + plane;
            let tile = cal.tile(eye, plane);
            let ratio = g_ref / cal.planes[plane].gain;
            let mut lights: Vec<f64> = Vec::new();
            for y in tile.origin[1] + 4..tile.origin[1] + tile.size[1] - 4 {
                for x in tile.origin[0] + 4..tile.origin[0] + tile.size[0] - 4 {
                    let c = img[y as usize * w + x as usize][1] as u32;
                    lights.push(cal.planes[plane].transfer.luminance(c) / ratio);
                }
            }
            lights.sort_by(f64::total_cmp);
            let median = lights[lights.len() / 2];
            let want = 0.5 * (view + 1) as f64 / 7.0;
            assert!(
                (median - want).abs() < 0.02 * want + 0.005,
                "eye {eye} plane {plane}: grey {median:.4}, want {want:.4}"
            );
            let ink = lights.iter().filter(|&&l| l > 0.9).count();
            assert!(ink > 30, "eye {eye} plane {plane}: {ink} label pixels");
        }
    }
}

/// Nonius lines: the left eye's only above the horizontal line, the right
/// eye's only below (checked on the layers, in visual directions).
#[test]
fn nonius_lines_are_above_for_the_left_eye_and_below_for_the_right() {
    let cal = Calibration::load(&misaligned()).unwrap();
    let p: Pattern = "nonius?line_arcmin=4".parse().unwrap();
    let layers = p.layers(&cal).unwrap();
    for eye in 0..2 {
        for plane in 0..3 {
            let geo = dioptra::pattern::ViewGeometry::new(&cal, eye, plane);
            let [w, h] = geo.layer_size;
            let (mut above, mut below) = (0, 0);
            for y in 0..h {
                for x in 0..w {
                    let v = layers.get(eye * 3 + plane, x, y)[0];
                    let d = geo.pixel_direction_deg(x, y);
                    // Off the horizontal line, a lit pixel is a nonius mark.
                    if v > 0.0 && d.y.abs() > 0.1 {
                        if d.y > 0.0 {
                            above += 1
                        } else {
                            below += 1
                        }
                    }
                }
            }
            let (mine, theirs) = if eye == 0 {
                (above, below)
            } else {
                (below, above)
            };
            assert!(
                mine > 50 && theirs == 0,
                "eye {eye} plane {plane}: {mine} marks on its side, {theirs} on the other"
            );
        }
    }
}

#[test]
fn bad_patterns_are_typed_errors_naming_their_key() {
    let cal = Calibration::load(&misaligned()).unwrap();
    for (spec, key) in [
        ("bogus", "name"),
        ("flat", "code"),
        ("flat:x", "code"),
        ("grid?eye=up", "eye"),
        ("grid?line_arcmin=0", "line_arcmin"),
        ("grid?spacing_deg=nan", "spacing_deg"),
        ("grid?colour=red", "colour"),
        ("grid?white=maybe", "white"),
        ("dots?plane=", "plane"),
    ] {
        let e = spec.parse::<Pattern>().unwrap_err();
        assert_eq!((e.spec.as_str(), e.key.as_str()), (spec, key), "{e}");
    }
    for (spec, key) in [("grid?plane=near,nowhere", "plane"), ("flat:256", "code")] {
        let p: Pattern = spec.parse().unwrap();
        let e = p.layers(&cal).unwrap_err();
        assert_eq!(e.key, key, "{e}");
    }
    let p: Pattern = "flat:7?eye=right&plane=far".parse().unwrap();
    assert_eq!(p.kind, PatternKind::Flat(7));
    assert_eq!(p.eyes, [false, true]);
}

/// Bad input on the command line: one line, a non-zero exit, no output.
#[test]
fn a_bad_pattern_writes_nothing() {
    for spec in ["grid?plane=nowhere", "flat:999", "spiral"] {
        let out = temp_dir("bad");
        let o = dioptra(&[
            "render",
            "--calibration",
            misaligned().to_str().unwrap(),
            "--pattern",
            spec,
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{spec}: succeeded");
        assert_eq!(stderr.trim().lines().count(), 1, "{spec}: {stderr}");
        assert!(!out.exists(), "{spec}: wrote {}", out.display());
    }
}
