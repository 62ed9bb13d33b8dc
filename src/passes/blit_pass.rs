//! The copy of the display image into a swapchain image, as a pass like the
//! others: declared uses, recorded in the frame's own submission. Nearest
//! sampling when the window's size differs, so codes are never blended.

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
}

pub struct BlitPass {
    display: Arc<Image>,
    device: Arc<Device>,
}

impl BlitPass {
    pub fn new(device: &Arc<Device>, display: &Arc<Image>) -> Self {
        BlitPass {
            display: display.clone(),
            device: device.clone(),
        }
    }

    /// The blit, then `target` handed to the presentation engine.
    pub fn steps(&self, target: SwapTarget) -> Vec<Step<'_>> {
        vec![
            Step::new(
                Some("blit"),
                vec![
                    ImageUse::new(&self.display, Access::TransferRead),
                    ImageUse::external(target.image, Access::TransferWrite),
                ],
                move |cmd| self.record(cmd, target),
            ),
            Step::transition(vec![ImageUse::external(target.image, Access::Present)]),
        ]
    }

    fn record(&self, cmd: vk::CommandBuffer, target: SwapTarget) -> Result<()> {
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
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
                self.display.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                target.image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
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
    Step::new(
        None,
        vec![ImageUse::new(display, Access::TransferWrite)],
        move |cmd| {
            let black = vk::ClearColorValue {
                float32: [0.0, 0.0, 0.0, 1.0],
            };
            unsafe {
                device.raw.cmd_clear_color_image(
                    cmd,
                    display.raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &black,
                    &[display.full_range()],
                )
            };
            Ok(())
        },
    )
}
