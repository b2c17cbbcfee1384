//! Reference pass (`glsl/reference.comp`): the exact equation (1) of docs/method.md by brute
//! force over every texel of the map, on the GPU, or over the fitted SG sum evaluated at the
//! same texels (`sg-reference`), which separates the fit's error from the closed form's.
//!
//! The texels are split into chunks of about [`TERMS_PER_CHUNK`] pixel-texel terms and at
//! most [`MAX_LOOP_ITERATIONS`] texels, one submission each, so that a 1024x512 map over a 512x512 image (1.4e11 terms) never runs
//! into a device timeout; each chunk adds to a compensated (Kahan) per-pixel sum.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::gbuffer::GBufferPass;
use super::{spirv, workgroup_2d, MAX_LOOP_ITERATIONS};
use crate::envmap::EnvMap;
use crate::error::Result;
use crate::fabric::Fabric;
use crate::gpu::pipeline::{compute_barrier, Resource};
use crate::gpu::{Buffer, ComputePipeline, Context, Timestamps};
use crate::layouts::{FitTexel, ReferenceAccum, ReferenceParams};
use crate::sg::Lobe;

/// Pixel-texel terms per submission (about 0.25 s on lavapipe with 2 cores).
pub const TERMS_PER_CHUNK: u64 = 1 << 26;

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
    accum: Buffer,
    _texels: Buffer,
    width: u32,
    height: u32,
    map_width: u32,
    map_height: u32,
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
        let n = gbuffer.width as u64 * gbuffer.height as u64;
        let accum = Buffer::new(
            ctx,
            "reference accumulator",
            n * std::mem::size_of::<ReferenceAccum>() as u64,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let pipeline = ComputePipeline::new(ctx, "reference", spirv::REFERENCE, &workgroup_2d())?;
        pipeline.bind(&[
            Resource::Buffer(&gbuffer.buffer),
            Resource::Buffer(&texels),
            Resource::Buffer(&accum),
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
        })
    }

    /// Runs every chunk (one submission each), calling `progress(done, total)` after each;
    /// returns the GPU milliseconds summed over the chunks.
    pub fn run(&mut self, fabric: &Fabric, mut progress: impl FnMut(u64, u64)) -> Result<f64> {
        let total = self.map_width as u64 * self.map_height as u64;
        let pixels = (self.width as u64 * self.height as u64).max(1);
        // Each run integrates anew (as the Monte Carlo pass does): a second run of one pass
        // gives the same image, not twice it.
        self.accum.write(bytemuck::cast_slice(&vec![
            ReferenceAccum::default();
            pixels as usize
        ]))?;
        // Each invocation loops over the chunk's texels: at most MAX_LOOP_ITERATIONS.
        let chunk = (TERMS_PER_CHUNK / pixels).clamp(1, total.min(MAX_LOOP_ITERATIONS as u64));
        let mut timestamps = Timestamps::new(&self.ctx, 1)?;
        let mut gpu_ms = 0.0;
        let mut first = 0u64;
        let (albedo_kd, fabric_params) = fabric.gpu_params();
        while first < total {
            let count = chunk.min(total - first);
            let params = ReferenceParams {
                albedo_kd,
                fabric: fabric_params,
                dims: [self.width, self.height, 0, 0],
                map: [self.map_width, self.map_height, first as u32, count as u32],
            };
            self.ctx.submit_and_wait(|cmd| {
                timestamps.reset(cmd);
                timestamps.begin(cmd, "reference");
                self.pipeline.dispatch_threads(
                    cmd,
                    [self.width, self.height, 1],
                    bytemuck::bytes_of(&params),
                );
                timestamps.end(cmd);
                compute_barrier(&self.ctx, cmd);
                Ok(())
            })?;
            gpu_ms += timestamps.read()?.first().map(|t| t.1).unwrap_or(0.0);
            first += count;
            progress(first, total);
        }
        Ok(gpu_ms)
    }

    /// The integrated radiance, RGBA with A = 1 where covered.
    pub fn result(&self) -> Result<Vec<[f32; 4]>> {
        let accum: Vec<ReferenceAccum> = self.accum.read()?;
        Ok(accum
            .iter()
            .take((self.width * self.height) as usize)
            .map(|a| a.sum)
            .collect())
    }
}
