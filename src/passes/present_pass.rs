//! Present pass: maps each layer onto its tile of the monitor image
//! (alignment homography, flips and quarter turns, bilinear resampling),
//! equalises the planes' gains, and encodes through the inverse transfer
//! function with ordered dither. One dispatch per tile; pixels outside every
//! tile are never written (the renderer clears them once).

use super::filter_pass::format_qualifier;
use super::{bytes_of, groups};
use crate::calibration::Calibration;
use crate::gpu::descriptor::{self, DescriptorPool, DescriptorSetLayout};
use crate::gpu::{Buffer, Device, Image, Pipeline, PipelineLayout, Sampler, ShaderModule};
use crate::render::layout::ViewLayout;
use crate::render::present_reference::{tile_params, transfer_lut, TileParams, TILE_PARAMS_SIZE};
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

/// Buckets of the transfer index (shaders/present.comp INDEX_BUCKETS).
pub const INDEX_BUCKETS: usize = 1024;

/// For each plane and bucket k, the last code whose luminance is at most
/// (k / K)^2: where the shader starts its short scan for a luminance's code.
pub fn transfer_index(lut: &[f32], codes: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity(lut.len() / codes * (INDEX_BUCKETS + 1));
    for table in lut.chunks_exact(codes) {
        for k in 0..=INDEX_BUCKETS {
            let y = ((k as f64 / INDEX_BUCKETS as f64).powi(2)) as f32;
            out.push((table.partition_point(|&g| g <= y).max(1) - 1) as u32);
        }
    }
    out
}

pub struct PresentPass {
    pipeline: Pipeline,
    layout: PipelineLayout,
    _set_layout: DescriptorSetLayout,
    _pool: DescriptorPool,
    set: vk::DescriptorSet,
    _lut: Buffer,
    _index: Buffer,
    _sampler: Sampler,
    tiles: Vec<TileParams>,
    device: Arc<Device>,
}

impl PresentPass {
    /// Expects `layers` in ComputeShaderRead and `display` in ComputeShaderWrite when recorded.
    pub fn new(
        device: &Arc<Device>,
        cal: &Calibration,
        layout: &ViewLayout,
        layers: &Image,
        display: &Image,
    ) -> Result<Self> {
        let cs = vk::ShaderStageFlags::COMPUTE;
        let lut = transfer_lut(cal);
        let lut_buf = Buffer::with_data(
            device,
            "transfer LUT",
            crate::gpu::buffer::as_bytes(&lut),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let codes = (1usize << cal.monitor.bits_per_channel) as usize;
        let index = transfer_index(&lut, codes);
        let index_buf = Buffer::with_data(
            device,
            "transfer index",
            crate::gpu::buffer::as_bytes(&index),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let set_layout = DescriptorSetLayout::new(
            device,
            "present set layout",
            &[
                descriptor::binding(0, vk::DescriptorType::COMBINED_IMAGE_SAMPLER, cs),
                descriptor::binding(1, vk::DescriptorType::STORAGE_IMAGE, cs),
                descriptor::binding(2, vk::DescriptorType::STORAGE_BUFFER, cs),
                descriptor::binding(3, vk::DescriptorType::STORAGE_BUFFER, cs),
            ],
        )?;
        let pool = DescriptorPool::new(
            device,
            "present pool",
            1,
            &[
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    descriptor_count: 1,
                },
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::STORAGE_IMAGE,
                    descriptor_count: 1,
                },
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::STORAGE_BUFFER,
                    descriptor_count: 2,
                },
            ],
        )?;
        let set = pool.allocate(&set_layout)?;
        let sampler = Sampler::nearest(device, "present layer sampler")?;
        descriptor::write_sampled_image(
            device,
            set,
            0,
            layers.array_view,
            sampler.raw,
            vk::ImageLayout::GENERAL,
        );
        descriptor::write_storage_image(
            device,
            set,
            1,
            display.layer_views[0],
            vk::ImageLayout::GENERAL,
        );
        descriptor::write_buffer(
            device,
            set,
            2,
            vk::DescriptorType::STORAGE_BUFFER,
            lut_buf.raw,
        );
        descriptor::write_buffer(
            device,
            set,
            3,
            vk::DescriptorType::STORAGE_BUFFER,
            index_buf.raw,
        );
        let push = [vk::PushConstantRange {
            stage_flags: cs,
            offset: 0,
            size: TILE_PARAMS_SIZE as u32,
        }];
        let pipeline_layout =
            PipelineLayout::new(device, "present pipeline layout", &[set_layout.raw], &push)?;
        let shader = ShaderModule::from_registry_with(
            device,
            "present.comp",
            &[("OUTPUT_FORMAT", format_qualifier(display.desc.format)?)],
        )?;
        let pipeline = Pipeline::compute(device, "present pipeline", &pipeline_layout, &shader)?;
        let tiles = tile_params(cal);
        debug_assert_eq!(tiles.len(), layout.layers());
        Ok(PresentPass {
            pipeline,
            layout: pipeline_layout,
            _set_layout: set_layout,
            _pool: pool,
            set,
            _lut: lut_buf,
            _index: index_buf,
            _sampler: sampler,
            tiles,
            device: device.clone(),
        })
    }

    /// Records one dispatch per tile; with `only_plane`, the other planes'
    /// tiles are written black (gain 0) for a time-multiplexed display.
    pub fn record(&self, cmd: vk::CommandBuffer, only_plane: Option<usize>) {
        let d = &self.device.raw;
        let planes = self.tiles.len() / 2;
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline.raw);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.layout.raw,
                0,
                &[self.set],
                &[],
            );
            for (i, t) in self.tiles.iter().enumerate() {
                let mut t = *t;
                if only_plane.is_some_and(|p| p != i % planes) {
                    t.gain_ratio = 0.0;
                }
                d.cmd_push_constants(
                    cmd,
                    self.layout.raw,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytes_of(&t),
                );
                d.cmd_dispatch(cmd, groups(t.size[0] as u32), groups(t.size[1] as u32), 1);
            }
        }
    }
}
