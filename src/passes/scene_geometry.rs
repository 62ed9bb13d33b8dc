//! The scene pass's geometry: every mesh in one vertex and one index buffer,
//! and one draw per object.

use crate::gpu::{Buffer, Device};
use crate::scene::{Scene, Vertex};
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

/// One object's indexed draw.
pub struct Draw {
    pub object: u32,
    pub texture: Option<usize>,
    pub first_index: u32,
    pub index_count: u32,
    pub vertex_offset: i32,
}

pub struct SceneGeometry {
    /// Read by the vertex shader as a storage buffer.
    pub vertices: Buffer,
    pub indices: Buffer,
    pub draws: Vec<Draw>,
}

impl SceneGeometry {
    pub fn new(device: &Arc<Device>, scene: &Scene) -> Result<Self> {
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        let mut ranges = Vec::new();
        for m in &scene.meshes {
            ranges.push((
                indices.len() as u32,
                m.indices.len() as u32,
                vertices.len() as i32,
            ));
            vertices.extend_from_slice(&m.vertices);
            indices.extend_from_slice(&m.indices);
        }
        if vertices.is_empty() || indices.is_empty() {
            anyhow::bail!("scene '{}' has nothing to draw", scene.name);
        }
        use crate::gpu::buffer::as_bytes;
        let vertices = Buffer::device_local_with_data(
            device,
            "scene vertices",
            as_bytes(&vertices),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let indices = Buffer::device_local_with_data(
            device,
            "scene indices",
            as_bytes(&indices),
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?;
        let draws = scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (first_index, index_count, vertex_offset) = ranges[o.mesh];
                Draw {
                    object: i as u32,
                    texture: o.material.texture,
                    first_index,
                    index_count,
                    vertex_offset,
                }
            })
            .collect();
        Ok(SceneGeometry {
            vertices,
            indices,
            draws,
        })
    }
}

// The std430 layout the shaders declare.
const _: () = assert!(std::mem::size_of::<Vertex>() == 44);
