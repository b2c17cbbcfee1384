//! Reference pass (`glsl/reference.comp`): the exact equation (1) of docs/method.md by brute
//! force over every texel of the map, on the GPU, or over the fitted SG sum evaluated at the
//! same texels (`sg-reference`), which separates the fit's error from the closed form's.
//!
//! The texels are split into submissions by [`crate::frame::accumulate`]; each chunk adds to
//! a compensated (Kahan) per-pixel sum.
//!
//! A fabric that is the paper's model ([`Fabric::as_single`]) runs the single-thread path;
//! any other runs the full Sadeghi model (docs/method.md §6.1): a second pipeline of the same
//! shader, specialised by [`ReferenceSpec::FullModel`], reading the fabric and its tangent
//! samples ([`GpuFabric::pack`]) from two small buffers, with chunks sized for the loop over
//! the samples that every texel runs.

use std::sync::Arc;

use ash::vk;

use super::gbuffer::GBufferPass;
use super::{spirv, workgroup_2d};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::{Fabric, Scattering, TangentRule, MAX_TANGENT_SAMPLES, MAX_THREADS};
use crate::frame::{accumulate, accumulate_costing, Accumulator, Commands, FrameTimes, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets, Pipeline, Program, Timestamps};
use crate::layouts::{FitTexel, GpuFabric, GpuTangentSample, ReferenceParams};
use crate::model::visibility::MASKING_BLEND_DEG;
use crate::sg::Lobe;

crate::spec_constants! {
    /// Specialization constants of `glsl/reference.comp` beside [`super::Workgroup`].
    pub enum ReferenceSpec {
        /// `FULL_MODEL`: integrate the full Sadeghi model of the bound fabric (docs/method.md
        /// §6.1) instead of the paper's single thread.
        FullModel = 2,
        /// `MASKING_BLEND`: the width of the masking blend `u(d)`, radians
        /// ([`MASKING_BLEND_DEG`]).
        MaskingBlend = 3,
    }
}

/// Most tangent samples a fabric has ([`MAX_THREADS`] curves of [`MAX_TANGENT_SAMPLES`]):
/// the capacity of [`FullModelBuffers`]' sample buffer.
pub const MAX_FABRIC_SAMPLES: usize = MAX_THREADS * MAX_TANGENT_SAMPLES as usize;

/// The full model's inputs of a pass (the reference and Monte Carlo passes): one
/// [`GpuFabric`] and its tangent samples, in host-visible storage buffers sized for any
/// valid fabric, bound always (the single-thread path ignores them).
pub struct FullModelBuffers {
    /// The fabric (`fabrics[0]` in the shaders).
    pub fabric: Buffer,
    /// Its tangent samples, [`MAX_FABRIC_SAMPLES`] slots.
    pub samples: Buffer,
}

impl FullModelBuffers {
    /// Zeroed buffers named after `pass`.
    pub fn new(ctx: &Arc<Context>, pass: &str) -> Result<Self> {
        Ok(FullModelBuffers {
            fabric: Buffer::with_data(
                ctx,
                &format!("{pass} fabric"),
                &[GpuFabric::default()],
                vk::BufferUsageFlags::STORAGE_BUFFER,
            )?,
            samples: Buffer::with_data(
                ctx,
                &format!("{pass} tangent samples"),
                &[GpuTangentSample::default(); MAX_FABRIC_SAMPLES],
                vk::BufferUsageFlags::STORAGE_BUFFER,
            )?,
        })
    }

    /// Writes `fabric` and its tangent samples ([`GpuFabric::pack`]); returns the sample
    /// count. No submission may be reading the buffers.
    pub fn upload(&mut self, fabric: &Fabric) -> Result<u64> {
        let (packed, samples) = GpuFabric::pack(&[(fabric.clone(), TangentRule::Samples)]);
        if samples.len() > MAX_FABRIC_SAMPLES {
            return Err(Error::param(
                "tangent_samples",
                samples.len(),
                format!("a fabric has at most {MAX_FABRIC_SAMPLES} tangent samples"),
            ));
        }
        self.fabric.write(bytemuck::cast_slice(&packed))?;
        self.samples.write(bytemuck::cast_slice(&samples))?;
        Ok(samples.len() as u64)
    }
}

/// What the reference integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceSource {
    /// The map's texels.
    Map,
    /// The fitted SG sum at the map's texel centres.
    Lobes,
}

/// The texels the reference integrates: radiance times solid angle, and centre direction.
/// For [`ReferenceSource::Lobes`] the radiance is the SG sum at the centre, evaluated in f64
/// on the host (it is the same for every pixel).
pub fn reference_texels(env: &EnvMap, source: ReferenceSource, lobes: &[Lobe]) -> Vec<FitTexel> {
    let (w, h) = (env.width, env.height);
    let mut out = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        let omega = EnvMap::solid_angle(w, h, j);
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let l: [f64; 3] = match source {
                ReferenceSource::Map => env.texel(i, j).map(|x| x as f64),
                ReferenceSource::Lobes => lobes.iter().fold([0.0; 3], |acc, lobe| {
                    let v = lobe.eval(d);
                    [acc[0] + v[0], acc[1] + v[1], acc[2] + v[2]]
                }),
            };
            out.push(FitTexel {
                radiance_weight: [
                    (l[0] * omega) as f32,
                    (l[1] * omega) as f32,
                    (l[2] * omega) as f32,
                    omega as f32,
                ],
                direction: [d[0] as f32, d[1] as f32, d[2] as f32, 0.0],
            });
        }
    }
    out
}

/// The reference pipelines (the paper's model, and the full model once a fabric needs it),
/// the map's texels, the full model's fabric and samples, and the accumulator.
pub struct ReferencePass {
    ctx: Arc<Context>,
    single: Pipeline,
    full: Option<Pipeline>,
    sets: DescriptorSets,
    program: Arc<Program>,
    accum: Accumulator,
    _texels: Buffer,
    full_inputs: FullModelBuffers,
    width: u32,
    height: u32,
    map_width: u32,
    map_height: u32,
    source: ReferenceSource,
}

impl ReferencePass {
    /// Prepares the integration of `env` (or of `lobes` at its texels) for `gbuffer`.
    pub fn new(
        ctx: &Arc<Context>,
        gbuffer: &GBufferPass,
        env: &EnvMap,
        lobes: &[Lobe],
        source: ReferenceSource,
    ) -> Result<Self> {
        let texels = reference_texels(env, source, lobes);
        let texels = Buffer::with_data(
            ctx,
            "reference map texels",
            &texels,
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let accum = Accumulator::new(
            ctx,
            "reference accumulator",
            gbuffer.width as u64 * gbuffer.height as u64,
        )?;
        let full_inputs = FullModelBuffers::new(ctx, "reference")?;
        let program = Program::new(ctx, "reference", spirv::REFERENCE)?;
        let sets = program.descriptor_sets("reference", 1)?;
        sets.bind(
            0,
            &[
                ("GBufferBuf", Resource::Buffer(&gbuffer.buffer)),
                ("MapBuf", Resource::Buffer(&texels)),
                ("AccumBuf", Resource::Buffer(&accum.buffer)),
                ("FabricBuf", Resource::Buffer(&full_inputs.fabric)),
                ("TangentBuf", Resource::Buffer(&full_inputs.samples)),
            ],
        )?;
        let single = program.pipeline("reference", &specialization(false))?;
        Ok(ReferencePass {
            ctx: ctx.clone(),
            single,
            full: None,
            sets,
            program,
            accum,
            _texels: texels,
            full_inputs,
            width: gbuffer.width,
            height: gbuffer.height,
            map_width: env.width,
            map_height: env.height,
            source,
        })
    }

    /// Integrates anew with `fabric` ([`accumulate`]'s contract), calling
    /// `progress(done, total)` with the texels integrated; returns the pass's GPU time
    /// summed over the chunks, under [`ReferenceChunk`]'s name for this source. The paper's
    /// model when `fabric` is one ([`Fabric::as_single`]), else the full model (its pipeline
    /// built on first use). The error names an invalid parameter of `fabric`.
    pub fn run(
        &mut self,
        timestamps: &mut Timestamps,
        fabric: &Fabric,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        fabric.validate()?;
        if let Some(single) = fabric.as_single() {
            return match self.source {
                ReferenceSource::Map => self.run_chunks::<false>(timestamps, &single, progress),
                ReferenceSource::Lobes => self.run_chunks::<true>(timestamps, &single, progress),
            };
        }
        let samples = self.upload_full(fabric)?;
        match self.source {
            ReferenceSource::Map => self.run_full::<false>(timestamps, samples, progress),
            ReferenceSource::Lobes => self.run_full::<true>(timestamps, samples, progress),
        }
    }

    fn run_chunks<const LOBES: bool>(
        &self,
        timestamps: &mut Timestamps,
        fabric: &Scattering,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        let (albedo_kd, fabric_params) = fabric.gpu_params();
        let texels = self.map_width as u64 * self.map_height as u64;
        let chunk = |first: u64, count: u64| ReferenceChunk::<LOBES> {
            pass: self,
            pipeline: &self.single,
            params: ReferenceParams {
                albedo_kd,
                fabric: fabric_params,
                dims: [self.width, self.height, 0, 0],
                map: [self.map_width, self.map_height, first as u32, count as u32],
            },
        };
        accumulate(&self.ctx, timestamps, &self.accum, texels, chunk, progress)
    }

    /// Writes `fabric` and its tangent samples into the full model's buffers and builds its
    /// pipeline if needed; returns the sample count.
    fn upload_full(&mut self, fabric: &Fabric) -> Result<u64> {
        let samples = self.full_inputs.upload(fabric)?;
        if self.full.is_none() {
            self.full = Some(
                self.program
                    .pipeline("reference full model", &specialization(true))?,
            );
        }
        Ok(samples)
    }

    /// The full model's chunks: each texel loops over `samples` tangent samples, so a chunk
    /// holds `1 + samples` times fewer texels ([`accumulate_costing`]).
    fn run_full<const LOBES: bool>(
        &self,
        timestamps: &mut Timestamps,
        samples: u64,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        let Some(pipeline) = self.full.as_ref() else {
            unreachable!("upload_full builds the full model's pipeline")
        };
        let texels = self.map_width as u64 * self.map_height as u64;
        let chunk = |first: u64, count: u64| ReferenceChunk::<LOBES> {
            pass: self,
            pipeline,
            params: ReferenceParams {
                albedo_kd: [0.0; 4],
                fabric: [0.0; 4],
                dims: [self.width, self.height, 0, 0],
                map: [self.map_width, self.map_height, first as u32, count as u32],
            },
        };
        accumulate_costing(
            &self.ctx,
            timestamps,
            &self.accum,
            texels,
            1 + samples,
            chunk,
            progress,
        )
    }

    /// The per-pixel sums the pass accumulates into.
    pub fn accumulator(&self) -> &Accumulator {
        &self.accum
    }

    /// The integrated radiance, RGBA with A = 1 where covered.
    pub fn result(&self) -> Result<Vec<[f32; 4]>> {
        self.accum.result()
    }
}

/// One chunk of texels of a [`ReferencePass`]: `sg-reference` when it integrates the SG sum
/// (`LOBES`), else `reference`.
pub struct ReferenceChunk<'a, const LOBES: bool> {
    pass: &'a ReferencePass,
    pipeline: &'a Pipeline,
    params: ReferenceParams,
}

impl<const LOBES: bool> Pass for ReferenceChunk<'_, LOBES> {
    const NAME: &'static str = if LOBES { "sg-reference" } else { "reference" };

    fn record(&self, c: &Commands<'_>) {
        let pass = self.pass;
        self.pipeline.dispatch_threads(
            c.cmd,
            &pass.sets,
            0,
            [pass.width, pass.height, 1],
            bytemuck::bytes_of(&self.params),
        );
    }
}

/// The reference shader's specialization: the 2D workgroup, the full model or not, and the
/// masking blend's width.
fn specialization(full_model: bool) -> crate::gpu::Specialization {
    workgroup_2d()
        .set(ReferenceSpec::FullModel, full_model)
        .set(
            ReferenceSpec::MaskingBlend,
            MASKING_BLEND_DEG.to_radians() as f32,
        )
}
