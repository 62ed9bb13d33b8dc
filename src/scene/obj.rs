//! Wavefront OBJ models through tobj, placed in front of the eyes.

use super::{Material, Mesh, Scene, Vertex};
use anyhow::{bail, Context, Result};
use glam::{Mat4, Vec3};
use std::path::Path;

/// Loads every model of an OBJ file as one mesh (triangulated; normals
/// computed per face where the file has none).
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    let shown = path.display();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _materials) =
        tobj::load_obj(path, &opts).map_err(|e| anyhow::anyhow!("{shown}: {e}"))?;
    let mut mesh = Mesh::default();
    for m in &models {
        let mm = &m.mesh;
        if mm.positions.iter().any(|v| !v.is_finite()) {
            bail!(
                "{shown}: model '{}' has a non-finite vertex coordinate",
                m.name
            );
        }
        let count = mm.positions.len() / 3;
        if let Some(&bad) = mm.indices.iter().find(|&&i| i as usize >= count) {
            bail!(
                "{shown}: model '{}' indexes vertex {bad} of {count}",
                m.name
            );
        }
        let base = mesh.vertices.len() as u32;
        let has_normals = mm.normals.len() == mm.positions.len();
        for i in 0..count {
            let p = [
                mm.positions[3 * i],
                mm.positions[3 * i + 1],
                mm.positions[3 * i + 2],
            ];
            let n = if has_normals {
                [
                    mm.normals[3 * i],
                    mm.normals[3 * i + 1],
                    mm.normals[3 * i + 2],
                ]
            } else {
                [0.0; 3]
            };
            let colour = if mm.vertex_color.len() == mm.positions.len() {
                [
                    mm.vertex_color[3 * i],
                    mm.vertex_color[3 * i + 1],
                    mm.vertex_color[3 * i + 2],
                ]
            } else {
                [1.0; 3]
            };
            let uv = if mm.texcoords.len() / 2 == count {
                [mm.texcoords[2 * i], mm.texcoords[2 * i + 1]]
            } else {
                [0.0; 2]
            };
            mesh.vertices.push(Vertex {
                position: p,
                normal: n,
                colour,
                uv,
            });
        }
        if !has_normals {
            // Area-weighted vertex normals from the faces.
            for tri in mm.indices.chunks_exact(3) {
                let [a, b, c] = [tri[0], tri[1], tri[2]]
                    .map(|i| Vec3::from(mesh.vertices[(base + i) as usize].position));
                let n = (b - a).cross(c - a);
                for &i in tri {
                    let v = &mut mesh.vertices[(base + i) as usize];
                    v.normal = (Vec3::from(v.normal) + n).to_array();
                }
            }
            for v in &mut mesh.vertices[base as usize..] {
                v.normal = Vec3::from(v.normal).normalize_or_zero().to_array();
            }
        }
        mesh.indices.extend(mm.indices.iter().map(|i| base + i));
    }
    if mesh.indices.is_empty() {
        bail!("{shown}: no triangles to draw");
    }
    Ok(mesh)
}

/// A model scaled to 4 cm across and centred at `distance_m` straight ahead.
pub fn model_scene(path: &Path, distance_m: f32) -> Result<Scene> {
    let mesh = load_mesh(path).with_context(|| format!("loading scene {}", path.display()))?;
    let (lo, hi) = mesh.vertices.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), v| {
            let p = Vec3::from(v.position);
            (lo.min(p), hi.max(p))
        },
    );
    let size = (hi - lo).max_element().max(1e-9);
    let model = Mat4::from_translation(Vec3::new(0.0, 0.0, -distance_m))
        * Mat4::from_scale(Vec3::splat(0.04 / size))
        * Mat4::from_translation(-(lo + hi) / 2.0);
    let mut s = Scene::new(&path.display().to_string());
    let m = s.add_mesh(mesh);
    s.add(m, model, Material::plain(Vec3::splat(0.8)));
    Ok(s)
}

/// `builtin:NAME` or a path to an OBJ file.
pub fn load_scene(spec: &str) -> Result<Scene> {
    if let Some(name) = spec.strip_prefix("builtin:") {
        return super::builtin::by_name(name).with_context(|| {
            format!("{spec}: no such built-in scene (built-ins: default, fronto)")
        });
    }
    let path = Path::new(spec);
    if !path.exists() {
        bail!("{spec}: scene file not found");
    }
    model_scene(path, 0.394)
}
