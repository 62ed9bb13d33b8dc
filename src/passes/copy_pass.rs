//! The bandwidth bound the filter pass is measured against: a plain copy of
//! the same bytes it touches (each layer's rectangle of colour and depth).

use crate::frame_plan::ViewLayout;
use crate::gpu::recorder::{ImageUse, Step};
use crate::gpu::{Access, Device, Image, ImageDesc};
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

pub struct CopyPass {
    colour: Arc<Image>,
    depth: Arc<Image>,
    colour_dst: Image,
    depth_dst: Image,
    regions: Vec<(u32, [u32; 2])>,
    device: Arc<Device>,
}

impl CopyPass {
    pub fn new(
        device: &Arc<Device>,
        layout: &ViewLayout,
        colour: &Arc<Image>,
        depth: &Arc<Image>,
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
        let regions = layout
            .views
            .iter()
            .enumerate()
            .map(|(i, v)| (i as u32, v.layer_size))
            .collect();
        Ok(CopyPass {
            colour: colour.clone(),
            depth: depth.clone(),
            colour_dst,
            depth_dst,
            regions,
            device: device.clone(),
        })
    }

    /// One step: colour and depth copied into the pass's own targets.
    pub fn steps(&self) -> Vec<Step<'_>> {
        let pairs = [
            (&*self.colour, &self.colour_dst),
            (&*self.depth, &self.depth_dst),
        ]
        .map(|(src, dst)| {
            (
                src,
                ImageUse::new(src, Access::TransferRead),
                ImageUse::new(dst, Access::TransferWrite),
            )
        });
        let uses = pairs.iter().flat_map(|&(_, s, d)| [s, d]).collect();
        vec![Step::new(Some("copy"), uses, move |cmd| {
            self.record(cmd, pairs);
            Ok(())
        })]
    }

    fn record(&self, cmd: vk::CommandBuffer, pairs: [(&Image, ImageUse, ImageUse); 2]) {
        for (src, src_use, dst_use) in pairs {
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
                    src_use.image,
                    src_use.layout(),
                    dst_use.image,
                    dst_use.layout(),
                    &regions,
                )
            };
        }
    }
}
