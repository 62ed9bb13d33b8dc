//! `--pattern flash:K`: a patch of the monitor, white on every K-th
//! presented frame (frames 0, K, 2K, ...) and black otherwise, for a
//! photodiode (checked against the onset log by `dioptra timing check`).
//! By default a square in the first corner of the monitor that no tile
//! touches, so the stimulus is untouched. No Vulkan here: the patch is
//! written into the display image by `src/passes/flash_pass.rs`.

use crate::calibration::Calibration;
use anyhow::{bail, Result};

/// Default side of the patch (px).
pub const DEFAULT_SIZE_PX: u32 = 32;
/// The smallest patch tried for the default corner (px).
const MIN_SIZE_PX: u32 = 4;

/// The `--pattern` values `dioptra run` takes: `flash:K`, K ≥ 2 (white on
/// every frame would not flash). One place, so other patterns join here.
pub fn parse_pattern(s: &str) -> Result<u32> {
    let Some(k) = s.strip_prefix("flash:") else {
        bail!("--pattern: unknown pattern '{s}' (flash:K)");
    };
    match k.parse::<u32>() {
        Ok(k) if k >= 2 => Ok(k),
        _ => bail!("--pattern flash:K: K must be a whole number from 2, got '{k}'"),
    }
}

/// A rectangle of monitor pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Patch {
    pub origin_px: [u32; 2],
    pub size_px: [u32; 2],
}

impl Patch {
    fn overlaps_tile(&self, cal: &Calibration) -> bool {
        cal.tiles.iter().any(|t| {
            let (a0, a1) = (self.origin_px, self.size_px);
            let (b0, b1) = (t.origin, t.size);
            (0..2).all(|i| a0[i] < b0[i] + b1[i] && b0[i] < a0[i] + a1[i])
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlashPattern {
    pub every: u32,
    pub patch: Patch,
}

impl FlashPattern {
    /// Whether the patch is white on presented frame `frame`.
    pub fn white(&self, frame: u64) -> bool {
        frame.is_multiple_of(self.every as u64)
    }
}

/// Where the patch goes: `at` (top-left, px) if given, which must keep the
/// patch on the monitor; else the first corner (bottom-left, bottom-right,
/// top-left, top-right) where a `size` square touches no tile, shrinking
/// it down to 4 px if none has room.
pub fn place(cal: &Calibration, at: Option<[u32; 2]>, size: u32) -> Result<Patch> {
    let (w, h) = (cal.monitor.width_px, cal.monitor.height_px);
    if size == 0 {
        bail!("--flash-size: must be at least 1 px");
    }
    if let Some([x, y]) = at {
        if x as u64 + size as u64 > w as u64 || y as u64 + size as u64 > h as u64 {
            bail!("--flash-at {x},{y}: a {size} px patch there leaves the {w}x{h} monitor");
        }
        return Ok(Patch {
            origin_px: [x, y],
            size_px: [size, size],
        });
    }
    let mut s = size.min(w).min(h);
    while s >= MIN_SIZE_PX.min(size) {
        for origin in [[0, h - s], [w - s, h - s], [0, 0], [w - s, 0]] {
            let p = Patch {
                origin_px: origin,
                size_px: [s, s],
            };
            if !p.overlaps_tile(cal) {
                return Ok(p);
            }
        }
        s /= 2;
    }
    bail!("--pattern flash: no corner of the monitor has room for a patch outside the tiles: give --flash-at X,Y")
}

/// Whether the patch covers part of a tile (allowed where asked for: warned).
pub fn covers_a_tile(cal: &Calibration, p: &Patch) -> bool {
    p.overlaps_tile(cal)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Calibration {
        let text = include_str!("../../tests/data/tiny.toml");
        Calibration::from_toml(text, "tiny.toml", None).unwrap()
    }

    #[test]
    fn pattern_names() {
        assert_eq!(parse_pattern("flash:4").unwrap(), 4);
        for bad in ["flash:1", "flash:0", "flash:x", "flash:", "flash", "grid"] {
            assert!(parse_pattern(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn every_kth_frame_is_white() {
        let f = FlashPattern {
            every: 3,
            patch: Patch {
                origin_px: [0, 0],
                size_px: [1, 1],
            },
        };
        let w: Vec<bool> = (0..7).map(|i| f.white(i)).collect();
        assert_eq!(w, [true, false, false, true, false, false, true]);
    }

    #[test]
    fn the_default_patch_is_in_a_corner_outside_every_tile() {
        let cal = tiny();
        let p = place(&cal, None, DEFAULT_SIZE_PX).unwrap();
        // tiny.toml: three corners are touched by tiles; the top-right is free.
        assert_eq!(p.origin_px, [320 - 32, 0]);
        assert_eq!(p.size_px, [32, 32]);
        // Independently: no pixel of the patch is in a tile.
        for y in 0..32 {
            for x in 288..320 {
                assert!(cal.tiles.iter().all(|t| !t.contains(x, y)), "{x},{y}");
            }
        }
    }

    #[test]
    fn a_patch_asked_for_must_be_on_the_monitor() {
        let cal = tiny();
        assert!(place(&cal, Some([300, 10]), 20).is_ok());
        let e = place(&cal, Some([301, 10]), 20).unwrap_err().to_string();
        assert!(e.starts_with("--flash-at 301,10"), "{e}");
        let p = place(&cal, Some([20, 10]), 8).unwrap();
        assert!(covers_a_tile(&cal, &p));
    }
}
