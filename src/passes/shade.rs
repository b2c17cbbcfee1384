//! Shade pass (`glsl/shade.comp`): SG-integrated cloth radiance per G-buffer texel.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::azimuthal_table::AzimuthalTable;
use super::gbuffer::GBufferPass;
use super::{groups, spirv, WORKGROUP_2D};
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::gpu::pipeline::Resource;
use crate::gpu::{Binding, Buffer, ComputePipeline, Context, Image, Timestamps};
use crate::layouts::ShadeParams;
use crate::sg::MAX_LOBES;

/// Largest number of quadrature intervals accepted.
pub const MAX_INTERVALS: u32 = 64;

/// How `lambda_phi`, the azimuthal sharpness of a lobe, is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LambdaPhiMode {
    /// `lambda cos(theta_node) cos(theta_xi)` at every quadrature node (exact factorisation).
    #[default]
    PerNode,
    /// `lambda cos^2(theta_xi)` once per lobe (Xu et al.).
    Frozen,
}

/// Which terms of the model are evaluated; each reaches the shader as a specialization
/// constant, so a disabled term is compiled out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Terms {
    /// Surface reflection.
    pub surface: bool,
    /// Volume scattering, Gaussian part `(1 - k_d) g(gamma_v)`.
    pub volume: bool,
    /// Volume scattering, isotropic part `k_d`.
    pub isotropic: bool,
}

impl Terms {
    /// Every term.
    pub const ALL: Terms = Terms {
        surface: true,
        volume: true,
        isotropic: true,
    };
}

impl Default for Terms {
    fn default() -> Self {
        Terms::ALL
    }
}

/// Settings of the shade pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeConfig {
    /// Piecewise-linear quadrature intervals in theta_i (the paper uses 4; views within 30
    /// degrees of the thread axis get twice as many).
    pub intervals: u32,
    /// Azimuthal sharpness mode.
    pub lambda_phi: LambdaPhiMode,
    /// Terms evaluated.
    pub terms: Terms,
}

impl Default for ShadeConfig {
    fn default() -> Self {
        ShadeConfig {
            intervals: 4,
            lambda_phi: LambdaPhiMode::PerNode,
            terms: Terms::ALL,
        }
    }
}

impl ShadeConfig {
    /// Checks the interval count.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_INTERVALS).contains(&self.intervals) {
            return Err(Error::param(
                "intervals",
                self.intervals,
                format!("must lie in 1..={MAX_INTERVALS}"),
            ));
        }
        Ok(())
    }
}

/// The shade pipeline and its output buffer of RGBA radiance (A = coverage).
pub struct ShadePass {
    pipeline: ComputePipeline,
    /// Output, host-visible, one RGBA per pixel.
    pub output: Buffer,
    width: u32,
    height: u32,
    table: crate::passes::azimuthal_table::TableConfig,
}

impl ShadePass {
    /// Prepares shading of `gbuffer` with `lobes` (a buffer of `GpuLobe`), the table and the
    /// environment texture (for the background of built-in shapes).
    pub fn new(
        ctx: &Arc<Context>,
        config: ShadeConfig,
        gbuffer: &GBufferPass,
        lobes: &Buffer,
        table: &AzimuthalTable,
        environment: &Image,
    ) -> Result<Self> {
        config.validate()?;
        let (width, height) = (gbuffer.width, gbuffer.height);
        let output = Buffer::new(
            ctx,
            "shade output",
            width as u64 * height as u64 * 16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let pipeline = ComputePipeline::new(
            ctx,
            "shade",
            spirv::SHADE,
            &[
                Binding::StorageBuffer,
                Binding::StorageBuffer,
                Binding::SampledImage,
                Binding::SampledImage,
                Binding::StorageBuffer,
            ],
            std::mem::size_of::<ShadeParams>() as u32,
            &[
                (0, WORKGROUP_2D[0]),
                (1, WORKGROUP_2D[1]),
                (2, config.intervals),
                (3, MAX_LOBES as u32),
                (4, config.terms.surface as u32),
                (5, config.terms.volume as u32),
                (6, config.terms.isotropic as u32),
                (7, (config.lambda_phi == LambdaPhiMode::Frozen) as u32),
                (8, gbuffer.is_shape() as u32),
            ],
        )?;
        pipeline.bind(&[
            Resource::Buffer(&gbuffer.buffer),
            Resource::Buffer(lobes),
            Resource::Sampled(&table.image),
            Resource::Sampled(environment),
            Resource::Buffer(&output),
        ])?;
        Ok(ShadePass {
            pipeline,
            output,
            width,
            height,
            table: table.config,
        })
    }

    /// Records the shading of `lobe_count` lobes with `fabric`.
    pub fn record(
        &self,
        cmd: vk::CommandBuffer,
        timestamps: &mut Timestamps,
        fabric: &Fabric,
        lobe_count: usize,
    ) {
        let params = ShadeParams {
            albedo_kd: [
                fabric.albedo[0] as f32,
                fabric.albedo[1] as f32,
                fabric.albedo[2] as f32,
                fabric.kd as f32,
            ],
            fabric: [
                fabric.f0() as f32,
                fabric.gamma_s as f32,
                fabric.gamma_v as f32,
                0.0,
            ],
            table_lambda: self.table.shader_range(),
            dims: [self.width, self.height, lobe_count.min(MAX_LOBES) as u32, 0],
        };
        timestamps.begin(cmd, "shade");
        self.pipeline.dispatch(
            cmd,
            [
                groups(self.width, WORKGROUP_2D[0]),
                groups(self.height, WORKGROUP_2D[1]),
                1,
            ],
            bytemuck::bytes_of(&params),
        );
        timestamps.end(cmd);
    }
}
