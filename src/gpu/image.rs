//! 2D (array) images that own their memory, with a view and an optional sampler.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::{Buffer, Context};
use crate::error::{Error, Result};

/// Sampler addressing of an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Addressing {
    /// Clamp to edge on both axes (tables).
    Clamp,
    /// Repeat on u, clamp on v (lat-long maps).
    RepeatU,
    /// Repeat on both axes, filtered between mip levels too (surface textures).
    Repeat,
}

/// An image, its view and a linear sampler; freed on drop.
pub struct Image {
    ctx: Arc<Context>,
    /// The image.
    pub image: vk::Image,
    /// A view of all layers (`2D_ARRAY` when layers > 1, else `2D`).
    pub view: vk::ImageView,
    /// A linear-filtering sampler.
    pub sampler: vk::Sampler,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Array layers.
    pub layers: u32,
    /// Mip levels (1 but for [`Image::mipmapped`]).
    pub levels: u32,
    /// Texel format.
    pub format: vk::Format,
    allocation: Option<Allocation>,
}

impl Image {
    /// Creates an RGBA32F image usable as storage image, sampled texture and copy target.
    pub fn new_rgba32f(
        ctx: &Arc<Context>,
        name: &str,
        width: u32,
        height: u32,
        layers: u32,
        addressing: Addressing,
    ) -> Result<Self> {
        Self::create(ctx, name, [width, height], layers, 1, addressing)
    }

    /// A sampled RGBA32F texture with a mip level per entry of `levels` (largest first,
    /// each `(width, height, texels)`, sides halving), uploaded, repeating on both axes and
    /// filtered trilinearly; left in `SHADER_READ_ONLY_OPTIMAL`.
    pub fn mipmapped(
        ctx: &Arc<Context>,
        name: &str,
        levels: &[(u32, u32, &[[f32; 4]])],
    ) -> Result<Self> {
        let Some(&(width, height, _)) = levels.first() else {
            return Err(Error::Vulkan(format!("texture '{name}' has no levels")));
        };
        let image = Self::create(
            ctx,
            name,
            [width, height],
            1,
            levels.len() as u32,
            Addressing::Repeat,
        )?;
        let mut data: Vec<[f32; 4]> = Vec::new();
        let mut regions = Vec::with_capacity(levels.len());
        for (level, &(w, h, texels)) in levels.iter().enumerate() {
            if texels.len() != (w * h) as usize {
                return Err(Error::Vulkan(format!(
                    "texture '{name}' level {level}: {} texels for {w}x{h}",
                    texels.len()
                )));
            }
            regions
                .push(copy_region(level as u32, w, h, 1).buffer_offset((data.len() * 16) as u64));
            data.extend_from_slice(texels);
        }
        image.upload_regions(&data, &regions)?;
        Ok(image)
    }

    fn create(
        ctx: &Arc<Context>,
        name: &str,
        [width, height]: [u32; 2],
        layers: u32,
        levels: u32,
        addressing: Addressing,
    ) -> Result<Self> {
        let max = ctx.properties.limits.max_image_dimension2_d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(Error::Vulkan(format!(
                "image '{name}' of {width}x{height} exceeds the device limit of {max}"
            )));
        }
        let format = vk::Format::R32G32B32A32_SFLOAT;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(levels)
            .array_layers(layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(
                vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_DST
                    | vk::ImageUsageFlags::TRANSFER_SRC,
            )
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let device = &ctx.device;
        // SAFETY: valid device and create info.
        let image = unsafe { device.create_image(&info, None) }?;
        // SAFETY: image just created.
        let requirements = unsafe { device.get_image_memory_requirements(image) };
        let allocation = match ctx.allocator().allocate(&AllocationCreateDesc {
            name,
            requirements,
            location: MemoryLocation::GpuOnly,
            linear: false,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        }) {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: unused image.
                unsafe { device.destroy_image(image, None) };
                return Err(Error::Allocation {
                    name: name.to_string(),
                    error: source,
                });
            }
        };
        ctx.note_memory();
        let mut img = Image {
            ctx: ctx.clone(),
            image,
            view: vk::ImageView::null(),
            sampler: vk::Sampler::null(),
            width,
            height,
            layers,
            levels,
            format,
            allocation: None,
        };
        // SAFETY: memory from the allocator for this image's requirements.
        let bound =
            unsafe { device.bind_image_memory(image, allocation.memory(), allocation.offset()) };
        img.allocation = Some(allocation);
        bound?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(image)
            .view_type(if layers > 1 {
                vk::ImageViewType::TYPE_2D_ARRAY
            } else {
                vk::ImageViewType::TYPE_2D
            })
            .format(format)
            .subresource_range(img.subresources());
        // SAFETY: valid image with bound memory.
        img.view = unsafe { device.create_image_view(&view_info, None) }?;
        let (u_mode, v_mode) = match addressing {
            Addressing::Clamp => (
                vk::SamplerAddressMode::CLAMP_TO_EDGE,
                vk::SamplerAddressMode::CLAMP_TO_EDGE,
            ),
            Addressing::RepeatU => (
                vk::SamplerAddressMode::REPEAT,
                vk::SamplerAddressMode::CLAMP_TO_EDGE,
            ),
            Addressing::Repeat => (
                vk::SamplerAddressMode::REPEAT,
                vk::SamplerAddressMode::REPEAT,
            ),
        };
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .mipmap_mode(if levels > 1 {
                vk::SamplerMipmapMode::LINEAR
            } else {
                vk::SamplerMipmapMode::NEAREST
            })
            .address_mode_u(u_mode)
            .address_mode_v(v_mode)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .max_lod((levels - 1) as f32);
        // SAFETY: valid device.
        img.sampler = unsafe { device.create_sampler(&sampler_info, None) }?;
        ctx.name(image, name);
        ctx.name(img.view, &format!("{name} view"));
        ctx.name(img.sampler, &format!("{name} sampler"));
        Ok(img)
    }

    /// The subresource range of all layers and levels.
    pub fn subresources(&self) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            base_mip_level: 0,
            level_count: self.levels,
            base_array_layer: 0,
            layer_count: self.layers,
        }
    }

    /// Records a layout transition with a full compute/transfer barrier.
    pub fn transition(&self, cmd: vk::CommandBuffer, from: vk::ImageLayout, to: vk::ImageLayout) {
        let barrier = vk::ImageMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::MEMORY_WRITE)
            .dst_access_mask(vk::AccessFlags::MEMORY_READ | vk::AccessFlags::MEMORY_WRITE)
            .old_layout(from)
            .new_layout(to)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(self.image)
            .subresource_range(self.subresources());
        // SAFETY: cmd is recording; the image belongs to this device.
        unsafe {
            self.ctx.device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier],
            )
        };
    }

    /// Uploads RGBA32F texels (layer-major, row-major) and leaves the image in
    /// `SHADER_READ_ONLY_OPTIMAL`.
    pub fn upload(&self, texels: &[[f32; 4]]) -> Result<()> {
        let expected = (self.width * self.height * self.layers) as usize;
        if texels.len() != expected || self.levels != 1 {
            return Err(Error::Vulkan(format!(
                "image upload of {} texels into {}x{}x{} of {} levels",
                texels.len(),
                self.width,
                self.height,
                self.layers,
                self.levels
            )));
        }
        self.upload_regions(texels, &[self.whole_region()])
    }

    /// Uploads `texels` by the copy `regions` (offsets into them) and leaves every level in
    /// `SHADER_READ_ONLY_OPTIMAL`.
    fn upload_regions(&self, texels: &[[f32; 4]], regions: &[vk::BufferImageCopy]) -> Result<()> {
        let staging = Buffer::with_data(
            &self.ctx,
            "image upload staging",
            texels,
            vk::BufferUsageFlags::TRANSFER_SRC,
        )?;
        self.ctx.submit_and_wait(|cmd| {
            self.transition(
                cmd,
                vk::ImageLayout::UNDEFINED,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            );
            // SAFETY: recording; the regions lie within staging and the image.
            unsafe {
                self.ctx.device.cmd_copy_buffer_to_image(
                    cmd,
                    staging.buffer,
                    self.image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    regions,
                )
            };
            self.transition(
                cmd,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            );
            Ok(())
        })?;
        Ok(())
    }

    /// The copy region of every texel of every layer (mip 0), tightly packed.
    fn whole_region(&self) -> vk::BufferImageCopy {
        copy_region(0, self.width, self.height, self.layers)
    }

    /// Reads all texels back (layer-major), the image being in `layout`; it is left there.
    pub fn download(&self, layout: vk::ImageLayout) -> Result<Vec<[f32; 4]>> {
        let n = (self.width * self.height * self.layers) as u64;
        let staging = Buffer::new(
            &self.ctx,
            "image download staging",
            n * 16,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )?;
        self.ctx.submit_and_wait(|cmd| {
            self.transition(cmd, layout, vk::ImageLayout::TRANSFER_SRC_OPTIMAL);
            let region = self.whole_region();
            // SAFETY: recording; staging is large enough.
            unsafe {
                self.ctx.device.cmd_copy_image_to_buffer(
                    cmd,
                    self.image,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    staging.buffer,
                    &[region],
                )
            };
            self.transition(cmd, vk::ImageLayout::TRANSFER_SRC_OPTIMAL, layout);
            let barrier = vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ);
            // SAFETY: recording.
            unsafe {
                self.ctx.device.cmd_pipeline_barrier(
                    cmd,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::HOST,
                    vk::DependencyFlags::empty(),
                    &[barrier],
                    &[],
                    &[],
                )
            };
            Ok(())
        })?;
        staging.read()
    }

    /// A combined image-sampler descriptor in `SHADER_READ_ONLY_OPTIMAL`.
    pub fn sampled_descriptor(&self) -> vk::DescriptorImageInfo {
        vk::DescriptorImageInfo {
            sampler: self.sampler,
            image_view: self.view,
            image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        }
    }

    /// A storage-image descriptor in `GENERAL`.
    pub fn storage_descriptor(&self) -> vk::DescriptorImageInfo {
        vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: self.view,
            image_layout: vk::ImageLayout::GENERAL,
        }
    }
}

/// The tightly packed copy region of a `width` x `height` mip level (`layers` layers from 0).
fn copy_region(level: u32, width: u32, height: u32, layers: u32) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: level,
            base_array_layer: 0,
            layer_count: layers,
        })
        .image_extent(vk::Extent3D {
            width,
            height,
            depth: 1,
        })
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: owners wait for GPU work that uses the image before dropping it.
        unsafe {
            let d = &self.ctx.device;
            if self.sampler != vk::Sampler::null() {
                d.destroy_sampler(self.sampler, None);
            }
            if self.view != vk::ImageView::null() {
                d.destroy_image_view(self.view, None);
            }
            d.destroy_image(self.image, None);
        }
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator().free(a);
        }
    }
}
