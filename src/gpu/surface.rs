//! A window's VkSurfaceKHR, owned and destroyed here (before the instance).

use super::Instance;
use anyhow::{Context, Result};
use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};
use std::ffi::CStr;
use std::sync::Arc;

pub struct Surface {
    pub raw: vk::SurfaceKHR,
    pub loader: ash::khr::surface::Instance,
    /// Bits per channel the swapchain's format must show (the monitor's).
    pub bits: u32,
    _instance: Arc<Instance>,
}

/// Instance extensions a surface on this display needs.
pub fn required_extensions(display: RawDisplayHandle) -> Result<Vec<&'static CStr>> {
    let names = ash_window::enumerate_required_extensions(display)
        .context("no Vulkan surface support for this display")?;
    // SAFETY: ash-window returns pointers to static NUL-terminated names.
    Ok(names
        .iter()
        .map(|&p| unsafe { CStr::from_ptr(p) })
        .collect())
}

impl Surface {
    pub fn new(
        instance: &Arc<Instance>,
        display: RawDisplayHandle,
        window: RawWindowHandle,
    ) -> Result<Self> {
        let raw = unsafe {
            ash_window::create_surface(&instance.entry, &instance.raw, display, window, None)
        }
        .context("vkCreate*SurfaceKHR")?;
        Ok(Surface {
            raw,
            loader: ash::khr::surface::Instance::new(&instance.entry, &instance.raw),
            bits: 8,
            _instance: instance.clone(),
        })
    }
}

impl Surface {
    /// The formats this surface offers on `device`.
    pub fn formats(&self, device: &super::Device) -> Result<Vec<vk::SurfaceFormatKHR>> {
        unsafe {
            self.loader
                .get_physical_device_surface_formats(device.physical.raw, self.raw)
        }
        .context("vkGetPhysicalDeviceSurfaceFormatsKHR")
    }
}

impl Drop for Surface {
    fn drop(&mut self) {
        unsafe { self.loader.destroy_surface(self.raw, None) };
    }
}
