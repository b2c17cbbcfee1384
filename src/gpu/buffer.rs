//! Buffers that own their memory.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::Context;
use crate::error::{Error, Result};

/// A buffer and its allocation; freed on drop.
pub struct Buffer {
    ctx: Arc<Context>,
    /// The Vulkan buffer.
    pub buffer: vk::Buffer,
    /// Size in bytes.
    pub size: u64,
    allocation: Option<Allocation>,
    name: String,
}

impl Buffer {
    /// Creates a buffer of `size` bytes (at least 4) in `location`, named `name`.
    pub fn new(
        ctx: &Arc<Context>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> Result<Self> {
        let size = size.max(4);
        let limit = ctx.properties.limits.max_storage_buffer_range as u64;
        if usage.contains(vk::BufferUsageFlags::STORAGE_BUFFER) && size > limit {
            return Err(Error::Vulkan(format!(
                "buffer '{name}' of {size} bytes exceeds the device's storage-buffer range of \
                 {limit} bytes (use a smaller image or map)"
            )));
        }
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let device = &ctx.device;
        // SAFETY: valid device and create info.
        let buffer = unsafe { device.create_buffer(&info, None) }?;
        // SAFETY: buffer just created.
        let requirements = unsafe { device.get_buffer_memory_requirements(buffer) };
        let allocation = ctx.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: true,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        });
        let allocation = match allocation {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: the buffer is unused.
                unsafe { device.destroy_buffer(buffer, None) };
                return Err(Error::Allocation {
                    name: name.to_string(),
                    error: source,
                });
            }
        };
        // SAFETY: memory from the allocator for this buffer's requirements.
        if let Err(e) =
            unsafe { device.bind_buffer_memory(buffer, allocation.memory(), allocation.offset()) }
        {
            let _ = ctx.allocator().free(allocation);
            // SAFETY: the buffer is unused.
            unsafe { device.destroy_buffer(buffer, None) };
            return Err(e.into());
        }
        ctx.name(buffer, name);
        ctx.note_memory();
        Ok(Buffer {
            ctx: ctx.clone(),
            buffer,
            size,
            allocation: Some(allocation),
            name: name.to_string(),
        })
    }

    /// A host-visible storage buffer filled with `data`.
    pub fn with_data<T: bytemuck::Pod>(
        ctx: &Arc<Context>,
        name: &str,
        data: &[T],
        usage: vk::BufferUsageFlags,
    ) -> Result<Self> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let mut b = Self::new(
            ctx,
            name,
            bytes.len() as u64,
            usage,
            MemoryLocation::CpuToGpu,
        )?;
        b.write(bytes)?;
        Ok(b)
    }

    /// Copies `bytes` into a host-visible buffer at offset 0.
    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let name = self.name.clone();
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| Error::Vulkan(format!("buffer '{name}' is not host-visible")))?;
        if bytes.len() > slice.len() {
            return Err(Error::Vulkan(format!(
                "buffer '{name}': {} bytes do not fit in {}",
                bytes.len(),
                slice.len()
            )));
        }
        slice[..bytes.len()].copy_from_slice(bytes);
        Ok(())
    }

    /// Reads a host-visible buffer as a vector of `T` (its whole size, rounded down).
    pub fn read<T: bytemuck::Pod>(&self) -> Result<Vec<T>> {
        let slice = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .ok_or_else(|| Error::Vulkan(format!("buffer '{}' is not host-visible", self.name)))?;
        let n = slice.len() / std::mem::size_of::<T>();
        let mut out = vec![T::zeroed(); n];
        bytemuck::cast_slice_mut::<T, u8>(&mut out)
            .copy_from_slice(&slice[..n * std::mem::size_of::<T>()]);
        Ok(out)
    }

    /// The buffer's debug name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A descriptor for the whole buffer.
    pub fn descriptor(&self) -> vk::DescriptorBufferInfo {
        vk::DescriptorBufferInfo {
            buffer: self.buffer,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator().free(a);
        }
        // SAFETY: owners wait for GPU work that uses the buffer before dropping it.
        unsafe { self.ctx.device.destroy_buffer(self.buffer, None) };
    }
}
