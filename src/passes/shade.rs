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

/// Which effects of the model are evaluated; each reaches the shader as a specialization
/// constant, so a disabled effect is compiled out (no ALU, no table fetches).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Effects {
    /// Surface reflection.
    pub surface: bool,
    /// Volume scattering, Gaussian part `(1 - k_d) g(gamma_v)`.
    pub volume: bool,
    /// Volume scattering, isotropic part `k_d`.
    pub isotropic: bool,
    /// Schlick Fresnel (off: `F_r = F_t = 1`).
    pub fresnel: bool,
}

/// Names of the effects on the command line, in order.
pub const EFFECT_NAMES: [&str; 4] = ["surface", "volume", "kd", "fresnel"];

impl Effects {
    /// Every effect.
    pub const ALL: Effects = Effects {
        surface: true,
        volume: true,
        isotropic: true,
        fresnel: true,
    };

    /// Parses a comma-separated list of [`EFFECT_NAMES`] (or `all`); unlisted effects are off.
    pub fn parse(list: &str) -> Result<Effects> {
        let mut e = Effects {
            surface: false,
            volume: false,
            isotropic: false,
            fresnel: false,
        };
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name {
                "all" => e = Effects::ALL,
                "surface" => e.surface = true,
                "volume" => e.volume = true,
                "kd" => e.isotropic = true,
                "fresnel" => e.fresnel = true,
                other => {
                    return Err(Error::param(
                        "effects",
                        other,
                        format!("unknown effect; known: all, {}", EFFECT_NAMES.join(", ")),
                    ))
                }
            }
        }
        if !(e.surface || e.volume || e.isotropic) {
            return Err(Error::param(
                "effects",
                list,
                "enable at least one of surface, volume, kd",
            ));
        }
        Ok(e)
    }

    /// These effects less those the fabric's parameters make zero: the volume's Gaussian part
    /// when the albedo is 0 or k_d = 1, its isotropic part when the albedo is 0 or k_d = 0.
    pub fn effective(self, fabric: &Fabric) -> Effects {
        let dark = fabric.albedo.iter().all(|a| *a == 0.0);
        Effects {
            volume: self.volume && !dark && fabric.kd < 1.0,
            isotropic: self.isotropic && !dark && fabric.kd > 0.0,
            ..self
        }
    }

    /// Highest power p of `cos(phi_d / 2)` the table must hold for these effects.
    pub fn table_powers(self) -> u32 {
        match (self.fresnel, self.volume || self.isotropic, self.surface) {
            (true, true, _) => 10,
            (true, false, true) => 6,
            (false, _, true) => 1,
            _ => 0,
        }
    }
}

impl Default for Effects {
    fn default() -> Self {
        Effects::ALL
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
    /// Effects evaluated (before [`Effects::effective`]).
    pub effects: Effects,
    /// Switch off effects the fabric's parameters make zero ([`Effects::effective`]).
    pub auto_effects: bool,
}

impl Default for ShadeConfig {
    fn default() -> Self {
        ShadeConfig {
            intervals: 4,
            lambda_phi: LambdaPhiMode::PerNode,
            effects: Effects::ALL,
            auto_effects: true,
        }
    }
}

impl ShadeConfig {
    /// The effects a frame with `fabric` evaluates.
    pub fn effects_for(&self, fabric: &Fabric) -> Effects {
        if self.auto_effects {
            self.effects.effective(fabric)
        } else {
            self.effects
        }
    }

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
    /// environment texture (for the background of built-in shapes), evaluating `effects`
    /// (already reduced to what the fabric needs).
    pub fn new(
        ctx: &Arc<Context>,
        config: ShadeConfig,
        effects: Effects,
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
                (4, effects.surface as u32),
                (5, effects.volume as u32),
                (6, effects.isotropic as u32),
                (7, (config.lambda_phi == LambdaPhiMode::Frozen) as u32),
                (8, gbuffer.is_shape() as u32),
                (9, effects.fresnel as u32),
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
        let (albedo_kd, fabric_params) = fabric.gpu_params();
        let params = ShadeParams {
            albedo_kd,
            fabric: fabric_params,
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
