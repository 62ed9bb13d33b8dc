//! `dioptra info`: the Vulkan devices and what they offer.

use crate::gpu::{physical_device, version_string, Instance, InstanceConfig};

pub fn run() -> anyhow::Result<()> {
    let instance = Instance::new(&InstanceConfig {
        app_name: "dioptra info".into(),
        enable_validation: false,
        sync_validation: false,
        surface_extensions: Vec::new(),
    })?;
    println!("Vulkan instance {}", version_string(instance.api_version));
    for pd in physical_device::enumerate(&instance)? {
        let i = &pd.info;
        let yes = |b: bool| if b { "yes" } else { "no" };
        println!("device: {} ({:?})", i.name, i.device_type);
        println!("  api version: {}", version_string(i.api_version));
        println!("  maxMultiviewViewCount: {}", i.max_multiview_view_count);
        println!("  maxImageDimension2D: {}", i.max_image_dimension_2d);
        println!("  maxImageArrayLayers: {}", i.max_image_array_layers);
        println!(
            "  maxFramebufferWidth, Height: {}, {}",
            i.max_framebuffer[0], i.max_framebuffer[1]
        );
        println!(
            "  largest device-local heap: {} MiB",
            i.device_local_heap_bytes >> 20
        );
        println!(
            "  timestamps: {} (period {} ns, {} valid bits)",
            yes(i.timestamp_valid_bits > 0),
            i.timestamp_period,
            i.timestamp_valid_bits
        );
        println!(
            "  present timing: VK_KHR_present_id {}, VK_KHR_present_wait {}, VK_GOOGLE_display_timing {}, VK_EXT_calibrated_timestamps {}",
            yes(i.has_present_id),
            yes(i.has_present_wait),
            yes(i.has_display_timing),
            yes(i.has_calibrated_timestamps)
        );
    }
    Ok(())
}
