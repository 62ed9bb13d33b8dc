//! The bandwidth bound the filter pass is measured against: a plain copy of
//! the same bytes it touches (each layer's rectangle of colour and depth).

use crate::gpu::{Access, Device, Image, ImageDesc};
use crate::render::layout::ViewLayout;
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

pub struct CopyPass {
    colour_dst: Image,
    depth_dst: Image,
    regions: Vec<(u32, [u32; 2])>,
    device: Arc<Device>,
}

impl CopyPass {
    pub fn new(
        device: &Arc<Device>,
        layout: &ViewLayout,
        colour: &Image,
        depth: &Image,
    ) -> Result<Self> {
        let dst = |name: &str, src: &Image| {
            Image::new(
                device,
                name,
                // SAMPLED only so that the image may have views; nothing samples it.
                ImageDesc {
                    usage: vk::ImageUsageFlags::TRANSFER_DST | vk::ImageUsageFlags::SAMPLED,
                    ..src.desc
                },
            )
        };
        let colour_dst = dst("copy colour target", colour)?;
        let depth_dst = dst("copy depth target", depth)?;
        device.submit_and_wait(|cmd| {
            colour_dst.barrier(cmd, Access::Undefined, Access::TransferWrite);
            depth_dst.barrier(cmd, Access::Undefined, Access::TransferWrite);
            Ok(())
        })?;
        let regions = layout
            .views
            .iter()
            .enumerate()
            .map(|(i, v)| (i as u32, v.layer_size))
            .collect();
        Ok(CopyPass {
            colour_dst,
            depth_dst,
            regions,
            device: device.clone(),
        })
    }

    /// Copies colour and depth; both sources must be in TransferRead.
    pub fn record(&self, cmd: vk::CommandBuffer, colour: &Image, depth: &Image) {
        for (src, dst) in [(colour, &self.colour_dst), (depth, &self.depth_dst)] {
            // Orders this copy after the previous frame's into the same target.
            dst.barrier(cmd, Access::TransferWrite, Access::TransferWrite);
            let aspect = if src.aspect.contains(vk::ImageAspectFlags::DEPTH) {
                vk::ImageAspectFlags::DEPTH
            } else {
                src.aspect
            };
            let regions: Vec<vk::ImageCopy> = self
                .regions
                .iter()
                .map(|&(layer, [w, h])| {
                    let sub = vk::ImageSubresourceLayers {
                        aspect_mask: aspect,
                        mip_level: 0,
                        base_array_layer: layer,
                        layer_count: 1,
                    };
                    vk::ImageCopy {
                        src_subresource: sub,
                        src_offset: vk::Offset3D::default(),
                        dst_subresource: sub,
                        dst_offset: vk::Offset3D::default(),
                        extent: vk::Extent3D {
                            width: w,
                            height: h,
                            depth: 1,
                        },
                    }
                })
                .collect();
            unsafe {
                self.device.raw.cmd_copy_image(
                    cmd,
                    src.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    dst.raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &regions,
                )
            };
        }
    }
}
