//! A `set` in place (`src/scene/adjust.rs`, `{"cmd":"set"}` of `run
//! --control`): a grating loaded at one distance and contrast, moved and
//! faded by a set, renders as the grating loaded at the new values, on
//! lavapipe with validation on. The independent reference is a fresh load
//! of the same built-in with the new parameters (its vertices placed and
//! coloured by `grating_scene`, not by the model scale and the shader's
//! contrast map). With two frames in flight every slot's frame shows the
//! change, and a set of one field keeps the other.

use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::present_reference::Layers;
use dioptra::render::renderer::{Placement, RenderOptions, Renderer};
use dioptra::scene::adjust::{change, objects};
use dioptra::scene::load_scene;

struct Frame {
    layers: Layers,
    depth: Vec<f32>,
    sizes: Vec<[u32; 2]>,
}

fn read(r: &mut Renderer) -> Frame {
    Frame {
        layers: r.read_layers().unwrap(),
        depth: r.read_depth().unwrap(),
        sizes: r.layout.views.iter().map(|v| v.layer_size).collect(),
    }
}

fn fresh(ctx: &GpuContext, cal: &Calibration, spec: &str, options: RenderOptions) -> Frame {
    let mut r = Renderer::new(&ctx.device, cal, &load_scene(spec).unwrap(), options).unwrap();
    r.frame().unwrap();
    read(&mut r)
}

/// The spacing of f16 values at `v` (10 fraction bits; subnormal below 2^-14).
fn f16_step(v: f32) -> f32 {
    2f32.powi(v.max(2f32.powi(-14)).log2().floor() as i32 - 10)
}

/// Pixels that differ by more than two f16 steps, away from the stimulus's
/// outline. The layers are f16: rounded once when the filter is fused and
/// twice when it is a pass of its own (it reads and writes them), each time
/// within half a step, so two renders of one radiance differ by at most two
/// steps (their f32 arithmetic differs far below a step). Off the outline: a pixel whose
/// 3 × 3 neighbourhood holds both surface and no surface (stored depth 0)
/// in either frame may be covered in one and not the other, the outline's
/// vertices being placed by different arithmetic. Returns (differing,
/// surface pixels compared); pixels with no surface near are compared too
/// (both black) but not counted.
fn differing(a: &Frame, b: &Frame) -> (usize, usize) {
    let [w, h] = a.layers.extent;
    let surface = |f: &Frame, l: usize, x: i64, y: i64| {
        f.depth[(l * h as usize + y as usize) * w as usize + x as usize] > 0.0
    };
    let (mut bad, mut compared) = (0, 0);
    for (l, &[lw, lh]) in a.sizes.iter().enumerate() {
        for y in 1..lh as i64 - 1 {
            for x in 1..lw as i64 - 1 {
                let mut seen = [false; 2];
                for f in [a, b] {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            seen[surface(f, l, x + dx, y + dy) as usize] = true;
                        }
                    }
                }
                if seen[0] && seen[1] {
                    continue;
                }
                compared += seen[1] as usize;
                let (p, q) = (
                    a.layers.get(l, x as u32, y as u32),
                    b.layers.get(l, x as u32, y as u32),
                );
                let off = (0..3)
                    .any(|c| (p[c] - q[c]).abs() > 2.0 * f16_step(p[c].abs().max(q[c].abs())));
                bad += off as usize;
            }
        }
    }
    (bad, compared)
}

#[test]
fn a_set_grating_renders_as_one_loaded_with_its_values() {
    let cal = Calibration::builtin();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let loaded = "builtin:grating?cpd=3&diopters=2.54&contrast=1&mean=0.4";
    for placement in [Placement::Fused, Placement::Separate] {
        let options = RenderOptions {
            placement,
            frames_in_flight: 2,
            ..RenderOptions::default()
        };
        let scene = load_scene(loaded).unwrap();
        let info = objects(&scene);
        let mut r = Renderer::new(&ctx.device, &cal, &scene, options).unwrap();
        for _ in 0..2 {
            r.frame().unwrap();
        }
        let before = read(&mut r);
        let want = fresh(
            &ctx,
            &cal,
            "builtin:grating?cpd=3&diopters=2.2&contrast=0.3&mean=0.4",
            options,
        );
        // The test can fail: unchanged, the grating is elsewhere in depth
        // (all on the 2.54 D plane, not shared with 1.87 D) and of another
        // contrast, so it differs on two of the three planes' layers but
        // where the two sinusoids cross.
        let (bad, compared) = differing(&before, &want);
        assert!(bad > compared / 2, "{placement:?}: {bad} of {compared}");

        r.change_object(0, 0, &change(&info[0], Some(2.2), Some(0.3)).unwrap())
            .unwrap();
        // Both slots' frames, and one more.
        for k in 0..3 {
            r.frame().unwrap();
            let (bad, compared) = differing(&read(&mut r), &want);
            assert!(compared > 1000, "{compared}");
            assert_eq!(
                bad, 0,
                "{placement:?}, frame {k} after the set: {bad} of {compared}"
            );
        }

        // Contrast alone: the distance stays where the last set put it.
        r.change_object(0, 0, &change(&info[0], None, Some(0.8)).unwrap())
            .unwrap();
        let want = fresh(
            &ctx,
            &cal,
            "builtin:grating?cpd=3&diopters=2.2&contrast=0.8&mean=0.4",
            options,
        );
        for _ in 0..2 {
            r.frame().unwrap();
            assert_eq!(differing(&read(&mut r), &want).0, 0, "{placement:?}");
        }
    }
    ctx.check_validation().unwrap();
}

/// Hard cases of a set, with known answers: nearer than the nearest plane
/// (5 D) all of the grating's light is on the nearest plane's layers;
/// beyond the farthest (0.01 D, 100 m, and 1e-6 D, 1000 km: a scale of
/// 2.5 million) all on the farthest's; nearer than the near clip (100 D,
/// 1 cm, against 0.05 m) nothing is drawn; contrast 0 is a uniform field at
/// the mean, so every surface pixel of a layer holds the same radiance (the
/// mean times that layer's weight). No NaN or infinity anywhere.
#[test]
fn hard_sets_keep_to_their_known_answers() {
    let cal = Calibration::builtin();
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let scene = load_scene("builtin:grating?cpd=3&diopters=2.54&mean=0.4").unwrap();
    let info = objects(&scene);
    let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
    let planes: Vec<f64> = cal.planes.iter().map(|p| p.diopters()).collect();
    let nearest = (0..planes.len())
        .max_by(|&a, &b| planes[a].total_cmp(&planes[b]))
        .unwrap();
    let farthest = (0..planes.len())
        .min_by(|&a, &b| planes[a].total_cmp(&planes[b]))
        .unwrap();
    // Light per plane, over both eyes' layers.
    let light = |r: &mut Renderer, d: f64| -> Vec<f64> {
        r.change_object(0, 0, &change(&info[0], Some(d), None).unwrap())
            .unwrap();
        r.frame().unwrap();
        let f = read(r);
        let mut per_plane = vec![0.0; planes.len()];
        for (l, &[w, h]) in f.sizes.iter().enumerate() {
            for y in 0..h {
                for x in 0..w {
                    let t = f.layers.get(l, x, y);
                    assert!(t.iter().all(|c| c.is_finite()), "{d} D: {t:?}");
                    per_plane[r.layout.views[l].plane] += t[0] as f64;
                }
            }
        }
        assert!(f.depth.iter().all(|z| z.is_finite()), "{d} D");
        per_plane
    };
    for (d, on) in [
        (5.0, Some(nearest)),
        (0.01, Some(farthest)),
        (1e-6, Some(farthest)),
        (100.0, None),
    ] {
        let p = light(&mut r, d);
        let total: f64 = p.iter().sum();
        match on {
            Some(k) => {
                assert!(p[k] > 1000.0, "{d} D: {p:?}");
                assert!(p[k] > 0.999 * total, "{d} D: not all on plane {k}: {p:?}");
            }
            None => assert_eq!(total, 0.0, "{d} D: drawn nearer than the near clip: {p:?}"),
        }
    }

    // Contrast 0 at 2.2 D (between two planes: two weights in play).
    r.change_object(0, 0, &change(&info[0], Some(2.2), Some(0.0)).unwrap())
        .unwrap();
    r.frame().unwrap();
    let f = read(&mut r);
    let [w, h] = f.layers.extent;
    let mut lit_layers = 0;
    for (l, &[lw, lh]) in f.sizes.iter().enumerate() {
        let values: Vec<f32> = (0..lh)
            .flat_map(|y| (0..lw).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                f.depth[(l * h as usize + y as usize) * w as usize + x as usize] > 0.0
            })
            .map(|(x, y)| f.layers.get(l, x, y)[0])
            .collect();
        let (lo, hi) = values.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        if hi > 0.0 {
            lit_layers += 1;
            // The weight varies only with depth, which is constant across a
            // fronto-parallel grating up to the layer's f16 rounding.
            assert!(hi - lo <= 2.0 * f16_step(hi), "layer {l}: {lo}..{hi}");
            assert!(hi <= 0.4 + f16_step(0.4), "layer {l}: {hi} over the mean");
        }
    }
    assert!(
        lit_layers >= 2,
        "2.2 D lies between two planes: {lit_layers} lit layers"
    );
    ctx.check_validation().unwrap();
}
