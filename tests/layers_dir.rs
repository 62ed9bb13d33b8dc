//! A render-shaped folder read back for showing (src/render/layers_dir.rs):
//! the layers are the PNGs' values, and each way a folder can be wrong for
//! a display is refused by kind and key.

use dioptra::calibration::Calibration;
use dioptra::render::layers_dir::{load, LayersDirError, LayersDirProblem as P};
use std::path::{Path, PathBuf};
use std::process::Command;

fn tiny() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny.toml")
}

fn kind_key(e: LayersDirError) -> (P, String) {
    (e.kind, e.key)
}

#[test]
fn a_folder_loads_as_its_pngs_and_is_refused_by_kind_and_key() {
    let dir = std::env::temp_dir().join(format!("dioptra-layers-dir-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Command::new(env!("CARGO_BIN_EXE_dioptra"))
        .args(["render", "--calibration", tiny().to_str().unwrap()])
        .args([
            "--scene",
            "builtin:occlusion",
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = Calibration::load(&tiny()).unwrap();
    let layers = load(&dir, &cal).unwrap();
    // Layer 4 (right eye, middle plane) pixel (7, 5), from its PNG.
    let png = image::open(dir.join("layers/right-mid.png"))
        .unwrap()
        .to_rgb16();
    let p = png.get_pixel(7, 5);
    let t = layers.get(4, 7, 5);
    for c in 0..3 {
        assert_eq!(t[c], p[c] as f32 / 65535.0);
    }
    assert!(layers.texels.iter().any(|t| t[0] > 0.0));

    // Another display: the far plane moved, then a monitor of other depth.
    let text = std::fs::read_to_string(tiny()).unwrap();
    let other = |name: &str, from: &str, to: &str| {
        assert!(text.contains(from));
        let path = dir.join(name);
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        Calibration::load(&path).unwrap()
    };
    let moved = other("moved.toml", "diopters = 1.87", "diopters = 1.80");
    assert_eq!(
        kind_key(load(&dir, &moved).unwrap_err()),
        (P::OtherCalibration, "planes[2]".into())
    );
    let deep = other("deep.toml", "bits_per_channel = 8", "bits_per_channel = 10");
    assert_eq!(
        kind_key(load(&dir, &deep).unwrap_err()),
        (P::OtherCalibration, "monitor.bits_per_channel".into())
    );
    // A layer missing; then no timing.json at all.
    std::fs::rename(dir.join("layers/left-far.png"), dir.join("left-far.png")).unwrap();
    assert_eq!(
        kind_key(load(&dir, &cal).unwrap_err()),
        (P::MissingLayer, "layers/left-far.png".into())
    );
    std::fs::remove_file(dir.join("timing.json")).unwrap();
    assert_eq!(
        kind_key(load(&dir, &cal).unwrap_err()),
        (P::NotARender, "timing.json".into())
    );
    let _ = std::fs::remove_dir_all(&dir);
}
