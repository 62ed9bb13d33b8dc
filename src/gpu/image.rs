//! 2D array images (one layer per focal plane / view) with their views, and staging
//! upload/readback.

use std::sync::Arc;

use anyhow::{anyhow, bail, Context, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::buffer::Buffer;
use super::device::Device;

#[derive(Clone, Copy, Debug)]
pub struct ImageDesc {
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    pub format: vk::Format,
    pub usage: vk::ImageUsageFlags,
}

pub struct Image {
    pub raw: vk::Image,
    pub desc: ImageDesc,
    pub aspect: vk::ImageAspectFlags,
    /// `VK_IMAGE_VIEW_TYPE_2D_ARRAY` over all layers (what multiview and compute bind).
    pub array_view: vk::ImageView,
    /// One `2D` view per layer (for per-plane sampling or presenting).
    pub layer_views: Vec<vk::ImageView>,
    allocation: Option<Allocation>,
    device: Arc<Device>,
}

/// Bytes per texel of the formats this project uses; None for compressed/unknown ones.
pub fn texel_size(format: vk::Format) -> Option<u32> {
    use vk::Format as F;
    Some(match format {
        F::R8_UNORM | F::R8_UINT | F::S8_UINT => 1,
        F::R16_SFLOAT | F::R16_UNORM | F::R8G8_UNORM | F::D16_UNORM => 2,
        F::R8G8B8A8_UNORM
        | F::R8G8B8A8_SRGB
        | F::B8G8R8A8_UNORM
        | F::B8G8R8A8_SRGB
        | F::R32_SFLOAT
        | F::R32_UINT
        | F::D32_SFLOAT
        | F::R16G16_SFLOAT
        | F::A2B10G10R10_UNORM_PACK32
        | F::A2R10G10B10_UNORM_PACK32
        | F::B10G11R11_UFLOAT_PACK32 => 4,
        F::R16G16B16A16_SFLOAT | F::R16G16B16A16_UNORM | F::R32G32_SFLOAT => 8,
        F::R32G32B32A32_SFLOAT | F::R32G32B32A32_UINT => 16,
        _ => return None,
    })
}

fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D32_SFLOAT | vk::Format::D16_UNORM | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        vk::Format::D24_UNORM_S8_UINT | vk::Format::D32_SFLOAT_S8_UINT => {
            vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL
        }
        vk::Format::S8_UINT => vk::ImageAspectFlags::STENCIL,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

impl Image {
    pub fn new(device: &Arc<Device>, name: &str, desc: ImageDesc) -> Result<Self> {
        if desc.width == 0 || desc.height == 0 || desc.layers == 0 {
            bail!("image {name:?}: empty extent {desc:?}");
        }
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D {
                width: desc.width,
                height: desc.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(desc.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let raw = unsafe { device.raw.create_image(&info, None) }
            .with_context(|| format!("vkCreateImage({name}, {desc:?})"))?;
        let requirements = unsafe { device.raw.get_image_memory_requirements(raw) };
        let allocation = device.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                unsafe { device.raw.destroy_image(raw, None) };
                return Err(anyhow!(e).context(format!("allocating memory for image {name}")));
            }
        };
        // From here `image` owns everything created so far; its Drop cleans up on error.
        let mut image = Image {
            raw,
            desc,
            aspect: aspect_of(desc.format),
            array_view: vk::ImageView::null(),
            layer_views: Vec::new(),
            allocation: Some(allocation),
            device: device.clone(),
        };
        let alloc = image.allocation.as_ref().context("allocation")?;
        unsafe {
            device
                .raw
                .bind_image_memory(raw, alloc.memory(), alloc.offset())
        }
        .with_context(|| format!("vkBindImageMemory({name})"))?;
        device.set_name(raw, name);

        image.array_view = image.create_view(vk::ImageViewType::TYPE_2D_ARRAY, 0, desc.layers)?;
        device.set_name(image.array_view, &format!("{name} (array view)"));
        for layer in 0..desc.layers {
            let view = image.create_view(vk::ImageViewType::TYPE_2D, layer, 1)?;
            image.layer_views.push(view);
            device.set_name(view, &format!("{name} (layer {layer})"));
        }
        Ok(image)
    }

    fn create_view(
        &self,
        ty: vk::ImageViewType,
        first_layer: u32,
        count: u32,
    ) -> Result<vk::ImageView> {
        let info = vk::ImageViewCreateInfo::default()
            .image(self.raw)
            .view_type(ty)
            .format(self.desc.format)
            .subresource_range(self.layers_range(first_layer, count));
        unsafe { self.device.raw.create_image_view(&info, None) }.context("vkCreateImageView")
    }

    /// A 2D-array view of layers `first..first + count`, owned by the returned
    /// value, which keeps the image alive as long as it lives.
    pub fn range_view(self: &Arc<Self>, first: u32, count: u32) -> Result<ImageView> {
        let raw = self.create_view(vk::ImageViewType::TYPE_2D_ARRAY, first, count)?;
        self.device
            .set_name(raw, &format!("layers {first}..{}", first + count));
        Ok(ImageView {
            raw,
            image: self.clone(),
        })
    }

    pub fn extent(&self) -> vk::Extent2D {
        vk::Extent2D {
            width: self.desc.width,
            height: self.desc.height,
        }
    }

    /// A copy of every layer, whole, into an image of the same size (colour).
    pub fn whole_copy(&self) -> vk::ImageCopy {
        let all = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: self.desc.layers,
        };
        vk::ImageCopy {
            src_subresource: all,
            src_offset: vk::Offset3D::default(),
            dst_subresource: all,
            dst_offset: vk::Offset3D::default(),
            extent: vk::Extent3D {
                width: self.desc.width,
                height: self.desc.height,
                depth: 1,
            },
        }
    }

    pub fn layers_range(&self, first_layer: u32, count: u32) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange::default()
            .aspect_mask(self.aspect)
            .base_mip_level(0)
            .level_count(1)
            .base_array_layer(first_layer)
            .layer_count(count)
    }

    pub fn full_range(&self) -> vk::ImageSubresourceRange {
        self.layers_range(0, self.desc.layers)
    }

    fn layer_bytes(&self) -> Result<u64> {
        let texel = texel_size(self.desc.format)
            .with_context(|| format!("no texel size known for {:?}", self.desc.format))?;
        Ok(self.desc.width as u64 * self.desc.height as u64 * texel as u64)
    }

    fn copy_region(&self, first_layer: u32, count: u32) -> vk::BufferImageCopy {
        // Depth+stencil cannot be copied in one region; this copies depth only then.
        let aspect = if self.aspect.contains(vk::ImageAspectFlags::DEPTH) {
            vk::ImageAspectFlags::DEPTH
        } else {
            self.aspect
        };
        vk::BufferImageCopy::default()
            .image_subresource(
                vk::ImageSubresourceLayers::default()
                    .aspect_mask(aspect)
                    .mip_level(0)
                    .base_array_layer(first_layer)
                    .layer_count(count),
            )
            .image_extent(vk::Extent3D {
                width: self.desc.width,
                height: self.desc.height,
                depth: 1,
            })
    }

    /// A staging buffer holding `data`, every layer tightly packed, checked
    /// against the image's size and usage (src/gpu/image_transfer.rs copies it).
    pub(super) fn upload_staging(&self, data: &[u8]) -> Result<Buffer> {
        if !self.desc.usage.contains(vk::ImageUsageFlags::TRANSFER_DST) {
            bail!("image upload needs TRANSFER_DST usage");
        }
        let expected = self.layer_bytes()? * self.desc.layers as u64;
        if data.len() as u64 != expected {
            bail!(
                "image upload: {} bytes given, {expected} expected",
                data.len()
            );
        }
        Buffer::with_data(
            &self.device,
            "image upload staging",
            data,
            vk::BufferUsageFlags::TRANSFER_SRC,
        )
    }

    /// A host-readable buffer for layers `first..first + count`.
    pub(super) fn readback_staging(&self, first: u32, count: u32) -> Result<Buffer> {
        // Checked here: validation would catch it, but only when enabled.
        if !self.desc.usage.contains(vk::ImageUsageFlags::TRANSFER_SRC) {
            bail!("image readback needs TRANSFER_SRC usage");
        }
        if count == 0 || first + count > self.desc.layers {
            bail!("layers {first}..{} of {}", first + count, self.desc.layers);
        }
        Buffer::new(
            &self.device,
            "image readback staging",
            self.layer_bytes()? * count as u64,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )
    }

    /// Records the copy of `staging` into every layer, the image in `layout`.
    pub(super) fn record_copy_from(
        &self,
        cmd: vk::CommandBuffer,
        staging: &Buffer,
        layout: vk::ImageLayout,
    ) {
        let region = self.copy_region(0, self.desc.layers);
        unsafe {
            self.device
                .raw
                .cmd_copy_buffer_to_image(cmd, staging.raw, self.raw, layout, &[region])
        };
    }

    /// Records the copy of layers `first..first + count` into `staging`,
    /// the image in `layout`, made visible to the host.
    pub(super) fn record_copy_to(
        &self,
        cmd: vk::CommandBuffer,
        staging: &Buffer,
        (first, count): (u32, u32),
        layout: vk::ImageLayout,
    ) {
        let region = self.copy_region(first, count);
        unsafe {
            self.device
                .raw
                .cmd_copy_image_to_buffer(cmd, self.raw, layout, staging.raw, &[region])
        };
        super::barrier::host_read_barrier(&self.device, cmd);
    }

    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        unsafe {
            // Views first: they reference the image.
            for &view in &self.layer_views {
                self.device.raw.destroy_image_view(view, None);
            }
            if self.array_view != vk::ImageView::null() {
                self.device.raw.destroy_image_view(self.array_view, None);
            }
            self.device.raw.destroy_image(self.raw, None);
        }
        if let Some(allocation) = self.allocation.take() {
            let _ = self.device.allocator().free(allocation);
        }
    }
}

/// IEEE half to f32, for checking RGBA16F readbacks on the CPU.
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let mant = (h & 0x3ff) as f32;
    match exp {
        0 => sign * mant * 2f32.powi(-24),
        31 if mant == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        _ => sign * (1.0 + mant / 1024.0) * 2f32.powi(exp - 15),
    }
}

/// An extra view of an image, destroyed with this value; it holds the image,
/// so the image cannot go first.
pub struct ImageView {
    pub raw: vk::ImageView,
    image: Arc<Image>,
}

impl Drop for ImageView {
    fn drop(&mut self) {
        unsafe { self.image.device.raw.destroy_image_view(self.raw, None) };
    }
}
