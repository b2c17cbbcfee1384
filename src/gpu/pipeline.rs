//! Compute pipelines with their descriptor set, push constants and specialization constants.

use std::sync::Arc;

use ash::vk;

use super::{Buffer, Context, Image};
use crate::error::{Error, Result};

/// The kind of one descriptor binding (binding numbers are the slice index).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Binding {
    /// `buffer` (storage buffer).
    StorageBuffer,
    /// `sampler2D` / `sampler2DArray`.
    SampledImage,
    /// `image2D` / `image2DArray` with a declared format.
    StorageImage,
}

/// A resource bound to one binding.
pub enum Resource<'a> {
    /// A storage buffer.
    Buffer(&'a Buffer),
    /// A combined image sampler, image in `SHADER_READ_ONLY_OPTIMAL`.
    Sampled(&'a Image),
    /// A storage image, image in `GENERAL`.
    Storage(&'a Image),
}

/// One compute pipeline with one descriptor set, or several of the same layout (one per
/// set of resources the same shader runs on, e.g. one per object).
pub struct ComputePipeline {
    ctx: Arc<Context>,
    name: String,
    bindings: Vec<Binding>,
    module: vk::ShaderModule,
    set_layout: vk::DescriptorSetLayout,
    /// The pipeline layout.
    pub layout: vk::PipelineLayout,
    pool: vk::DescriptorPool,
    sets: Vec<vk::DescriptorSet>,
    /// The pipeline.
    pub pipeline: vk::Pipeline,
    push_size: u32,
}

impl ComputePipeline {
    /// Builds a pipeline from SPIR-V, specialising constant `id` to each `(id, value)`
    /// (32-bit values; floats as their bits).
    pub fn new(
        ctx: &Arc<Context>,
        name: &str,
        spirv: &[u8],
        bindings: &[Binding],
        push_size: u32,
        specialization: &[(u32, u32)],
    ) -> Result<Self> {
        Self::with_sets(ctx, name, spirv, bindings, push_size, specialization, 1)
    }

    /// As [`ComputePipeline::new`], with `sets` (at least 1) descriptor sets of the same
    /// layout, bound with [`ComputePipeline::bind_set`] and dispatched with
    /// [`ComputePipeline::dispatch_set`].
    pub fn with_sets(
        ctx: &Arc<Context>,
        name: &str,
        spirv: &[u8],
        bindings: &[Binding],
        push_size: u32,
        specialization: &[(u32, u32)],
        sets: u32,
    ) -> Result<Self> {
        assert!(sets >= 1, "{name}: a pipeline needs a descriptor set");
        let limit = ctx.properties.limits.max_push_constants_size;
        if push_size > limit {
            return Err(Error::Vulkan(format!(
                "{name}: {push_size} bytes of push constants exceed the device's {limit}"
            )));
        }
        let code = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .map_err(|e| Error::Vulkan(format!("{name}: bad SPIR-V: {e}")))?;
        let mut p = ComputePipeline {
            ctx: ctx.clone(),
            name: name.to_string(),
            bindings: bindings.to_vec(),
            module: vk::ShaderModule::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pool: vk::DescriptorPool::null(),
            sets: Vec::new(),
            pipeline: vk::Pipeline::null(),
            push_size,
        };
        let device = &ctx.device;
        // SAFETY: valid SPIR-V words from build.rs; every handle created here is owned by
        // `p` and destroyed in its Drop, also on the error paths below.
        unsafe {
            p.module = device
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&code), None)?;
            let layout_bindings: Vec<_> = bindings
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    vk::DescriptorSetLayoutBinding::default()
                        .binding(i as u32)
                        .descriptor_type(Self::descriptor_type(*b))
                        .descriptor_count(1)
                        .stage_flags(vk::ShaderStageFlags::COMPUTE)
                })
                .collect();
            p.set_layout = device.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings),
                None,
            )?;
            let set_layouts = [p.set_layout];
            let ranges = [vk::PushConstantRange {
                stage_flags: vk::ShaderStageFlags::COMPUTE,
                offset: 0,
                size: push_size,
            }];
            let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
            if push_size > 0 {
                layout_info = layout_info.push_constant_ranges(&ranges);
            }
            p.layout = device.create_pipeline_layout(&layout_info, None)?;
            let mut sizes: Vec<vk::DescriptorPoolSize> = Vec::new();
            for b in bindings {
                let ty = Self::descriptor_type(*b);
                match sizes.iter_mut().find(|s| s.ty == ty) {
                    Some(s) => s.descriptor_count += sets,
                    None => sizes.push(vk::DescriptorPoolSize {
                        ty,
                        descriptor_count: sets,
                    }),
                }
            }
            if sizes.is_empty() {
                sizes.push(vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::STORAGE_BUFFER,
                    descriptor_count: sets,
                });
            }
            p.pool = device.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default()
                    .max_sets(sets)
                    .pool_sizes(&sizes),
                None,
            )?;
            let layouts = vec![p.set_layout; sets as usize];
            p.sets = device.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(p.pool)
                    .set_layouts(&layouts),
            )?;
            let entries: Vec<vk::SpecializationMapEntry> = specialization
                .iter()
                .enumerate()
                .map(|(i, (id, _))| vk::SpecializationMapEntry {
                    constant_id: *id,
                    offset: (i * 4) as u32,
                    size: 4,
                })
                .collect();
            let data: Vec<u32> = specialization.iter().map(|(_, v)| *v).collect();
            let spec = vk::SpecializationInfo::default()
                .map_entries(&entries)
                .data(bytemuck::cast_slice(&data));
            let stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(p.module)
                .name(c"main")
                .specialization_info(&spec);
            let info = [vk::ComputePipelineCreateInfo::default()
                .stage(stage)
                .layout(p.layout)];
            p.pipeline = device
                .create_compute_pipelines(vk::PipelineCache::null(), &info, None)
                .map_err(|(_, e)| Error::Vulkan(format!("{name}: pipeline creation: {e:?}")))?[0];
        }
        ctx.name(p.module, name);
        ctx.name(p.pipeline, name);
        ctx.name(p.layout, name);
        for (i, set) in p.sets.iter().enumerate() {
            if sets == 1 {
                ctx.name(*set, name);
            } else {
                ctx.name(*set, &format!("{name} [{i}]"));
            }
        }
        ctx.name(p.set_layout, name);
        ctx.name(p.pool, name);
        Ok(p)
    }

    fn descriptor_type(b: Binding) -> vk::DescriptorType {
        match b {
            Binding::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            Binding::SampledImage => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
            Binding::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
        }
    }

    /// Points the descriptor set at `resources`, one per binding in order. Must not be
    /// called while a submission using this pipeline is pending.
    pub fn bind(&self, resources: &[Resource]) -> Result<()> {
        self.bind_set(0, resources)
    }

    /// Points descriptor set `set` at `resources`, as [`ComputePipeline::bind`].
    pub fn bind_set(&self, set: usize, resources: &[Resource]) -> Result<()> {
        let set = self.sets[set];
        if resources.len() != self.bindings.len() {
            return Err(Error::Vulkan(format!(
                "{}: {} resources for {} bindings",
                self.name,
                resources.len(),
                self.bindings.len()
            )));
        }
        let buffer_infos: Vec<[vk::DescriptorBufferInfo; 1]> = resources
            .iter()
            .map(|r| match r {
                Resource::Buffer(b) => [b.descriptor()],
                _ => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let image_infos: Vec<[vk::DescriptorImageInfo; 1]> = resources
            .iter()
            .map(|r| match r {
                Resource::Sampled(i) => [i.sampled_descriptor()],
                Resource::Storage(i) => [i.storage_descriptor()],
                _ => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let mut writes = Vec::new();
        for (i, (r, b)) in resources.iter().zip(&self.bindings).enumerate() {
            let matches = matches!(
                (r, b),
                (Resource::Buffer(_), Binding::StorageBuffer)
                    | (Resource::Sampled(_), Binding::SampledImage)
                    | (Resource::Storage(_), Binding::StorageImage)
            );
            if !matches {
                return Err(Error::Vulkan(format!(
                    "{}: binding {i} expects {b:?}",
                    self.name
                )));
            }
            let w = vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(i as u32)
                .descriptor_type(Self::descriptor_type(*b));
            writes.push(match r {
                Resource::Buffer(_) => w.buffer_info(&buffer_infos[i]),
                _ => w.image_info(&image_infos[i]),
            });
        }
        // SAFETY: every info points at live resources; the set is not in use.
        unsafe { self.ctx.device.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    /// Records a dispatch of `groups` workgroups with `push` as push constants, inside a
    /// debug label carrying the pipeline's name.
    pub fn dispatch(&self, cmd: vk::CommandBuffer, groups: [u32; 3], push: &[u8]) {
        self.dispatch_set(cmd, 0, groups, push);
    }

    /// As [`ComputePipeline::dispatch`], with descriptor set `set`.
    pub fn dispatch_set(&self, cmd: vk::CommandBuffer, set: usize, groups: [u32; 3], push: &[u8]) {
        assert_eq!(
            push.len() as u32,
            self.push_size,
            "{}: push constant size",
            self.name
        );
        let d = &self.ctx.device;
        self.ctx.begin_label(cmd, &self.name);
        // SAFETY: cmd is recording; the set was bound with `bind`.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.layout,
                0,
                &[self.sets[set]],
                &[],
            );
            if !push.is_empty() {
                d.cmd_push_constants(cmd, self.layout, vk::ShaderStageFlags::COMPUTE, 0, push);
            }
            d.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
        }
        self.ctx.end_label(cmd);
    }
}

/// Records a full compute→compute/transfer/host memory barrier (passes are ordered by it).
pub fn compute_barrier(ctx: &Context, cmd: vk::CommandBuffer) {
    let barrier = vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(
            vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::SHADER_WRITE
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::HOST_READ,
        );
    // SAFETY: cmd is recording.
    unsafe {
        ctx.device.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
            vk::PipelineStageFlags::COMPUTE_SHADER
                | vk::PipelineStageFlags::TRANSFER
                | vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &[barrier],
            &[],
            &[],
        )
    };
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        // SAFETY: owners wait for GPU work before dropping; null handles are ignored.
        unsafe {
            let d = &self.ctx.device;
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_descriptor_pool(self.pool, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_shader_module(self.module, None);
        }
    }
}
