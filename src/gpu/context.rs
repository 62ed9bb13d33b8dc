//! An instance and device with the project's validation policy: the Khronos
//! validation layer on in debug builds and tests, errors counted.

use super::{Device, Instance, InstanceConfig, ValidationCounter};
use anyhow::Result;
use std::sync::Arc;

#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    pub validation: bool,
    pub sync_validation: bool,
    /// Substring of the device name (`--device NAME`).
    pub device: Option<String>,
}

impl ContextOptions {
    /// Validation on, any device: what the tests use.
    pub fn validating() -> Self {
        ContextOptions {
            validation: true,
            sync_validation: false,
            device: None,
        }
    }

    /// Validation on in debug builds; `DIOPTRA_VALIDATION=0|1` overrides.
    pub fn from_env(device: Option<String>) -> Self {
        let validation = match std::env::var("DIOPTRA_VALIDATION").as_deref() {
            Ok("0") => false,
            Ok(_) => true,
            Err(_) => cfg!(debug_assertions),
        };
        let sync_validation = std::env::var("DIOPTRA_SYNC_VALIDATION").as_deref() == Ok("1");
        ContextOptions {
            validation,
            sync_validation: validation && sync_validation,
            device,
        }
    }
}

pub struct GpuContext {
    pub device: Arc<Device>,
    pub validation: Arc<ValidationCounter>,
    pub validating: bool,
}

impl GpuContext {
    pub fn new(opts: &ContextOptions) -> Result<Self> {
        Self::with_extensions(opts, Vec::new(), Vec::new())
    }

    /// For presenting: the surface's instance extensions and VK_KHR_swapchain.
    pub fn for_surface(
        opts: &ContextOptions,
        surface_extensions: Vec<&'static std::ffi::CStr>,
    ) -> Result<Self> {
        Self::with_extensions(opts, surface_extensions, vec![ash::khr::swapchain::NAME])
    }

    fn with_extensions(
        opts: &ContextOptions,
        surface_extensions: Vec<&'static std::ffi::CStr>,
        device_extensions: Vec<&'static std::ffi::CStr>,
    ) -> Result<Self> {
        let instance = Instance::new(&InstanceConfig {
            app_name: "dioptra".into(),
            enable_validation: opts.validation,
            sync_validation: opts.sync_validation,
            surface_extensions,
        })?;
        let validation = instance.validation();
        let physical = super::physical_device::pick(&instance, opts.device.as_deref())?;
        let device = Device::new(
            &instance,
            physical,
            &super::DeviceConfig {
                extensions: device_extensions,
            },
        )?;
        Ok(GpuContext {
            device,
            validation,
            validating: opts.validation,
        })
    }

    pub fn instance(&self) -> &Arc<Instance> {
        &self.device.instance
    }

    /// An error if the validation layer reported any error so far.
    pub fn check_validation(&self) -> Result<()> {
        let n = self.validation.errors();
        if n > 0 {
            let last = self.validation.last_messages();
            anyhow::bail!(
                "{n} Vulkan validation error(s); last: {}",
                last.last().map(String::as_str).unwrap_or("?")
            );
        }
        Ok(())
    }
}
