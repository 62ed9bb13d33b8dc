//! The photodiode's flash patch (`run --pattern flash:K`) on lavapipe with
//! validation on: white frames light exactly the patch at the top code,
//! black frames leave it black, and no pixel outside it changes.

use dioptra::calibration::Calibration;
use dioptra::display::flash::{place, DEFAULT_SIZE_PX};
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::render::renderer::{FrameWork, RenderOptions, Renderer};
use dioptra::scene::load_scene;

fn tiny(bits: u32) -> Calibration {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny.toml"))
            .unwrap()
            .replacen(
                "bits_per_channel = 8",
                &format!("bits_per_channel = {bits}"),
                1,
            );
    Calibration::from_toml(&text, "tiny.toml", None).unwrap()
}

fn frame(r: &mut Renderer, white: bool) -> Vec<[u16; 3]> {
    let f = r.begin().unwrap();
    let work = FrameWork {
        only_plane: None,
        time_s: Some(0.0),
        flash_white: white,
        ..FrameWork::default()
    };
    r.submit(&f, Some(work), None).unwrap();
    r.wait_idle().unwrap();
    r.read_display().unwrap()
}

#[test]
fn the_patch_flashes_and_nothing_else_changes() {
    let ctx = GpuContext::new(&ContextOptions::validating()).unwrap();
    let scene = load_scene("builtin:default").unwrap();
    // 8 bits (R8G8B8A8) and 10 bits (the 16-bit display image).
    for bits in [8u32, 10] {
        let cal = tiny(bits);
        let top = ((1u32 << bits) - 1) as u16;
        let patch = place(&cal, None, DEFAULT_SIZE_PX).unwrap();
        let plain = {
            let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
            frame(&mut r, false)
        };
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default()).unwrap();
        r.set_flash(patch.origin_px, patch.size_px).unwrap();
        let w = cal.monitor.width_px as usize;
        let inside = |i: usize| {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            (patch.origin_px[0]..patch.origin_px[0] + patch.size_px[0]).contains(&x)
                && (patch.origin_px[1]..patch.origin_px[1] + patch.size_px[1]).contains(&y)
        };
        // White, black, white again: each frame writes the patch afresh.
        for white in [true, false, true] {
            let img = frame(&mut r, white);
            let mut lit = 0;
            for (i, (p, q)) in img.iter().zip(&plain).enumerate() {
                if inside(i) {
                    let want = if white { [top; 3] } else { [0; 3] };
                    assert_eq!(*p, want, "{bits} bits, pixel {i}");
                    lit += 1;
                } else {
                    assert_eq!(p, q, "{bits} bits, pixel {i} outside the patch");
                }
            }
            assert_eq!(lit, (patch.size_px[0] * patch.size_px[1]) as usize);
        }
        // The stimulus is there: the comparison outside could fail.
        assert!(plain.iter().any(|p| p.iter().any(|&c| c > 0)));
    }
    ctx.check_validation().unwrap();
}
