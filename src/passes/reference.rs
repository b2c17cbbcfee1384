//! Reference pass (`glsl/reference.comp`): the exact equation (1) of docs/method.md by brute
//! force over every texel of the map, on the GPU, or over the fitted SG sum evaluated at the
//! same texels (`sg-reference`), which separates the fit's error from the closed form's.
//!
//! The texels are split into submissions by [`crate::frame::accumulate`]; each chunk adds to
//! a compensated (Kahan) per-pixel sum.

use std::sync::Arc;

use ash::vk;

use super::gbuffer::GBufferPass;
use super::{spirv, workgroup_2d};
use crate::envmap::EnvMap;
use crate::error::Result;
use crate::fabric::Scattering;
use crate::frame::{accumulate, Accumulator, Commands, FrameTimes, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, ComputePipeline, Context, Timestamps};
use crate::layouts::{FitTexel, ReferenceParams};
use crate::sg::Lobe;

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

/// The reference pipeline, the map's texels and the accumulator.
pub struct ReferencePass {
    ctx: Arc<Context>,
    pipeline: ComputePipeline,
    accum: Accumulator,
    _texels: Buffer,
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
        let pipeline = ComputePipeline::new(ctx, "reference", spirv::REFERENCE, &workgroup_2d())?;
        pipeline.bind(&[
            Resource::Buffer(&gbuffer.buffer),
            Resource::Buffer(&texels),
            Resource::Buffer(&accum.buffer),
        ])?;
        Ok(ReferencePass {
            ctx: ctx.clone(),
            pipeline,
            accum,
            _texels: texels,
            width: gbuffer.width,
            height: gbuffer.height,
            map_width: env.width,
            map_height: env.height,
            source,
        })
    }

    /// Integrates anew with `fabric` ([`accumulate`]'s contract), calling
    /// `progress(done, total)` with the texels integrated; returns the pass's GPU time
    /// summed over the chunks, under [`ReferenceChunk`]'s name for this source.
    pub fn run(
        &self,
        timestamps: &mut Timestamps,
        fabric: &Scattering,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        match self.source {
            ReferenceSource::Map => self.run_chunks::<false>(timestamps, fabric, progress),
            ReferenceSource::Lobes => self.run_chunks::<true>(timestamps, fabric, progress),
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
            params: ReferenceParams {
                albedo_kd,
                fabric: fabric_params,
                dims: [self.width, self.height, 0, 0],
                map: [self.map_width, self.map_height, first as u32, count as u32],
            },
        };
        accumulate(&self.ctx, timestamps, &self.accum, texels, chunk, progress)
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
    params: ReferenceParams,
}

impl<const LOBES: bool> Pass for ReferenceChunk<'_, LOBES> {
    const NAME: &'static str = if LOBES { "sg-reference" } else { "reference" };

    fn record(&self, c: &Commands<'_>) {
        let pass = self.pass;
        pass.pipeline.dispatch_threads(
            c.cmd,
            [pass.width, pass.height, 1],
            bytemuck::bytes_of(&self.params),
        );
    }
}
