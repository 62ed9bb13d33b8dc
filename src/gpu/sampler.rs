//! Samplers. The passes read their layers with texelFetch, so one nearest,
//! clamp-to-edge sampler serves them all; texture maps take a bilinear,
//! repeating one.

use std::sync::Arc;

use anyhow::{Context, Result};
use ash::vk;

use super::device::Device;

pub struct Sampler {
    pub raw: vk::Sampler,
    device: Arc<Device>,
}

impl Sampler {
    pub fn nearest(device: &Arc<Device>, name: &str) -> Result<Self> {
        Self::new(
            device,
            name,
            vk::Filter::NEAREST,
            vk::SamplerAddressMode::CLAMP_TO_EDGE,
        )
    }

    /// Bilinear, wrapping (uv outside 0..1 tiles the map), one mip level.
    pub fn linear_repeat(device: &Arc<Device>, name: &str) -> Result<Self> {
        Self::new(
            device,
            name,
            vk::Filter::LINEAR,
            vk::SamplerAddressMode::REPEAT,
        )
    }

    fn new(
        device: &Arc<Device>,
        name: &str,
        filter: vk::Filter,
        address: vk::SamplerAddressMode,
    ) -> Result<Self> {
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(address)
            .address_mode_v(address)
            .address_mode_w(address)
            .max_lod(0.0);
        let raw = unsafe { device.raw.create_sampler(&info, None) }
            .with_context(|| format!("vkCreateSampler({name})"))?;
        device.set_name(raw, name);
        Ok(Sampler {
            raw,
            device: device.clone(),
        })
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_sampler(self.raw, None) };
    }
}
