//! The copy of the display image into a swapchain image, as a pass like the
//! others: declared uses, recorded in the frame's own submission. A plain
//! copy where the swapchain image has the display image's size and format
//! (no conversion at all, and no blit support needed: lavapipe cannot blit
//! A2R10G10B10); else a blit, nearest sampling, so codes are never blended.

use crate::gpu::recorder::{ImageUse, Step};
use crate::gpu::{Access, Device, Image};
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

/// Where a frame goes on screen: an acquired swapchain image.
#[derive(Clone, Copy, Debug)]
pub struct SwapTarget {
    pub image: vk::Image,
    pub extent: vk::Extent2D,
    pub format: vk::Format,
}

pub struct BlitPass {
    display: Arc<Image>,
    /// The device blits from the display image's format.
    blit_src: bool,
    device: Arc<Device>,
}

impl BlitPass {
    pub fn new(device: &Arc<Device>, display: &Arc<Image>) -> Self {
        let features = device.format_features(display.desc.format);
        BlitPass {
            display: display.clone(),
            blit_src: features.contains(vk::FormatFeatureFlags::BLIT_SRC),
            device: device.clone(),
        }
    }

    /// The blit, then `target` handed to the presentation engine.
    pub fn steps(&self, target: SwapTarget) -> Vec<Step<'_>> {
        let src = ImageUse::new(&self.display, Access::TransferRead);
        let dst = ImageUse::external(target.image, Access::TransferWrite);
        vec![
            Step::new(Some("blit"), vec![src, dst], move |cmd| {
                self.record(cmd, target, [src, dst])
            }),
            Step::transition(vec![ImageUse::external(target.image, Access::Present)]),
        ]
    }

    fn record(
        &self,
        cmd: vk::CommandBuffer,
        target: SwapTarget,
        [src, dst]: [ImageUse; 2],
    ) -> Result<()> {
        let d = &self.display.desc;
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
        if target.format == d.format && target.extent == self.display.extent() {
            let region = self.display.whole_copy();
            unsafe {
                self.device.raw.cmd_copy_image(
                    cmd,
                    src.image,
                    src.layout(),
                    dst.image,
                    dst.layout(),
                    &[region],
                )
            };
            return Ok(());
        }
        if !self.blit_src {
            anyhow::bail!(
                "the window is {}x{} ({:?}), the display image {}x{} ({:?}): showing it needs a blit, \
                 which {} cannot do from {:?}; size the window to the monitor",
                target.extent.width,
                target.extent.height,
                target.format,
                d.width,
                d.height,
                d.format,
                self.device.info().name,
                d.format
            );
        }
        let corner = |w: u32, h: u32| vk::Offset3D {
            x: w as i32,
            y: h as i32,
            z: 1,
        };
        let region = vk::ImageBlit {
            src_subresource: layers,
            src_offsets: [
                vk::Offset3D::default(),
                corner(self.display.desc.width, self.display.desc.height),
            ],
            dst_subresource: layers,
            dst_offsets: [
                vk::Offset3D::default(),
                corner(target.extent.width, target.extent.height),
            ],
        };
        unsafe {
            self.device.raw.cmd_blit_image(
                cmd,
                src.image,
                src.layout(),
                dst.image,
                dst.layout(),
                &[region],
                vk::Filter::NEAREST,
            )
        };
        Ok(())
    }
}

/// Monitor pixels outside every tile stay black: the display image is
/// cleared once, before its first frame, and never written there again.
pub fn clear_display_step<'a>(device: &'a Device, display: &'a Image) -> Step<'a> {
    let dst = ImageUse::new(display, Access::TransferWrite);
    Step::new(None, vec![dst], move |cmd| {
        let black = vk::ClearColorValue {
            float32: [0.0, 0.0, 0.0, 1.0],
        };
        unsafe {
            device.raw.cmd_clear_color_image(
                cmd,
                dst.image,
                dst.layout(),
                &black,
                &[display.full_range()],
            )
        };
        Ok(())
    })
}
