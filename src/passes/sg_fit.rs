//! SG fit pass (`glsl/sg_fit.comp`): fits J spherical Gaussians to the environment map on
//! the GPU (docs/method.md §5), deterministically.
//!
//! 1. The map is box-averaged into a fit grid of at most `grid_width` x `grid_width / 2`
//!    texels, solid-angle weighted so every texel's energy is kept (a one-texel sun keeps
//!    its power, spread over one fit texel).
//! 2. Greedy placement: J times, a lobe goes on the brightest residual texel, with the
//!    sharpness whose half-maximum cap has the solid angle of the residual's half-maximum
//!    region, and is subtracted. A sun therefore gets its own sharp lobe first.
//! 3. Adam on all parameters (axis, ln lambda, ln mu) of a log-space loss
//!    `sum_t w_t sum_c (ln(L^_tc + e) - ln(L_tc + e))^2`, so the sky is not drowned by the
//!    sun, with a cosine-decayed learning rate.
//!    Every comparison with the grid sees a lobe through the texel's footprint (the SG
//!    convolved with a Gaussian of the texel's area), so energy is matched at any sharpness.
//! 4. The amplitudes are re-solved by non-negative linear least squares (solid-angle
//!    weighted) with axes and sharpness fixed, which restores the energy of every lobe.
//! 5. The relative L2 error of the fit over the grid is measured.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{groups, spirv, MAX_LOOP_ITERATIONS, WORKGROUP_1D};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::gpu::pipeline::{compute_barrier, Resource};
use crate::gpu::{Binding, Buffer, ComputePipeline, Context, Image, Timestamps};
use crate::layouts::{FitLobeState, FitParams, FitTexel, GpuLobe};
use crate::sg::{validate_lobe_count, Lobe, MAX_LOBES};

/// Projected Gauss–Seidel sweeps of the amplitude solve, split over as many dispatches as
/// [`MAX_LOOP_ITERATIONS`] requires (a sweep over J lobes runs J (J + 1) loop iterations).
pub const NNLS_SWEEPS: u32 = 400;

/// Widest fit grid: the Gram kernel loops over every grid texel in one invocation, which
/// must stay within [`MAX_LOOP_ITERATIONS`] (256 x 128 = 32768 texels).
pub const MAX_GRID_WIDTH: u32 = 256;

/// NNLS sweeps per dispatch for `lobes` lobes.
pub fn nnls_sweeps_per_dispatch(lobes: u32) -> u32 {
    (MAX_LOOP_ITERATIONS / (lobes * (lobes + 1) + 1)).clamp(1, NNLS_SWEEPS)
}

/// Settings of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Lobe count J (1..=64).
    pub lobes: usize,
    /// Largest fit-grid width (the height is half); smaller maps are fitted at their size.
    pub grid_width: u32,
    /// Adam steps.
    pub steps: u32,
    /// Learning rate of ln lambda and ln mu.
    pub learning_rate: f32,
    /// Learning rate of the axis.
    pub axis_learning_rate: f32,
    /// Sharpness bounds.
    pub lambda_min: f32,
    /// Sharpness bounds.
    pub lambda_max: f32,
    /// Loss epsilon relative to the map's mean radiance.
    pub epsilon: f32,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            lobes: 10,
            grid_width: 128,
            steps: 150,
            learning_rate: 0.05,
            axis_learning_rate: 0.02,
            lambda_min: 0.05,
            lambda_max: 2e4,
            epsilon: 0.02,
        }
    }
}

/// Whether `env` halves exactly down to at most `grid_width` columns (else the host must
/// box-average it first).
pub fn halves_to_grid(width: u32, height: u32, grid_width: u32) -> bool {
    let (mut w, mut h) = (width, height);
    while w > grid_width.max(2) && w % 2 == 0 && h % 2 == 0 {
        w /= 2;
        h /= 2;
    }
    w <= grid_width.max(2)
}

/// The fit's result.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// The lobes, world space.
    pub lobes: Vec<Lobe>,
    /// Relative L2 error of the fitted map on the fit grid, solid-angle weighted.
    pub relative_error: f64,
}

const KERNELS: [&str; 7] = [
    "sg_fit downsample",
    "sg_fit greedy",
    "sg_fit loss gradient",
    "sg_fit adam",
    "sg_fit gram",
    "sg_fit nnls",
    "sg_fit error",
];

/// Buffers and pipelines of the fit.
pub struct SgFit {
    config: FitConfig,
    grid_w: u32,
    grid_h: u32,
    block: u32,
    source_w: u32,
    source_h: u32,
    mean: f32,
    pipelines: Vec<ComputePipeline>,
    /// The fitted lobes (host-visible).
    pub lobes: Buffer,
    stats: Buffer,
    _grid: Buffer,
    _scratch: Buffer,
    _state: Buffer,
    _normal: Buffer,
}

impl SgFit {
    /// Prepares a fit of `env` (already uploaded as `env_image`).
    pub fn new(
        ctx: &Arc<Context>,
        env: &EnvMap,
        env_image: &Image,
        config: FitConfig,
    ) -> Result<Self> {
        validate_lobe_count(config.lobes)?;
        if !(2..=MAX_GRID_WIDTH).contains(&config.grid_width) {
            return Err(Error::param(
                "fit grid",
                config.grid_width,
                format!("must lie in 2..={MAX_GRID_WIDTH}"),
            ));
        }
        // Halve while both grid sides stay integral, down to at most `grid_width` columns.
        let (mut grid_w, mut grid_h) = (env.width, env.height);
        while grid_w > config.grid_width.max(2) && grid_w % 2 == 0 && grid_h % 2 == 0 {
            grid_w /= 2;
            grid_h /= 2;
        }
        if grid_w > config.grid_width.max(2) {
            return Err(Error::param(
                "fit grid",
                format!("{}x{}", env.width, env.height),
                "the map does not halve down to the fit grid; box-average it first \
                 (render::fit_source does)",
            ));
        }
        let block = env.width / grid_w;
        let n = (grid_w * grid_h) as u64;
        let j = config.lobes as u64;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let grid = Buffer::new(
            ctx,
            "sg_fit grid",
            n * std::mem::size_of::<FitTexel>() as u64,
            storage,
            MemoryLocation::GpuOnly,
        )?;
        let scratch = Buffer::new(
            ctx,
            "sg_fit scratch",
            n * 16,
            storage,
            MemoryLocation::GpuOnly,
        )?;
        let lobes = Buffer::new(
            ctx,
            "sg_fit lobes",
            j * std::mem::size_of::<GpuLobe>() as u64,
            storage,
            MemoryLocation::GpuToCpu,
        )?;
        let state = Buffer::new(
            ctx,
            "sg_fit state",
            j * std::mem::size_of::<FitLobeState>() as u64,
            storage,
            MemoryLocation::GpuOnly,
        )?;
        let normal = Buffer::new(
            ctx,
            "sg_fit normal equations",
            (j * j + 3 * j) * 4,
            storage,
            MemoryLocation::GpuOnly,
        )?;
        let stats = Buffer::new(ctx, "sg_fit stats", 16, storage, MemoryLocation::GpuToCpu)?;
        let bindings = [
            Binding::SampledImage,
            Binding::StorageBuffer,
            Binding::StorageBuffer,
            Binding::StorageBuffer,
            Binding::StorageBuffer,
            Binding::StorageBuffer,
            Binding::StorageBuffer,
        ];
        let mut pipelines = Vec::new();
        for (k, name) in KERNELS.iter().enumerate() {
            let p = ComputePipeline::new(
                ctx,
                name,
                spirv::SG_FIT,
                &bindings,
                std::mem::size_of::<FitParams>() as u32,
                &[(0, WORKGROUP_1D), (1, k as u32), (2, MAX_LOBES as u32)],
            )?;
            p.bind(&[
                Resource::Sampled(env_image),
                Resource::Buffer(&grid),
                Resource::Buffer(&scratch),
                Resource::Buffer(&lobes),
                Resource::Buffer(&state),
                Resource::Buffer(&normal),
                Resource::Buffer(&stats),
            ])?;
            pipelines.push(p);
        }
        let mean = (env
            .texels
            .iter()
            .map(|t| (t[0] + t[1] + t[2]) as f64)
            .sum::<f64>()
            / (3.0 * env.texels.len().max(1) as f64)) as f32;
        Ok(SgFit {
            config,
            grid_w,
            grid_h,
            block,
            source_w: env.width,
            source_h: env.height,
            mean,
            pipelines,
            lobes,
            stats,
            _grid: grid,
            _scratch: scratch,
            _state: state,
            _normal: normal,
        })
    }

    fn params(&self, step: u32) -> FitParams {
        let c = &self.config;
        let progress = step as f32 / c.steps.max(1) as f32;
        // Cosine decay to 5% of the initial rate.
        let decay = 0.05 + 0.95 * 0.5 * (1.0 + (std::f32::consts::PI * progress).cos());
        FitParams {
            dims: [self.grid_w, self.grid_h, c.lobes as u32, step],
            source: [self.source_w, self.source_h, self.block, c.steps],
            adam: [
                c.learning_rate * decay,
                c.axis_learning_rate * decay,
                0.9,
                0.999,
            ],
            limits: [
                c.lambda_min.ln(),
                c.lambda_max.ln(),
                (c.epsilon * self.mean).max(1e-12),
                self.mean,
            ],
        }
    }

    /// Records the whole fit into `cmd` with timestamps around it.
    pub fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, timestamps: &mut Timestamps) {
        let n = self.grid_w * self.grid_h;
        let j = self.config.lobes as u32;
        let p0 = self.params(0);
        let push = |s: u32| bytemuck::bytes_of(&self.params(s)).to_vec();
        timestamps.begin(cmd, "sg fit");
        self.pipelines[0].dispatch(
            cmd,
            [groups(n, WORKGROUP_1D), 1, 1],
            bytemuck::bytes_of(&p0),
        );
        compute_barrier(ctx, cmd);
        self.pipelines[1].dispatch(cmd, [1, 1, 1], bytemuck::bytes_of(&p0));
        compute_barrier(ctx, cmd);
        for s in 0..self.config.steps {
            let p = push(s);
            self.pipelines[2].dispatch(cmd, [groups(n, WORKGROUP_1D), 1, 1], &p);
            compute_barrier(ctx, cmd);
            self.pipelines[3].dispatch(cmd, [j, 1, 1], &p);
            compute_barrier(ctx, cmd);
        }
        self.pipelines[4].dispatch(cmd, [groups(j * (j + 1), WORKGROUP_1D), 1, 1], &push(0));
        compute_barrier(ctx, cmd);
        let per_dispatch = nnls_sweeps_per_dispatch(j);
        let mut done = 0;
        while done < NNLS_SWEEPS {
            let sweeps = per_dispatch.min(NNLS_SWEEPS - done);
            let mut p = self.params(0);
            p.dims[3] = sweeps;
            self.pipelines[5].dispatch(cmd, [1, 1, 1], bytemuck::bytes_of(&p));
            compute_barrier(ctx, cmd);
            done += sweeps;
        }
        self.pipelines[6].dispatch(cmd, [1, 1, 1], &push(0));
        compute_barrier(ctx, cmd);
        timestamps.end(cmd);
    }

    /// Reads the fitted lobes and error after the submission completed.
    pub fn result(&self) -> Result<FitResult> {
        let raw: Vec<GpuLobe> = self.lobes.read()?;
        let lobes = raw
            .iter()
            .take(self.config.lobes)
            .map(|l| Lobe {
                axis: [
                    l.axis_sharpness[0] as f64,
                    l.axis_sharpness[1] as f64,
                    l.axis_sharpness[2] as f64,
                ],
                sharpness: l.axis_sharpness[3] as f64,
                amplitude: [
                    l.amplitude[0] as f64,
                    l.amplitude[1] as f64,
                    l.amplitude[2] as f64,
                ],
            })
            .collect();
        let stats: Vec<[f32; 4]> = self.stats.read()?;
        Ok(FitResult {
            lobes,
            relative_error: stats[0][0] as f64,
        })
    }

    /// The fit grid's size.
    pub fn grid_size(&self) -> (u32, u32) {
        (self.grid_w, self.grid_h)
    }
}
