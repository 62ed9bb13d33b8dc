//! The swapchain: FIFO presentation of a UNORM image (codes pass through
//! untouched), recreated on resize, out-of-date or suboptimal.

use super::surface::Surface;
use super::Device;
use anyhow::{bail, Context, Result};
use ash::vk;
use std::sync::Arc;

pub struct Swapchain {
    pub raw: vk::SwapchainKHR,
    pub loader: ash::khr::swapchain::Device,
    pub images: Vec<vk::Image>,
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    pub present_mode: vk::PresentModeKHR,
    /// Signalled by the frame that copies into image i, waited on by its present.
    rendered: Vec<vk::Semaphore>,
    device: Arc<Device>,
}

pub enum Acquired {
    Image { index: u32, suboptimal: bool },
    OutOfDate,
}

impl Swapchain {
    /// `size`: the window's size in pixels (non-zero).
    pub fn new(
        device: &Arc<Device>,
        surface: &Surface,
        size: [u32; 2],
        old: Option<&Swapchain>,
    ) -> Result<Self> {
        let pd = device.physical.raw;
        let supported = unsafe {
            surface.loader.get_physical_device_surface_support(
                pd,
                device.queue_family_index,
                surface.raw,
            )
        }
        .context("vkGetPhysicalDeviceSurfaceSupportKHR")?;
        if !supported {
            bail!("the device's queue cannot present to this window");
        }
        let caps = unsafe {
            surface
                .loader
                .get_physical_device_surface_capabilities(pd, surface.raw)
        }
        .context("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?;
        let formats = unsafe {
            surface
                .loader
                .get_physical_device_surface_formats(pd, surface.raw)
        }
        .context("vkGetPhysicalDeviceSurfaceFormatsKHR")?;
        let modes = unsafe {
            surface
                .loader
                .get_physical_device_surface_present_modes(pd, surface.raw)
        }
        .context("vkGetPhysicalDeviceSurfacePresentModesKHR")?;
        // UNORM, never SRGB, as deep as the monitor (`dioptra run` has
        // refused shallower surfaces unless told --allow-lower-depth).
        let format = super::surface_format::choose(&formats, surface.bits, true)?.format;
        if !modes.contains(&vk::PresentModeKHR::FIFO) {
            bail!("the surface offers no FIFO present mode");
        }
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: size[0].clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: size[1].clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            bail!("the window has zero size");
        }
        // Two images: acquiring the next one then waits until the last present
        // was shown, which is the cadence the pacer reads.
        let mut count = caps.min_image_count.max(2);
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            bail!("swapchain images cannot be transfer destinations here");
        }
        let loader = ash::khr::swapchain::Device::new(&device.instance.raw, &device.raw);
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(surface.raw)
            .min_image_count(count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true)
            .old_swapchain(old.map_or(vk::SwapchainKHR::null(), |o| o.raw));
        let raw =
            unsafe { loader.create_swapchain(&info, None) }.context("vkCreateSwapchainKHR")?;
        device.set_name(raw, "swapchain");
        let images =
            unsafe { loader.get_swapchain_images(raw) }.context("vkGetSwapchainImagesKHR")?;
        let semaphore = || unsafe {
            device
                .raw
                .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
        };
        let mut rendered = Vec::new();
        for _ in 0..images.len() {
            rendered.push(semaphore().context("vkCreateSemaphore")?);
        }
        Ok(Swapchain {
            raw,
            loader,
            images,
            format: format.format,
            extent,
            present_mode: vk::PresentModeKHR::FIFO,
            rendered,
            device: device.clone(),
        })
    }

    /// Acquires the next image, signalling `signal` (the frame slot's own
    /// semaphore, free again once that slot's fence has signalled).
    pub fn acquire(&mut self, signal: vk::Semaphore) -> Result<Acquired> {
        match unsafe {
            self.loader
                .acquire_next_image(self.raw, u64::MAX, signal, vk::Fence::null())
        } {
            Ok((index, suboptimal)) => Ok(Acquired::Image { index, suboptimal }),
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(Acquired::OutOfDate),
            Err(vk::Result::ERROR_SURFACE_LOST_KHR) => Err(surface_lost("vkAcquireNextImageKHR")),
            Err(e) => Err(e).context("vkAcquireNextImageKHR"),
        }
    }

    /// The semaphore the copy into image `index` signals.
    pub fn rendered_semaphore(&self, index: u32) -> vk::Semaphore {
        self.rendered[index as usize]
    }

    /// Queues image `index`; Ok(false) when the swapchain must be recreated.
    pub fn present(&self, index: u32) -> Result<bool> {
        let waits = [self.rendered[index as usize]];
        let swapchains = [self.raw];
        let indices = [index];
        let info = vk::PresentInfoKHR::default()
            .wait_semaphores(&waits)
            .swapchains(&swapchains)
            .image_indices(&indices);
        let queue = self.device.queue();
        match unsafe { self.loader.queue_present(*queue, &info) } {
            Ok(false) => Ok(true),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(false),
            Err(vk::Result::ERROR_SURFACE_LOST_KHR) => Err(surface_lost("vkQueuePresentKHR")),
            Err(e) => Err(e).context("vkQueuePresentKHR"),
        }
    }
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        unsafe {
            let _ = self.device.wait_idle();
            for s in &self.rendered {
                self.device.raw.destroy_semaphore(*s, None);
            }
            self.loader.destroy_swapchain(self.raw, None);
        }
    }
}

/// The window's surface is gone (its compositor died, or the window was
/// destroyed): nothing to recreate, the run ends.
fn surface_lost(call: &str) -> anyhow::Error {
    anyhow::anyhow!("lost the window's surface ({call}: VK_ERROR_SURFACE_LOST_KHR)")
}
