//! Descriptor set layouts and pools (the sets themselves, their writes and
//! their checks against the shaders: src/gpu/bound_set.rs).

use std::sync::Arc;

use anyhow::{Context, Result};
use ash::vk;

use super::device::Device;

pub struct DescriptorSetLayout {
    pub raw: vk::DescriptorSetLayout,
    device: Arc<Device>,
}

impl DescriptorSetLayout {
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        bindings: &[vk::DescriptorSetLayoutBinding<'_>],
    ) -> Result<Self> {
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(bindings);
        let raw = unsafe { device.raw.create_descriptor_set_layout(&info, None) }
            .with_context(|| format!("vkCreateDescriptorSetLayout({name})"))?;
        device.set_name(raw, name);
        Ok(Self {
            raw,
            device: device.clone(),
        })
    }
}

impl Drop for DescriptorSetLayout {
    fn drop(&mut self) {
        unsafe {
            self.device
                .raw
                .destroy_descriptor_set_layout(self.raw, None)
        };
    }
}

/// Owns a pool; sets allocated from it are freed with it.
pub struct DescriptorPool {
    pub raw: vk::DescriptorPool,
    device: Arc<Device>,
}

impl DescriptorPool {
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        max_sets: u32,
        sizes: &[vk::DescriptorPoolSize],
    ) -> Result<Self> {
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(max_sets)
            .pool_sizes(sizes);
        let raw = unsafe { device.raw.create_descriptor_pool(&info, None) }
            .with_context(|| format!("vkCreateDescriptorPool({name})"))?;
        device.set_name(raw, name);
        Ok(Self {
            raw,
            device: device.clone(),
        })
    }

    pub fn allocate(&self, layout: &DescriptorSetLayout) -> Result<vk::DescriptorSet> {
        let layouts = [layout.raw];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.raw)
            .set_layouts(&layouts);
        let sets = unsafe { self.device.raw.allocate_descriptor_sets(&info) }
            .context("vkAllocateDescriptorSets")?;
        sets.into_iter()
            .next()
            .context("no descriptor set returned")
    }
}

impl Drop for DescriptorPool {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_descriptor_pool(self.raw, None) };
    }
}
