//! Shared test scenarios: each runs the real pipeline on the Vulkan device (lavapipe here).
#![allow(dead_code)] // not every test binary uses every scenario

use std::sync::Arc;

use anyhow::{ensure, Context, Result};
use ash::vk;
use dioptra::gpu::bound_set::{bind, BoundImage, BoundSets, Resource};
use dioptra::gpu::buffer::{as_bytes, f32s_from_bytes};
use dioptra::gpu::image::f16_to_f32;
use dioptra::gpu::pipeline::set_viewport_scissor;
use dioptra::gpu::recorder::{ImageUse, Recorder, Step};
use dioptra::gpu::{
    Access, Buffer, Device, GraphicsDesc, Image, ImageDesc, Instance, InstanceConfig, Pipeline,
    PipelineLayout, Profiler, ShaderModule, ValidationCounter,
};
use glam::{Mat4, Vec3, Vec4};

pub fn setup(sync_validation: bool) -> Result<(Arc<ValidationCounter>, Arc<Device>)> {
    let instance = Instance::new(&InstanceConfig {
        app_name: "dioptra test".into(),
        enable_validation: true,
        sync_validation,
        surface_extensions: Vec::new(),
    })?;
    let counter = instance.validation();
    let device = Device::create_default(&instance, None)?;
    Ok((counter, device))
}

/// Call after every GPU object (and the device and instance) has been dropped, so
/// leak reports at vkDestroyDevice are counted too.
pub fn assert_no_validation_errors(counter: &ValidationCounter) {
    let messages = counter.last_messages();
    assert_eq!(
        counter.errors(),
        0,
        "validation errors:\n{}",
        messages.join("\n")
    );
    if counter.warnings() > 0 {
        eprintln!("validation warnings:\n{}", messages.join("\n"));
    }
}

pub const VIEWS: u32 = 6;
pub const MV_WIDTH: u32 = 96;
pub const MV_HEIGHT: u32 = 64;
pub const CLEAR: [f32; 4] = [0.5, 0.25, 0.75, 1.0];

fn view_color(i: u32) -> [f32; 4] {
    // Multiples of 1/8: exact in half floats.
    [
        i as f32 / 8.0,
        1.0 - i as f32 / 8.0,
        0.25 * (i % 4) as f32,
        1.0,
    ]
}

fn view_offset(i: u32) -> Vec3 {
    let x = [-0.6, 0.0, 0.6][(i % 3) as usize];
    let y = [-0.5, 0.5][(i / 3) as usize];
    Vec3::new(x, y, 0.1 * (i + 1) as f32)
}

fn view_matrix(i: u32) -> Mat4 {
    Mat4::from_translation(view_offset(i)) * Mat4::from_scale(Vec3::new(0.25, 0.25, 1.0))
}

/// Pixel at the centroid of view `i`'s triangle.
fn view_centroid_pixel(i: u32) -> (u32, u32) {
    let m = view_matrix(i);
    let verts = [(-1.0, 1.0), (1.0, 1.0), (0.0, -1.0)];
    let mut c = Vec4::ZERO;
    for (x, y) in verts {
        c += m * Vec4::new(x, y, 0.0, 1.0);
    }
    c /= 3.0;
    let px = (c.x + 1.0) * 0.5 * MV_WIDTH as f32;
    let py = (c.y + 1.0) * 0.5 * MV_HEIGHT as f32;
    (px as u32, py as u32)
}

/// One multiview pass (viewMask 0b111111) into a 6-layer RGBA16F + D32 array; checks
/// every layer's colour and depth on the CPU.
pub fn run_multiview(device: &Arc<Device>) -> Result<()> {
    let color = Image::new(
        device,
        "multiview color",
        ImageDesc {
            width: MV_WIDTH,
            height: MV_HEIGHT,
            layers: VIEWS,
            format: vk::Format::R16G16B16A16_SFLOAT,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
        },
    )?;
    let depth = Image::new(
        device,
        "multiview depth",
        ImageDesc {
            width: MV_WIDTH,
            height: MV_HEIGHT,
            layers: VIEWS,
            format: vk::Format::D32_SFLOAT,
            usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                | vk::ImageUsageFlags::TRANSFER_SRC,
        },
    )?;

    // std140: mat4 view_proj[6]; vec4 color[6];
    let mut ubo: Vec<f32> = Vec::new();
    for i in 0..VIEWS {
        ubo.extend_from_slice(&view_matrix(i).to_cols_array());
    }
    for i in 0..VIEWS {
        ubo.extend_from_slice(&view_color(i));
    }
    let views = Buffer::with_data(
        device,
        "per-view matrices",
        as_bytes(&ubo),
        vk::BufferUsageFlags::UNIFORM_BUFFER,
    )?;

    let vs = ShaderModule::from_registry(device, "multiview_triangle.vert")?;
    let fs = ShaderModule::from_registry(device, "multiview_triangle.frag")?;
    let bound = BoundSets::one(
        device,
        "multiview",
        0,
        &[&vs, &fs],
        vec![bind(0, Resource::Buffer(&views))],
    )?;
    let layout = PipelineLayout::new(device, "multiview layout", &[bound.layout()], &[])?;
    let pipeline = Pipeline::graphics(
        device,
        "multiview triangle",
        &layout,
        &GraphicsDesc {
            vertex: &vs,
            fragment: &fs,
            color_formats: &[color.desc.format],
            depth_format: Some(depth.desc.format),
            view_mask: (1 << VIEWS) - 1,
            depth_compare: vk::CompareOp::LESS,
            cull_mode: vk::CullModeFlags::NONE,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
        },
    )?;
    let mut profiler = Profiler::new(device, 4)?;

    let mut rec = Recorder::new(device);
    let color_use = ImageUse::new(&color, Access::ColorAttachmentWrite);
    let depth_use = ImageUse::new(&depth, Access::DepthAttachmentWrite);
    device.submit_and_wait(|cmd| {
        profiler.begin_frame(cmd);
        // Timestamps outside the render pass: inside, each takes one query per view.
        profiler.begin(cmd, "multiview")?;
        rec.record(
            cmd,
            None,
            vec![Step::transition(vec![color_use, depth_use])],
        )?;
        let color_att = [vk::RenderingAttachmentInfo::default()
            .image_view(color.array_view)
            .image_layout(color_use.layout())
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                color: vk::ClearColorValue { float32: CLEAR },
            })];
        let depth_att = vk::RenderingAttachmentInfo::default()
            .image_view(depth.array_view)
            .image_layout(depth_use.layout())
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            });
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent: color.extent(),
            })
            .layer_count(1) // ignored with a view mask
            .view_mask((1 << VIEWS) - 1)
            .color_attachments(&color_att)
            .depth_attachment(&depth_att);
        unsafe {
            device.raw.cmd_begin_rendering(cmd, &info);
            device
                .raw
                .cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline.raw);
            device.raw.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                layout.raw,
                0,
                &[bound.set(0)],
                &[],
            );
            set_viewport_scissor(device, cmd, color.extent());
            device.raw.cmd_draw(cmd, 3, 1, 0, 0);
            device.raw.cmd_end_rendering(cmd);
        }
        profiler.end(cmd)?;
        Ok(())
    })?;
    let timings = profiler.results()?;
    eprintln!("multiview pass: {:.3} ms", timings[0].ms);
    ensure!(timings[0].ms > 0.0, "timestamp delta should be positive");

    let colors = rec.readback(&color)?;
    let depths = f32s_from_bytes(&rec.readback(&depth)?);
    let texel = |layer: u32, (x, y): (u32, u32)| -> [f32; 4] {
        let idx = ((layer * MV_HEIGHT + y) * MV_WIDTH + x) as usize * 8;
        let mut out = [0.0; 4];
        for (c, o) in out.iter_mut().enumerate() {
            let b = &colors[idx + 2 * c..idx + 2 * c + 2];
            *o = f16_to_f32(u16::from_le_bytes([b[0], b[1]]));
        }
        out
    };
    let depth_at =
        |layer: u32, (x, y): (u32, u32)| depths[((layer * MV_HEIGHT + y) * MV_WIDTH + x) as usize];

    for layer in 0..VIEWS {
        let inside = view_centroid_pixel(layer);
        let got = texel(layer, inside);
        ensure!(
            got == view_color(layer),
            "layer {layer} pixel {inside:?}: {got:?}, expected {:?}",
            view_color(layer)
        );
        let z = depth_at(layer, inside);
        let want_z = view_offset(layer).z;
        ensure!(
            (z - want_z).abs() < 1e-6,
            "layer {layer} depth {z}, expected {want_z}"
        );
        for outside in [(0, 0), view_centroid_pixel((layer + 1) % VIEWS)] {
            let got = texel(layer, outside);
            ensure!(
                got == CLEAR,
                "layer {layer} pixel {outside:?}: {got:?}, expected clear {CLEAR:?}"
            );
            ensure!(
                depth_at(layer, outside) == 1.0,
                "layer {layer} depth at {outside:?} not cleared"
            );
        }
    }
    Ok(())
}

pub const CS_WIDTH: u32 = 40; // not a multiple of 8: exercises the bounds check
pub const CS_HEIGHT: u32 = 20;
pub const CS_LAYERS: u32 = 3;

fn input_texel(x: u32, y: u32, l: u32) -> [f32; 4] {
    let base = x as f32 * 0.5 + y as f32 * 0.25 + l as f32 * 100.0;
    [base, base + 0.125, -base, 1.0 + l as f32]
}

/// Mirrors remap_texel() in shaders/common.glsl with layer reversal.
fn expected_texel(x: u32, y: u32, l: u32) -> [f32; 4] {
    let c = input_texel(x, y, CS_LAYERS - 1 - l);
    let bgra = [c[2], c[1], c[0], c[3]];
    bgra.map(|v| v * 2.0 + l as f32)
}

/// A compute pass (local_size 8x8) that imageLoads one array image and imageStores another.
pub fn run_compute(device: &Arc<Device>) -> Result<()> {
    let desc = |usage| ImageDesc {
        width: CS_WIDTH,
        height: CS_HEIGHT,
        layers: CS_LAYERS,
        format: vk::Format::R32G32B32A32_SFLOAT,
        usage,
    };
    let src = Arc::new(Image::new(
        device,
        "compute src",
        desc(
            vk::ImageUsageFlags::STORAGE
                | vk::ImageUsageFlags::TRANSFER_DST
                | vk::ImageUsageFlags::TRANSFER_SRC,
        ),
    )?);
    let dst = Arc::new(Image::new(
        device,
        "compute dst",
        desc(vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC),
    )?);
    let mut input = Vec::new();
    for l in 0..CS_LAYERS {
        for y in 0..CS_HEIGHT {
            for x in 0..CS_WIDTH {
                input.extend_from_slice(&input_texel(x, y, l));
            }
        }
    }
    let mut rec = Recorder::new(device);
    rec.upload(&src, as_bytes(&input), Access::ComputeShaderRead)?;
    let cs = ShaderModule::from_registry(device, "layer_remap.comp")?;
    let bound = BoundSets::one(
        device,
        "remap",
        0,
        &[&cs],
        vec![
            bind(
                0,
                Resource::StorageImage(BoundImage::array(&src, Access::ComputeShaderRead)),
            ),
            bind(
                1,
                Resource::StorageImage(BoundImage::array(&dst, Access::ComputeShaderWrite)),
            ),
        ],
    )?;
    let layout = PipelineLayout::new(device, "remap layout", &[bound.layout()], &[])?;
    let pipeline = Pipeline::compute(device, "layer remap", &layout, &cs)?;
    let mut profiler = Profiler::new(device, 2)?;

    device.submit_and_wait(|cmd| {
        profiler.begin_frame(cmd);
        rec.record(cmd, None, vec![Step::transition(bound.uses(0))])?;
        profiler.begin(cmd, "layer remap")?;
        unsafe {
            device
                .raw
                .cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline.raw);
            device.raw.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                layout.raw,
                0,
                &[bound.set(0)],
                &[],
            );
            device
                .raw
                .cmd_dispatch(cmd, CS_WIDTH.div_ceil(8), CS_HEIGHT.div_ceil(8), CS_LAYERS);
        }
        profiler.end(cmd)?;
        Ok(())
    })?;
    let timings = profiler.results()?;
    eprintln!("compute pass: {:.3} ms", timings[0].ms);
    ensure!(
        timings[0].ms > 0.0 && timings[0].ms < 10_000.0,
        "odd timing {timings:?}"
    );

    let out = f32s_from_bytes(&rec.readback(&dst)?);
    ensure!(out.len() == (CS_WIDTH * CS_HEIGHT * CS_LAYERS * 4) as usize);
    for l in 0..CS_LAYERS {
        for y in 0..CS_HEIGHT {
            for x in 0..CS_WIDTH {
                let i = (((l * CS_HEIGHT + y) * CS_WIDTH + x) * 4) as usize;
                let want = expected_texel(x, y, l);
                ensure!(
                    out[i..i + 4] == want,
                    "texel ({x},{y},{l}): {:?}, expected {want:?}",
                    &out[i..i + 4]
                );
            }
        }
    }

    // Single-layer readback of the source goes through the same staging path.
    let layer1 = f32s_from_bytes(&rec.readback_layer(&src, 1)?);
    ensure!(
        layer1[..4] == input_texel(0, 0, 1),
        "layer readback mismatch"
    );
    Ok(())
}

/// Device-local buffer -> staging upload -> staging readback.
pub fn run_buffer_roundtrip(device: &Arc<Device>) -> Result<()> {
    let data: Vec<u32> = (0..1000u32)
        .map(|i| i.wrapping_mul(2_654_435_761))
        .collect();
    let buffer = Buffer::device_local_with_data(
        device,
        "roundtrip",
        as_bytes(&data),
        vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_SRC,
    )?;
    let back = buffer.readback().context("readback")?;
    ensure!(back == as_bytes(&data), "buffer roundtrip mismatch");
    Ok(())
}
