//! A render-shaped folder's layers, read back to be shown as they are
//! (`run --scene DIR`, the control channel's `load` of a folder): what
//! `render`, `render --filter optimal` and `decompose` write
//! (`layers/<eye>-<plane>.png`, 16-bit linear RGB, and `timing.json`, which
//! names the calibration the folder was made for; src/render/headless.rs).
//!
//! The layers were projected and filtered for that calibration, so the
//! folder is refused, before anything is shown, where the display differs in
//! what the layers depend on or the issue names: the monitor's size and
//! depth, the planes (names, distances, rectangles), the eyes, and each
//! tile's place, size and layer raster. The tiles' warps may differ: an
//! alignment nudged after the render re-maps the same layers, as it would a
//! fresh render's. Where the folder's calibration can no longer be read, the
//! layer rasters alone are checked (and a warning says so).

use super::present_reference::Layers;
use crate::calibration::{Calibration, EYE_NAMES, PROTOTYPE_2004_NAME};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayersDirProblem {
    /// No `timing.json`, or not one `render` wrote.
    NotARender,
    /// A layer PNG the display needs is missing.
    MissingLayer,
    /// A layer PNG that cannot be read, or is not 16-bit RGB.
    BadLayer,
    /// Made for a display that differs (the key says where).
    OtherCalibration,
}

/// One line: the folder, the key (a file in it, or the calibration's key
/// that differs) and the problem.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{dir}: {key}: {problem}")]
pub struct LayersDirError {
    pub dir: String,
    pub key: String,
    pub kind: LayersDirProblem,
    pub problem: String,
}

/// Whether `spec` (a `--scene` or a `load`'s scene) names a folder.
pub fn is_layers_dir(spec: &str) -> bool {
    Path::new(spec).is_dir()
}

/// The folder's layers for display `cal` (its layout's extent), checked.
pub fn load(dir: &Path, cal: &Calibration) -> Result<Layers, LayersDirError> {
    let err = |key: &str, kind, problem: String| LayersDirError {
        dir: dir.display().to_string(),
        key: key.to_string(),
        kind,
        problem,
    };
    let timing = dir.join("timing.json");
    let text = std::fs::read_to_string(&timing).map_err(|e| {
        err(
            "timing.json",
            LayersDirProblem::NotARender,
            format!("cannot read ({e}): not a folder dioptra render wrote"),
        )
    })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        err(
            "timing.json",
            LayersDirProblem::NotARender,
            format!("not JSON: {e}"),
        )
    })?;
    let Some(origin) = v["calibration"].as_str() else {
        return Err(err(
            "timing.json",
            LayersDirProblem::NotARender,
            "names no calibration".into(),
        ));
    };
    let made_for = if origin == PROTOTYPE_2004_NAME {
        Ok(Calibration::builtin())
    } else {
        Calibration::load(Path::new(origin))
    };
    match made_for {
        Ok(theirs) => {
            if let Some((key, problem)) = difference(cal, &theirs) {
                return Err(err(
                    &key,
                    LayersDirProblem::OtherCalibration,
                    format!("made for {origin}: {problem}"),
                ));
            }
        }
        Err(e) => log::warn!(
            "{}: its calibration cannot be read ({e}); only the layer rasters are checked",
            dir.display()
        ),
    }
    let n = cal.planes.len();
    let mut layers = Layers::filled(cal.layer_extent(), 2 * n, [0.0, 0.0, 0.0, 1.0]);
    for l in 0..2 * n {
        let rel = format!("layers/{}-{}.png", EYE_NAMES[l / n], cal.planes[l % n].name);
        let path = dir.join(&rel);
        if !path.is_file() {
            return Err(err(&rel, LayersDirProblem::MissingLayer, "missing".into()));
        }
        let (w, h, rgb) =
            read_rgb16(&path).map_err(|p| err(&rel, LayersDirProblem::BadLayer, p))?;
        let want = cal.tile(l / n, l % n).layer_size();
        if [w, h] != want {
            return Err(err(
                &rel,
                LayersDirProblem::OtherCalibration,
                format!(
                    "a {w} x {h} layer, where this display's tile has {} x {}",
                    want[0], want[1]
                ),
            ));
        }
        for y in 0..h {
            for x in 0..w {
                let i = 3 * (y * w + x) as usize;
                let c = |k: usize| rgb[i + k] as f32 / 65535.0;
                layers.set(l, x, y, [c(0), c(1), c(2), 1.0]);
            }
        }
    }
    Ok(layers)
}

/// A 16-bit RGB PNG's size and samples.
fn read_rgb16(path: &Path) -> Result<(u32, u32, Vec<u16>), String> {
    let bytes = crate::input_file::read(path, crate::input_file::MAX_IMAGE_BYTES)
        .map_err(|e| format!("cannot read: {e}"))?;
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().map_err(|e| format!("not a PNG: {e}"))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("cannot decode: {e}"))?;
    if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Sixteen {
        return Err(format!(
            "{:?} {:?}, not the 16-bit RGB render writes",
            info.bit_depth, info.color_type
        ));
    }
    let samples = buf[..info.buffer_size()]
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    Ok((info.width, info.height, samples))
}

/// The first thing the layers depend on where `ours` and `theirs` differ:
/// its key and how.
fn difference(ours: &Calibration, theirs: &Calibration) -> Option<(String, String)> {
    let m = (&ours.monitor, &theirs.monitor);
    if (m.0.width_px, m.0.height_px) != (m.1.width_px, m.1.height_px) {
        return Some((
            "monitor".into(),
            format!(
                "a {} x {} monitor, this one is {} x {}",
                m.1.width_px, m.1.height_px, m.0.width_px, m.0.height_px
            ),
        ));
    }
    if m.0.bits_per_channel != m.1.bits_per_channel {
        return Some((
            "monitor.bits_per_channel".into(),
            format!(
                "{} bits, this display {}",
                m.1.bits_per_channel, m.0.bits_per_channel
            ),
        ));
    }
    if ours.planes.len() != theirs.planes.len() {
        return Some((
            "planes".into(),
            format!(
                "{} planes, this display {}",
                theirs.planes.len(),
                ours.planes.len()
            ),
        ));
    }
    for (i, (a, b)) in ours.planes.iter().zip(&theirs.planes).enumerate() {
        if a.name != b.name {
            return Some((
                format!("planes[{i}].name"),
                format!("'{}', here '{}'", b.name, a.name),
            ));
        }
        if a.rect != b.rect {
            return Some((
                format!("planes[{i}]"),
                format!(
                    "plane '{}' at {:.4} D, here at {:.4} D or elsewhere",
                    b.name,
                    b.diopters(),
                    a.diopters()
                ),
            ));
        }
    }
    for (e, (a, b)) in ours.eyes.iter().zip(&theirs.eyes).enumerate() {
        if a.nodal_point != b.nodal_point {
            return Some((
                format!("eyes.{}", EYE_NAMES[e]),
                format!(
                    "the {} eye at {:?} m, here at {:?} m",
                    EYE_NAMES[e], b.nodal_point, a.nodal_point
                ),
            ));
        }
    }
    for (eye, name) in EYE_NAMES.iter().enumerate() {
        for (p, plane) in ours.planes.iter().enumerate() {
            let (a, b) = (ours.tile(eye, p), theirs.tile(eye, p));
            let place = |t: &crate::calibration::Tile| (t.origin, t.size, t.layer_size());
            if place(a) != place(b) {
                return Some((
                    format!("tiles ({name} {})", plane.name),
                    format!(
                        "the tile at {:?}, {:?} px, layer {:?}; here at {:?}, {:?} px, layer {:?}",
                        b.origin,
                        b.size,
                        b.layer_size(),
                        a.origin,
                        a.size,
                        a.layer_size()
                    ),
                ));
            }
        }
    }
    None
}
