//! Compute programs and their pipelines. A [`Program`] is one SPIR-V module with the
//! descriptor set layout and pipeline layout built from its reflected interface
//! ([`super::reflect`]); it yields any number of specialised [`Pipeline`]s sharing that
//! layout, and [`DescriptorSets`] of that layout. [`ComputePipeline`] bundles one program,
//! one pipeline and its sets for the passes that need no more.

use std::sync::Arc;

use ash::vk;

use super::reflect::{self, DescriptorKind, Reflection, SpecType};
use super::{Buffer, Context, Image};
use crate::error::{Error, Result};

/// A resource bound to one binding.
#[derive(Clone, Copy)]
pub enum Resource<'a> {
    /// A storage buffer.
    Buffer(&'a Buffer),
    /// A combined image sampler, image in `SHADER_READ_ONLY_OPTIMAL`.
    Sampled(&'a Image),
    /// A storage image, image in `GENERAL`.
    Storage(&'a Image),
    /// A storage image the caller owns (an embedding application's), by its view, in
    /// `GENERAL`.
    StorageView(vk::ImageView),
}

/// A specialization constant of one program, named by a Rust enum whose discriminants are
/// the shader's `constant_id`s (declared with [`spec_constants!`](crate::spec_constants)).
pub trait SpecId: Copy + std::fmt::Debug {
    /// The `constant_id`.
    fn id(self) -> u32;
}

/// Declares an enum of specialization constants: each variant's discriminant is its
/// `constant_id` in the shader; `ALL` lists every variant (a test checks them against the
/// SPIR-V's `SpecId` decorations).
#[macro_export]
macro_rules! spec_constants {
    ($(#[$meta:meta])* $vis:vis enum $name:ident {
        $($(#[$vmeta:meta])* $variant:ident = $id:literal,)*
    }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr(u32)]
        $vis enum $name {
            $($(#[$vmeta])* $variant = $id,)*
        }
        impl $name {
            /// Every constant, in id order.
            pub const ALL: &'static [$name] = &[$($name::$variant,)*];
        }
        impl $crate::gpu::pipeline::SpecId for $name {
            fn id(self) -> u32 {
                self as u32
            }
        }
    };
}

/// A specialization constant's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpecValue {
    /// For a `bool` constant.
    Bool(bool),
    /// For an `int` or `uint` constant (range-checked against the constant's type).
    Int(i64),
    /// For a `float` constant.
    F32(f32),
}

impl From<bool> for SpecValue {
    fn from(v: bool) -> Self {
        SpecValue::Bool(v)
    }
}
impl From<u32> for SpecValue {
    fn from(v: u32) -> Self {
        SpecValue::Int(v as i64)
    }
}
impl From<i32> for SpecValue {
    fn from(v: i32) -> Self {
        SpecValue::Int(v as i64)
    }
}
impl From<f32> for SpecValue {
    fn from(v: f32) -> Self {
        SpecValue::F32(v)
    }
}

/// The values of a pipeline's specialization constants, by id.
#[derive(Clone, Debug, Default)]
pub struct Specialization {
    values: Vec<(u32, SpecValue)>,
}

impl Specialization {
    /// No constant specialised.
    pub fn new() -> Self {
        Self::default()
    }

    /// The value set for constant `id`, if any.
    pub fn value(&self, id: u32) -> Option<SpecValue> {
        self.values.iter().find(|(i, _)| *i == id).map(|(_, v)| *v)
    }

    /// Sets constant `id` to `value` (a later value for the same id replaces it).
    pub fn set(mut self, id: impl SpecId, value: impl Into<SpecValue>) -> Self {
        let id = id.id();
        self.values.retain(|(i, _)| *i != id);
        self.values.push((id, value.into()));
        self
    }

    /// The 32-bit words of the values for `reflection`'s constants, checking that each id
    /// exists there and that each value fits its type.
    fn words(&self, shader: &str, reflection: &Reflection) -> Result<Vec<(u32, u32)>> {
        let err = |m: String| Error::Shader {
            shader: shader.to_string(),
            message: m,
        };
        self.values
            .iter()
            .map(|&(id, value)| {
                let constant = reflection
                    .spec_constant(id)
                    .ok_or_else(|| err(format!("no specialization constant {id}")))?;
                let word = match (constant.ty, value) {
                    (SpecType::Bool, SpecValue::Bool(b)) => b as u32,
                    (SpecType::U32, SpecValue::Int(v)) if u32::try_from(v).is_ok() => v as u32,
                    (SpecType::I32, SpecValue::Int(v)) if i32::try_from(v).is_ok() => {
                        v as i32 as u32
                    }
                    (SpecType::F32, SpecValue::F32(f)) => f.to_bits(),
                    (ty, v) => {
                        return Err(err(format!(
                            "specialization constant {id} of type {ty:?} cannot take {v:?}"
                        )))
                    }
                };
                Ok((id, word))
            })
            .collect()
    }
}

/// One shader module with the layouts of its reflected interface: one descriptor set
/// (set 0) and at most one push-constant range, visible to the compute stage.
pub struct Program {
    ctx: Arc<Context>,
    name: String,
    reflection: Reflection,
    module: vk::ShaderModule,
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
}

impl Program {
    /// Reflects `spirv` and builds its module and layouts; `name` names them (and errors).
    pub fn new(ctx: &Arc<Context>, name: &str, spirv: &[u8]) -> Result<Arc<Self>> {
        let code = reflect::words(name, spirv)?;
        let reflection = Reflection::new(name, &code)?;
        let err = |m: String| Error::Shader {
            shader: name.to_string(),
            message: m,
        };
        if let Some(b) = reflection.bindings.iter().find(|b| b.set != 0) {
            return Err(err(format!(
                "binding {} is in set {}; programs have only set 0",
                b.binding, b.set
            )));
        }
        let push_size = reflection.push_constant_size;
        let limit = ctx.properties.limits.max_push_constants_size;
        if push_size > limit {
            return Err(err(format!(
                "{push_size} bytes of push constants exceed the device's {limit}"
            )));
        }
        let mut p = Program {
            ctx: ctx.clone(),
            name: name.to_string(),
            reflection,
            module: vk::ShaderModule::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
        };
        let device = &ctx.device;
        // SAFETY: valid SPIR-V words from build.rs; every handle created here is owned by
        // `p` and destroyed in its Drop, also on the error paths below.
        unsafe {
            p.module = device
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&code), None)?;
            let layout_bindings: Vec<_> = p
                .reflection
                .bindings
                .iter()
                .map(|b| {
                    vk::DescriptorSetLayoutBinding::default()
                        .binding(b.binding)
                        .descriptor_type(descriptor_type(b.kind))
                        .descriptor_count(b.count)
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
        }
        ctx.name(p.module, name);
        ctx.name(p.set_layout, name);
        ctx.name(p.layout, name);
        Ok(Arc::new(p))
    }

    /// The program's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The reflected interface.
    pub fn reflection(&self) -> &Reflection {
        &self.reflection
    }

    /// The pipeline specialised by `specialization`, named `name`.
    pub fn pipeline(
        self: &Arc<Self>,
        name: &str,
        specialization: &Specialization,
    ) -> Result<Pipeline> {
        let values = specialization.words(&self.name, &self.reflection)?;
        let local_size = self.reflection.local_size_with(&values);
        if local_size.contains(&0) {
            return Err(Error::Shader {
                shader: self.name.clone(),
                message: format!("{name}: workgroup size {local_size:?}"),
            });
        }
        let entries: Vec<vk::SpecializationMapEntry> = values
            .iter()
            .enumerate()
            .map(|(i, (id, _))| vk::SpecializationMapEntry {
                constant_id: *id,
                offset: (i * 4) as u32,
                size: 4,
            })
            .collect();
        let data: Vec<u32> = values.iter().map(|(_, v)| *v).collect();
        let spec = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(bytemuck::cast_slice(&data));
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(self.module)
            .name(c"main")
            .specialization_info(&spec);
        let info = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(self.layout)];
        // SAFETY: the module and layout are alive (owned by self); the pipeline is owned by
        // the returned value and destroyed in its Drop.
        let pipeline = unsafe {
            self.ctx
                .device
                .create_compute_pipelines(vk::PipelineCache::null(), &info, None)
                .map_err(|(_, e)| Error::Vulkan(format!("{name}: pipeline creation: {e:?}")))?[0]
        };
        self.ctx.name(pipeline, name);
        Ok(Pipeline {
            program: self.clone(),
            name: name.to_string(),
            pipeline,
            local_size,
        })
    }

    /// `count` (at least 1) descriptor sets of the program's layout, named `name` (with
    /// their index when several).
    pub fn descriptor_sets(self: &Arc<Self>, name: &str, count: u32) -> Result<DescriptorSets> {
        assert!(count >= 1, "{name}: no descriptor set asked for");
        let mut sizes: Vec<vk::DescriptorPoolSize> = Vec::new();
        for b in &self.reflection.bindings {
            let ty = descriptor_type(b.kind);
            match sizes.iter_mut().find(|s| s.ty == ty) {
                Some(s) => s.descriptor_count += b.count * count,
                None => sizes.push(vk::DescriptorPoolSize {
                    ty,
                    descriptor_count: b.count * count,
                }),
            }
        }
        if sizes.is_empty() {
            sizes.push(vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: count,
            });
        }
        let mut s = DescriptorSets {
            program: self.clone(),
            name: name.to_string(),
            pool: vk::DescriptorPool::null(),
            sets: Vec::new(),
        };
        let device = &self.ctx.device;
        // SAFETY: the pool is owned by `s` and destroyed in its Drop, also on the error path.
        unsafe {
            s.pool = device.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default()
                    .max_sets(count)
                    .pool_sizes(&sizes),
                None,
            )?;
            let layouts = vec![self.set_layout; count as usize];
            s.sets = device.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(s.pool)
                    .set_layouts(&layouts),
            )?;
        }
        self.ctx.name(s.pool, name);
        for (i, set) in s.sets.iter().enumerate() {
            if count == 1 {
                self.ctx.name(*set, name);
            } else {
                self.ctx.name(*set, &format!("{name} [{i}]"));
            }
        }
        Ok(s)
    }
}

impl Drop for Program {
    fn drop(&mut self) {
        // SAFETY: pipelines and sets hold the program alive, so none uses these any more;
        // null handles are ignored.
        unsafe {
            let d = &self.ctx.device;
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_shader_module(self.module, None);
        }
    }
}

fn descriptor_type(kind: DescriptorKind) -> vk::DescriptorType {
    match kind {
        DescriptorKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
        DescriptorKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
        DescriptorKind::CombinedImageSampler => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
        DescriptorKind::SampledImage => vk::DescriptorType::SAMPLED_IMAGE,
        DescriptorKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
        DescriptorKind::Sampler => vk::DescriptorType::SAMPLER,
    }
}

/// Descriptor sets of one program's layout, one per set of resources the program runs on
/// (e.g. one per object).
pub struct DescriptorSets {
    program: Arc<Program>,
    name: String,
    pool: vk::DescriptorPool,
    sets: Vec<vk::DescriptorSet>,
}

impl DescriptorSets {
    /// Points set `set` at `resources`, each named as the shader names its binding
    /// ([`ReflectedBinding::name`](super::reflect::ReflectedBinding::name): the variable, or
    /// an unnamed block's block), in any order; every binding must be given once. Must not
    /// be called while a submission using the set is pending.
    pub fn bind(&self, set: usize, named: &[(&str, Resource)]) -> Result<()> {
        let bindings = &self.program.reflection.bindings;
        let err = |m: String| Error::Shader {
            shader: self.program.name.clone(),
            message: format!("{}: {m}", self.name),
        };
        let known = || {
            let names: Vec<&str> = bindings.iter().map(|b| b.name.as_str()).collect();
            names.join(", ")
        };
        for (i, (name, _)) in named.iter().enumerate() {
            if !bindings.iter().any(|b| b.name == *name) {
                return Err(err(format!("no binding named {name} (it has {})", known())));
            }
            if named[..i].iter().any(|(n, _)| n == name) {
                return Err(err(format!("binding {name} given twice")));
            }
        }
        let resources = bindings
            .iter()
            .map(|b| {
                named
                    .iter()
                    .find(|(n, _)| *n == b.name)
                    .map(|(_, r)| *r)
                    .ok_or_else(|| err(format!("binding {} ({}) not given", b.name, b.binding)))
            })
            .collect::<Result<Vec<Resource>>>()?;
        let dst = *self
            .sets
            .get(set)
            .ok_or_else(|| err(format!("no descriptor set {set}")))?;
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
                Resource::StorageView(view) => [vk::DescriptorImageInfo::default()
                    .image_view(*view)
                    .image_layout(vk::ImageLayout::GENERAL)],
                _ => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let mut writes = Vec::new();
        for (i, (r, b)) in resources.iter().zip(bindings).enumerate() {
            let matches = matches!(
                (r, b.kind),
                (Resource::Buffer(_), DescriptorKind::StorageBuffer)
                    | (Resource::Buffer(_), DescriptorKind::UniformBuffer)
                    | (Resource::Sampled(_), DescriptorKind::CombinedImageSampler)
                    | (Resource::Storage(_), DescriptorKind::StorageImage)
                    | (Resource::StorageView(_), DescriptorKind::StorageImage)
            );
            if !matches || b.count != 1 {
                return Err(err(format!(
                    "binding {} holds {} x {:?}",
                    b.binding, b.count, b.kind
                )));
            }
            let w = vk::WriteDescriptorSet::default()
                .dst_set(dst)
                .dst_binding(b.binding)
                .descriptor_type(descriptor_type(b.kind));
            writes.push(match r {
                Resource::Buffer(_) => w.buffer_info(&buffer_infos[i]),
                _ => w.image_info(&image_infos[i]),
            });
        }
        // SAFETY: every info points at live resources; the set is not in use.
        unsafe { self.program.ctx.device.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }
}

impl Drop for DescriptorSets {
    fn drop(&mut self) {
        // SAFETY: owners wait for GPU work before dropping; freeing the pool frees its sets.
        unsafe {
            self.program
                .ctx
                .device
                .destroy_descriptor_pool(self.pool, None)
        };
    }
}

/// One specialised pipeline of a [`Program`].
pub struct Pipeline {
    program: Arc<Program>,
    name: String,
    pipeline: vk::Pipeline,
    local_size: [u32; 3],
}

impl Pipeline {
    /// The workgroup size after specialisation.
    pub fn local_size(&self) -> [u32; 3] {
        self.local_size
    }

    /// Workgroups that cover `threads` invocations (rounded up per dimension).
    pub fn groups_for(&self, threads: [u32; 3]) -> [u32; 3] {
        [0, 1, 2].map(|i| threads[i].div_ceil(self.local_size[i]))
    }

    /// Records a dispatch of `groups` workgroups on descriptor set `set` of `sets` with
    /// `push` as push constants, inside a debug label carrying the pipeline's name.
    pub fn dispatch(
        &self,
        cmd: vk::CommandBuffer,
        sets: &DescriptorSets,
        set: usize,
        groups: [u32; 3],
        push: &[u8],
    ) {
        let program = &self.program;
        assert!(
            Arc::ptr_eq(program, &sets.program),
            "{}: descriptor sets of another program",
            self.name
        );
        assert_eq!(
            push.len() as u32,
            program.reflection.push_constant_size,
            "{}: push constant size",
            self.name
        );
        let d = &program.ctx.device;
        program.ctx.begin_label(cmd, &self.name);
        // SAFETY: cmd is recording; the set was bound with `DescriptorSets::bind`.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                program.layout,
                0,
                &[sets.sets[set]],
                &[],
            );
            if !push.is_empty() {
                d.cmd_push_constants(cmd, program.layout, vk::ShaderStageFlags::COMPUTE, 0, push);
            }
            d.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
        }
        program.ctx.end_label(cmd);
    }

    /// As [`Pipeline::dispatch`], with enough workgroups for `threads` invocations
    /// ([`Pipeline::groups_for`]); the shader bounds-checks the excess.
    pub fn dispatch_threads(
        &self,
        cmd: vk::CommandBuffer,
        sets: &DescriptorSets,
        set: usize,
        threads: [u32; 3],
        push: &[u8],
    ) {
        self.dispatch(cmd, sets, set, self.groups_for(threads), push);
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: owners wait for GPU work before dropping.
        unsafe {
            self.program
                .ctx
                .device
                .destroy_pipeline(self.pipeline, None)
        };
    }
}

/// One program with one pipeline and its descriptor sets: the shape of a pass that runs one
/// kernel.
pub struct ComputePipeline {
    pipeline: Pipeline,
    sets: DescriptorSets,
}

impl ComputePipeline {
    /// Builds `spirv`'s program and its pipeline specialised by `specialization`, with one
    /// descriptor set; all named `name`.
    pub fn new(
        ctx: &Arc<Context>,
        name: &str,
        spirv: &[u8],
        specialization: &Specialization,
    ) -> Result<Self> {
        Self::with_sets(ctx, name, spirv, specialization, 1)
    }

    /// As [`ComputePipeline::new`], with `sets` (at least 1) descriptor sets, bound with
    /// [`ComputePipeline::bind_set`] and dispatched with
    /// [`ComputePipeline::dispatch_threads_set`].
    pub fn with_sets(
        ctx: &Arc<Context>,
        name: &str,
        spirv: &[u8],
        specialization: &Specialization,
        sets: u32,
    ) -> Result<Self> {
        let program = Program::new(ctx, name, spirv)?;
        Ok(ComputePipeline {
            pipeline: program.pipeline(name, specialization)?,
            sets: program.descriptor_sets(name, sets)?,
        })
    }

    /// The pipeline.
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// Points the descriptor set at `resources`, one per binding in order.
    pub fn bind(&self, resources: &[(&str, Resource)]) -> Result<()> {
        self.sets.bind(0, resources)
    }

    /// Points descriptor set `set` at `resources`, as [`ComputePipeline::bind`].
    pub fn bind_set(&self, set: usize, resources: &[(&str, Resource)]) -> Result<()> {
        self.sets.bind(set, resources)
    }

    /// Records a dispatch covering `threads` invocations with `push` as push constants.
    pub fn dispatch_threads(&self, cmd: vk::CommandBuffer, threads: [u32; 3], push: &[u8]) {
        self.pipeline
            .dispatch_threads(cmd, &self.sets, 0, threads, push);
    }

    /// As [`ComputePipeline::dispatch_threads`], with descriptor set `set`.
    pub fn dispatch_threads_set(
        &self,
        cmd: vk::CommandBuffer,
        set: usize,
        threads: [u32; 3],
        push: &[u8],
    ) {
        self.pipeline
            .dispatch_threads(cmd, &self.sets, set, threads, push);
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
