//! A render that lit nothing where light was due is an error, not a silent
//! success. Two checks on the frame read back:
//!
//! - **Present**: the monitor image is all black, yet the CPU reference of the
//!   present pass (src/render/present_reference.rs, which the GPU matches
//!   code for code) gives some tile pixel a non-zero code from the layers
//!   read back. Exact; the reference runs only when the image is black.
//! - **Scene**: every layer is black, yet the background is not and every
//!   object is surely lit (unlit with a non-black colour, or lit with
//!   ambient · colour > 0; untextured, no checker, no black vertex). Along any direction the
//!   views of one eye share, the nearest surface is then non-black, and the
//!   depth filter's weights for its depth sum to 1 over the planes, so some
//!   layer must hold light. Where the eye's views share no direction (the
//!   centre of the nearest plane's rectangle is outside another view), no
//!   claim is made.

use crate::calibration::Calibration;
use crate::render::present_reference::{present_pixel, tile_params, transfer_lut, Layers};
use crate::scene::{Material, Mesh, Scene};
use glam::Vec3;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NothingLit {
    #[error("the monitor image is black, yet tile {tile} pixel ({x}, {y}) must show codes {codes:?} (the present pass wrote nothing)")]
    Present {
        tile: usize,
        x: u32,
        y: u32,
        codes: [u16; 3],
    },
    #[error("every layer is black, yet the scene's background and objects must light some (the scene pass drew nothing)")]
    Scene,
}

pub fn check(
    cal: &Calibration,
    scene: &Scene,
    layers: &Layers,
    display: &[[u16; 3]],
) -> Result<(), NothingLit> {
    if display.iter().any(|c| c.iter().any(|&v| v > 0)) {
        return Ok(());
    }
    let lut = transfer_lut(cal);
    for (i, tp) in tile_params(cal).iter().enumerate() {
        for y in 0..tp.size[1] as u32 {
            for x in 0..tp.size[0] as u32 {
                let codes = present_pixel(tp, &lut, layers, [x, y]);
                if codes.iter().any(|&c| c > 0) {
                    return Err(NothingLit::Present {
                        tile: i,
                        x,
                        y,
                        codes,
                    });
                }
            }
        }
    }
    let layers_black = layers
        .texels
        .iter()
        .all(|t| t[..3].iter().all(|&v| v == 0.0));
    if layers_black && must_light(cal, scene) {
        return Err(NothingLit::Scene);
    }
    Ok(())
}

fn surely_lit(m: &Material, mesh: &Mesh, ambient: Vec3) -> bool {
    let base = if m.unlit {
        m.colour
    } else {
        m.colour * ambient
    };
    // Vertex colours multiply the material's (shaders/scene.frag).
    let vertices = mesh
        .vertices
        .iter()
        .all(|v| v.colour.iter().all(|&c| c > 0.0));
    m.texture.is_none() && m.checker == 0.0 && base.min_element() > 0.0 && vertices
}

/// Whether the scene must put light into some layer (module docs).
pub fn must_light(cal: &Calibration, scene: &Scene) -> bool {
    if scene.background.max_element() <= 0.0
        || !scene
            .objects
            .iter()
            .all(|o| surely_lit(&o.material, &scene.meshes[o.mesh], scene.ambient))
    {
        return false;
    }
    let near = cal.frustum(0, 0);
    let direction = near.rect.centre() - near.eye;
    (0..cal.planes.len()).all(|p| {
        let f = cal.frustum(0, p);
        f.project(near.eye + direction)
            .is_some_and(|(u, v, _)| (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::present_reference::present;

    fn layers_for(cal: &Calibration, value: f32) -> Layers {
        let extent = cal.tiles.iter().fold([1, 1], |e, t| {
            let s = t.layer_size();
            [e[0].max(s[0]), e[1].max(s[1])]
        });
        Layers::filled(extent, cal.tiles.len(), [value, value, value, 1.0])
    }

    fn laptop() -> Calibration {
        Calibration::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/laptop.toml"),
        )
        .unwrap()
    }

    #[test]
    fn a_black_monitor_image_from_lit_layers_is_an_error() {
        let cal = laptop();
        let layers = layers_for(&cal, 0.5);
        let black = vec![[0u16; 3]; (cal.monitor.width_px * cal.monitor.height_px) as usize];
        let e = check(&cal, &Scene::new("s"), &layers, &black).unwrap_err();
        assert!(
            matches!(e, NothingLit::Present { codes, .. } if codes.iter().all(|&c| c > 0)),
            "{e}"
        );
        // What the present pass must write passes.
        let shown = present(&cal, &layers);
        assert_eq!(check(&cal, &Scene::new("s"), &layers, &shown), Ok(()));
    }

    #[test]
    fn black_layers_are_an_error_only_where_the_scene_must_light_some() {
        let cal = laptop();
        let layers = layers_for(&cal, 0.0);
        let black = present(&cal, &layers);
        assert!(black.iter().all(|c| *c == [0; 3]));
        let mut scene = Scene::new("s");
        // A black background and nothing else: black is right.
        assert_eq!(check(&cal, &scene, &layers, &black), Ok(()));
        scene.background = Vec3::splat(0.2);
        assert_eq!(check(&cal, &scene, &layers, &black), Err(NothingLit::Scene));
        // A black object might cover everything: no claim.
        let mesh = scene.add_mesh(Mesh::quad());
        scene.add(mesh, glam::Mat4::IDENTITY, Material::emissive(Vec3::ZERO));
        assert_eq!(check(&cal, &scene, &layers, &black), Ok(()));
        // A surely lit object cannot.
        scene.objects[0].material = Material::plain(Vec3::splat(0.5));
        assert_eq!(check(&cal, &scene, &layers, &black), Err(NothingLit::Scene));
    }
}
