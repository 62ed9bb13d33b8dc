//! Conformance of the Vulkan pipeline on lavapipe against the CPU reference,
//! with the Khronos validation layer on (a validation error fails `render`).

use dioptra::calibration::{summary, Calibration, View};
use dioptra::gpu::context::ContextOptions;
use dioptra::optics::FilterKind;
use dioptra::render::headless::{render, Rendered};
use dioptra::render::present_reference;
use dioptra::render::renderer::{LayerFormat, Placement, RenderOptions};
use dioptra::scene::{builtin, Scene};
use glam::{DVec2, Vec3};

fn opts(
    filter: Option<FilterKind>,
    placement: Placement,
    layer_format: LayerFormat,
) -> RenderOptions {
    RenderOptions {
        filter,
        placement,
        layer_format,
        with_copy: false,
        views_per_pass: None,
    }
}

fn run(cal: &Calibration, scene: &Scene, o: RenderOptions) -> Rendered {
    let r = render(cal, scene, o, 1, &ContextOptions::validating()).expect("render");
    assert_eq!(r.validation_errors, 0);
    r
}

/// Depth-filter output equals the CPU reference's weights exactly (f32
/// layers): the shader and `StoredDepthFilter::weights_shader` run the same
/// f32 operations, and both are correctly rounded.
#[test]
fn depth_filter_matches_cpu_reference_exactly() {
    let cal = Calibration::builtin();
    let scene = builtin::default_scene();
    let unweighted = run(
        &cal,
        &scene,
        opts(None, Placement::Separate, LayerFormat::F32),
    );
    for kind in FilterKind::ALL {
        let reference = cal.stored_depth_filter(kind);
        for placement in [Placement::Separate, Placement::Fused] {
            let r = run(&cal, &scene, opts(Some(kind), placement, LayerFormat::F32));
            let (mut checked, mut split) = (0usize, 0usize);
            for (l, size) in r.layer_sizes.iter().enumerate() {
                let plane = l % cal.planes.len();
                for y in 0..size[1] {
                    for x in 0..size[0] {
                        let i = (l * r.layers.extent[1] as usize + y as usize)
                            * r.layers.extent[0] as usize
                            + x as usize;
                        let s = r.depth[i];
                        // The same stored depth in both renders: same geometry.
                        assert_eq!(
                            s, unweighted.depth[i],
                            "depth differs at layer {l} ({x}, {y})"
                        );
                        let w = reference
                            .weights(s)
                            .expect("finite stored depth")
                            .weight(plane);
                        let c = unweighted.layers.get(l, x, y);
                        let got = r.layers.get(l, x, y);
                        for ch in 0..3 {
                            assert_eq!(
                                got[ch].to_bits(),
                                (c[ch] * w).to_bits(),
                                "{kind} {placement:?} layer {l} ({x}, {y}) ch {ch}: GPU {} vs CPU {} * {w}",
                                got[ch],
                                c[ch]
                            );
                        }
                        checked += 1;
                        split += (w > 0.0 && w < 1.0) as usize;
                    }
                }
            }
            assert!(checked > 3_000_000);
            if kind == FilterKind::Tent {
                assert!(split > 100_000, "only {split} pixels split between planes");
            }
        }
    }
}

/// Marker centres land on the CPU-projected pixel within 0.5 px in every
/// layer and in every tile of the display image.
#[test]
fn markers_land_on_projected_pixels() {
    for cal in [Calibration::builtin(), general_calibration()] {
        // Nine markers, each at its own elevation (0.8 degrees apart: the eyes
        // have no vertical parallax, so no two overlap in any view), spread in
        // azimuth and in distance across the planes' range.
        let points: Vec<Vec3> = (0..9)
            .map(|k| {
                let elevation = (-3.2f32 + 0.8 * k as f32).to_radians();
                let azimuth = [-2.0f32, 1.0, -1.0, 2.0, 0.0, -1.5, 1.5, -0.5, 0.5][k].to_radians();
                let d = [0.30f32, 0.36, 0.42, 0.48, 0.55, 0.33, 0.39, 0.45, 0.52][k];
                Vec3::new(azimuth.tan() * d, elevation.tan() * d, -d)
            })
            .collect();
        let size = 0.0015;
        let scene = builtin::marker_scene(&points, size);
        let r = run(&cal, &scene, opts(None, Placement::Fused, LayerFormat::F32));
        for view in cal.views() {
            let l = view.eye * cal.planes.len() + view.plane;
            let [lw, lh] = view.tile.layer_size();
            // Search 0.35 degrees around: a marker is 0.29 degrees at most,
            // its nearest neighbour 0.8 degrees away.
            let arcmin = summary::angular_pixel_arcmin(&cal, view.eye, view.plane)[0];
            let radius = (0.35 * 60.0 / arcmin).ceil() as i64;
            for p in &points {
                // The CPU reference: the marker's corners projected exactly, and
                // the pixels whose centres they enclose (the rasterisation rule).
                let px = |q: Vec3| {
                    let (u, v, _) = view.frustum.project(q.as_dvec3()).unwrap();
                    DVec2::new(u * lw as f64, v * lh as f64)
                };
                let h = size / 2.0;
                let corners = [(-h, -h), (h, -h), (h, h), (-h, h)]
                    .map(|(dx, dy)| px(*p + Vec3::new(dx, dy, 0.0)));
                let want = coverage_centroid(&corners);
                assert!(
                    (want - px(*p)).abs().max_element() <= 0.5,
                    "coverage centroid {want} vs centre {}",
                    px(*p)
                );
                let got = centroid(
                    |x, y| r.layers.get(l, x, y)[0] as f64,
                    [lw, lh],
                    want,
                    radius,
                );
                assert!(
                    (got - want).length() < 0.5,
                    "{}: layer {l}: marker expected at {want} found at {got}",
                    cal.name
                );
                // The same marker on the monitor, through the tile's mapping.
                let m = view.tile.layer_to_monitor(want);
                let mon = [cal.monitor.width_px, cal.monitor.height_px];
                let enc = cal.encoder(view.plane);
                let found = centroid(
                    |x, y| {
                        if view.tile.contains(x, y) {
                            enc.decode(r.display[(y * mon[0] + x) as usize][0] as u32)
                        } else {
                            0.0
                        }
                    },
                    mon,
                    m,
                    radius + 2,
                );
                assert!(
                    (found - m).length() < 0.5,
                    "{}: tile {l}: marker at {m} found at {found}",
                    cal.name
                );
            }
        }
    }
}

/// Centre of the pixel centres inside a convex polygon (corners in order).
fn coverage_centroid(c: &[DVec2; 4]) -> DVec2 {
    let lo = c
        .iter()
        .fold(DVec2::splat(f64::MAX), |a, p| a.min(*p))
        .floor();
    let hi = c
        .iter()
        .fold(DVec2::splat(f64::MIN), |a, p| a.max(*p))
        .ceil();
    let (mut n, mut acc) = (0.0, DVec2::ZERO);
    for y in lo.y as i64..hi.y as i64 {
        for x in lo.x as i64..hi.x as i64 {
            let q = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let side = |a: DVec2, b: DVec2| (b - a).perp_dot(q - a);
            let s: Vec<f64> = (0..4).map(|i| side(c[i], c[(i + 1) % 4])).collect();
            if s.iter().all(|&v| v > 0.0) || s.iter().all(|&v| v < 0.0) {
                n += 1.0;
                acc += q;
            }
        }
    }
    assert!(n > 0.0, "marker covers no pixel centre");
    acc / n
}

/// Brightness-weighted centre of the pixels within `radius` of `near`
/// (pixel centres at integer + 0.5).
fn centroid(value: impl Fn(u32, u32) -> f64, size: [u32; 2], near: DVec2, radius: i64) -> DVec2 {
    let (mut sum, mut acc) = (0.0, DVec2::ZERO);
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            let (x, y) = (near.x as i64 + dx, near.y as i64 + dy);
            if x < 0 || y < 0 || x >= size[0] as i64 || y >= size[1] as i64 {
                continue;
            }
            let v = value(x as u32, y as u32);
            sum += v;
            acc += v * DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
        }
    }
    assert!(sum > 0.0, "nothing found near {near}");
    acc / sum
}

/// The laptop layout with a rotated tile, a flipped one and an alignment warp.
fn general_calibration() -> Calibration {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/laptop.toml"))
        .unwrap()
        .replacen(
            "origin_px = [83, 235]\nsize_px = [474, 222]",
            "origin_px = [83, 235]\nsize_px = [474, 222]\nflip_y = true\nhomography = [[1.004, 0.01, -1.5], [-0.006, 0.998, 1.25], [2e-6, -3e-6, 1.0]]",
            1,
        )
        .replacen(
            "origin_px = [650, 490]\nsize_px = [620, 290]",
            "origin_px = [650, 490]\nsize_px = [290, 620]\nrotate_deg = 90\nflip_x = true",
            1,
        )
        .replacen("height_px = 800", "height_px = 1200", 1);
    let cal = Calibration::from_toml(&text, "general.toml", None).unwrap();
    assert!(!cal.tile(0, 1).warp.is_identity() && cal.tile(1, 2).rotation.0 == 1);
    cal
}

/// The monitor image equals the CPU present reference run on the GPU's own
/// layers: every code within 1 and at most 0.1 % of them off by one (the
/// shader's division and interpolation may round differently at a code
/// boundary; Vulkan allows 2.5 ulp for division).
#[test]
fn display_matches_cpu_present_reference() {
    for cal in [Calibration::builtin(), general_calibration()] {
        let r = run(
            &cal,
            &builtin::default_scene(),
            opts(Some(FilterKind::Tent), Placement::Fused, LayerFormat::F16),
        );
        let want = present_reference::present(&cal, &r.layers);
        assert_eq!(want.len(), r.display.len());
        let mut off = 0usize;
        for (i, (a, b)) in r.display.iter().zip(&want).enumerate() {
            for c in 0..3 {
                let d = (a[c] as i32 - b[c] as i32).abs();
                assert!(
                    d <= 1,
                    "{}: pixel {i} channel {c}: GPU {} vs CPU {}",
                    cal.name,
                    a[c],
                    b[c]
                );
                off += d as usize;
            }
        }
        let lit = want.iter().filter(|p| p.iter().any(|&c| c > 0)).count();
        assert!(lit > 100_000, "{}: only {lit} lit pixels", cal.name);
        assert!(
            off * 1000 <= 3 * want.len(),
            "{}: {off} codes off by one",
            cal.name
        );
    }
}

/// End to end: `display` decoded through each plane's transfer function and
/// gain, summed over one eye's planes along a visual line, reproduces the
/// single-plane radiance within the optics core's bound (the mean of one
/// 8x8 dither tile per plane) plus the rgba16f rounding of each layer value.
#[test]
fn intensity_is_constant_along_visual_lines() {
    let cal = Calibration::builtin();
    let cells = [
        (0.30f32, 0.8f32),
        (0.35, 0.5),
        (0.394, 1.0),
        (0.45, 0.1),
        (0.50, 0.02),
        (0.60, 0.6),
    ];
    let scene = builtin::fronto_scene(&cells);
    let r = run(
        &cal,
        &scene,
        opts(Some(FilterKind::Tent), Placement::Fused, LayerFormat::F16),
    );
    let stack = cal.plane_stack();
    let mut checked = 0;
    for eye in 0..2 {
        let views: Vec<View> = cal.views().into_iter().filter(|v| v.eye == eye).collect();
        for (i, &(dist, radiance)) in cells.iter().enumerate() {
            // Visual lines through the middle of the cell (cells span 3 degrees).
            let a = 3.0f64.to_radians();
            let (col, row) = ((i % 3) as f64, (i / 3) as f64);
            // Near the centre: parallax lets a nearer cell cover up to 0.84
            // degrees of its neighbour's edge in one eye.
            for (ox, oy) in [(0.0, 0.0), (-0.1, 0.1), (0.1, -0.1)] {
                let head = glam::DVec3::new(
                    (col - 1.0 + ox) * a * dist as f64,
                    (0.5 - row + oy) * a * dist as f64,
                    -(dist as f64),
                );
                let w = stack.weights(FilterKind::Tent, 1.0 / dist as f64).unwrap();
                let (mut sum, mut bound) = (0.0, 0.0);
                for v in &views {
                    let (u, vv, _) = v.frustum.project(head).unwrap();
                    let [lw, lh] = v.tile.layer_size();
                    let m = v
                        .tile
                        .layer_to_monitor(DVec2::new(u * lw as f64, vv * lh as f64));
                    // The dither tile (8x8 monitor pixels, aligned) holding the line.
                    let (x0, y0) = ((m.x as u32) / 8 * 8, (m.y as u32) / 8 * 8);
                    let enc = cal.encoder(v.plane);
                    let mut mean = 0.0;
                    for y in y0..y0 + 8 {
                        for x in x0..x0 + 8 {
                            assert!(v.tile.contains(x, y));
                            mean += enc.decode(
                                r.display[(y * cal.monitor.width_px + x) as usize][1] as u32,
                            ) / 64.0;
                        }
                    }
                    let wi = w.weight(v.plane);
                    sum += mean;
                    let l = radiance as f64;
                    bound += enc.error_bound(l, wi) + wi * l * f64::powi(2.0, -11);
                }
                let err = (sum - radiance as f64).abs();
                assert!(err <= bound + 1e-9, "eye {eye} cell {i} ({dist} m, L {radiance}): sum {sum}, error {err} > bound {bound}");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 36);
}

/// Splitting the views over several multiview passes (as 2 eyes x 4 planes
/// must on lavapipe) gives the same layers as one pass.
#[test]
fn views_split_over_passes_render_the_same() {
    let cal = Calibration::builtin();
    let scene = builtin::default_scene();
    let one = run(
        &cal,
        &scene,
        opts(Some(FilterKind::Tent), Placement::Fused, LayerFormat::F32),
    );
    for per_pass in [4, 1] {
        let o = RenderOptions {
            views_per_pass: Some(per_pass),
            ..opts(Some(FilterKind::Tent), Placement::Fused, LayerFormat::F32)
        };
        let split = run(&cal, &scene, o);
        assert_eq!(split.layers, one.layers, "{per_pass} views per pass");
        assert_eq!(split.display, one.display);
    }
}

/// Synchronization validation sees no hazard in a frame of every pass.
#[test]
fn synchronization_validation_is_clean() {
    let cal = Calibration::builtin();
    let ctx = ContextOptions {
        validation: true,
        sync_validation: true,
        device: None,
    };
    let o = RenderOptions {
        with_copy: true,
        ..opts(Some(FilterKind::Box), Placement::Separate, LayerFormat::F16)
    };
    let r =
        render(&cal, &builtin::default_scene(), o, 2, &ctx).expect("render with sync validation");
    assert_eq!(r.validation_errors, 0);
    assert_eq!(r.times.len(), 2);
    assert!(r
        .times
        .iter()
        .all(|t| t.scene_ms > 0.0 && t.filter_ms > 0.0 && t.present_ms > 0.0 && t.copy_ms > 0.0));
}

/// Monitors deeper than 8 bits: the display image (16-bit UNORM holding
/// code / max code) read back and written as a 16-bit `display.png` gives the
/// codes the CPU present reference gives on the GPU's own layers, within
/// the same bound as at 8 bits (every code within 1, at most 0.3 % off by one).
#[test]
fn deep_monitors_match_cpu_present_reference_through_display_png() {
    for bits in [10u32, 12, 16] {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/calibration/laptop.toml"
        ))
        .unwrap()
        .replacen(
            "bits_per_channel = 8",
            &format!("bits_per_channel = {bits}"),
            1,
        );
        let cal = Calibration::from_toml(&text, "deep.toml", None).unwrap();
        let scene = builtin::default_scene();
        let o = opts(Some(FilterKind::Tent), Placement::Fused, LayerFormat::F16);
        let out = std::env::temp_dir().join(format!(
            "dioptra-conformance-{}-deep{bits}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&out);
        let r = dioptra::render::headless::render_to_dir(
            &out,
            &cal,
            &scene,
            o,
            1,
            &ContextOptions::validating(),
        )
        .expect("render");
        assert_eq!(r.validation_errors, 0);
        let max = (1u32 << bits) - 1;
        let want = present_reference::present(&cal, &r.layers);
        // display.png: 16-bit RGB, the codes scaled to the full range.
        let decoder = png::Decoder::new(std::fs::File::open(out.join("display.png")).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.bit_depth, png::BitDepth::Sixteen, "{bits} bits");
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(
            (info.width, info.height),
            (cal.monitor.width_px, cal.monitor.height_px)
        );
        let png_codes: Vec<u32> = buf[..info.buffer_size()]
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]) as u32)
            .map(|v| ((v as f64) * max as f64 / 65535.0).round() as u32)
            .collect();
        let mut off = 0usize;
        let mut top = 0u32;
        for (i, w) in want.iter().enumerate() {
            for c in 0..3 {
                let (gpu, png, cpu) = (r.display[i][c] as u32, png_codes[3 * i + c], w[c] as u32);
                assert_eq!(
                    gpu, png,
                    "{bits} bits: pixel {i} channel {c}: read back vs PNG"
                );
                let d = gpu.abs_diff(cpu);
                assert!(
                    d <= 1,
                    "{bits} bits: pixel {i} channel {c}: GPU {gpu} vs CPU {cpu}"
                );
                off += d as usize;
                top = top.max(gpu);
            }
        }
        // The codes use the deep range (not 8-bit codes in a 16-bit file).
        assert!(top > max / 2, "{bits} bits: brightest code {top}");
        let lit = want.iter().filter(|p| p.iter().any(|&c| c > 0)).count();
        assert!(lit > 100_000, "{bits} bits: only {lit} lit pixels");
        assert!(
            off * 1000 <= 3 * want.len(),
            "{bits} bits: {off} codes off by one"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}
