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

fn read(r: &Renderer) -> Frame {
    Frame {
        layers: r.read_layers().unwrap(),
        depth: r.read_depth().unwrap(),
        sizes: r.layout.views.iter().map(|v| v.layer_size).collect(),
    }
}

fn fresh(ctx: &GpuContext, cal: &Calibration, spec: &str, options: RenderOptions) -> Frame {
    let mut r = Renderer::new(&ctx.device, cal, &load_scene(spec).unwrap(), options).unwrap();
    r.frame().unwrap();
    read(&r)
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
        let before = read(&r);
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
            let (bad, compared) = differing(&read(&r), &want);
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
            assert_eq!(differing(&read(&r), &want).0, 0, "{placement:?}");
        }
    }
    ctx.check_validation().unwrap();
}
