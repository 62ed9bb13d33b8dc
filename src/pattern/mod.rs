//! Calibration patterns: per-layer images drawn on the CPU in visual
//! directions (src/pattern/view.rs) and sent through the present pass
//! (`Renderer::for_layers`), so that each plane's projection, tile placement,
//! flips, warp, gain and encoding act on them exactly as on a scene.
//!
//! `--pattern NAME[?key=value&...]`: `grid`, `cross`, `nonius`, `checker`,
//! `plane-id`, `dots`, `flat:CODE`. Keys: `eye` (left, right or both),
//! `plane` (names, comma-separated), `line_arcmin`, `spacing_deg`,
//! `dot_arcmin`, `white` (grid: every plane white instead of its colour).

pub mod checker;
pub mod dots;
pub mod flat;
pub mod levels;
pub mod lines;
pub mod plane_id;
pub mod view;

use crate::calibration::{Calibration, EYE_NAMES};
use crate::render::present_reference::Layers;
use rayon::prelude::*;
use std::str::FromStr;
pub use view::ViewGeometry;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PatternKind {
    /// Lines every `spacing_deg` of azimuth and elevation, each plane in its colour.
    Grid,
    /// One horizontal and one vertical line through each eye's line of sight.
    Cross,
    /// Vertical lines for the left eye above, for the right eye below a
    /// horizontal line both see (binocular alignment).
    Nonius,
    /// Squares of `spacing_deg` in azimuth and elevation.
    Checker,
    /// Each tile at its own grey, labelled with its eye and plane.
    PlaneId,
    /// Dots every `spacing_deg`, the one on the line of sight twice as wide
    /// (for `calibrate align`).
    Dots,
    /// The chosen tiles at this monitor code, exactly; the others black.
    Flat(u32),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Pattern {
    /// As given, for messages.
    pub spec: String,
    pub kind: PatternKind,
    /// Which eyes show it (left, right).
    pub eyes: [bool; 2],
    /// Which planes show it, by name; None: every plane (flat: the nearest).
    pub planes: Option<Vec<String>>,
    pub line_arcmin: f64,
    pub spacing_deg: f64,
    pub dot_arcmin: f64,
    pub white: bool,
}

/// A pattern that cannot be drawn: the pattern as given, the key and the problem.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("--pattern {spec}: {key}: {problem}")]
pub struct PatternError {
    pub spec: String,
    /// `name`, `code` or the parameter's key.
    pub key: String,
    pub problem: String,
}

const KEYS: [&str; 6] = [
    "eye",
    "plane",
    "line_arcmin",
    "spacing_deg",
    "dot_arcmin",
    "white",
];

impl FromStr for Pattern {
    type Err = PatternError;
    fn from_str(s: &str) -> Result<Self, PatternError> {
        let err = |key: &str, problem: String| PatternError {
            spec: s.to_string(),
            key: key.to_string(),
            problem,
        };
        let (name, query) = s.split_once('?').unwrap_or((s, ""));
        let kind = match name {
            "grid" => PatternKind::Grid,
            "cross" => PatternKind::Cross,
            "nonius" => PatternKind::Nonius,
            "checker" => PatternKind::Checker,
            "plane-id" => PatternKind::PlaneId,
            "dots" => PatternKind::Dots,
            "flat" => return Err(err("code", "flat needs a code: flat:CODE".into())),
            _ => match name.strip_prefix("flat:") {
                Some(code) => PatternKind::Flat(code.parse().map_err(|_| {
                    err("code", format!("'{code}' is not a whole number"))
                })?),
                None => {
                    return Err(err(
                        "name",
                        format!(
                            "unknown pattern '{name}' (expected grid, cross, nonius, checker, plane-id, dots or flat:CODE)"
                        ),
                    ))
                }
            },
        };
        let mut p = Pattern {
            spec: s.to_string(),
            kind,
            eyes: [true, true],
            planes: None,
            line_arcmin: 2.0,
            spacing_deg: 1.0,
            dot_arcmin: 12.0,
            white: false,
        };
        let mut seen: Vec<&str> = Vec::new();
        for item in query.split('&').filter(|i| !i.is_empty()) {
            let (k, v) = item.split_once('=').unwrap_or((item, ""));
            if !KEYS.contains(&k) {
                return Err(err(k, format!("unknown key (keys: {})", KEYS.join(", "))));
            }
            if seen.contains(&k) {
                return Err(err(k, "given twice".into()));
            }
            seen.push(k);
            let number = |lo: f64, hi: f64| -> Result<f64, PatternError> {
                match v.parse::<f64>() {
                    Ok(x) if x.is_finite() && x >= lo && x <= hi => Ok(x),
                    _ => Err(err(k, format!("'{v}' is not a number in [{lo}, {hi}]"))),
                }
            };
            match k {
                "eye" => {
                    p.eyes = match v {
                        "left" => [true, false],
                        "right" => [false, true],
                        "both" => [true, true],
                        _ => return Err(err(k, format!("'{v}' is not left, right or both"))),
                    }
                }
                "plane" => {
                    let names: Vec<String> = v.split(',').map(str::to_string).collect();
                    if names.iter().any(String::is_empty) {
                        return Err(err(k, format!("'{v}' is not a list of plane names")));
                    }
                    p.planes = Some(names);
                }
                "line_arcmin" => p.line_arcmin = number(0.01, 600.0)?,
                "spacing_deg" => p.spacing_deg = number(0.05, 90.0)?,
                "dot_arcmin" => p.dot_arcmin = number(0.01, 600.0)?,
                "white" => {
                    p.white = match v {
                        "" | "1" | "true" => true,
                        "0" | "false" => false,
                        _ => return Err(err(k, format!("'{v}' is not true or false"))),
                    }
                }
                _ => unreachable!("checked against KEYS"),
            }
        }
        Ok(p)
    }
}

/// The grid's plane colours, near to far (more planes cycle through them).
pub const PLANE_COLOURS: [[f32; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 0.0],
    [1.0, 0.0, 1.0],
    [0.0, 1.0, 1.0],
];

/// The layers' extent for `cal`: the largest tile's layer (as
/// src/frame_plan/view_layout.rs sizes them).

impl Pattern {
    fn err(&self, key: &str, problem: impl Into<String>) -> PatternError {
        PatternError {
            spec: self.spec.clone(),
            key: key.to_string(),
            problem: problem.into(),
        }
    }

    /// Which planes show the pattern, checked against the calibration.
    pub fn plane_mask(&self, cal: &Calibration) -> Result<Vec<bool>, PatternError> {
        let n = cal.planes.len();
        match &self.planes {
            None if matches!(self.kind, PatternKind::Flat(_)) => {
                Ok((0..n).map(|i| i == 0).collect())
            }
            None => Ok(vec![true; n]),
            Some(names) => {
                let mut mask = vec![false; n];
                for name in names {
                    let i = cal
                        .planes
                        .iter()
                        .position(|p| &p.name == name)
                        .ok_or_else(|| {
                            let known: Vec<&str> =
                                cal.planes.iter().map(|p| p.name.as_str()).collect();
                            self.err(
                                "plane",
                                format!(
                                    "no plane is named '{name}' (planes: {})",
                                    known.join(", ")
                                ),
                            )
                        })?;
                    mask[i] = true;
                }
                Ok(mask)
            }
        }
    }

    /// Checks the pattern against `cal` (before any GPU work).
    pub fn check(&self, cal: &Calibration) -> Result<(), PatternError> {
        self.plane_mask(cal)?;
        if let PatternKind::Flat(code) = self.kind {
            let top = (1u32 << cal.monitor.bits_per_channel) - 1;
            if code > top {
                return Err(self.err(
                    "code",
                    format!(
                        "{code} is above the monitor's top code {top} ({} bits)",
                        cal.monitor.bits_per_channel
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether view (eye, plane) shows the pattern.
    pub fn shows(&self, mask: &[bool], eye: usize, plane: usize) -> bool {
        self.eyes[eye] && mask[plane]
    }

    /// The layers (linear radiance, eye-major like the views) that show the
    /// pattern through `cal`; views that do not show it are black.
    pub fn layers(&self, cal: &Calibration) -> Result<Layers, PatternError> {
        self.check(cal)?;
        let mask = self.plane_mask(cal)?;
        let extent = cal.layer_extent();
        let n = cal.planes.len();
        let mut layers = Layers::filled(extent, 2 * n, [0.0, 0.0, 0.0, 1.0]);
        let texels_per_layer = extent[0] as usize * extent[1] as usize;
        let flat = match self.kind {
            PatternKind::Flat(code) => Some(flat::radiance_for_codes(cal, code)),
            _ => None,
        };
        let label = plane_id::Labels::new(cal);
        layers
            .texels
            .par_chunks_mut(texels_per_layer)
            .enumerate()
            .for_each(|(view, texels)| {
                let (eye, plane) = (view / n, view % n);
                if !self.shows(&mask, eye, plane) {
                    return;
                }
                let geo = ViewGeometry::new(cal, eye, plane);
                let [w, h] = geo.layer_size;
                for y in 0..h {
                    for x in 0..w {
                        let rgb = match self.kind {
                            PatternKind::Flat(_) => {
                                let l = flat.as_ref().unwrap()[plane];
                                [l; 3]
                            }
                            PatternKind::PlaneId => label.radiance(&geo, x, y),
                            _ => {
                                let c = self.coverage(&geo, x, y);
                                let colour = if self.kind == PatternKind::Grid && !self.white {
                                    PLANE_COLOURS[plane % PLANE_COLOURS.len()]
                                } else {
                                    [1.0; 3]
                                };
                                colour.map(|v| v * c)
                            }
                        };
                        texels[y as usize * extent[0] as usize + x as usize] =
                            [rgb[0], rgb[1], rgb[2], 1.0];
                    }
                }
            });
        Ok(layers)
    }

    /// How much of layer pixel (x, y) the pattern covers, 0 to 1.
    fn coverage(&self, geo: &ViewGeometry, x: u32, y: u32) -> f32 {
        let s = self.spacing_deg;
        let hw = self.line_arcmin / 60.0 / 2.0;
        (match self.kind {
            PatternKind::Grid => lines::grid(geo, x, y, s, hw),
            PatternKind::Cross => lines::cross(geo, x, y, hw),
            PatternKind::Nonius => lines::nonius(geo, x, y, s, hw),
            PatternKind::Checker => checker::coverage(geo, x, y, s),
            PatternKind::Dots => dots::coverage(geo, x, y, s, self.dot_arcmin / 60.0 / 2.0),
            PatternKind::PlaneId | PatternKind::Flat(_) => 0.0,
        }) as f32
    }

    /// A one-line description for messages.
    pub fn describe(&self, cal: &Calibration) -> String {
        let mask = self.plane_mask(cal).unwrap_or_default();
        let planes: Vec<&str> = cal
            .planes
            .iter()
            .zip(&mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| p.name.as_str())
            .collect();
        let eyes: Vec<&str> = EYE_NAMES
            .iter()
            .zip(self.eyes)
            .filter(|(_, e)| *e)
            .map(|(n, _)| *n)
            .collect();
        format!(
            "pattern {} on {} eye(s), plane(s) {}",
            self.spec.split('?').next().unwrap_or(""),
            eyes.join("+"),
            planes.join(",")
        )
    }
}
