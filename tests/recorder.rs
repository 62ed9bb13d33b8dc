//! The frame recorder and frames in flight, on lavapipe with core and
//! synchronization validation on: barriers follow from what steps declare,
//! a wrong declaration is caught, and frames recorded ahead of the GPU give
//! the images a frame rendered alone gives.

#[path = "common/mod.rs"]
mod common;

use ash::vk;
use dioptra::calibration::Calibration;
use dioptra::gpu::context::{ContextOptions, GpuContext};
use dioptra::gpu::recorder::{ImageUse, Recorder, Step};
use dioptra::gpu::{Access, Image, ImageDesc};
use dioptra::render::renderer::{FrameWork, RenderOptions, Renderer};
use dioptra::scene::load_scene;
use std::sync::Arc;

fn image(device: &Arc<dioptra::gpu::Device>, name: &str) -> Image {
    Image::new(
        device,
        name,
        ImageDesc {
            width: 16,
            height: 8,
            layers: 1,
            format: vk::Format::R32G32B32A32_SFLOAT,
            // SAMPLED only so that the image may have views.
            usage: vk::ImageUsageFlags::TRANSFER_SRC
                | vk::ImageUsageFlags::TRANSFER_DST
                | vk::ImageUsageFlags::SAMPLED,
        },
    )
    .unwrap()
}

fn clear(device: &dioptra::gpu::Device, cmd: vk::CommandBuffer, img: &Image, v: f32) {
    unsafe {
        device.raw.cmd_clear_color_image(
            cmd,
            img.raw,
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            &vk::ClearColorValue { float32: [v; 4] },
            &[img.full_range()],
        )
    };
}

fn copy(device: &dioptra::gpu::Device, cmd: vk::CommandBuffer, src: &Image, dst: &Image) {
    let sub = vk::ImageSubresourceLayers {
        aspect_mask: vk::ImageAspectFlags::COLOR,
        mip_level: 0,
        base_array_layer: 0,
        layer_count: 1,
    };
    let region = vk::ImageCopy {
        src_subresource: sub,
        src_offset: vk::Offset3D::default(),
        dst_subresource: sub,
        dst_offset: vk::Offset3D::default(),
        extent: vk::Extent3D {
            width: 16,
            height: 8,
            depth: 1,
        },
    };
    unsafe {
        device.raw.cmd_copy_image(
            cmd,
            src.raw,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            dst.raw,
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            &[region],
        )
    };
}

/// Clear A, copy A to B twice: one barrier for A's first write, one each for
/// A's change to a read and B's first write, none for A read again, one for
/// B written again (write after write). The copy arrives, hazard-free.
#[test]
fn barriers_follow_declarations() -> anyhow::Result<()> {
    let (counter, device) = common::setup(true)?;
    let (a, b) = (image(&device, "a"), image(&device, "b"));
    let mut rec = Recorder::new(&device);
    let d = &device;
    device.submit_and_wait(|cmd| {
        let copy_step = || {
            Step::new(
                None,
                vec![
                    ImageUse::new(&a, Access::TransferRead),
                    ImageUse::new(&b, Access::TransferWrite),
                ],
                |cmd| {
                    copy(d, cmd, &a, &b);
                    Ok(())
                },
            )
        };
        rec.record(
            cmd,
            None,
            vec![
                Step::new(
                    None,
                    vec![ImageUse::new(&a, Access::TransferWrite)],
                    |cmd| {
                        clear(d, cmd, &a, 0.375);
                        Ok(())
                    },
                ),
                copy_step(),
                copy_step(),
            ],
        )
    })?;
    assert_eq!(rec.barriers, 4);
    assert_eq!(rec.state(&a), Access::TransferRead);
    assert_eq!(rec.state(&b), Access::TransferWrite);
    let texels = dioptra::gpu::buffer::f32s_from_bytes(&rec.readback(&b)?);
    assert!(texels.iter().all(|&v| v == 0.375), "{:?}", &texels[..4]);
    drop((a, b, rec, device));
    common::assert_no_validation_errors(&counter);
    Ok(())
}

/// A step that declares a read but clears the image: the layout the
/// recorder put it in is not the one the clear names, and validation says so.
#[test]
fn a_wrong_declaration_is_caught_by_validation() -> anyhow::Result<()> {
    let (counter, device) = common::setup(false)?;
    let a = image(&device, "a");
    let mut rec = Recorder::new(&device);
    let d = &device;
    device.submit_and_wait(|cmd| {
        rec.record(
            cmd,
            None,
            vec![Step::new(
                None,
                vec![ImageUse::new(&a, Access::TransferRead)],
                |cmd| {
                    clear(d, cmd, &a, 1.0);
                    Ok(())
                },
            )],
        )
    })?;
    drop((a, rec, device));
    let messages = counter.last_messages();
    assert!(
        counter.errors() >= 1 && messages.iter().any(|m| m.to_lowercase().contains("layout")),
        "validation missed the wrong layout: {messages:?}"
    );
    Ok(())
}

/// An animated scene recorded two frames ahead (slots 0 and 1 in flight at
/// once, each with its own object buffer) ends with the display image of
/// the same last frame rendered alone, and with no validation message,
/// synchronization included.
#[test]
fn frames_in_flight_give_the_images_of_frames_alone() -> anyhow::Result<()> {
    let cal = Calibration::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/tiny.toml"
    )))?;
    let scene = load_scene("builtin:spin")?;
    let mut opts = ContextOptions::validating();
    opts.sync_validation = true;
    let ctx = GpuContext::new(&opts)?;
    let times = [0.25, 0.5, 0.75, 1.0, 1.25];
    let ahead = {
        let mut r = Renderer::new(
            &ctx.device,
            &cal,
            &scene,
            RenderOptions {
                frames_in_flight: 2,
                ..RenderOptions::default()
            },
        )?;
        let mut finished = 0;
        for &t in &times {
            let f = r.begin()?;
            finished += f.finished.is_some() as usize;
            let work = FrameWork {
                only_plane: None,
                time_s: Some(t),
                ..FrameWork::default()
            };
            r.submit(&f, Some(work), None)?;
        }
        // Every frame but the last two was waited for by a later one.
        assert_eq!(finished, times.len() - 2);
        r.wait_idle()?;
        r.read_display()?
    };
    let alone = {
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default())?;
        r.frame_for(None, Some(1.25))?;
        r.read_display()?
    };
    let at_zero = {
        let mut r = Renderer::new(&ctx.device, &cal, &scene, RenderOptions::default())?;
        r.frame_for(None, Some(0.0))?;
        r.read_display()?
    };
    assert_eq!(ahead, alone);
    // The scene really moved: the comparison could fail.
    assert_ne!(alone, at_zero);
    ctx.check_validation()?;
    Ok(())
}
