//! Monte Carlo pass (`glsl/monte_carlo.comp`): the baseline a user would pick instead of
//! the SG method, and what a production path tracer does for one bounce of environment light.
//! Equation (1) of docs/method.md is estimated with N directions per pixel drawn by a
//! [`Sampling`] strategy (docs/method.md §2.1):
//!
//! - [`Sampling::Map`]: importance sampling of the environment map in proportion to
//!   `max(r, g, b) * omega`, through an alias table built on the host in f64; every sample
//!   is a texel centre;
//! - [`Sampling::Bsdf`]: importance sampling of the cloth model by a mixture over its three
//!   parts (f64 twin: [`crate::reference::sampling`]); a continuous direction sees the map as
//!   a piecewise-constant integrand, the term `f_s cos L omega_mid` of its texel spread
//!   evenly over the texel's true solid angle;
//! - [`Sampling::Mis`] (the default): both, alternating, combined by the power heuristic with
//!   weights that depend on the texel only.
//!
//! Each is unbiased for exactly the sum the reference pass computes: its difference from the
//! reference is pure sampling noise, with a standard deviation falling as `1/sqrt(N)`.
//! Samples are split into submissions by [`crate::frame::accumulate`].
//!
//! A fabric that is not the paper's model ([`Fabric::as_single`]) is estimated with the full
//! Sadeghi model (docs/method.md §6.2) by every strategy: a second pipeline of the same
//! shader ([`MonteCarloSpec::FullModel`]) reads the fabric and its tangent samples
//! ([`FullModelBuffers`]) and evaluates the full integrand at the texels the samples land in;
//! its BSDF samples pick a tangent sample in proportion to its weight and draw from that
//! thread's mixture in the tilted frame.

use std::sync::Arc;

use ash::vk;

use super::gbuffer::GBufferPass;
use super::reference::FullModelBuffers;
use super::{spirv, workgroup_2d};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::{Fabric, Scattering, MAX_THREADS};
use crate::frame::{accumulate_costing, Accumulator, Commands, FrameTimes, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets, Pipeline, Program, Timestamps};
use crate::layouts::{MonteCarloParams, MonteCarloRadiance, MonteCarloTexel};
use crate::model::visibility::MASKING_BLEND_DEG;
use crate::reference::sampling::{
    alternating_counts, MixtureTable, MIN_COS_THETA, MIXTURE_ENTRIES, MIXTURE_FLOOR,
};

/// Largest sample count per pixel accepted.
pub const MAX_SAMPLES: u32 = 1 << 20;

/// Which directions the Monte Carlo pass draws (docs/method.md §2.1). Serialised by
/// [`Sampling::name`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// Texels of the map, in proportion to `max(rgb)` times solid angle.
    Map,
    /// Directions from a mixture that follows the cloth model's three parts.
    Bsdf,
    /// Both, sample `k` from the map when `k` is even and from the model when odd, combined
    /// by multiple importance sampling (power heuristic).
    #[default]
    Mis,
}

impl Sampling {
    /// Every strategy, in the order reports list them.
    pub const ALL: [Sampling; 3] = [Sampling::Map, Sampling::Bsdf, Sampling::Mis];

    /// The name at the interfaces: `map`, `bsdf`, `mis`.
    pub fn name(self) -> &'static str {
        match self {
            Sampling::Map => "map",
            Sampling::Bsdf => "bsdf",
            Sampling::Mis => "mis",
        }
    }

    /// The strategy called `name` (see [`Sampling::name`]).
    pub fn from_name(name: &str) -> Result<Self> {
        Sampling::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| Error::param("sampling", name, "must be map, bsdf or mis"))
    }

    /// The samples `(n_map, n_bsdf)` each strategy gets of `samples` directions.
    pub fn counts(self, samples: u32) -> (u32, u32) {
        match self {
            Sampling::Map => (samples, 0),
            Sampling::Bsdf => (0, samples),
            Sampling::Mis => alternating_counts(samples),
        }
    }

    /// The shader's code (`SAMPLING_*` in `glsl/include/layouts.glsl`).
    fn id(self) -> u32 {
        match self {
            Sampling::Map => 0,
            Sampling::Bsdf => 1,
            Sampling::Mis => 2,
        }
    }
}

impl std::fmt::Display for Sampling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The alias table of `env`: texel `k` is drawn with probability `p_k = w_k / W`, where
/// `w_k = max(L_k) omega_k` and `W = sum w_k`; its estimator weight is `L_k omega_k / p_k`.
/// Returns the slots and `W` (0 for a black map, whose slots all weigh 0).
pub fn alias_table(env: &EnvMap) -> (Vec<MonteCarloTexel>, f64) {
    let (w, h) = (env.width, env.height);
    let n = (w * h) as usize;
    let mut weights = Vec::with_capacity(n);
    let mut slots = Vec::with_capacity(n);
    for j in 0..h {
        let omega = EnvMap::solid_angle(w, h, j);
        for i in 0..w {
            let l = env.texel(i, j).map(|x| x.max(0.0) as f64);
            let d = EnvMap::direction(w, h, i, j);
            weights.push(l[0].max(l[1]).max(l[2]) * omega);
            slots.push((l, d));
        }
    }
    let total: f64 = weights.iter().sum();
    let mut out: Vec<MonteCarloTexel> = slots
        .iter()
        .zip(&weights)
        .enumerate()
        .map(|(k, ((l, d), &wk))| {
            let m = l[0].max(l[1]).max(l[2]);
            // L omega / p = L omega W / (max(L) omega) = (L / max(L)) W.
            let weight = if wk > 0.0 {
                [l[0] / m * total, l[1] / m * total, l[2] / m * total]
            } else {
                [0.0; 3]
            };
            MonteCarloTexel {
                direction_keep: [d[0] as f32, d[1] as f32, d[2] as f32, 1.0],
                weight: [weight[0] as f32, weight[1] as f32, weight[2] as f32, 0.0],
                alias: [k as u32, 0, 0, 0],
            }
        })
        .collect();
    if total <= 0.0 {
        return (out, 0.0);
    }
    // Vose's method: slots whose scaled probability is below 1 borrow the rest from one
    // above 1.
    let mut q: Vec<f64> = weights.iter().map(|wk| wk * n as f64 / total).collect();
    let (mut small, mut large): (Vec<usize>, Vec<usize>) = (0..n).partition(|&k| q[k] < 1.0);
    while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
        small.pop();
        out[s].direction_keep[3] = q[s] as f32;
        out[s].alias[0] = l as u32;
        q[l] -= 1.0 - q[s];
        if q[l] < 1.0 {
            large.pop();
            small.push(l);
        }
    }
    // What is left is 1 up to rounding.
    for k in small.into_iter().chain(large) {
        out[k].direction_keep[3] = 1.0;
        out[k].alias[0] = k as u32;
    }
    (out, total)
}

/// What the BSDF strategy needs of each texel of `env`, whose alias table has total weight
/// `total` (0 for a black map): the radiance of the piecewise-constant integrand
/// `L omega_mid / omega_exact` and the map strategy's density per solid angle
/// `p_k / omega_exact` (0 everywhere for a black map). docs/method.md §2.1.
pub fn texel_radiance(env: &EnvMap, total: f64) -> Vec<MonteCarloRadiance> {
    let (w, h) = (env.width, env.height);
    let mut out = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        let omega = EnvMap::solid_angle(w, h, j);
        let exact = EnvMap::exact_solid_angle(w, h, j);
        for i in 0..w {
            let l = env.texel(i, j).map(|x| x.max(0.0) as f64);
            let m = l[0].max(l[1]).max(l[2]);
            let density = if total > 0.0 {
                m * omega / total / exact
            } else {
                0.0
            };
            let r = l.map(|x| (x * omega / exact) as f32);
            out.push(MonteCarloRadiance {
                radiance_density: [r[0], r[1], r[2], density as f32],
            });
        }
    }
    out
}

crate::spec_constants! {
    /// Specialization constants of `glsl/monte_carlo.comp` beside [`super::Workgroup`].
    pub enum MonteCarloSpec {
        /// `MIXTURE_FLOOR` ([`MIXTURE_FLOOR`]).
        MixtureFloor = 2,
        /// `MIN_COS_THETA` ([`MIN_COS_THETA`]).
        MinCosTheta = 3,
        /// `MIXTURE_ENTRIES` ([`MIXTURE_ENTRIES`]).
        MixtureEntries = 4,
        /// `FULL_MODEL`: estimate the full Sadeghi model of the bound fabric (docs/method.md
        /// §6.2) instead of the paper's single thread.
        FullModel = 5,
        /// `MASKING_BLEND`: the width of the masking blend `u(d)`, radians
        /// ([`MASKING_BLEND_DEG`]).
        MaskingBlend = 6,
    }
}

/// The Monte Carlo shader's specialization: the 2D workgroup, the sampling constants, the
/// full model or not, and the masking blend's width.
fn specialization(full_model: bool) -> crate::gpu::Specialization {
    workgroup_2d()
        .set(MonteCarloSpec::MixtureFloor, MIXTURE_FLOOR as f32)
        .set(MonteCarloSpec::MinCosTheta, MIN_COS_THETA as f32)
        .set(MonteCarloSpec::MixtureEntries, MIXTURE_ENTRIES as u32)
        .set(MonteCarloSpec::FullModel, full_model)
        .set(
            MonteCarloSpec::MaskingBlend,
            MASKING_BLEND_DEG.to_radians() as f32,
        )
}

/// The Monte Carlo pipelines (the paper's model, and the full model once a fabric needs it),
/// the alias table, the full model's fabric and samples, and the accumulator.
pub struct MonteCarloPass {
    ctx: Arc<Context>,
    single: Pipeline,
    full: Option<Pipeline>,
    sets: DescriptorSets,
    program: Arc<Program>,
    full_inputs: FullModelBuffers,
    accum: Accumulator,
    _texels: Buffer,
    _radiance: Buffer,
    /// The mixture tables of `mixture_threads`, one per thread (the BSDF strategy's shares).
    mixture: Buffer,
    mixture_threads: Vec<Scattering>,
    width: u32,
    height: u32,
    slots: u32,
    map_width: u32,
    map_height: u32,
}

impl MonteCarloPass {
    /// Prepares the estimation of equation (1) over `env` for `gbuffer`.
    pub fn new(ctx: &Arc<Context>, gbuffer: &GBufferPass, env: &EnvMap) -> Result<Self> {
        let (table, total) = alias_table(env);
        let texels = Buffer::with_data(
            ctx,
            "monte carlo alias table",
            &table,
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let radiance = Buffer::with_data(
            ctx,
            "monte carlo texel radiance",
            &texel_radiance(env, total),
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let mixture = Buffer::with_data(
            ctx,
            "monte carlo mixture table",
            &[[0f32; 4]; MIXTURE_ENTRIES * MAX_THREADS],
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let accum = Accumulator::new(
            ctx,
            "monte carlo accumulator",
            gbuffer.width as u64 * gbuffer.height as u64,
        )?;
        let full_inputs = FullModelBuffers::new(ctx, "monte carlo")?;
        let program = Program::new(ctx, "monte carlo", spirv::MONTE_CARLO)?;
        let sets = program.descriptor_sets("monte carlo", 1)?;
        sets.bind(
            0,
            &[
                ("GBufferBuf", Resource::Buffer(&gbuffer.buffer)),
                ("AliasBuf", Resource::Buffer(&texels)),
                ("AccumBuf", Resource::Buffer(&accum.buffer)),
                ("RadianceBuf", Resource::Buffer(&radiance)),
                ("MixtureBuf", Resource::Buffer(&mixture)),
                ("FabricBuf", Resource::Buffer(&full_inputs.fabric)),
                ("TangentBuf", Resource::Buffer(&full_inputs.samples)),
            ],
        )?;
        let single = program.pipeline("monte carlo", &specialization(false))?;
        Ok(MonteCarloPass {
            ctx: ctx.clone(),
            single,
            full: None,
            sets,
            program,
            full_inputs,
            accum,
            _texels: texels,
            _radiance: radiance,
            mixture,
            mixture_threads: Vec::new(),
            width: gbuffer.width,
            height: gbuffer.height,
            slots: table.len() as u32,
            map_width: env.width,
            map_height: env.height,
        })
    }

    /// Uploads the mixture tables of `threads` (thread `k`'s at entry `k MIXTURE_ENTRIES`)
    /// unless they are already there (about 20 ms of f64 quadrature per thread).
    fn mixture_if_needed(&mut self, threads: &[Scattering]) -> Result<()> {
        if self.mixture_threads == threads {
            return Ok(());
        }
        let entries: Vec<[f32; 4]> = threads
            .iter()
            .flat_map(|t| MixtureTable::new(t).entries)
            .map(|e| [e[0] as f32, e[1] as f32, e[2] as f32, 0.0])
            .collect();
        self.mixture.write(bytemuck::cast_slice(&entries))?;
        self.mixture_threads = threads.to_vec();
        Ok(())
    }

    /// Estimates with `samples` directions per pixel drawn by `sampling` (random stream
    /// `seed`), replacing any earlier estimate ([`crate::frame::accumulate`]'s contract);
    /// returns the pass's GPU time summed over the chunks. The paper's model when `fabric`
    /// is one ([`Fabric::as_single`]), else the full model (its pipeline built on first
    /// use). Errors name the sample count or an invalid parameter of `fabric`.
    pub fn run(
        &mut self,
        timestamps: &mut Timestamps,
        fabric: &Fabric,
        sampling: Sampling,
        samples: u32,
        seed: u32,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        if !(1..=MAX_SAMPLES).contains(&samples) {
            return Err(Error::param(
                "samples",
                samples,
                format!("must lie in 1..={MAX_SAMPLES}"),
            ));
        }
        fabric.validate()?;
        let params = |[albedo_kd, fabric]: [[f32; 4]; 2]| MonteCarloParams {
            albedo_kd,
            fabric,
            dims: [self.width, self.height, self.slots, seed],
            samples: [0, 0, samples, sampling.id()],
            map: [self.map_width, self.map_height, 0, 0],
        };
        let Some(single) = fabric.as_single() else {
            // The single-thread parameters are unused by the full model's pipeline.
            let params = params([[0.0; 4]; 2]);
            if sampling != Sampling::Map {
                let threads: Vec<Scattering> = (0..fabric.threads.len())
                    .map(|k| fabric.scattering(k))
                    .collect();
                self.mixture_if_needed(&threads)?;
            }
            let tangent_samples = self.full_inputs.upload(fabric)?;
            if self.full.is_none() {
                self.full = Some(
                    self.program
                        .pipeline("monte carlo full model", &specialization(true))?,
                );
            }
            let Some(full) = self.full.as_ref() else {
                unreachable!("the full model's pipeline was just built")
            };
            // Per sample, one loop over the tangent samples for the integrand; a BSDF or MIS
            // sample adds the scan that picks one and two of the density. (The one loop per
            // invocation that sums the weights, at most MAX_FABRIC_SAMPLES iterations, fits
            // in the half of lavapipe's limit that MAX_LOOP_ITERATIONS leaves.)
            let loops = if sampling == Sampling::Map { 1 } else { 4 };
            let cost = 1 + loops * tangent_samples;
            return self.run_chunks(timestamps, full, params, cost, progress);
        };
        let params = params(single.gpu_params().into());
        if sampling != Sampling::Map {
            self.mixture_if_needed(&[single])?;
        }
        self.run_chunks(timestamps, &self.single, params, 1, progress)
    }

    /// The chunks of one estimate by `pipeline`: `params` with each chunk's first sample and
    /// count filled in; `cost` the loop iterations per sample (`1 + tangent samples` for the
    /// full model); `progress(done, total)` counts the samples after each chunk.
    fn run_chunks(
        &self,
        timestamps: &mut Timestamps,
        pipeline: &Pipeline,
        params: MonteCarloParams,
        cost: u64,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        let chunk = |first: u64, count: u64| {
            let mut params = params;
            params.samples[0] = first as u32;
            params.samples[1] = count as u32;
            MonteCarloChunk {
                pass: self,
                pipeline,
                params,
            }
        };
        accumulate_costing(
            &self.ctx,
            timestamps,
            &self.accum,
            params.samples[2] as u64,
            cost,
            chunk,
            progress,
        )
    }

    /// The per-pixel sums the pass accumulates into.
    pub fn accumulator(&self) -> &Accumulator {
        &self.accum
    }

    /// The estimated radiance, RGBA with A = 1 where covered.
    pub fn result(&self) -> Result<Vec<[f32; 4]>> {
        self.accum.result()
    }
}

/// One chunk of samples of a [`MonteCarloPass`].
pub struct MonteCarloChunk<'a> {
    pass: &'a MonteCarloPass,
    pipeline: &'a Pipeline,
    params: MonteCarloParams,
}

impl Pass for MonteCarloChunk<'_> {
    const NAME: &'static str = "monte carlo";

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

#[cfg(test)]
mod tests {
    use super::*;

    fn map(texels: Vec<[f32; 3]>, w: u32, h: u32) -> EnvMap {
        let mut env = EnvMap::constant(w, h, [0.0; 3]);
        env.texels = texels;
        env
    }

    /// The probability the table gives each texel: (keep_k + sum of (1 - keep_s) over the
    /// slots aliasing k) / n.
    fn probabilities(table: &[MonteCarloTexel]) -> Vec<f64> {
        let n = table.len() as f64;
        let mut p = vec![0.0; table.len()];
        for (s, t) in table.iter().enumerate() {
            let keep = t.direction_keep[3] as f64;
            p[s] += keep / n;
            p[t.alias[0] as usize] += (1.0 - keep) / n;
        }
        p
    }

    #[test]
    fn alias_probabilities_follow_max_rgb_times_solid_angle() {
        let (w, h) = (16, 8);
        let texels: Vec<[f32; 3]> = (0..w * h)
            .map(|k| {
                let x = ((k * 7919) % 97) as f32;
                if k % 5 == 0 {
                    [0.0; 3]
                } else {
                    [x, 0.5 * x, (k % 3) as f32]
                }
            })
            .collect();
        let env = map(texels, w, h);
        let (table, total) = alias_table(&env);
        let p = probabilities(&table);
        for j in 0..h {
            let omega = EnvMap::solid_angle(w, h, j);
            for i in 0..w {
                let k = (j * w + i) as usize;
                let l = env.texel(i, j);
                let want = l[0].max(l[1]).max(l[2]) as f64 * omega / total;
                assert!((p[k] - want).abs() < 1e-6, "texel {k}: {} vs {want}", p[k]);
                // The estimator weight times p is L omega, the texel's term.
                for (w, l) in table[k].weight.iter().zip(l) {
                    let term = *w as f64 * want;
                    let exact = l as f64 * omega;
                    assert!((term - exact).abs() <= 1e-5 * exact.max(1e-30) + 1e-12);
                }
            }
        }
    }

    #[test]
    fn black_map_has_zero_total() {
        let env = map(vec![[0.0; 3]; 8], 4, 2);
        let (_, total) = alias_table(&env);
        assert_eq!(total, 0.0);
        let radiance = texel_radiance(&env, total);
        assert!(radiance.iter().all(|r| r.radiance_density == [0.0; 4]));
    }

    #[test]
    fn texel_radiance_spreads_each_term_over_the_true_solid_angle() {
        let (w, h) = (8, 4);
        let texels: Vec<[f32; 3]> = (0..w * h)
            .map(|k| match k % 4 {
                0 => [0.0; 3],
                1 => [2.0, 1.0, 0.5],
                _ => [k as f32, 0.0, 1.0],
            })
            .collect();
        let env = map(texels, w, h);
        let (table, total) = alias_table(&env);
        let radiance = texel_radiance(&env, total);
        let p = probabilities(&table);
        let mut mass = 0.0;
        for j in 0..h {
            let exact = EnvMap::exact_solid_angle(w, h, j);
            for i in 0..w {
                let k = (j * w + i) as usize;
                let r = radiance[k].radiance_density;
                // Over the texel's true solid angle: the reference's term L omega_mid, and the
                // map's probability.
                for (c, l) in env.texel(i, j).iter().enumerate() {
                    let want = *l as f64 * EnvMap::solid_angle(w, h, j);
                    let got = r[c] as f64 * exact;
                    assert!(
                        (got - want).abs() <= 1e-6 * want,
                        "texel {k}: {got} vs {want}"
                    );
                }
                let got = r[3] as f64 * exact;
                assert!(
                    (got - p[k]).abs() <= 1e-6 * p[k].max(1e-30),
                    "{got} vs {}",
                    p[k]
                );
                mass += got;
            }
        }
        assert!((mass - 1.0).abs() < 1e-6, "{mass}");
    }

    #[test]
    fn sampling_names_round_trip_and_counts_add_up() {
        for s in Sampling::ALL {
            assert_eq!(Sampling::from_name(s.name()).unwrap(), s);
            for n in [1, 2, 7, 1 << 20] {
                let (a, b) = s.counts(n);
                assert_eq!(a + b, n, "{s} {n}");
            }
        }
        assert_eq!(Sampling::default(), Sampling::Mis);
        assert_eq!(Sampling::Mis.counts(1), (1, 0));
        let e = Sampling::from_name("light").unwrap_err().to_string();
        assert!(e.contains("sampling") && e.contains("light"), "{e}");
    }
}
