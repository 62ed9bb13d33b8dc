//! Human-readable summary of a calibration (`dioptra calibration check`).

use super::{Calibration, TransferSource, EYE_NAMES};
use crate::optics::ARCMIN;
use std::fmt::Write;

/// Angular size (arcmin) of one layer pixel of a view, horizontally and
/// vertically, at the rectangle's centre.
pub fn angular_pixel_arcmin(cal: &Calibration, eye: usize, plane: usize) -> [f64; 2] {
    let p = &cal.planes[plane];
    let [w, h] = cal.tile(eye, plane).layer_size();
    let d = p.distance_m;
    [
        (p.rect.width() / w as f64 / d) / ARCMIN,
        (p.rect.height() / h as f64 / d) / ARCMIN,
    ]
}

/// Tiles whose pixels are not square on their plane (more than 2 % apart).
pub fn aspect_warnings(cal: &Calibration) -> Vec<String> {
    let mut out = Vec::new();
    for eye in 0..2 {
        for (pi, p) in cal.planes.iter().enumerate() {
            let [ax, ay] = angular_pixel_arcmin(cal, eye, pi);
            if (ax / ay - 1.0).abs() > 0.02 {
                out.push(format!(
                    "{} eye '{}' tile: pixels are not square on the plane ({ax:.3} x {ay:.3} arcmin)",
                    EYE_NAMES[eye], p.name
                ));
            }
        }
    }
    out
}

pub fn summary(cal: &Calibration) -> String {
    let mut s = String::new();
    let m = &cal.monitor;
    let _ = writeln!(s, "calibration '{}' ({}): valid", cal.name, cal.origin);
    let _ = writeln!(
        s,
        "monitor: {} x {} px, {} mm pitch, {} Hz, {} bits per channel",
        m.width_px, m.height_px, m.pixel_pitch_mm, m.refresh_hz, m.bits_per_channel
    );
    for e in &cal.eyes {
        let p = e.nodal_point;
        let _ = writeln!(
            s,
            "eye {}: nodal point ({:.4}, {:.4}, {:.4}) m",
            e.name, p.x, p.y, p.z
        );
    }
    let _ = writeln!(s, "planes (near to far):");
    for (i, p) in cal.planes.iter().enumerate() {
        let spacing = if i + 1 < cal.planes.len() {
            format!(
                ", {:.3} D to the next",
                p.diopters() - cal.planes[i + 1].diopters()
            )
        } else {
            String::new()
        };
        let transfer = match &p.transfer_source {
            TransferSource::Gamma(g) => format!("gamma {g}"),
            TransferSource::Table(path) => format!("table {}", path.display()),
        };
        let _ = writeln!(
            s,
            "  {:<6} {:.4} m = {:.3} D{spacing}; {:.1} x {:.1} mm; gain {}; {transfer}",
            p.name,
            p.distance_m,
            p.diopters(),
            p.rect.width() * 1e3,
            p.rect.height() * 1e3,
            p.gain
        );
    }
    let _ = writeln!(s, "tiles:");
    for eye in 0..2 {
        for (pi, p) in cal.planes.iter().enumerate() {
            let t = cal.tile(eye, pi);
            let [ax, ay] = angular_pixel_arcmin(cal, eye, pi);
            let mut orient = Vec::new();
            if t.flip_x {
                orient.push("flip x".to_string());
            }
            if t.flip_y {
                orient.push("flip y".to_string());
            }
            if t.rotation.0 != 0 {
                orient.push(format!("rotate {}", t.rotation.degrees()));
            }
            if !t.warp.is_identity() {
                orient.push("warped".to_string());
            }
            let _ = writeln!(
                s,
                "  {:<5} {:<6} {:>4} x {:<4} px at ({:>4}, {:>4}); {:.3} x {:.3} arcmin per pixel{}",
                EYE_NAMES[eye],
                p.name,
                t.size[0],
                t.size[1],
                t.origin[0],
                t.origin[1],
                ax,
                ay,
                if orient.is_empty() { String::new() } else { format!("; {}", orient.join(", ")) }
            );
        }
    }
    let _ = writeln!(
        s,
        "dithering: {}",
        if cal.dither {
            "on (8x8 ordered)"
        } else {
            "off"
        }
    );
    let _ = writeln!(
        s,
        "present to light: {} ms (added to logged onsets)",
        cal.present_to_light_ms
    );
    for w in &cal.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}
