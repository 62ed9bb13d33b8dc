//! The scene's objects as the shaders read them (model and normal matrices,
//! material), one buffer per frame in flight so that animating frame k never
//! writes what the GPU still reads for frame k-1. A `set` (an object moved
//! or its contrast changed in place, `scene/adjust.rs`) changes the objects
//! at rest and is written into each slot's buffer when that slot is next
//! recorded, so it too never touches a frame in flight.

use crate::gpu::{Buffer, Device};
use crate::scene::adjust::Change;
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
    /// Vertex radiance v is shown as mean + gain · (v − mean): 1 and 0 as loaded.
    pub contrast_gain: f32,
    pub contrast_mean: f32,
}

const NO_TEXTURE: u32 = u32::MAX;

// The std430 layout the shaders declare.
const _: () = assert!(std::mem::size_of::<ObjectGpu>() == 176);

pub struct SceneObjects {
    /// One per frame slot, host-visible.
    buffers: Vec<Buffer>,
    /// At rest (time 0), what animation starts from: as loaded, with the
    /// changes `set` since.
    rest: Vec<ObjectGpu>,
    /// Each object's model as loaded (a `set` scale is relative to it).
    loaded_models: Vec<Mat4>,
    /// Per slot: `rest` changed since its buffer was written.
    stale: Vec<bool>,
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
                contrast_gain: 1.0,
                contrast_mean: 0.0,
            })
            .collect();
        let buffers: Vec<Buffer> = (0..slots.max(1))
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
            stale: vec![false; buffers.len()],
            buffers,
            loaded_models: rest.iter().map(|o| o.model).collect(),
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

    /// Object `object` changed as `change` says, from the next frame
    /// recorded in each slot on ([`Self::sync`]). Out of range: an error.
    pub fn change(&mut self, object: usize, change: &Change) -> Result<()> {
        let Some(o) = self.rest.get_mut(object) else {
            anyhow::bail!(
                "set: no object {object} (the scene has {})",
                self.rest.len()
            );
        };
        if let Some(s) = change.scale {
            // About the head centre (the head frame's origin): every point
            // keeps its direction, so its angular size stays.
            o.model = Mat4::from_scale(glam::Vec3::splat(s)) * self.loaded_models[object];
            o.normal = normal_matrix(o.model);
        }
        if let Some(c) = change.contrast {
            o.contrast_gain = c.gain;
            o.contrast_mean = c.mean;
        }
        self.stale.iter_mut().for_each(|s| *s = true);
        Ok(())
    }

    /// Slot `slot`'s buffer, which no frame in flight may be reading, brought
    /// up to the objects at rest if a `set` changed them since.
    pub fn sync(&mut self, slot: usize) -> Result<()> {
        if std::mem::take(&mut self.stale[slot]) {
            self.buffers[slot].write(0, crate::gpu::buffer::as_bytes(&self.rest))?;
        }
        Ok(())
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
