//! Changing a loaded object in place (`{"cmd":"set"}` of `dioptra run
//! --control`): its distance in diopters and its contrast, without building
//! its scene again. Pure math: the scene pass applies a [`Change`] as a
//! scale of the object's model about the head centre and an affine map of
//! its emitted vertex radiance (`shaders/scene.frag`).
//!
//! - **Distance:** the object is scaled about the head centre (the head
//!   frame's origin), so every point keeps its direction from there: its
//!   angular size, and a grating's cycles per degree, stay exact
//!   (`builtin.rs`, `grating_scene`), as in the fuse stimulus's depth step.
//!   Its distance is the one its scene declares (a grating's plane, the fuse
//!   stimulus's surround), else that of its bounding box's centre.
//! - **Contrast:** Michelson contrast about the object's mean radiance, for
//!   emissive objects whose radiance comes from their vertices: declared by
//!   the scene (a grating's `mean` and `contrast`), else read from the range
//!   of its vertex radiance (all channels). Contrast is set absolutely: the
//!   gain is the new contrast over the loaded one.

use super::{Modulation, Scene};
use glam::Vec3;

/// What a `set` may change of one object, from its scene as loaded.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectInfo {
    /// Its distance from the head centre as loaded (m), which `diopters`
    /// replaces.
    pub distance_m: f32,
    /// Its radiance's mean and contrast as loaded, or why contrast cannot
    /// be set on it.
    pub modulation: Result<Modulation, String>,
}

/// What the scene pass does to an object: None keeps that part as it is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Change {
    /// Scale about the head centre, relative to the object as loaded.
    pub scale: Option<f32>,
    /// Vertex radiance `v` becomes `mean + gain · (v − mean)`.
    pub contrast: Option<ContrastGain>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContrastGain {
    pub gain: f32,
    pub mean: f32,
}

/// A `set` that cannot be applied: the key it is about, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct SetError {
    pub key: &'static str,
    pub message: String,
}

impl SetError {
    fn new(key: &'static str, message: impl Into<String>) -> Self {
        SetError {
            key,
            message: message.into(),
        }
    }
}

/// The distance `diopters` may ask for, and a contrast, before any object is
/// looked at (the command's own range checks).
pub fn check_values(diopters: Option<f64>, contrast: Option<f64>) -> Result<(), SetError> {
    if diopters.is_none() && contrast.is_none() {
        return Err(SetError::new("diopters", "give diopters, contrast or both"));
    }
    if let Some(d) = diopters {
        // An object cannot be scaled out to infinity (0 D).
        if !(d.is_finite() && d > 0.0) {
            return Err(SetError::new(
                "diopters",
                format!("must be a number > 0, got {d}"),
            ));
        }
    }
    if let Some(c) = contrast {
        if !(0.0..=1.0).contains(&c) {
            return Err(SetError::new(
                "contrast",
                format!("must be within 0..=1, got {c}"),
            ));
        }
    }
    Ok(())
}

/// The change that puts an object at `diopters` and gives it `contrast`.
pub fn change(
    info: &ObjectInfo,
    diopters: Option<f64>,
    contrast: Option<f64>,
) -> Result<Change, SetError> {
    check_values(diopters, contrast)?;
    let scale = diopters.map(|d| ((1.0 / d) / info.distance_m as f64) as f32);
    let contrast = match contrast {
        None => None,
        Some(c) => {
            let m = info
                .modulation
                .as_ref()
                .map_err(|why| SetError::new("contrast", why.clone()))?;
            if m.contrast <= 0.0 {
                return Err(SetError::new(
                    "contrast",
                    "its radiance is uniform as loaded: there is no contrast to scale",
                ));
            }
            Some(ContrastGain {
                gain: (c / m.contrast as f64) as f32,
                mean: m.mean,
            })
        }
    };
    Ok(Change { scale, contrast })
}

/// Each object's [`ObjectInfo`], in the scene's object order.
pub fn objects(scene: &Scene) -> Vec<ObjectInfo> {
    scene
        .objects
        .iter()
        .map(|o| {
            let mesh = &scene.meshes[o.mesh];
            let distance_m = o.distance_m.unwrap_or_else(|| {
                let (lo, hi) = mesh.vertices.iter().fold(
                    (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                    |(lo, hi), v| {
                        let p = o.model.transform_point3(Vec3::from(v.position));
                        (lo.min(p), hi.max(p))
                    },
                );
                ((lo + hi) / 2.0).length()
            });
            let m = &o.material;
            let modulation = if !m.unlit {
                Err("it is lit: contrast is set on emissive stimuli".to_string())
            } else if m.checker > 0.0 || m.texture.is_some() {
                Err("its radiance comes from a checkerboard or map, not its vertices".to_string())
            } else if let Some(d) = o.modulation {
                Ok(d)
            } else {
                let (lo, hi) = mesh
                    .vertices
                    .iter()
                    .flat_map(|v| v.colour)
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), c| {
                        (lo.min(c), hi.max(c))
                    });
                if lo.is_finite() && lo + hi > 0.0 {
                    Ok(Modulation {
                        mean: (lo + hi) / 2.0,
                        contrast: (hi - lo) / (hi + lo),
                    })
                } else {
                    Err("it emits nothing: there is no contrast to scale".to_string())
                }
            };
            ObjectInfo {
                distance_m,
                modulation,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene;

    fn info(spec: &str) -> Vec<ObjectInfo> {
        objects(&load_scene(spec).unwrap())
    }

    #[test]
    fn a_grating_declares_its_distance_and_modulation() {
        let g = info("builtin:grating?diopters=2.5&contrast=0.4&mean=0.3&phase_deg=33");
        assert_eq!(g.len(), 1);
        assert!((g[0].distance_m - 0.4).abs() < 1e-6);
        let m = g[0].modulation.clone().unwrap();
        assert_eq!((m.mean, m.contrast), (0.3, 0.4));
        let c = change(&g[0], Some(2.0), Some(0.1)).unwrap();
        // 0.5 m is 1.25 times 0.4 m; 0.1 is a quarter of 0.4.
        assert!((c.scale.unwrap() - 1.25).abs() < 1e-6);
        assert_eq!(c.contrast.unwrap().mean, 0.3);
        assert!((c.contrast.unwrap().gain - 0.25).abs() < 1e-6);
        assert_eq!(change(&g[0], None, Some(0.4)).unwrap().scale, None);
    }

    #[test]
    fn without_a_declaration_the_bounding_box_and_vertex_range_stand_in() {
        // fuse: one mesh whose surround's distance is declared, of uniform
        // colour; fronto: uniform emissive quads, whose distance is their
        // centre's from the head centre (off axis by up to 3 degrees).
        let f = info("builtin:fuse?distance_m=0.5&offset_d=0.5");
        assert!((f[0].distance_m - 0.5).abs() < 1e-6);
        let e = change(&f[0], None, Some(0.5)).unwrap_err();
        assert_eq!(e.key, "contrast");
        let r = info("builtin:fronto");
        for (o, d) in r.iter().zip([0.30f32, 0.35, 0.394]) {
            assert!((o.distance_m - d).abs() < 1e-3, "{} vs {d}", o.distance_m);
        }
        let lit = info("builtin:default");
        assert!(lit.iter().all(|o| o.modulation.is_err()));
    }

    #[test]
    fn bad_values_name_their_key() {
        let g = &info("builtin:grating")[0];
        for (d, c, key) in [
            (Some(0.0), None, "diopters"),
            (Some(-1.0), None, "diopters"),
            (Some(f64::INFINITY), None, "diopters"),
            (Some(f64::NAN), None, "diopters"),
            (None, Some(1.5), "contrast"),
            (None, Some(f64::NAN), "contrast"),
            (None, None, "diopters"),
        ] {
            assert_eq!(change(g, d, c).unwrap_err().key, key, "{d:?} {c:?}");
        }
        // A contrast of 0 is a blank field at the mean: allowed.
        assert_eq!(
            change(g, None, Some(0.0)).unwrap().contrast.unwrap().gain,
            0.0
        );
    }
}
