#[path = "common/mod.rs"]
mod common;

use ash::vk;
use dioptra::gpu::{Buffer, MemoryLocation};

/// Both GPU scenarios with synchronization validation on: no hazards may be reported.
#[test]
fn scenarios_are_hazard_free() -> anyhow::Result<()> {
    let (counter, device) = common::setup(true)?;
    common::run_multiview(&device)?;
    common::run_compute(&device)?;
    common::run_buffer_roundtrip(&device)?;
    drop(device);
    common::assert_no_validation_errors(&counter);
    Ok(())
}

/// Proves synchronization validation is really on: a fill then a copy of the same buffer
/// without a barrier must be reported as a read-after-write hazard.
#[test]
fn missing_barrier_is_caught() -> anyhow::Result<()> {
    let (counter, device) = common::setup(true)?;
    let usage = vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST;
    let a = Buffer::new(&device, "hazard a", 256, usage, MemoryLocation::GpuOnly)?;
    let b = Buffer::new(&device, "hazard b", 256, usage, MemoryLocation::GpuOnly)?;
    device.submit_and_wait(|cmd| {
        unsafe {
            device.raw.cmd_fill_buffer(cmd, a.raw, 0, 256, 7);
            // Deliberately no barrier here.
            let region = vk::BufferCopy::default().size(256);
            device.raw.cmd_copy_buffer(cmd, a.raw, b.raw, &[region]);
        }
        Ok(())
    })?;
    drop((a, b, device));
    assert!(counter.errors() >= 1, "sync validation missed the hazard");
    assert!(
        counter
            .last_messages()
            .iter()
            .any(|m| m.contains("SYNC-HAZARD-READ")),
        "{:?}",
        counter.last_messages()
    );
    Ok(())
}
