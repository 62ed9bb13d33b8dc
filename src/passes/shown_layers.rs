//! Precomputed layers shown as they are (a render-shaped folder,
//! src/render/layers_dir.rs): uploaded once into an image of their own,
//! and copied whole into the frame's layers in place of the scene and the
//! depth filter (they were filtered, or decomposed, when they were made),
//! so the present pass maps them like any frame's.

use crate::gpu::recorder::{ImageUse, Recorder, Step};
use crate::gpu::{Access, Device, Image, ImageDesc};
use anyhow::Result;
use ash::vk;
use std::sync::Arc;

pub struct ShownLayers {
    layers: Image,
    /// The frame's layers, which the present pass reads.
    colour: Arc<Image>,
    device: Arc<Device>,
}

impl ShownLayers {
    /// `texels`: every layer, tightly packed, in `colour`'s format.
    pub fn new(
        device: &Arc<Device>,
        recorder: &mut Recorder,
        colour: &Arc<Image>,
        texels: &[u8],
    ) -> Result<Self> {
        let layers = Image::new(
            device,
            "shown layers",
            ImageDesc {
                // SAMPLED only so that the image may have views.
                usage: vk::ImageUsageFlags::TRANSFER_DST
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::SAMPLED,
                ..colour.desc
            },
        )?;
        recorder.upload(&layers, texels, Access::TransferRead)?;
        Ok(ShownLayers {
            layers,
            colour: colour.clone(),
            device: device.clone(),
        })
    }

    /// The layers copied into the frame's.
    pub fn steps(&self) -> Vec<Step<'_>> {
        let src = ImageUse::new(&self.layers, Access::TransferRead);
        let dst = ImageUse::new(&self.colour, Access::TransferWrite);
        vec![Step::new(Some("scene"), vec![src, dst], move |cmd| {
            let region = self.layers.whole_copy();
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
            Ok(())
        })]
    }
}
