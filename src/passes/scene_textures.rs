//! The scene pass's diffuse maps: one linear rgba16f image per map, one
//! bilinear repeating sampler, and one descriptor set (set 1 of the scene
//! pipeline) per map, bound per draw. Built only for a pipeline with the
//! texture path.
//!
//! The maps' sRGB codes are decoded here on the CPU, exactly, rather than by
//! an `_SRGB` image format: lavapipe's sRGB decode is off by up to 2 % (dark
//! codes), too much for calibrated radiance. Filtering then happens in linear
//! light, as with an sRGB format.

use crate::gpu::bound_set::{bind, BoundImage, BoundSets, Resource};
use crate::gpu::recorder::Recorder;
use crate::gpu::{Access, Device, Image, ImageDesc, Sampler, ShaderModule};
use crate::scene::texture::srgb_to_linear;
use crate::scene::Texture;
use anyhow::{Context, Result};
use ash::vk;
use std::sync::Arc;

/// How the fragment shader reads a map: uploaded into this once, never
/// written after.
const MAP: Access = Access::FragmentShaderRead;

pub struct SceneTextures {
    /// Set 1 of the scene pipeline, one per map.
    pub bound: BoundSets,
    _sampler: Sampler,
    images: Vec<Arc<Image>>,
}

impl SceneTextures {
    /// Uploads every map. With none (a scene that declares textures but has
    /// no map), one white texel, so the shader's set is still valid.
    /// `fragment`: the scene's fragment shader (its set 1 is checked).
    pub fn new(
        device: &Arc<Device>,
        fragment: &ShaderModule,
        textures: &[Texture],
    ) -> Result<Self> {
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
        let mut recorder = Recorder::new(device);
        for t in textures {
            let name = format!("texture {}", t.source.display());
            let image = Arc::new(Image::new(
                device,
                &name,
                ImageDesc {
                    width: t.width,
                    height: t.height,
                    layers: 1,
                    format: vk::Format::R16G16B16A16_SFLOAT,
                    usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
                },
            )?);
            recorder
                .upload(&image, &linear_rgba16f(t), MAP)
                .with_context(|| format!("uploading {name}"))?;
            images.push(image);
        }
        let sampler = Sampler::linear_repeat(device, "scene texture sampler")?;
        let sets = images
            .iter()
            .map(|image| {
                let map = BoundImage::single(image, MAP)?.immutable();
                Ok(vec![bind(0, Resource::Sampled(map, &sampler))])
            })
            .collect::<Result<Vec<_>>>()?;
        let bound = BoundSets::new(device, "scene textures", 1, &[fragment], &sets)?;
        Ok(SceneTextures {
            bound,
            _sampler: sampler,
            images,
        })
    }

    /// The set to bind for a draw: its map's, or any (the shader does not
    /// sample for an object without a map).
    pub fn set(&self, texture: Option<usize>) -> vk::DescriptorSet {
        self.bound
            .set(texture.unwrap_or(0).min(self.bound.len() - 1))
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
