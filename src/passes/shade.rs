//! Shade pass (`glsl/shade.comp`): SG-integrated cloth radiance per G-buffer texel with the
//! paper's one-thread model. One [`ShadeProgram`] holds this program, the full model's
//! ([`super::shade_full`], `glsl/shade_full.comp`) and their descriptor sets; it yields one
//! pipeline per effect set ([`ShadePass`]). In a scene of several objects, one dispatch per
//! material, each shading the pixels of its objects into one shared output.

use std::sync::Arc;

use super::azimuthal_table::AzimuthalTable;
pub use super::shade_full::ShadeModel;
use super::{spirv, workgroup_2d};
use crate::config::{Effects, LambdaPhiMode, Pieces, ShadeConfig, TableConfig};
use crate::error::{Error, Result};
use crate::fabric::{Fabric, FresnelMode};
use crate::frame::{Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets, Image, Pipeline, Program};
use crate::layouts::ShadeParams;
use crate::model::terms::Term;
use crate::sg::{LOBE_BUFFER_BYTES, MAX_LOBES};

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
    /// Each material's fabric, a buffer of `GpuFabric` (read by the full model's pipelines).
    pub fabrics: &'a Buffer,
    /// The materials' tangent samples, a buffer of `GpuTangentSample`.
    pub tangent_samples: &'a Buffer,
    /// The lobes, a buffer of [`LOBE_BUFFER_BYTES`] with uniform-buffer usage
    /// ([`crate::sg::gpu_lobe_block`]).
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

crate::spec_constants! {
    /// Specialization constants of `glsl/shade.comp` beside [`super::Workgroup`], which
    /// `glsl/shade_full.comp` shares (`glsl/include/shade_lobe.glsl`).
    pub enum ShadeSpec {
        /// `INTERVALS`: the quadrature intervals of a part ([`ShadeConfig::intervals`]).
        Intervals = 2,
        /// `MAX_LOBES` ([`MAX_LOBES`]).
        MaxLobes = 3,
        /// `ENABLE_SURFACE` ([`Effects::term`] of [`Term::Surface`]).
        EnableSurface = 4,
        /// `ENABLE_VOLUME` ([`Effects::term`] of [`Term::VolumeGaussian`]).
        EnableVolume = 5,
        /// `ENABLE_ISOTROPIC` ([`Effects::term`] of [`Term::VolumeIsotropic`]).
        EnableIsotropic = 6,
        /// `FROZEN_LAMBDA_PHI` ([`LambdaPhiMode::Frozen`]).
        FrozenLambdaPhi = 7,
        /// `BACKGROUND_ENV` ([`ShadeBindings::background_env`]).
        BackgroundEnv = 8,
        /// `FRESNEL` ([`Effects::fresnel`]).
        Fresnel = 9,
        /// `SELECT_MATERIAL` ([`ShadeBindings::select_material`]).
        SelectMaterial = 10,
        /// `SHARP_LOBES` ([`ShadeBindings::sharp_lobes`]).
        SharpLobes = 11,
        /// `FRESNEL_POLYNOMIAL` (the fabric's [`FresnelMode::Exact`], as the polynomial of
        /// [`Scattering::fresnel_polynomial`](crate::fabric::Scattering::fresnel_polynomial); off: Schlick's formula).
        FresnelPolynomial = 12,
        /// `TABLE_AT_NODES`: every node reads the table ([`LambdaPhiMode::PerNode`],
        /// [`LambdaPhiMode::Frozen`]); off, each part reads it at three points
        /// ([`LambdaPhiMode::Interpolated`]).
        TableAtNodes = 17,
        /// `QUADRATIC_PIECES`: the parabola through each pair of intervals
        /// ([`Pieces::Quadratic`]); off, linear pieces.
        QuadraticPieces = 18,
    }
}

impl ShadeSpec {
    /// The constant that switches `term` on.
    pub const fn enable(term: Term) -> ShadeSpec {
        match term {
            Term::Surface => ShadeSpec::EnableSurface,
            Term::VolumeGaussian => ShadeSpec::EnableVolume,
            Term::VolumeIsotropic => ShadeSpec::EnableIsotropic,
        }
    }
}

/// The shade program bound to one set of resources; [`ShadeProgram::pass`] specialises it.
pub struct ShadeProgram {
    paper: (Arc<Program>, Arc<DescriptorSets>),
    full: (Arc<Program>, Arc<DescriptorSets>),
    width: u32,
    height: u32,
    table: TableConfig,
    background_env: bool,
    select_material: bool,
    sharp_lobes: bool,
}

impl ShadeProgram {
    /// Builds the program and binds its descriptor set to `bindings`.
    pub fn new(ctx: &Arc<Context>, bindings: &ShadeBindings) -> Result<Self> {
        let (width, height) = (bindings.width, bindings.height);
        let pixels = width as u64 * height as u64;
        if bindings.output.size < pixels * 16 {
            return Err(Error::param(
                "shade output",
                bindings.output.name(),
                format!("smaller than {width}x{height} RGBA32F pixels"),
            ));
        }
        if bindings.lobes.size < LOBE_BUFFER_BYTES {
            return Err(Error::param(
                "shade lobes",
                bindings.lobes.name(),
                format!(
                    "{} bytes; the shade passes read a block of {LOBE_BUFFER_BYTES}",
                    bindings.lobes.size
                ),
            ));
        }
        // The bindings of both programs, then the full model's two.
        let resources = [
            ("GBufferBuf", Resource::Buffer(bindings.gbuffer)),
            ("LobeBuf", Resource::Buffer(bindings.lobes)),
            ("azimuthal_table", Resource::Sampled(&bindings.table.image)),
            ("environment", Resource::Sampled(bindings.environment)),
            ("OutBuf", Resource::Buffer(bindings.output)),
            (
                "ObjectMaterialBuf",
                Resource::Buffer(bindings.object_material),
            ),
            ("FabricBuf", Resource::Buffer(bindings.fabrics)),
            ("SampleBuf", Resource::Buffer(bindings.tangent_samples)),
        ];
        let program = |name: &str, code: &[u8], resources: &[(&str, Resource)]| -> Result<_> {
            let program = Program::new(ctx, name, code)?;
            let sets = program.descriptor_sets(name, 1)?;
            sets.bind(0, resources)?;
            Ok((program, Arc::new(sets)))
        };
        Ok(ShadeProgram {
            paper: program("shade", spirv::SHADE, &resources[..6])?,
            full: program("shade_full", spirv::SHADE_FULL, &resources)?,
            width,
            height,
            table: bindings.table.config,
            background_env: bindings.background_env,
            select_material: bindings.select_material,
            sharp_lobes: bindings.sharp_lobes,
        })
    }

    /// The pipeline evaluating `effects` (already reduced to what the fabric needs) with
    /// `config`, Fresnel by `fresnel` (the polynomial of the push constants for
    /// [`FresnelMode::Exact`], Schlick's formula otherwise).
    pub fn pass(
        &self,
        config: ShadeConfig,
        effects: Effects,
        fresnel: FresnelMode,
        model: ShadeModel,
    ) -> Result<ShadePass> {
        config.validate()?;
        let mut specialization = workgroup_2d()
            .set(ShadeSpec::Intervals, config.intervals)
            .set(ShadeSpec::MaxLobes, MAX_LOBES as u32)
            .set(
                ShadeSpec::QuadraticPieces,
                config.pieces == Pieces::Quadratic,
            );
        for term in Term::ALL {
            specialization = specialization.set(ShadeSpec::enable(term), effects.term(term));
        }
        let specialization = super::bessel_fast(super::basis_weights(super::shared_constants(
            specialization,
        )))
        .set(
            ShadeSpec::FrozenLambdaPhi,
            config.lambda_phi == LambdaPhiMode::Frozen,
        )
        .set(ShadeSpec::BackgroundEnv, self.background_env)
        .set(ShadeSpec::Fresnel, effects.fresnel)
        .set(ShadeSpec::SelectMaterial, self.select_material)
        .set(ShadeSpec::SharpLobes, self.sharp_lobes)
        .set(ShadeSpec::FresnelPolynomial, fresnel == FresnelMode::Exact)
        .set(
            ShadeSpec::TableAtNodes,
            config.lambda_phi != LambdaPhiMode::Interpolated,
        );
        let (name, (program, sets), specialization) = if model.full {
            let s = super::shade_full::specialise(specialization, model, &config);
            ("shade_full", &self.full, s)
        } else {
            ("shade", &self.paper, specialization)
        };
        Ok(ShadePass {
            pipeline: program.pipeline(name, &specialization)?,
            config,
            model,
            sets: sets.clone(),
            width: self.width,
            height: self.height,
            table: self.table,
        })
    }
}

/// One shade pipeline, specialised to one effect set; it writes into an output buffer it
/// does not own, so that several pipelines (one per material) can fill one image.
pub struct ShadePass {
    pipeline: Pipeline,
    sets: Arc<DescriptorSets>,
    width: u32,
    height: u32,
    table: TableConfig,
    config: ShadeConfig,
    model: ShadeModel,
}

impl ShadePass {
    /// The shading of `lobe_count` lobes with `fabric` of the pixels of `material` (all
    /// pixels without material selection), as a pass to record: one dispatch for the paper's
    /// model, as many as lavapipe's loop limit needs for the full model
    /// ([`super::shade_full::lobes_per_dispatch`], which refuses a fabric of which one lobe
    /// alone is too long). Lobes `first_spot` on are the map's sources, shaded as spot lights
    /// ([`crate::sg::GPU_SPOT`]). The background shows the map turned by `background_turns`
    /// ([`ShadeParams::fresnel_high`]).
    pub fn material(
        &self,
        fabric: &Fabric,
        lobe_count: usize,
        first_spot: u32,
        material: u32,
        background_turns: f32,
    ) -> Result<ShadeMaterial<'_>> {
        let lobe_count = lobe_count.min(MAX_LOBES) as u32;
        let lobes_per_dispatch = if self.model.full {
            super::shade_full::lobes_per_dispatch(fabric, &self.config, self.model)?
        } else {
            lobe_count.max(1)
        };
        let scattering = fabric.scattering(0);
        let (albedo_kd, fabric_params) = scattering.gpu_params();
        let b = scattering.fresnel_polynomial().map(|x| x as f32);
        Ok(ShadeMaterial {
            pass: self,
            band: [0, 1],
            lobes_per_dispatch,
            params: ShadeParams {
                albedo_kd,
                fabric: fabric_params,
                table_lambda: self.table.shader_range(),
                dims: [self.width, self.height, lobe_count, material],
                fresnel_low: [b[1], b[2], b[3], b[4]],
                fresnel_high: [
                    b[5],
                    background_turns,
                    first_spot.min(lobe_count) as f32,
                    0.0,
                ],
                lobe_range: [0, lobe_count, 1, 0],
            },
        })
    }
}

// A band packs its first row and its step in 16 bits each (`ShadeParams::lobe_range.w`).
const _: () = assert!(crate::config::MAX_IMAGE_SIDE < 1 << 16);

/// One material's dispatches of a [`ShadePass`] ([`ShadePass::material`]): every row, or
/// a band of them.
#[derive(Clone, Copy)]
pub struct ShadeMaterial<'a> {
    pass: &'a ShadePass,
    params: ShadeParams,
    // The rows shaded: every band[1]-th from band[0].
    band: [u32; 2],
    lobes_per_dispatch: u32,
}

impl ShadeMaterial<'_> {
    /// The same shading of band `k` of `bands` (`1..=MAX_IMAGE_SIDE`): every `bands`-th
    /// row from row `k`, so that each band samples the whole image. Every pixel is shaded as
    /// in the whole image: the bands recorded one after the other (in any submissions) give
    /// the same texels.
    pub fn band(&self, k: u32, bands: u32) -> Self {
        let bands = bands.clamp(1, crate::config::MAX_IMAGE_SIDE);
        ShadeMaterial {
            band: [k.min(bands), bands],
            ..*self
        }
    }

    /// Whether this is the full model's shading (seconds for a large frame, where the paper's
    /// takes milliseconds).
    pub fn is_full_model(&self) -> bool {
        self.pass.model.full
    }

    /// Image rows.
    pub fn height(&self) -> u32 {
        self.pass.height
    }

    /// The lobe range `[first, end)` of each dispatch, every lobe in one of them (one empty
    /// range for no lobes: the background is still written).
    pub fn lobe_ranges(&self) -> Vec<(u32, u32)> {
        let count = self.params.dims[2];
        let step = self.lobes_per_dispatch.max(1);
        let mut ranges: Vec<(u32, u32)> = (0..count)
            .step_by(step as usize)
            .map(|first| (first, (first + step).min(count)))
            .collect();
        if ranges.is_empty() {
            ranges.push((0, 0));
        }
        ranges
    }
}

impl Pass for ShadeMaterial<'_> {
    const NAME: &'static str = "shade";

    fn record(&self, c: &Commands<'_>) {
        let pass = self.pass;
        let [first_row, step] = self.band;
        let rows = pass.height.saturating_sub(first_row).div_ceil(step);
        if rows == 0 {
            return;
        }
        let ranges = self.lobe_ranges();
        for (k, &(first, end)) in ranges.iter().enumerate() {
            if k > 0 {
                // The next dispatch adds to this one's partial sums.
                c.barrier();
            }
            let last = k + 1 == ranges.len();
            let params = ShadeParams {
                lobe_range: [first, end, last as u32, first_row | step << 16],
                ..self.params
            };
            pass.pipeline.dispatch_threads(
                c.cmd,
                &pass.sets,
                0,
                [pass.width, rows, 1],
                bytemuck::bytes_of(&params),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FitConfig;

    #[test]
    fn term_switches_follow_the_term_order() {
        // docs of `Term`: the ENABLE_* constants are consecutive, in index order.
        for term in Term::ALL {
            assert_eq!(
                ShadeSpec::enable(term) as u32,
                ShadeSpec::EnableSurface as u32 + term.index() as u32,
                "{term:?}"
            );
        }
    }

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
