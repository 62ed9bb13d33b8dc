//! The scene's objects as the shaders read them (model and normal matrices,
//! material), one buffer per frame in flight so that animating frame k never
//! writes what the GPU still reads for frame k-1.

use crate::gpu::{Buffer, Device};
use crate::scene::{Scene, Spin, Translation};
use anyhow::Result;
use ash::vk;
use glam::{Mat3, Mat4, Vec4};
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy)]
pub struct ObjectGpu {
    pub model: Mat4,
    pub normal: Mat4,
    pub colour_checker: Vec4,
    pub specular_shininess: Vec4,
    pub unlit: u32,
    /// Index of its map, or NO_TEXTURE.
    pub texture: u32,
    pub pad: [u32; 2],
}

const NO_TEXTURE: u32 = u32::MAX;

// The std430 layout the shaders declare.
const _: () = assert!(std::mem::size_of::<ObjectGpu>() == 176);

pub struct SceneObjects {
    /// One per frame slot, host-visible.
    buffers: Vec<Buffer>,
    /// At rest (time 0), what animation starts from.
    rest: Vec<ObjectGpu>,
    spins: Vec<Spin>,
    translations: Vec<Translation>,
    /// Objects that move, each once.
    moving: Vec<usize>,
}

impl SceneObjects {
    pub fn new(device: &Arc<Device>, scene: &Scene, slots: usize) -> Result<Self> {
        let rest: Vec<ObjectGpu> = scene
            .objects
            .iter()
            .map(|o| ObjectGpu {
                model: o.model,
                normal: normal_matrix(o.model),
                colour_checker: o.material.colour.extend(o.material.checker),
                specular_shininess: o.material.specular.extend(o.material.shininess),
                unlit: o.material.unlit as u32,
                texture: o.material.texture.map_or(NO_TEXTURE, |t| t as u32),
                pad: [0; 2],
            })
            .collect();
        let buffers = (0..slots.max(1))
            .map(|i| {
                Buffer::with_data(
                    device,
                    &format!("scene objects (frame {i})"),
                    crate::gpu::buffer::as_bytes(&rest),
                    vk::BufferUsageFlags::STORAGE_BUFFER,
                )
            })
            .collect::<Result<_>>()?;
        let mut moving: Vec<usize> = scene.spins.iter().map(|s| s.object).collect();
        moving.extend(scene.translations.iter().map(|t| t.object));
        moving.sort_unstable();
        moving.dedup();
        Ok(SceneObjects {
            buffers,
            rest,
            spins: scene.spins.clone(),
            translations: scene.translations.clone(),
            moving,
        })
    }

    pub fn buffer(&self, slot: usize) -> &Buffer {
        &self.buffers[slot]
    }

    pub fn slots(&self) -> usize {
        self.buffers.len()
    }

    /// Whether anything is uploaded per frame (only for animated scenes).
    pub fn animated(&self) -> bool {
        !self.moving.is_empty()
    }

    /// Objects turn (spins, about their own origin) and move (translations)
    /// to where they are at time `t` (s), in slot `slot`'s buffer, which no
    /// frame in flight may be reading.
    pub fn set_time(&mut self, slot: usize, t: f64) -> Result<()> {
        for &object in &self.moving {
            let mut o = self.rest[object];
            let base = o.model;
            let mut turn = Mat4::IDENTITY;
            for spin in self.spins.iter().filter(|s| s.object == object) {
                turn = Mat4::from_axis_angle(spin.axis, (t * spin.rad_per_s as f64) as f32) * turn;
            }
            let mut origin = base.w_axis.truncate();
            for tr in self.translations.iter().filter(|s| s.object == object) {
                origin += tr.offset(t);
            }
            let mut rest = base;
            rest.w_axis = Vec4::W;
            o.model = Mat4::from_translation(origin) * turn * rest;
            o.normal = normal_matrix(o.model);
            let offset = (object * std::mem::size_of::<ObjectGpu>()) as u64;
            self.buffers[slot].write(offset, super::bytes_of(&o))?;
        }
        Ok(())
    }
}

fn normal_matrix(model: Mat4) -> Mat4 {
    Mat4::from_mat3(Mat3::from_mat4(model).inverse().transpose())
}
