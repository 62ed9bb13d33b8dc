//! The driver's own name and version (VK_KHR_driver_properties, core in
//! Vulkan 1.2), for the self-test's report: "NVIDIA 580.95.05" or
//! "Mesa 22.3.6 (LLVM 15.0.6)".

use crate::gpu::Device;
use ash::vk;

/// "driverName driverInfo", or the raw driverVersion where the device is
/// older than Vulkan 1.2.
pub fn describe(device: &Device) -> String {
    let instance = &device.instance.raw;
    let raw = device.physical.raw;
    let props = unsafe { instance.get_physical_device_properties(raw) };
    if props.api_version < vk::API_VERSION_1_2 {
        return format!("driverVersion {:#x}", props.driver_version);
    }
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut driver);
    unsafe { instance.get_physical_device_properties2(raw, &mut props2) };
    let name = driver
        .driver_name_as_c_str()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let info = driver
        .driver_info_as_c_str()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("{name} {info}").trim().to_owned()
}
