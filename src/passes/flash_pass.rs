//! The photodiode's patch (`--pattern flash:K`, src/display/flash.rs):
//! copied from a constant white or black buffer into a rectangle of the
//! display image after the present pass, so the blit shows it with the frame.

use crate::gpu::recorder::{ImageUse, Step};
use crate::gpu::{Access, Buffer, Device, Image};
use crate::passes::display_format::DisplayFormat;
use anyhow::{bail, Result};
use ash::vk;
use std::sync::Arc;

pub struct FlashPass {
    display: Arc<Image>,
    origin: [u32; 2],
    size: [u32; 2],
    /// Texels of the patch, white then black, in the display image's format.
    texels: Buffer,
    black_offset: u64,
    device: Arc<Device>,
}

impl FlashPass {
    pub fn new(
        device: &Arc<Device>,
        display: &Arc<Image>,
        format: DisplayFormat,
        origin: [u32; 2],
        size: [u32; 2],
    ) -> Result<Self> {
        let d = &display.desc;
        if size[0] == 0
            || size[1] == 0
            || origin[0] as u64 + size[0] as u64 > d.width as u64
            || origin[1] as u64 + size[1] as u64 > d.height as u64
        {
            bail!(
                "the flash patch {origin:?} + {size:?} is not on the {}x{} display",
                d.width,
                d.height
            );
        }
        // Opaque white and opaque black: every channel at its top code,
        // and colour 0 with alpha at its top code.
        let (white, black) = (format.texel([1.0; 4]), format.texel([0.0, 0.0, 0.0, 1.0]));
        let n = size[0] as usize * size[1] as usize;
        let mut data = white.repeat(n);
        data.extend(black.repeat(n));
        let texels = Buffer::with_data(
            device,
            "flash patch",
            &data,
            vk::BufferUsageFlags::TRANSFER_SRC,
        )?;
        Ok(FlashPass {
            display: display.clone(),
            origin,
            size,
            texels,
            black_offset: (white.len() * n) as u64,
            device: device.clone(),
        })
    }

    /// The patch, white or black, written over the display image.
    pub fn steps(&self, white: bool) -> Vec<Step<'_>> {
        let dst = ImageUse::new(&self.display, Access::TransferWrite);
        vec![Step::new(None, vec![dst], move |cmd| {
            let region = vk::BufferImageCopy {
                buffer_offset: if white { 0 } else { self.black_offset },
                buffer_row_length: 0,
                buffer_image_height: 0,
                image_subresource: vk::ImageSubresourceLayers {
                    aspect_mask: vk::ImageAspectFlags::COLOR,
                    mip_level: 0,
                    base_array_layer: 0,
                    layer_count: 1,
                },
                image_offset: vk::Offset3D {
                    x: self.origin[0] as i32,
                    y: self.origin[1] as i32,
                    z: 0,
                },
                image_extent: vk::Extent3D {
                    width: self.size[0],
                    height: self.size[1],
                    depth: 1,
                },
            };
            unsafe {
                self.device.raw.cmd_copy_buffer_to_image(
                    cmd,
                    self.texels.raw,
                    dst.image,
                    dst.layout(),
                    &[region],
                )
            };
            Ok(())
        })]
    }
}
