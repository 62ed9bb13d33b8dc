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
        let instance = Instance::new(&InstanceConfig {
            app_name: "dioptra".into(),
            enable_validation: opts.validation,
            sync_validation: opts.sync_validation,
            surface_extensions: Vec::new(),
        })?;
        let validation = instance.validation();
        let device = Device::create_default(&instance, opts.device.as_deref())?;
        Ok(GpuContext {
            device,
            validation,
            validating: opts.validation,
        })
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
