//! Thin Vulkan layer (ash): one concept a file, each Vulkan object owned by exactly one
//! struct that destroys it in Drop. Owners hold an `Arc<Device>` (which holds the
//! `Arc<Instance>`), so drop order is always objects -> device -> instance.

pub mod barrier;
pub mod bound_set;
pub mod buffer;
pub mod context;
pub mod descriptor;
pub mod device;
pub mod device_clock;
pub mod frames;
pub mod image;
pub mod image_transfer;
pub mod instance;
pub mod physical_device;
pub mod pipeline;
pub mod profiler;
pub mod recorder;
pub mod sampler;
pub mod shader;
pub mod shader_bindings;
pub mod surface;
pub mod surface_format;
pub mod swapchain;

pub use barrier::Access;
pub use buffer::{Buffer, MemoryLocation};
pub use device::{Device, DeviceConfig};
pub use image::{Image, ImageDesc};
pub use instance::{Instance, InstanceConfig, ValidationCounter};
pub use physical_device::{DeviceInfo, PhysicalDevice};
pub use pipeline::{GraphicsDesc, Pipeline, PipelineLayout};
pub use profiler::Profiler;
pub use sampler::Sampler;
pub use shader::{ShaderError, ShaderModule};

/// "1.3.230" from a `vk::make_api_version` value.
pub fn version_string(v: u32) -> String {
    use ash::vk;
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}
