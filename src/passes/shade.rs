//! Shade pass (`glsl/shade.comp`): SG-integrated cloth radiance per G-buffer texel, one
//! pipeline per effect set; in a scene of several objects, one dispatch per material, each
//! shading the pixels of its objects into one shared output.

use std::sync::Arc;

use ash::vk;

use super::azimuthal_table::{AzimuthalTable, TableConfig};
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

/// Whether lobes of sharpness up to `max_sharpness` can reach beyond the last column of
/// `table`: `lambda_phi = lambda cos(theta_i) cos(theta_xi) <= lambda`, so lobes no sharper
/// than the table's `lambda_max` never need the shader's path beyond it (docs/method.md §3).
pub fn lobes_beyond_table(max_sharpness: f64, table: &TableConfig) -> bool {
    max_sharpness.is_nan() || max_sharpness > table.lambda_max as f64
}

/// What a shade pipeline reads and writes.
pub struct ShadeBindings<'a> {
    /// The G-buffer, `width * height` texels: one object's, or a scene's composited one
    /// ([`super::composite::CompositePass`]) when `select_material`.
    pub gbuffer: &'a Buffer,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Background pixels show the map along the camera ray (built-in shapes and meshes),
    /// else 0.
    pub background_env: bool,
    /// Shade only the pixels whose object (`tangent.w` of the composited G-buffer) has the
    /// material of the dispatch, by `object_material`; off: every pixel.
    pub select_material: bool,
    /// The material of each object (one `u32` per object; bound, unread, when
    /// `select_material` is off).
    pub object_material: &'a Buffer,
    /// The lobes, a buffer of `GpuLobe`.
    pub lobes: &'a Buffer,
    /// Some lobe may be sharper than the table's last column ([`lobes_beyond_table`]); off,
    /// the shader's path beyond the table is compiled out.
    pub sharp_lobes: bool,
    /// The azimuthal table.
    pub table: &'a AzimuthalTable,
    /// The environment texture (for the background).
    pub environment: &'a Image,
    /// The output, one RGBA (radiance, coverage) per pixel, shared by every material.
    pub output: &'a Buffer,
}

/// One shade pipeline, specialised to one effect set; it writes into an output buffer it
/// does not own, so that several pipelines (one per material) can fill one image.
pub struct ShadePass {
    pipeline: ComputePipeline,
    width: u32,
    height: u32,
    table: TableConfig,
}

impl ShadePass {
    /// Prepares shading with `bindings`, evaluating `effects` (already reduced to what the
    /// fabric needs).
    pub fn new(
        ctx: &Arc<Context>,
        config: ShadeConfig,
        effects: Effects,
        bindings: &ShadeBindings,
    ) -> Result<Self> {
        config.validate()?;
        let (width, height) = (bindings.width, bindings.height);
        let pixels = width as u64 * height as u64;
        if bindings.output.size < pixels * 16 {
            return Err(Error::param(
                "shade output",
                bindings.output.name(),
                format!("smaller than {width}x{height} RGBA32F pixels"),
            ));
        }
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
                (8, bindings.background_env as u32),
                (9, effects.fresnel as u32),
                (10, bindings.select_material as u32),
                (11, bindings.sharp_lobes as u32),
            ],
        )?;
        pipeline.bind(&[
            Resource::Buffer(bindings.gbuffer),
            Resource::Buffer(bindings.lobes),
            Resource::Sampled(&bindings.table.image),
            Resource::Sampled(bindings.environment),
            Resource::Buffer(bindings.output),
            Resource::Buffer(bindings.object_material),
        ])?;
        Ok(ShadePass {
            pipeline,
            width,
            height,
            table: bindings.table.config,
        })
    }

    /// Records the shading of `lobe_count` lobes with `fabric`, of every pixel (or, with
    /// material selection, of material 0 and the background), timed as "shade".
    pub fn record(
        &self,
        cmd: vk::CommandBuffer,
        timestamps: &mut Timestamps,
        fabric: &Fabric,
        lobe_count: usize,
    ) {
        self.record_material(cmd, timestamps, "shade", fabric, lobe_count, 0);
    }

    /// Records the shading of the pixels of `material` (all pixels without material
    /// selection), timed as `label`.
    pub fn record_material(
        &self,
        cmd: vk::CommandBuffer,
        timestamps: &mut Timestamps,
        label: &str,
        fabric: &Fabric,
        lobe_count: usize,
        material: u32,
    ) {
        let (albedo_kd, fabric_params) = fabric.gpu_params();
        let params = ShadeParams {
            albedo_kd,
            fabric: fabric_params,
            table_lambda: self.table.shader_range(),
            dims: [
                self.width,
                self.height,
                lobe_count.min(MAX_LOBES) as u32,
                material,
            ],
        };
        timestamps.begin(cmd, label);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::passes::sg_fit::FitConfig;

    #[test]
    fn fitted_lobes_stay_within_the_default_table() {
        // The default frame compiles out the path beyond the table.
        let table = TableConfig::default();
        assert!(!lobes_beyond_table(
            FitConfig::default().lambda_max as f64,
            &table
        ));
        assert!(!lobes_beyond_table(table.lambda_max as f64, &table));
        assert!(lobes_beyond_table(table.lambda_max as f64 * 1.001, &table));
        assert!(lobes_beyond_table(f64::INFINITY, &table));
        assert!(lobes_beyond_table(f64::NAN, &table));
    }
}
