//! The scene pass's diffuse maps: one linear rgba16f image per map, one
//! bilinear repeating sampler, and one descriptor set (set 1 of the scene
//! pipeline) per map, bound per draw. Built only for a pipeline with the
//! texture path.
//!
//! The maps' sRGB codes are decoded here on the CPU, exactly, rather than by
//! an `_SRGB` image format: lavapipe's sRGB decode is off by up to 2 % (dark
//! codes), too much for calibrated radiance. Filtering then happens in linear
//! light, as with an sRGB format.

use crate::gpu::descriptor::{self, DescriptorPool, DescriptorSetLayout};
use crate::gpu::{Access, Device, Image, ImageDesc, Sampler};
use crate::scene::texture::srgb_to_linear;
use crate::scene::Texture;
use anyhow::{Context, Result};
use ash::vk;
use std::sync::Arc;

pub struct SceneTextures {
    sets: Vec<vk::DescriptorSet>,
    _pool: DescriptorPool,
    pub set_layout: DescriptorSetLayout,
    _sampler: Sampler,
    images: Vec<Image>,
}

impl SceneTextures {
    /// Uploads every map. With none (a scene that declares textures but has
    /// no map), one white texel, so the shader's set is still valid.
    pub fn new(device: &Arc<Device>, textures: &[Texture]) -> Result<Self> {
        let white;
        let textures = if textures.is_empty() {
            white = [Texture {
                source: "white texel".into(),
                width: 1,
                height: 1,
                rgba: vec![255; 4],
            }];
            &white[..]
        } else {
            textures
        };
        let mut images = Vec::new();
        for t in textures {
            let name = format!("texture {}", t.source.display());
            let image = Image::new(
                device,
                &name,
                ImageDesc {
                    width: t.width,
                    height: t.height,
                    layers: 1,
                    format: vk::Format::R16G16B16A16_SFLOAT,
                    usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
                },
            )?;
            image
                .upload(&linear_rgba16f(t), Access::FragmentShaderRead)
                .with_context(|| format!("uploading {name}"))?;
            images.push(image);
        }
        let sampler = Sampler::linear_repeat(device, "scene texture sampler")?;
        let ty = vk::DescriptorType::COMBINED_IMAGE_SAMPLER;
        let set_layout = DescriptorSetLayout::new(
            device,
            "scene texture set layout",
            &[descriptor::binding(0, ty, vk::ShaderStageFlags::FRAGMENT)],
        )?;
        let count = images.len() as u32;
        let pool = DescriptorPool::new(
            device,
            "scene texture pool",
            count,
            &[vk::DescriptorPoolSize {
                ty,
                descriptor_count: count,
            }],
        )?;
        let mut sets = Vec::new();
        for image in &images {
            let set = pool.allocate(&set_layout)?;
            descriptor::write_sampled_image(
                device,
                set,
                0,
                image.layer_views[0],
                sampler.raw,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            );
            sets.push(set);
        }
        Ok(SceneTextures {
            sets,
            _pool: pool,
            set_layout,
            _sampler: sampler,
            images,
        })
    }

    /// The set to bind for a draw: its map's, or any (the shader does not
    /// sample for an object without a map).
    pub fn set(&self, texture: Option<usize>) -> vk::DescriptorSet {
        self.sets[texture.unwrap_or(0).min(self.sets.len() - 1)]
    }

    /// Images uploaded (a white texel counts when the scene has no map).
    pub fn images(&self) -> usize {
        self.images.len()
    }
}

/// The map's texels as linear rgba16f bytes: colour through the sRGB EOTF,
/// alpha as is.
fn linear_rgba16f(t: &Texture) -> Vec<u8> {
    let lut: Vec<half::f16> = (0..=255u8)
        .map(|c| half::f16::from_f32(srgb_to_linear(c)))
        .collect();
    t.rgba
        .chunks_exact(4)
        .flat_map(|p| {
            [
                lut[p[0] as usize],
                lut[p[1] as usize],
                lut[p[2] as usize],
                half::f16::from_f32(p[3] as f32 / 255.0),
            ]
        })
        .flat_map(|h| h.to_le_bytes())
        .collect()
}
