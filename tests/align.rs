//! `dioptra calibrate align` on synthetic photos: the `dots` pattern drawn by
//! the real pipeline (`dioptra render --pattern`) through the current
//! calibration, shown by a display whose tiles are misaligned by known
//! homographies, photographed by a simulated camera at the left eye
//! (resampling, blur, vignetting, noise, a few spurious bright spots, a
//! rolled camera). The tool must recover each tile's homography to 0.1
//! tile pixel RMS; bad photos are one-line errors naming the photo, and the
//! calibration is left as it was.

use dioptra::calibration::Calibration;
use glam::{DMat3, DVec2, DVec3};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const PATTERN: &str = "dots?spacing_deg=1.5&dot_arcmin=15";
/// The camera: pixels per unit of tan(angle) (about 60 px per degree), size.
const FOCAL_PX: f64 = 3438.0;
const PHOTO: [usize; 2] = [1300, 700];
/// The camera of the reference tests: rolled, its principal point off centre.
const CAMERA: Camera = Camera {
    roll_deg: 0.7,
    offset: [7.3, -4.1],
};

/// A pinhole camera at the eye: its roll about the line of sight, and its
/// principal point's offset from the photo's centre (pixels).
struct Camera {
    roll_deg: f64,
    offset: [f64; 2],
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dioptra-align-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dioptra(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(args)
        .env("DIOPTRA_VALIDATION", "1")
        .output()
        .unwrap()
}

fn laptop() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("calibration/laptop.toml")
}

/// The misalignment of the left eye's near and far tiles: the warp that
/// would align them (tile pixels), rows as a calibration writes them.
fn truth(plane: usize) -> Option<DMat3> {
    let rows = match plane {
        0 => [
            [1.004, -0.005, 2.3],
            [0.0052, 1.003, -1.7],
            [2e-6, -3e-6, 1.0],
        ],
        2 => [
            [0.998, 0.007, -3.1],
            [-0.0069, 0.999, 0.8],
            [-1.5e-6, 2e-6, 1.0],
        ],
        _ => return None,
    };
    Some(DMat3::from_cols_array_2d(&rows).transpose())
}

fn apply(m: &DMat3, p: DVec2) -> DVec2 {
    let q = *m * p.extend(1.0);
    DVec2::new(q.x / q.z, q.y / q.z)
}

/// Monitor light (linear, 0..1) of `cal` showing the dots on the left eye's `plane`.
fn monitor_light(cal_path: &Path, cal: &Calibration, plane: usize, dir: &Path) -> Vec<f64> {
    let out = dir.join(format!("render-{plane}"));
    let o = dioptra(&[
        "render",
        "--calibration",
        cal_path.to_str().unwrap(),
        "--pattern",
        &format!("{PATTERN}&eye=left&plane={}", cal.planes[plane].name),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(out.join("display.png")).unwrap().to_rgb8();
    img.pixels()
        .map(|p| cal.planes[plane].transfer.luminance(p[1] as u32))
        .collect()
}

/// Photo of the left eye's `plane` showing `light`, on a display that puts
/// direction d where the truth's warp would draw it: the camera's ray for
/// each photo pixel meets the plane, the layer point goes through the tile
/// as the truth warps it, and the monitor is sampled there (bilinear),
/// then blurred, vignetted, noised and speckled.
fn photograph(
    cal: &Calibration,
    plane: usize,
    light: &[f64],
    seed: u64,
    camera: &Camera,
    warp: DMat3,
) -> Vec<f64> {
    let tile = cal.tile(0, plane);
    let r = cal.planes[plane].rect; // relative to the eye
    let (right, down) = (r.lower_right - r.lower_left, r.lower_left - r.upper_left);
    let normal = right.cross(down);
    let [lw, lh] = tile.layer_size().map(|v| v as f64);
    let (mw, mh) = (
        cal.monitor.width_px as usize,
        cal.monitor.height_px as usize,
    );
    let (w, h) = (PHOTO[0], PHOTO[1]);
    let (cx, cy) = (
        w as f64 / 2.0 + camera.offset[0],
        h as f64 / 2.0 + camera.offset[1],
    );
    let (s, c) = camera.roll_deg.to_radians().sin_cos();
    let sample = |m: DVec2| -> f64 {
        let (x, y) = (m.x - 0.5, m.y - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |xi: f64, yi: f64| -> f64 {
            if xi < 0.0 || yi < 0.0 || xi >= mw as f64 || yi >= mh as f64 {
                return 0.0;
            }
            light[yi as usize * mw + xi as usize]
        };
        (at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx) * (1.0 - fy)
            + (at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx) * fy
    };
    let mut img = vec![0.0; w * h];
    for py in 0..h {
        for px in 0..w {
            // The camera, rolled about its axis.
            let (u, v) = (px as f64 + 0.5 - cx, py as f64 + 0.5 - cy);
            let (u, v) = (c * u - s * v, s * u + c * v);
            let ray = DVec3::new(u / FOCAL_PX, -v / FOCAL_PX, -1.0);
            let t = normal.dot(r.upper_left) / normal.dot(ray);
            let q = ray * t - r.upper_left;
            let layer = DVec2::new(
                q.dot(right) / right.length_squared() * lw,
                q.dot(down) / down.length_squared() * lh,
            );
            let ideal = tile.layer_to_ideal(layer);
            let m = apply(&warp, ideal) + DVec2::new(tile.origin[0] as f64, tile.origin[1] as f64);
            // Light the display shows there: the monitor drew the current
            // calibration's image; the truth says which monitor point this is.
            img[py * w + px] = sample(m);
        }
    }
    // Blur: a separable Gaussian, sigma 1.2 px.
    let k: Vec<f64> = (-4..=4)
        .map(|i| (-(i as f64).powi(2) / (2.0 * 1.44)).exp())
        .collect();
    let ks: f64 = k.iter().sum();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (0..9)
                .map(|i| {
                    let xx = (x as i64 + i as i64 - 4).clamp(0, w as i64 - 1) as usize;
                    img[y * w + xx] * k[i]
                })
                .sum::<f64>()
                / ks;
        }
    }
    for y in 0..h {
        for x in 0..w {
            img[y * w + x] = (0..9)
                .map(|i| {
                    let yy = (y as i64 + i as i64 - 4).clamp(0, h as i64 - 1) as usize;
                    tmp[yy * w + x] * k[i]
                })
                .sum::<f64>()
                / ks;
        }
    }
    // Vignetting, noise, spurious spots; a camera's gain.
    let mut rng = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let mut uniform = || {
        rng ^= rng >> 12;
        rng ^= rng << 25;
        rng ^= rng >> 27;
        ((rng.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let rmax2 = (w * w + h * h) as f64 / 4.0;
    let specks: Vec<(f64, f64)> = (0..6)
        .map(|_| (uniform() * w as f64, uniform() * h as f64))
        .collect();
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 - w as f64 / 2.0, y as f64 - h as f64 / 2.0);
            let vig = 1.0 - 0.35 * (dx * dx + dy * dy) / rmax2;
            let mut v = 0.8 * img[y * w + x] * vig + 0.03;
            // Hot pixels, and dust glints a few pixels wide (as large as
            // the near plane's dots: only matching can reject them).
            for (i, &(sx, sy)) in specks.iter().enumerate() {
                let d2 = (x as f64 + 0.5 - sx).powi(2) + (y as f64 + 0.5 - sy).powi(2);
                let width = if i % 2 == 0 { 1.2 } else { 12.0 };
                v += 0.7 * (-d2 / width).exp();
            }
            let (u1, u2) = (uniform(), uniform());
            let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            img[y * w + x] = (v + 0.01 * n).clamp(0.0, 1.0);
        }
    }
    img
}

fn save(path: &Path, img: &[f64]) {
    let raw: Vec<u16> = img.iter().map(|v| (v * 65535.0).round() as u16).collect();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(PHOTO[0] as u32, PHOTO[1] as u32, raw)
        .unwrap()
        .save(path)
        .unwrap();
}

/// The three photos of the left eye through `cal_path`, with `edit` applied to plane `p`'s.
fn photos(cal_path: &Path, dir: &Path, edit: impl Fn(usize, &mut Vec<f64>)) -> Vec<PathBuf> {
    photos_by(
        cal_path,
        dir,
        &CAMERA,
        |p| truth(p).unwrap_or(DMat3::IDENTITY),
        edit,
    )
}

fn photos_by(
    cal_path: &Path,
    dir: &Path,
    camera: &Camera,
    warp: impl Fn(usize) -> DMat3,
    edit: impl Fn(usize, &mut Vec<f64>),
) -> Vec<PathBuf> {
    let cal = Calibration::load(cal_path).unwrap();
    (0..3)
        .map(|p| {
            let light = monitor_light(cal_path, &cal, p, dir);
            let mut img = photograph(&cal, p, &light, 100 + p as u64, camera, warp(p));
            edit(p, &mut img);
            let path = dir.join(format!("{}.png", cal.planes[p].name));
            save(&path, &img);
            path
        })
        .collect()
}

fn align(cal_path: &Path, photos: &[PathBuf]) -> Output {
    let list: Vec<&str> = photos.iter().map(|p| p.to_str().unwrap()).collect();
    dioptra(&[
        "calibrate",
        "align",
        "--eye",
        "left",
        "--photos",
        &list.join(","),
        "--reference",
        "mid",
        "--calibration",
        cal_path.to_str().unwrap(),
        "--pattern",
        PATTERN,
    ])
}

#[test]
fn recovers_each_tiles_misalignment_from_photos() {
    let dir = temp("recover");
    let cal_path = dir.join("display.toml");
    std::fs::copy(laptop(), &cal_path).unwrap();
    let shots = photos(&cal_path, &dir, |_, _| {});
    let o = align(&cal_path, &shots);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{stdout}");
    let before = Calibration::load(&laptop()).unwrap();
    let after = Calibration::load(&cal_path).unwrap();
    for plane in 0..3 {
        let tile = after.tile(0, plane);
        let want = truth(plane).unwrap_or(DMat3::IDENTITY);
        let [w, h] = tile.size.map(|v| v as f64);
        let mut ss = 0.0;
        let mut n = 0;
        for j in 0..=10 {
            for i in 0..=10 {
                let q = DVec2::new(w * i as f64 / 10.0, h * j as f64 / 10.0);
                ss += (tile.warp.apply(q) - apply(&want, q)).length_squared();
                n += 1;
            }
        }
        let rms = (ss / n as f64).sqrt();
        eprintln!("plane {plane}: recovered to {rms:.4} tile px rms");
        assert!(
            rms <= 0.1,
            "plane {plane}: {rms:.4} tile px rms from the truth"
        );
    }
    // The right eye's tiles, and the file's comments, as they were.
    for plane in 0..3 {
        assert_eq!(after.tile(1, plane), before.tile(1, plane));
    }
    let text = std::fs::read_to_string(&cal_path).unwrap();
    assert!(text.starts_with("# Debug layout on a 1280 x 800 laptop panel"));
    assert!(stdout.contains("arcmin rms before"), "{stdout}");
    let o = dioptra(&["calibration", "check", cal_path.to_str().unwrap()]);
    assert!(o.status.success());
}

/// `--camera-fov-deg`: with an upright, centred camera of known field of
/// view every plane, the middle one too, is aligned to the dots' ideal
/// directions.
#[test]
fn aligns_every_plane_to_ideal_directions_with_a_known_camera() {
    let dir = temp("camera");
    let cal_path = dir.join("display.toml");
    std::fs::copy(laptop(), &cal_path).unwrap();
    let mid =
        DMat3::from_cols_array_2d(&[[1.002, 0.003, -1.2], [-0.003, 1.001, 2.1], [0.0, 1e-6, 1.0]])
            .transpose();
    let warp = |p: usize| truth(p).unwrap_or(mid);
    let straight = Camera {
        roll_deg: 0.0,
        offset: [0.0, 0.0],
    };
    let shots = photos_by(&cal_path, &dir, &straight, warp, |_, _| {});
    let list: Vec<&str> = shots.iter().map(|p| p.to_str().unwrap()).collect();
    // The camera's horizontal field: its focal length over half the photo's width.
    let fov = 2.0 * (PHOTO[0] as f64 / 2.0 / FOCAL_PX).atan().to_degrees();
    let o = dioptra(&[
        "calibrate",
        "align",
        "--eye",
        "left",
        "--photos",
        &list.join(","),
        "--camera-fov-deg",
        &format!("{fov}"),
        "--calibration",
        cal_path.to_str().unwrap(),
        "--pattern",
        PATTERN,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("left mid:"), "{stdout}");
    let after = Calibration::load(&cal_path).unwrap();
    for plane in 0..3 {
        let tile = after.tile(0, plane);
        let want = warp(plane);
        let [w, h] = tile.size.map(|v| v as f64);
        let mut ss = 0.0;
        for j in 0..=10 {
            for i in 0..=10 {
                let q = DVec2::new(w * i as f64 / 10.0, h * j as f64 / 10.0);
                ss += (tile.warp.apply(q) - apply(&want, q)).length_squared();
            }
        }
        let rms = (ss / 121.0).sqrt();
        eprintln!("plane {plane}: recovered to {rms:.4} tile px rms");
        assert!(
            rms <= 0.1,
            "plane {plane}: {rms:.4} tile px rms from the truth"
        );
    }
}

/// A blank photo, a photo of the grid, a photo with a handful of dots:
/// one line naming the photo, and the calibration untouched.
#[test]
fn bad_photos_are_one_line_errors_naming_the_photo() {
    let dir = temp("bad");
    let cal_path = dir.join("display.toml");
    std::fs::copy(laptop(), &cal_path).unwrap();
    let good = photos(&cal_path, &dir, |_, _| {});
    let original = std::fs::read(&cal_path).unwrap();
    let cal = Calibration::load(&cal_path).unwrap();

    let blank = dir.join("blank.png");
    save(&blank, &vec![0.03; PHOTO[0] * PHOTO[1]]);

    // The grid pattern instead of the dots, photographed the same way.
    let grid_out = dir.join("grid-render");
    let o = dioptra(&[
        "render",
        "--calibration",
        cal_path.to_str().unwrap(),
        "--pattern",
        "grid?eye=left&plane=far&white&line_arcmin=6",
        "--out",
        grid_out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let img = image::open(grid_out.join("display.png")).unwrap().to_rgb8();
    let light: Vec<f64> = img
        .pixels()
        .map(|p| cal.planes[2].transfer.luminance(p[1] as u32))
        .collect();
    let grid = dir.join("grid.png");
    save(
        &grid,
        &photograph(&cal, 2, &light, 9, &CAMERA, DMat3::IDENTITY),
    );

    // Only the dots within 60 px of the anchor survive (a lens cap half on).
    let few = dir.join("few.png");
    let mut img = vec![0.0; PHOTO[0] * PHOTO[1]];
    {
        let good_far = image::open(&good[2]).unwrap().to_luma16();
        let (cx, cy) = (PHOTO[0] as f64 / 2.0, PHOTO[1] as f64 / 2.0);
        for (i, p) in good_far.pixels().enumerate() {
            let (x, y) = ((i % PHOTO[0]) as f64, (i / PHOTO[0]) as f64);
            let near = (x - cx).hypot(y - cy) < 100.0;
            img[i] = if near { p[0] as f64 / 65535.0 } else { 0.03 };
        }
    }
    save(&few, &img);

    use dioptra::align::{detect::Photo, match_dots, PhotoProblem};
    let pattern = dioptra::align::dots_pattern(Some(PATTERN)).unwrap();
    for (bad, kind, problem) in [
        (&blank, "blank", PhotoProblem::Blank),
        (&grid, "grid", PhotoProblem::WrongPattern),
        (&few, "few", PhotoProblem::TooFewDots),
    ] {
        // The kind, through the library, for the very file the CLI refuses
        // (the far plane's shot, left eye).
        let photo = Photo::load(bad).unwrap();
        let e = match_dots(&bad.display().to_string(), &photo, &cal, 0, 2, &pattern)
            .err()
            .unwrap_or_else(|| panic!("{kind}: matched"));
        assert_eq!(
            (e.kind, e.photo.as_str()),
            (problem, bad.to_str().unwrap()),
            "{e}"
        );
        let shots = vec![good[0].clone(), good[1].clone(), bad.clone()];
        let o = align(&cal_path, &shots);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{kind}: succeeded");
        assert_eq!(stderr.trim().lines().count(), 1, "{kind}: {stderr}");
        let line = stderr.trim().strip_prefix("error: ").unwrap();
        // The CLI's line is that error's, word for word.
        assert_eq!(line, e.to_string(), "{kind}");
        eprintln!("{kind}: {line}");
        assert_eq!(
            std::fs::read(&cal_path).unwrap(),
            original,
            "{kind}: calibration changed"
        );
    }
}

/// The error kinds, through the library.
#[test]
fn photo_problems_have_their_kind() {
    use dioptra::align::{detect::Photo, match_dots, PhotoProblem};
    let cal = Calibration::load(&laptop()).unwrap();
    let p = dioptra::align::dots_pattern(Some(PATTERN)).unwrap();
    let blank = Photo {
        width: 200,
        height: 100,
        pixels: vec![0.1; 20_000],
    };
    let e = match_dots("blank.png", &blank, &cal, 0, 0, &p)
        .err()
        .unwrap();
    assert_eq!(
        (e.photo.as_str(), e.kind),
        ("blank.png", PhotoProblem::Blank)
    );
    // One bright bar: a line, not dots.
    let mut bar = blank.pixels.clone();
    for x in 20..180 {
        for y in 48..52 {
            bar[y * 200 + x] = 0.9;
        }
    }
    let e = match_dots(
        "bar.png",
        &Photo {
            pixels: bar,
            ..blank
        },
        &cal,
        0,
        0,
        &p,
    )
    .err()
    .unwrap();
    assert_eq!(e.kind, PhotoProblem::WrongPattern, "{e}");
}
