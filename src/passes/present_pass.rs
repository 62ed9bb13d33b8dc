//! Present pass: maps each layer onto its tile of the monitor image
//! (alignment homography, flips and quarter turns, bilinear resampling),
//! equalises the planes' gains, and encodes through the inverse transfer
//! function with ordered dither. One scissored triangle per tile (or, in the
//! compute form, one dispatch); pixels outside every tile are never written
//! (the renderer clears them once).

use super::{bytes_of, groups};
use crate::calibration::Calibration;
use crate::frame_plan::{tile_params, transfer_lut, TileParams, ViewLayout, TILE_PARAMS_SIZE};
use crate::gpu::bound_set::{bind, BoundImage, BoundSets, Resource};
use crate::gpu::recorder::{ImageUse, Step};
use crate::gpu::{Access, Buffer, Device, Image, Pipeline, PipelineLayout, Sampler, ShaderModule};
use crate::passes::display_format::DisplayFormat;
use anyhow::{Context, Result};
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

/// How the present pass runs: the same per-pixel code either way
/// (`shaders/present_common.glsl`), identical codes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum PresentForm {
    /// One scissored triangle per tile: on lavapipe about a third faster
    /// than the compute form for the same pixels (BENCHMARKS.md).
    #[default]
    Fragment,
    /// One compute dispatch per tile.
    Compute,
}

impl PresentForm {
    /// The form that writes `format` exactly for a `bits`-deep monitor:
    /// the fragment form where GLSL cannot name the format as a storage
    /// image (A2R10G10B10); the compute form into R16G16B16A16_UNORM, as
    /// lavapipe's colour attachment writes to it keep about 12 bits (16-bit
    /// monitors came out up to 22 codes off the CPU reference; imageStore
    /// is exact; tests/conformance.rs deep_monitors_*); else as asked.
    pub fn for_display(asked: PresentForm, format: DisplayFormat, bits: u32) -> PresentForm {
        match format {
            DisplayFormat::A2r10g10b10 => PresentForm::Fragment,
            DisplayFormat::Rgba16 if bits > 8 => PresentForm::Compute,
            DisplayFormat::Rgba8 | DisplayFormat::Rgba16 | DisplayFormat::A2b10g10r10 => asked,
        }
    }
}

pub struct PresentPass {
    pipeline: Pipeline,
    /// The layers sampled, the transfer tables, and in the compute form
    /// the display written.
    bound: BoundSets,
    /// The fragment form's colour attachment: the display.
    display_use: Option<ImageUse>,
    display: Arc<Image>,
    layout: PipelineLayout,
    _lut: Buffer,
    _index: Buffer,
    _sampler: Sampler,
    tiles: Vec<TileParams>,
    device: Arc<Device>,
}

impl PresentPass {
    pub fn new(
        device: &Arc<Device>,
        cal: &Calibration,
        layout: &ViewLayout,
        layers: &Arc<Image>,
        display: &Arc<Image>,
        format: DisplayFormat,
        form: PresentForm,
    ) -> Result<Self> {
        let form = PresentForm::for_display(form, format, cal.monitor.bits_per_channel);
        let fragment = form == PresentForm::Fragment;
        let lut = transfer_lut(cal);
        let lut_buf = Buffer::with_data(
            device,
            "transfer LUT",
            crate::gpu::buffer::as_bytes(&lut),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let codes = 1usize << cal.monitor.bits_per_channel;
        let index = transfer_index(&lut, codes);
        let index_buf = Buffer::with_data(
            device,
            "transfer index",
            crate::gpu::buffer::as_bytes(&index),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let shaders = if fragment {
            vec![
                ShaderModule::from_registry(device, "present.vert")?,
                ShaderModule::from_registry(device, "present.frag")?,
            ]
        } else {
            let qualifier = format
                .qualifier()
                .context("the compute form needs a format GLSL can name")?;
            vec![ShaderModule::from_registry_with(
                device,
                "present.comp",
                &[("OUTPUT_FORMAT", qualifier)],
            )?]
        };
        let sampler = Sampler::nearest(device, "present layer sampler")?;
        // The sampler reads GENERAL in either form.
        let mut binds = vec![
            bind(
                0,
                Resource::Sampled(BoundImage::array(layers, Access::ShaderRead), &sampler),
            ),
            bind(2, Resource::Buffer(&lut_buf)),
            bind(3, Resource::Buffer(&index_buf)),
        ];
        // The display as a storage image in the compute form only: the
        // fragment form writes it as the colour attachment, and a format
        // without a GLSL qualifier has no storage usage at all.
        let display_use = if fragment {
            Some(ImageUse::new(display, Access::ColorAttachmentWrite))
        } else {
            let image = BoundImage::single(display, Access::ComputeShaderWrite)?;
            binds.push(bind(1, Resource::StorageImage(image)));
            None
        };
        let modules: Vec<&ShaderModule> = shaders.iter().collect();
        let bound = BoundSets::one(device, "present", 0, &modules, binds)?;
        let cs = vk::ShaderStageFlags::COMPUTE | vk::ShaderStageFlags::FRAGMENT;
        let push = [vk::PushConstantRange {
            stage_flags: cs,
            offset: 0,
            size: TILE_PARAMS_SIZE as u32,
        }];
        let pipeline_layout =
            PipelineLayout::new(device, "present pipeline layout", &[bound.layout()], &push)?;
        let pipeline = match shaders.as_slice() {
            [vs, fs] => Pipeline::graphics(
                device,
                "present pipeline (fragment)",
                &pipeline_layout,
                &crate::gpu::GraphicsDesc {
                    vertex: vs,
                    fragment: fs,
                    color_formats: &[display.desc.format],
                    depth_format: None,
                    view_mask: 0,
                    depth_compare: vk::CompareOp::ALWAYS,
                    cull_mode: vk::CullModeFlags::NONE,
                    topology: vk::PrimitiveTopology::TRIANGLE_LIST,
                },
            )?,
            [shader] => Pipeline::compute(device, "present pipeline", &pipeline_layout, &shader)?,
            _ => unreachable!("one or two shaders"),
        };
        let tiles = tile_params(cal);
        debug_assert_eq!(tiles.len(), layout.layers());
        Ok(PresentPass {
            pipeline,
            bound,
            display_use,
            display: display.clone(),
            layout: pipeline_layout,
            _lut: lut_buf,
            _index: index_buf,
            _sampler: sampler,
            tiles,
            device: device.clone(),
        })
    }

    /// One step: the layers read, the display's tiles written; with
    /// `only_plane`, the other planes' tiles are written black (gain 0) for a
    /// time-multiplexed display.
    /// New tile constants for the same layout (an alignment nudged: only
    /// warps differ), used from the next frame recorded.
    pub fn set_tiles(&mut self, cal: &Calibration) {
        self.tiles = tile_params(cal);
    }

    pub fn steps(&self, only_plane: Option<usize>) -> Vec<Step<'_>> {
        let mut uses = self.bound.uses(0);
        uses.extend(self.display_use);
        vec![Step::new(Some("present"), uses, move |cmd| {
            self.record(cmd, only_plane);
            Ok(())
        })]
    }

    fn record(&self, cmd: vk::CommandBuffer, only_plane: Option<usize>) {
        let d = &self.device.raw;
        let planes = self.tiles.len() / 2;
        let stages = vk::ShaderStageFlags::COMPUTE | vk::ShaderStageFlags::FRAGMENT;
        let bind = self.pipeline.bind_point;
        let fragment = self.display_use.is_some();
        let extent = self.display.extent();
        unsafe {
            if let Some(display) = self.display_use {
                let colour = [vk::RenderingAttachmentInfo::default()
                    .image_view(self.display.layer_views[0])
                    .image_layout(display.layout())
                    .load_op(vk::AttachmentLoadOp::LOAD)
                    .store_op(vk::AttachmentStoreOp::STORE)];
                let info = vk::RenderingInfo::default()
                    .render_area(vk::Rect2D {
                        offset: vk::Offset2D::default(),
                        extent,
                    })
                    .layer_count(1)
                    .color_attachments(&colour);
                d.cmd_begin_rendering(cmd, &info);
                crate::gpu::pipeline::set_viewport_scissor(&self.device, cmd, extent);
            }
            d.cmd_bind_pipeline(cmd, bind, self.pipeline.raw);
            d.cmd_bind_descriptor_sets(cmd, bind, self.layout.raw, 0, &[self.bound.set(0)], &[]);
            for (i, t) in self.tiles.iter().enumerate() {
                let mut t = *t;
                if only_plane.is_some_and(|p| p != i % planes) {
                    t.gain_ratio = 0.0;
                }
                d.cmd_push_constants(cmd, self.layout.raw, stages, 0, bytes_of(&t));
                if fragment {
                    let rect = vk::Rect2D {
                        offset: vk::Offset2D {
                            x: t.origin[0],
                            y: t.origin[1],
                        },
                        extent: vk::Extent2D {
                            width: t.size[0] as u32,
                            height: t.size[1] as u32,
                        },
                    };
                    d.cmd_set_scissor(cmd, 0, &[rect]);
                    d.cmd_draw(cmd, 3, 1, 0, 0);
                } else {
                    d.cmd_dispatch(cmd, groups(t.size[0] as u32), groups(t.size[1] as u32), 1);
                }
            }
            if fragment {
                d.cmd_end_rendering(cmd);
            }
        }
    }
}
