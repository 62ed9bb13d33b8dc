#[path = "common/mod.rs"]
mod common;

use dioptra::gpu::physical_device;
use dioptra::gpu::{Device, DeviceConfig, Instance, InstanceConfig};

#[test]
fn device_info() -> anyhow::Result<()> {
    let counter;
    {
        let (c, device) = common::setup(false)?;
        counter = c;
        let info = device.info();
        eprintln!("{info}");
        assert!(info.max_multiview_view_count >= 6, "{info}");
        assert!(info.timestamp_valid_bits > 0, "{info}");
        assert!(info.timestamp_period > 0.0, "{info}");
        assert!(device.features.multiview && device.features.synchronization2);
    }
    common::assert_no_validation_errors(&counter);
    Ok(())
}

#[test]
fn pick_device_by_name() -> anyhow::Result<()> {
    let instance = Instance::new(&InstanceConfig {
        enable_validation: true,
        ..Default::default()
    })?;
    let counter = instance.validation();
    {
        let all = physical_device::enumerate(&instance)?;
        assert!(!all.is_empty());
        // A substring of the first device's name, in another case, picks it.
        let first = &all[0].info.name;
        let part: String = first.chars().take(4).collect::<String>().to_uppercase();
        let picked = physical_device::pick(&instance, Some(&part))?;
        assert!(picked.info.name.to_uppercase().contains(&part));
        let err = physical_device::pick(&instance, Some("no-such-gpu")).unwrap_err();
        assert!(format!("{err:#}").contains("no-such-gpu"), "{err:#}");
        let device = Device::new(&instance, picked, &DeviceConfig::default())?;
        drop(device);
    }
    drop(instance);
    common::assert_no_validation_errors(&counter);
    Ok(())
}
