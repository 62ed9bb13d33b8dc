//! Pipeline layouts, compute pipelines and dynamic-rendering graphics pipelines
//! (multiview through `viewMask`).

use std::sync::Arc;

use anyhow::{bail, Context, Result};
use ash::vk;

use super::device::Device;
use super::shader::ShaderModule;

pub struct PipelineLayout {
    pub raw: vk::PipelineLayout,
    device: Arc<Device>,
}

impl PipelineLayout {
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        set_layouts: &[vk::DescriptorSetLayout],
        push_constants: &[vk::PushConstantRange],
    ) -> Result<Self> {
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(set_layouts)
            .push_constant_ranges(push_constants);
        let raw = unsafe { device.raw.create_pipeline_layout(&info, None) }
            .with_context(|| format!("vkCreatePipelineLayout({name})"))?;
        device.set_name(raw, name);
        Ok(Self {
            raw,
            device: device.clone(),
        })
    }
}

impl Drop for PipelineLayout {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_pipeline_layout(self.raw, None) };
    }
}

/// Fixed state of a graphics pipeline drawn with dynamic rendering.
/// Viewport and scissor are dynamic; there is no vertex input (vertices come from buffers
/// indexed by gl_VertexIndex).
pub struct GraphicsDesc<'a> {
    pub vertex: &'a ShaderModule,
    pub fragment: &'a ShaderModule,
    pub color_formats: &'a [vk::Format],
    pub depth_format: Option<vk::Format>,
    /// Bit i renders view i (gl_ViewIndex) into layer i; 0 = no multiview.
    pub view_mask: u32,
    pub depth_compare: vk::CompareOp,
    pub cull_mode: vk::CullModeFlags,
    pub topology: vk::PrimitiveTopology,
}

pub struct Pipeline {
    pub raw: vk::Pipeline,
    pub bind_point: vk::PipelineBindPoint,
    device: Arc<Device>,
}

impl Pipeline {
    pub fn compute(
        device: &Arc<Device>,
        name: &str,
        layout: &PipelineLayout,
        shader: &ShaderModule,
    ) -> Result<Self> {
        if shader.stage != vk::ShaderStageFlags::COMPUTE {
            bail!("{}: not a compute shader", shader.name);
        }
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(shader.raw)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.raw);
        let raw = unsafe {
            device
                .raw
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, e)| e)
        .with_context(|| format!("vkCreateComputePipelines({name})"))?[0];
        device.set_name(raw, name);
        Ok(Self {
            raw,
            bind_point: vk::PipelineBindPoint::COMPUTE,
            device: device.clone(),
        })
    }

    pub fn graphics(
        device: &Arc<Device>,
        name: &str,
        layout: &PipelineLayout,
        desc: &GraphicsDesc<'_>,
    ) -> Result<Self> {
        if !device.features.dynamic_rendering {
            bail!("{name}: dynamic rendering needs Vulkan 1.3");
        }
        let views = desc.view_mask.count_ones();
        let max_views = device.info().max_multiview_view_count;
        if 32 - desc.view_mask.leading_zeros() > max_views {
            bail!(
                "{name}: view mask {:#b} uses {views} views, device allows {max_views}",
                desc.view_mask
            );
        }
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(desc.vertex.raw)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(desc.fragment.raw)
                .name(c"main"),
        ];
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
        let input_assembly =
            vk::PipelineInputAssemblyStateCreateInfo::default().topology(desc.topology);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(desc.cull_mode)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let depth_on = desc.depth_format.is_some();
        let depth = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(depth_on)
            .depth_write_enable(depth_on)
            .depth_compare_op(desc.depth_compare);
        let blend_attachments: Vec<_> = desc
            .color_formats
            .iter()
            .map(|_| {
                vk::PipelineColorBlendAttachmentState::default()
                    .color_write_mask(vk::ColorComponentFlags::RGBA)
            })
            .collect();
        let blend =
            vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .view_mask(desc.view_mask)
            .color_attachment_formats(desc.color_formats)
            .depth_attachment_format(desc.depth_format.unwrap_or(vk::Format::UNDEFINED));
        let info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&input_assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(layout.raw)
            .push_next(&mut rendering);
        let raw = unsafe {
            device
                .raw
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, e)| e)
        .with_context(|| format!("vkCreateGraphicsPipelines({name})"))?[0];
        device.set_name(raw, name);
        Ok(Self {
            raw,
            bind_point: vk::PipelineBindPoint::GRAPHICS,
            device: device.clone(),
        })
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_pipeline(self.raw, None) };
    }
}

/// Sets a full-extent viewport (depth 0..1) and scissor.
pub fn set_viewport_scissor(device: &Device, cmd: vk::CommandBuffer, extent: vk::Extent2D) {
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: extent.width as f32,
        height: extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    let scissor = vk::Rect2D {
        offset: vk::Offset2D { x: 0, y: 0 },
        extent,
    };
    unsafe {
        device.raw.cmd_set_viewport(cmd, 0, &[viewport]);
        device.raw.cmd_set_scissor(cmd, 0, &[scissor]);
    }
}
