//! Buffers backed by gpu-allocator, plus staging upload/readback.
//!
//! lavapipe has one memory type that is both device-local and host-visible, so a missing
//! staging copy would never fail there; upload/readback always go through an explicit copy.

use std::sync::Arc;

use anyhow::{anyhow, bail, Context, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
pub use gpu_allocator::MemoryLocation;

use super::device::Device;

pub struct Buffer {
    pub raw: vk::Buffer,
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
    // Option so Drop can hand it back to the allocator by value.
    allocation: Option<Allocation>,
    device: Arc<Device>,
}

impl Buffer {
    pub fn new(
        device: &Arc<Device>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Self> {
        if size == 0 {
            bail!("buffer {name:?}: size 0");
        }
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let raw = unsafe { device.raw.create_buffer(&info, None) }
            .with_context(|| format!("vkCreateBuffer({name}, {size} bytes)"))?;
        let requirements = unsafe { device.raw.get_buffer_memory_requirements(raw) };
        let allocation = device.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                unsafe { device.raw.destroy_buffer(raw, None) };
                return Err(anyhow!(e).context(format!("allocating memory for buffer {name}")));
            }
        };
        // From here `buffer` owns both; its Drop cleans up on error.
        let buffer = Buffer {
            raw,
            size,
            usage,
            location,
            allocation: Some(allocation),
            device: device.clone(),
        };
        let alloc = buffer.allocation.as_ref().context("allocation")?;
        unsafe {
            device
                .raw
                .bind_buffer_memory(raw, alloc.memory(), alloc.offset())
        }
        .with_context(|| format!("vkBindBufferMemory({name})"))?;
        device.set_name(raw, name);
        Ok(buffer)
    }

    /// A host-visible buffer filled with `data` (uniforms, small constants).
    pub fn with_data(
        device: &Arc<Device>,
        name: &str,
        data: &[u8],
        usage: vk::BufferUsageFlags,
    ) -> Result<Self> {
        let mut buffer = Self::new(
            device,
            name,
            data.len() as u64,
            usage,
            MemoryLocation::CpuToGpu,
        )?;
        buffer.write(0, data)?;
        Ok(buffer)
    }

    /// A device-local buffer filled from `data` through a staging copy.
    pub fn device_local_with_data(
        device: &Arc<Device>,
        name: &str,
        data: &[u8],
        usage: vk::BufferUsageFlags,
    ) -> Result<Self> {
        let buffer = Self::new(
            device,
            name,
            data.len() as u64,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
        )?;
        buffer.upload(data)?;
        Ok(buffer)
    }

    pub fn is_mapped(&self) -> bool {
        self.allocation
            .as_ref()
            .is_some_and(|a| a.mapped_ptr().is_some())
    }

    /// Host-mapped bytes (CpuToGpu / GpuToCpu buffers only).
    pub fn mapped(&self) -> Result<&[u8]> {
        let alloc = self
            .allocation
            .as_ref()
            .context("buffer has no allocation")?;
        let slice = alloc
            .mapped_slice()
            .context("buffer memory is not host-visible")?;
        Ok(&slice[..self.size as usize])
    }

    pub fn mapped_mut(&mut self) -> Result<&mut [u8]> {
        let size = self.size as usize;
        let alloc = self
            .allocation
            .as_mut()
            .context("buffer has no allocation")?;
        let slice = alloc
            .mapped_slice_mut()
            .context("buffer memory is not host-visible")?;
        Ok(&mut slice[..size])
    }

    /// Writes host bytes at `offset` of a mapped buffer (memory is host-coherent in gpu-allocator).
    pub fn write(&mut self, offset: u64, data: &[u8]) -> Result<()> {
        let end = offset
            .checked_add(data.len() as u64)
            .filter(|&e| e <= self.size)
            .with_context(|| {
                format!(
                    "write of {} bytes at {offset} overflows {}",
                    data.len(),
                    self.size
                )
            })?;
        self.mapped_mut()?[offset as usize..end as usize].copy_from_slice(data);
        Ok(())
    }

    /// Reads a mapped buffer (the caller must have waited for the GPU writes).
    pub fn read(&self) -> Result<Vec<u8>> {
        Ok(self.mapped()?.to_vec())
    }

    /// Copies `data` into this buffer through a CpuToGpu staging buffer (needs TRANSFER_DST).
    pub fn upload(&self, data: &[u8]) -> Result<()> {
        if data.len() as u64 > self.size {
            bail!(
                "upload of {} bytes into a {} byte buffer",
                data.len(),
                self.size
            );
        }
        let staging = Buffer::with_data(
            &self.device,
            "upload staging",
            data,
            vk::BufferUsageFlags::TRANSFER_SRC,
        )?;
        self.device.submit_and_wait(|cmd| {
            let region = vk::BufferCopy::default().size(data.len() as u64);
            unsafe {
                self.device
                    .raw
                    .cmd_copy_buffer(cmd, staging.raw, self.raw, &[region])
            };
            Ok(())
        })
    }

    /// Copies the whole buffer into a GpuToCpu staging buffer and returns its bytes
    /// (needs TRANSFER_SRC). Waits for the queue, so earlier submits are visible.
    pub fn readback(&self) -> Result<Vec<u8>> {
        let staging = Buffer::new(
            &self.device,
            "readback staging",
            self.size,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )?;
        self.device.submit_and_wait(|cmd| {
            let region = vk::BufferCopy::default().size(self.size);
            unsafe {
                self.device
                    .raw
                    .cmd_copy_buffer(cmd, self.raw, staging.raw, &[region])
            };
            // Make the transfer write visible to host reads.
            super::barrier::host_read_barrier(&self.device, cmd);
            Ok(())
        })?;
        staging.read()
    }

    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let Some(allocation) = self.allocation.take() {
            // Nothing useful to do with a free error inside Drop.
            let _ = self.device.allocator().free(allocation);
        }
    }
}

/// Reinterprets plain-old-data as bytes (for uploads of f32/u32/glam arrays).
pub fn as_bytes<T: Copy>(data: &[T]) -> &[u8] {
    // SAFETY: T: Copy values are plain data here; the slice covers exactly their bytes.
    unsafe { std::slice::from_raw_parts(data.as_ptr() as *const u8, std::mem::size_of_val(data)) }
}

/// Reads little-endian f32s out of readback bytes.
pub fn f32s_from_bytes(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
