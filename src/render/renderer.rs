//! The frame: scene pass, depth-filter pass (unless fused), present pass.
//! Owns the images the passes share and the barriers between them.

use crate::calibration::Calibration;
use crate::gpu::{Access, Device, Image, ImageDesc, Profiler};
use crate::optics::{FilterKind, StoredDepthFilter};
use crate::passes::{CopyPass, FilterPass, PresentPass, ScenePass};
use crate::render::layout::ViewLayout;
use crate::render::present_reference::Layers;
use crate::scene::Scene;
use anyhow::{Context, Result};
use ash::vk;
use std::sync::Arc;
use std::time::Instant;

/// Where the depth filter's weights are applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Placement {
    /// In the scene pass's fragment shader: no extra memory traffic.
    Fused,
    /// In a compute pass over the rendered layers.
    Separate,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LayerFormat {
    /// rgba16f: half the bytes; what a display needs.
    F16,
    /// rgba32f: bit-exact comparisons with the CPU reference.
    F32,
}

impl LayerFormat {
    pub fn vk(self) -> vk::Format {
        match self {
            LayerFormat::F16 => vk::Format::R16G16B16A16_SFLOAT,
            LayerFormat::F32 => vk::Format::R32G32B32A32_SFLOAT,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// None: no depth filtering (every plane shows everything; for geometry checks).
    pub filter: Option<FilterKind>,
    pub placement: Placement,
    pub layer_format: LayerFormat,
    /// Also build the copy pass that bounds the filter pass (benchmarks).
    pub with_copy: bool,
    /// Views per multiview pass (default: the device's maxMultiviewViewCount).
    pub views_per_pass: Option<usize>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            filter: Some(FilterKind::Tent),
            placement: Placement::Fused,
            layer_format: LayerFormat::F16,
            with_copy: false,
            views_per_pass: None,
        }
    }
}

/// GPU and CPU times of one frame (ms).
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FrameTimes {
    pub scene_ms: f64,
    pub filter_ms: f64,
    pub present_ms: f64,
    pub copy_ms: f64,
    pub gpu_ms: f64,
    pub cpu_ms: f64,
}

pub struct Renderer {
    // Passes hold views into the images: they go first.
    scene: ScenePass,
    filter: Option<FilterPass>,
    present: PresentPass,
    copy: Option<CopyPass>,
    profiler: Profiler,
    colour: Image,
    depth: Image,
    display: Image,
    pub layout: ViewLayout,
    pub options: RenderOptions,
    max_code: u32,
    display_state: Access,
    colour_state: Access,
    depth_state: Access,
    device: Arc<Device>,
}

impl Renderer {
    pub fn new(
        device: &Arc<Device>,
        cal: &Calibration,
        scene: &Scene,
        options: RenderOptions,
    ) -> Result<Self> {
        // Before any image is made.
        let limits = crate::render::device_limits::DeviceLimits::of(device.info());
        crate::render::device_limits::check(cal, &limits, &options)?;
        crate::render::device_limits::check_scene(scene, &limits)?;
        let device_max = device.info().max_multiview_view_count as usize;
        let max_views = options
            .views_per_pass
            .map_or(device_max, |n| n.clamp(1, device_max));
        let layout = ViewLayout::new(cal, max_views, device.info().max_viewport);
        let layers = layout.layers() as u32;
        let usage_common = vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC;
        let colour = Image::new(
            device,
            "layers: radiance",
            ImageDesc {
                width: layout.extent[0],
                height: layout.extent[1],
                layers,
                format: options.layer_format.vk(),
                // TRANSFER_DST: the scene pass clears layers one by one for a background.
                usage: usage_common
                    | vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::TRANSFER_DST,
            },
        )?;
        let depth = Image::new(
            device,
            "layers: depth",
            ImageDesc {
                width: layout.extent[0],
                height: layout.extent[1],
                layers,
                format: vk::Format::D32_SFLOAT,
                usage: usage_common | vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            },
        )?;
        let display = Image::new(
            device,
            "display",
            ImageDesc {
                width: cal.monitor.width_px,
                height: cal.monitor.height_px,
                layers: 1,
                format: display_format(cal.monitor.bits_per_channel),
                usage: vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST,
            },
        )?;
        let stored: Option<StoredDepthFilter> = options.filter.map(|k| cal.stored_depth_filter(k));
        let fused = options.placement == Placement::Fused;
        let scene_pass = ScenePass::new(
            device,
            &layout,
            scene,
            &colour,
            &depth,
            stored.as_ref(),
            fused,
        )?;
        let filter = if fused {
            None
        } else {
            Some(FilterPass::new(
                device,
                &layout,
                &colour,
                &depth,
                stored.as_ref(),
            )?)
        };
        let present = PresentPass::new(device, cal, &layout, &colour, &display)?;
        let copy = if options.with_copy {
            Some(CopyPass::new(device, &layout, &colour, &depth)?)
        } else {
            None
        };
        let profiler = Profiler::new(device, 8)?;
        let mut r = Renderer {
            scene: scene_pass,
            filter,
            present,
            copy,
            profiler,
            colour,
            depth,
            display,
            layout,
            options,
            max_code: (1u32 << cal.monitor.bits_per_channel) - 1,
            display_state: Access::Undefined,
            colour_state: Access::Undefined,
            depth_state: Access::Undefined,
            device: device.clone(),
        };
        r.clear_display()?;
        Ok(r)
    }

    /// Monitor pixels outside every tile stay black: cleared once, never written.
    fn clear_display(&mut self) -> Result<()> {
        let display = &self.display;
        self.device.submit_and_wait(|cmd| {
            display.barrier(cmd, Access::Undefined, Access::TransferWrite);
            let black = vk::ClearColorValue {
                float32: [0.0, 0.0, 0.0, 1.0],
            };
            unsafe {
                self.device.raw.cmd_clear_color_image(
                    cmd,
                    display.raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &black,
                    &[display.full_range()],
                )
            };
            display.barrier(cmd, Access::TransferWrite, Access::ComputeShaderWrite);
            Ok(())
        })?;
        self.display_state = Access::ComputeShaderWrite;
        Ok(())
    }

    /// Renders one frame and waits for it.
    pub fn frame(&mut self) -> Result<FrameTimes> {
        self.frame_for(None, None)
    }

    /// Renders one frame at scene time `time_s` (animation), showing only
    /// plane `only_plane`'s tiles when given (time-multiplexed displays).
    pub fn frame_for(
        &mut self,
        only_plane: Option<usize>,
        time_s: Option<f64>,
    ) -> Result<FrameTimes> {
        if let Some(t) = time_s {
            self.scene.set_time(t)?;
        }
        let start = Instant::now();
        let fused = self.filter.is_none();
        let (colour, depth, display) = (&self.colour, &self.depth, &self.display);
        let (scene, filter, present, copy) = (&self.scene, &self.filter, &self.present, &self.copy);
        let profiler = &mut self.profiler;
        let (colour_prev, depth_prev, display_prev) =
            (self.colour_state, self.depth_state, self.display_state);
        // Final states, for the next frame's barriers and for readbacks.
        // Read by the present pass, compute or fragment form.
        let colour_end = Access::ShaderRead;
        let depth_end = if copy.is_some() {
            Access::TransferRead
        } else if fused {
            Access::DepthAttachmentWrite
        } else {
            Access::ComputeShaderRead
        };
        self.device.submit_and_wait(|cmd| {
            profiler.begin_frame(cmd);
            // From last frame's use (the fence between frames orders it anyway).
            colour.barrier(cmd, colour_prev, Access::ColorAttachmentWrite);
            depth.barrier(cmd, depth_prev, Access::DepthAttachmentWrite);
            profiler.begin(cmd, "scene")?;
            scene.record(cmd)?;
            profiler.end(cmd)?;
            if let Some(f) = filter {
                colour.barrier(
                    cmd,
                    Access::ColorAttachmentWrite,
                    Access::ComputeShaderWrite,
                );
                depth.barrier(cmd, Access::DepthAttachmentWrite, Access::ComputeShaderRead);
                profiler.begin(cmd, "filter")?;
                f.record(cmd);
                profiler.end(cmd)?;
                colour.barrier(cmd, Access::ComputeShaderWrite, Access::ShaderRead);
            } else {
                colour.barrier(cmd, Access::ColorAttachmentWrite, Access::ShaderRead);
            }
            display.barrier(cmd, display_prev, present.display_access());
            profiler.begin(cmd, "present")?;
            present.record(cmd, only_plane);
            profiler.end(cmd)?;
            if let Some(c) = copy {
                colour.barrier(cmd, Access::ShaderRead, Access::TransferRead);
                let depth_now = if fused {
                    Access::DepthAttachmentWrite
                } else {
                    Access::ComputeShaderRead
                };
                depth.barrier(cmd, depth_now, Access::TransferRead);
                profiler.begin(cmd, "copy")?;
                c.record(cmd, colour, depth);
                profiler.end(cmd)?;
                colour.barrier(cmd, Access::TransferRead, Access::ShaderRead);
            }
            Ok(())
        })?;
        self.colour_state = colour_end;
        self.depth_state = depth_end;
        self.display_state = self.present.display_access();
        let mut t = FrameTimes {
            cpu_ms: start.elapsed().as_secs_f64() * 1e3,
            ..Default::default()
        };
        for p in self.profiler.results()? {
            match p.name.as_str() {
                "scene" => t.scene_ms = p.ms,
                "filter" => t.filter_ms = p.ms,
                "present" => t.present_ms = p.ms,
                "copy" => t.copy_ms = p.ms,
                _ => {}
            }
        }
        t.gpu_ms = t.scene_ms + t.filter_ms + t.present_ms;
        Ok(t)
    }

    /// The weighted layers of the last frame, linear RGBA.
    pub fn read_layers(&self) -> Result<Layers> {
        let bytes = self
            .colour
            .readback_all(self.colour_state)
            .context("reading the layers back")?;
        let extent = self.layout.extent;
        Ok(match self.options.layer_format {
            LayerFormat::F16 => Layers::from_rgba16f(extent, self.layout.layers(), &bytes),
            LayerFormat::F32 => Layers::from_rgba32f(extent, self.layout.layers(), &bytes),
        })
    }

    /// The stored depth of every layer (reversed Z: D * near_clip).
    pub fn read_depth(&self) -> Result<Vec<f32>> {
        let bytes = self
            .depth
            .readback_all(self.depth_state)
            .context("reading depth back")?;
        Ok(crate::gpu::buffer::f32s_from_bytes(&bytes))
    }

    /// The monitor image of the last frame: RGB codes, row-major.
    pub fn read_display(&self) -> Result<Vec<[u16; 3]>> {
        let bytes = self
            .display
            .readback_all(self.display_state)
            .context("reading the display image back")?;
        Ok(match self.display.desc.format {
            vk::Format::R8G8B8A8_UNORM => bytes
                .chunks_exact(4)
                .map(|p| [p[0] as u16, p[1] as u16, p[2] as u16])
                .collect(),
            // UNORM16 holds code / max_code: scale back to codes.
            _ => bytes
                .chunks_exact(8)
                .map(|p| {
                    std::array::from_fn(|c| {
                        let v = u16::from_le_bytes([p[2 * c], p[2 * c + 1]]) as f64 / 65535.0;
                        (v * self.max_code as f64).round() as u16
                    })
                })
                .collect(),
        })
    }

    /// Records the copy of the last frame's display image into `dst` (a
    /// swapchain image, scaled with nearest sampling when sizes differ, so
    /// codes are never blended) and leaves `dst` ready to present.
    pub fn record_blit(
        &mut self,
        cmd: vk::CommandBuffer,
        dst: vk::Image,
        dst_extent: vk::Extent2D,
    ) {
        use crate::gpu::barrier::image_barrier;
        let range = self.display.full_range();
        self.display
            .barrier(cmd, self.display_state, Access::TransferRead);
        image_barrier(
            &self.device,
            cmd,
            dst,
            range,
            Access::Undefined,
            Access::TransferWrite,
        );
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
        let src_end = vk::Offset3D {
            x: self.display.desc.width as i32,
            y: self.display.desc.height as i32,
            z: 1,
        };
        let dst_end = vk::Offset3D {
            x: dst_extent.width as i32,
            y: dst_extent.height as i32,
            z: 1,
        };
        let region = vk::ImageBlit {
            src_subresource: layers,
            src_offsets: [vk::Offset3D::default(), src_end],
            dst_subresource: layers,
            dst_offsets: [vk::Offset3D::default(), dst_end],
        };
        unsafe {
            self.device.raw.cmd_blit_image(
                cmd,
                self.display.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                dst,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
                vk::Filter::NEAREST,
            )
        };
        image_barrier(
            &self.device,
            cmd,
            dst,
            range,
            Access::TransferWrite,
            Access::Present,
        );
        self.display_state = Access::TransferRead;
    }

    /// The scene pass's fragment shader has a texture path.
    pub fn scene_textured(&self) -> bool {
        self.scene.textured()
    }

    /// The optional paths the scene pass's fragment shader was built with.
    pub fn scene_variant(&self) -> crate::passes::scene_pass::SceneVariant {
        self.scene.variant()
    }

    /// Texture images the scene pass uploaded (0: no image, sampler or set).
    pub fn scene_texture_images(&self) -> usize {
        self.scene.texture_images()
    }

    /// The scene pass uploads object transforms each frame.
    pub fn scene_animated(&self) -> bool {
        self.scene.animated()
    }

    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }
}

/// 8-bit output for up to 8 bits per channel, 16-bit beyond.
pub fn display_format(bits: u32) -> vk::Format {
    if bits <= 8 {
        vk::Format::R8G8B8A8_UNORM
    } else {
        vk::Format::R16G16B16A16_UNORM
    }
}
