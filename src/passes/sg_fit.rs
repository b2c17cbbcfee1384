//! SG fit pass (`glsl/sg_fit.comp`): fits J spherical Gaussians to the environment map on
//! the GPU (docs/method.md §5), deterministically. The map is fitted as seen through a
//! normalised von Mises-Fisher prefilter of sharpness kappa (a width 1 / sqrt(kappa) of about
//! 8 degrees at the default 50), with every lobe seen through the same prefilter, so that what the fit matches is
//! what a cloth lobe of a few degrees or more integrates:
//!
//! 1. The map is box-averaged into a fit grid of at most `grid_width` x `grid_width / 2`
//!    texels, each keeping its energy and the luminance-weighted centroid of its light (a
//!    one-texel sun keeps its power and its direction).
//! 2. The prefiltered map B is the grid's energies convolved with the vMF (a sum over the
//!    rows the kernel reaches).
//! 3. Matching pursuit: over sharpness levels from 0.9 kappa down to lambda_min (each with
//!    its candidate axes at the texel centres of the coarsest lat-long grid that resolves
//!    it; correlations always summed over the fit grid), the lobe
//!    whose correlation with the residual gains most is added, and all amplitudes are
//!    re-solved by NNLS (closed-form Gram matrix). It stops adding lobes once the best gain
//!    is below [`STOP_GAIN`] of |B|^2: later lobes stay unused (amplitude 0).
//! 4. Adam on every used lobe's axis, ln lambda and ln mu, minimising the solid-angle
//!    weighted L2 distance of the blurred lobes to B, with a cosine-decayed learning rate;
//!    with [`FitConfig::hemisphere`] > 0 the loss adds that weight times the mean squared
//!    relative error of the cosine-weighted irradiance at [`HEMISPHERE_NORMALS`] normals
//!    (what a masked fabric's point sees of the map).
//! 5. The amplitudes are re-solved by NNLS on the fit grid with axes and sharpness fixed,
//!    for the same loss.
//! 6. The relative L2 error of the blurred lobes against B is measured.
//!
//! The stored lobes are the unblurred ones: a lobe of sharpness lambda is seen through the
//! prefilter as the lobe of sharpness lambda kappa / (lambda + kappa) with the same integral.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{spirv, Workgroup, MAX_LOOP_ITERATIONS, WORKGROUP_1D};
use crate::config::FitConfig;
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::frame::{Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets, Image, Pipeline, Program, Specialization};
use crate::layouts::{FitLevel, FitLobeState, FitParams, FitTexel, GpuLobe};
use crate::sg::{Lobe, LOBE_BUFFER_BYTES, MAX_LOBES};

/// Projected Gauss–Seidel sweeps of the final amplitude solve, split over as many
/// dispatches as [`MAX_LOOP_ITERATIONS`] requires (a sweep over J lobes runs J (J + 1) loop
/// iterations).
pub const NNLS_SWEEPS: u32 = 400;

/// The matching pursuit stops adding lobes when the best one would lower the squared error
/// by less than this fraction of the prefiltered map's squared norm.
pub const STOP_GAIN: f32 = 1e-7;

/// Ratio of successive sharpness levels of the matching pursuit.
pub const LEVEL_RATIO: f32 = 2.0;

/// Normals of the loss's hemispheres' term (a Fibonacci spiral over the sphere; at 64,
/// about 25 degrees apart, finer than a cosine lobe needs).
pub const HEMISPHERE_NORMALS: u32 = 64;

/// Floor of each normal's irradiance in the hemispheres' term, as a fraction of their mean:
/// below it an error counts as absolute, so a black hemisphere does not take every lobe.
pub const HEMISPHERE_FLOOR: f32 = 0.05;

/// Narrowest candidate grid (8 x 4 texels of 22.5 degrees).
pub const MIN_CANDIDATE_WIDTH: u32 = 8;

/// NNLS sweeps per dispatch for `lobes` lobes.
pub fn nnls_sweeps_per_dispatch(lobes: u32) -> u32 {
    (MAX_LOOP_ITERATIONS / (lobes * (lobes + 1) + 1)).clamp(1, NNLS_SWEEPS)
}

/// Narrowest map the fit reads: smaller maps are enlarged (nearest neighbour) to this width,
/// so that their texels are fitted as the constant patches they are, not as a few samples.
pub const MIN_FIT_WIDTH: u32 = 64;

/// The map the fit reads: the uploaded map when it halves exactly to the fit grid (the GPU
/// box-averages it); else its host box average at the grid width, or its enlargement when
/// narrower than [`MIN_FIT_WIDTH`].
pub fn fit_source(env: &EnvMap, config: &FitConfig) -> Option<EnvMap> {
    if env.width < MIN_FIT_WIDTH.min(config.grid_width) {
        Some(env.enlarge(MIN_FIT_WIDTH.min(config.grid_width)))
    } else if halves_to_grid(env.width, env.height, config.grid_width) {
        None
    } else {
        Some(env.downsample(config.grid_width))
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
    /// Relative L2 error of the blurred lobes against the prefiltered map on the fit grid,
    /// solid-angle weighted.
    pub relative_error: f64,
}

crate::spec_constants! {
    /// Specialization constants of `glsl/sg_fit.comp` beside [`Workgroup::X`].
    pub enum FitSpec {
        /// `KERNEL`: which [`Kernel`] the pipeline runs.
        Kernel = 1,
        /// `MAX_LOBES` ([`MAX_LOBES`]).
        MaxLobes = 2,
        /// `MAX_LOOP_ITERATIONS` ([`MAX_LOOP_ITERATIONS`]).
        MaxLoopIterations = 3,
        /// `HEMISPHERE_NORMALS` ([`HEMISPHERE_NORMALS`]).
        HemisphereNormals = 4,
    }
}

/// The fit's kernels: the values of the `KERNEL` specialization constant of
/// `glsl/sg_fit.comp`, each a case of the `switch (KERNEL)` in its `main`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Kernel {
    /// Source map to fit grid: energy and centroid per texel.
    Downsample = 0,
    /// The prefiltered map B on the fit grid.
    Blur = 1,
    /// Correlation of B with every candidate lobe.
    Project = 2,
    /// Gain of every candidate against the current residual.
    Score = 3,
    /// Takes the best candidate and re-solves the amplitudes.
    Select = 4,
    /// Per-texel derivative of the loss.
    LossGrad = 5,
    /// One optimiser step per lobe.
    Adam = 6,
    /// Normal equations of the amplitudes.
    Gram = 7,
    /// Amplitude solve.
    Nnls = 8,
    /// Relative error of the fit.
    Error = 9,
    /// The prefiltered map's irradiance at the hemispheres' normals.
    HemiTarget = 10,
    /// The model's irradiance there and the loss's derivative by it.
    HemiResidual = 11,
    /// The hemispheres' term's per-texel derivative, added to the L2 one.
    HemiGradient = 12,
    /// Every blurred lobe's irradiance at every normal.
    HemiLobes = 13,
    /// The hemispheres' term added to the normal equations.
    HemiGram = 14,
}

impl Kernel {
    /// Every kernel, in specialization-constant order.
    pub const ALL: [Kernel; 15] = [
        Kernel::Downsample,
        Kernel::Blur,
        Kernel::Project,
        Kernel::Score,
        Kernel::Select,
        Kernel::LossGrad,
        Kernel::Adam,
        Kernel::Gram,
        Kernel::Nnls,
        Kernel::Error,
        Kernel::HemiTarget,
        Kernel::HemiResidual,
        Kernel::HemiGradient,
        Kernel::HemiLobes,
        Kernel::HemiGram,
    ];

    /// The pipeline's debug name.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Downsample => "sg_fit downsample",
            Kernel::Blur => "sg_fit blur",
            Kernel::Project => "sg_fit project",
            Kernel::Score => "sg_fit score",
            Kernel::Select => "sg_fit select",
            Kernel::LossGrad => "sg_fit loss gradient",
            Kernel::Adam => "sg_fit adam",
            Kernel::Gram => "sg_fit gram",
            Kernel::Nnls => "sg_fit nnls",
            Kernel::Error => "sg_fit error",
            Kernel::HemiTarget => "sg_fit hemisphere target",
            Kernel::HemiResidual => "sg_fit hemisphere residual",
            Kernel::HemiGradient => "sg_fit hemisphere gradient",
            Kernel::HemiLobes => "sg_fit hemisphere lobes",
            Kernel::HemiGram => "sg_fit hemisphere gram",
        }
    }

    /// The GLSL function its case of `switch (KERNEL)` calls.
    pub fn function(self) -> &'static str {
        match self {
            Kernel::Downsample => "downsample",
            Kernel::Blur => "blur",
            Kernel::Project => "project",
            Kernel::Score => "score",
            Kernel::Select => "select_lobe",
            Kernel::LossGrad => "loss_grad",
            Kernel::Adam => "adam",
            Kernel::Gram => "gram",
            Kernel::Nnls => "nnls",
            Kernel::Error => "fit_error",
            Kernel::HemiTarget => "hemi_target",
            Kernel::HemiResidual => "hemi_residual",
            Kernel::HemiGradient => "hemi_gradient",
            Kernel::HemiLobes => "hemi_lobes",
            Kernel::HemiGram => "hemi_gram",
        }
    }
}

/// The candidate grids and sharpness levels of a fit's matching pursuit, computed once on
/// the host.
#[derive(Clone, Debug, PartialEq)]
pub struct FitPlan {
    /// Fit grid size.
    pub grid: (u32, u32),
    /// Prefilter sharpness used (the configured one, lowered to what the grid resolves).
    pub kappa: f32,
    /// Candidate grids (width, height): the fit grid, then halvings of it.
    pub grids: Vec<(u32, u32)>,
    /// Sharpness levels.
    pub levels: Vec<FitLevel>,
}

impl FitPlan {
    /// The plan of a fit grid of `w` x `h` texels.
    pub fn new(w: u32, h: u32, config: &FitConfig) -> Self {
        let mut grids = vec![(w, h)];
        let (mut gw, mut gh) = (w, h);
        while gw % 2 == 0 && gh % 2 == 0 && gw >= 2 * MIN_CANDIDATE_WIDTH {
            gw /= 2;
            gh /= 2;
            grids.push((gw, gh));
        }
        // The grid must resolve the prefilter: spacing pi / h at most its 1 / sqrt(kappa).
        let kappa = config
            .prefilter
            .min((h as f32 / std::f32::consts::PI).powi(2))
            .max(1.0);
        let blurred = |lambda: f32| lambda * kappa / (lambda + kappa);
        let mut sharpness = Vec::new();
        let mut s = 0.9 * kappa;
        let floor = blurred(config.lambda_min);
        while s > floor.max(0.2) {
            sharpness.push(s);
            s /= LEVEL_RATIO;
        }
        sharpness.push(floor.min(sharpness.last().copied().unwrap_or(floor)));
        let mut levels = Vec::new();
        let mut first = 0u32;
        for s in sharpness {
            // The coarsest grid whose spacing is at most 0.7 of the lobe's width 1 / sqrt(s).
            let spacing = 0.7 / s.sqrt();
            let g = grids
                .iter()
                .rposition(|&(_, gh)| std::f32::consts::PI / gh as f32 <= spacing)
                .unwrap_or(0);
            let (gw, gh) = grids[g];
            levels.push(FitLevel {
                grid: [gw, gh, 0, first],
                sharpness: [s, 0.0, 0.0, 0.0],
            });
            first += gw * gh;
        }
        FitPlan {
            grid: (w, h),
            kappa,
            grids,
            levels,
        }
    }

    /// Candidate lobes of the matching pursuit.
    pub fn candidates(&self) -> u32 {
        self.levels
            .last()
            .map(|l| l.grid[3] + l.grid[0] * l.grid[1])
            .unwrap_or(0)
    }
}

/// Buffers and pipelines of the fit: one program, one descriptor set, one pipeline per
/// [`Kernel`].
pub struct SgFit {
    config: FitConfig,
    plan: FitPlan,
    block: u32,
    source_w: u32,
    source_h: u32,
    // Indexed by `Kernel as usize`.
    pipelines: Vec<Pipeline>,
    sets: DescriptorSets,
    /// The fitted lobes (host-visible).
    pub lobes: Buffer,
    stats: Buffer,
    _grid: Buffer,
    _scratch: Buffer,
    _state: Buffer,
    _normal: Buffer,
    _candidates: Buffer,
    _levels: Buffer,
    _hemisphere: Buffer,
}

impl SgFit {
    /// Prepares a fit of `env` (already uploaded as `env_image`).
    pub fn new(
        ctx: &Arc<Context>,
        env: &EnvMap,
        env_image: &Image,
        config: FitConfig,
    ) -> Result<Self> {
        config.validate()?;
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
                 (fit_source does)",
            ));
        }
        let plan = FitPlan::new(grid_w, grid_h, &config);
        let block = env.width / grid_w;
        let n = (grid_w * grid_h) as u64;
        let j = config.lobes as u64;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let buffer =
            |name: &str, size: u64, location| Buffer::new(ctx, name, size, storage, location);
        let grid = buffer(
            "sg_fit grid",
            n * std::mem::size_of::<FitTexel>() as u64,
            MemoryLocation::GpuOnly,
        )?;
        let scratch = buffer("sg_fit scratch", 2 * n * 16, MemoryLocation::GpuOnly)?;
        // Read by the shade passes as a uniform block of MAX_LOBES lobes.
        let lobes = Buffer::new(
            ctx,
            "sg_fit lobes",
            LOBE_BUFFER_BYTES,
            storage | vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let state = buffer(
            "sg_fit state",
            j * std::mem::size_of::<FitLobeState>() as u64,
            MemoryLocation::GpuOnly,
        )?;
        let normal = buffer(
            "sg_fit normal equations",
            (j * j + 3 * j) * 4,
            MemoryLocation::GpuOnly,
        )?;
        let stats = buffer("sg_fit stats", 32, MemoryLocation::GpuToCpu)?;
        let candidates = buffer(
            "sg_fit candidates",
            plan.candidates() as u64 * 16,
            MemoryLocation::GpuOnly,
        )?;
        let levels = Buffer::with_data(ctx, "sg_fit levels", &plan.levels, storage)?;
        let hemisphere = buffer(
            "sg_fit hemisphere",
            (3 + j) * HEMISPHERE_NORMALS as u64 * 16,
            MemoryLocation::GpuOnly,
        )?;
        let program = Program::new(ctx, "sg_fit", spirv::SG_FIT)?;
        let sets = program.descriptor_sets("sg_fit", 1)?;
        sets.bind(
            0,
            &[
                ("source_map", Resource::Sampled(env_image)),
                ("FitGrid", Resource::Buffer(&grid)),
                ("Scratch", Resource::Buffer(&scratch)),
                ("Lobes", Resource::Buffer(&lobes)),
                ("State", Resource::Buffer(&state)),
                ("Normal", Resource::Buffer(&normal)),
                ("Stats", Resource::Buffer(&stats)),
                ("Candidates", Resource::Buffer(&candidates)),
                ("Levels", Resource::Buffer(&levels)),
                ("Hemisphere", Resource::Buffer(&hemisphere)),
            ],
        )?;
        let pipelines = Kernel::ALL
            .iter()
            .map(|&kernel| {
                let specialization = Specialization::new()
                    .set(Workgroup::X, WORKGROUP_1D)
                    .set(FitSpec::Kernel, kernel as u32)
                    .set(FitSpec::MaxLobes, MAX_LOBES as u32)
                    .set(FitSpec::MaxLoopIterations, MAX_LOOP_ITERATIONS)
                    .set(FitSpec::HemisphereNormals, HEMISPHERE_NORMALS);
                program.pipeline(kernel.name(), &specialization)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(SgFit {
            config,
            plan,
            block,
            source_w: env.width,
            source_h: env.height,
            pipelines,
            sets,
            lobes,
            stats,
            _grid: grid,
            _scratch: scratch,
            _state: state,
            _normal: normal,
            _candidates: candidates,
            _levels: levels,
            _hemisphere: hemisphere,
        })
    }

    /// Push constants with `index` in `dims.w` (step, lobe or sweep count).
    fn params(&self, index: u32) -> FitParams {
        let c = &self.config;
        let (w, h) = self.plan.grid;
        FitParams {
            dims: [w, h, c.lobes as u32, index],
            source: [
                self.source_w,
                self.source_h,
                self.block,
                self.plan.levels.len() as u32,
            ],
            adam: [c.learning_rate, c.axis_learning_rate, 0.9, 0.999],
            limits: [
                c.lambda_min.ln(),
                c.lambda_max.ln(),
                self.plan.kappa,
                STOP_GAIN,
            ],
            hemisphere: [c.hemisphere, HEMISPHERE_FLOOR, 0.0, 0.0],
        }
    }

    /// Records `kernel` over `groups` workgroups, then a barrier.
    fn dispatch(&self, c: &Commands<'_>, kernel: Kernel, groups: u32, p: FitParams) {
        let pipeline = &self.pipelines[kernel as usize];
        pipeline.dispatch(c.cmd, &self.sets, 0, [groups, 1, 1], bytemuck::bytes_of(&p));
        c.barrier();
    }

    /// Records `kernel` over `threads` invocations, then a barrier.
    fn dispatch_threads(&self, c: &Commands<'_>, kernel: Kernel, threads: u32, p: FitParams) {
        let pipeline = &self.pipelines[kernel as usize];
        pipeline.dispatch_threads(
            c.cmd,
            &self.sets,
            0,
            [threads, 1, 1],
            bytemuck::bytes_of(&p),
        );
        c.barrier();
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
                source: false,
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
        self.plan.grid
    }

    /// The grids and sharpness levels of this fit.
    pub fn plan(&self) -> &FitPlan {
        &self.plan
    }
}

impl Pass for SgFit {
    const NAME: &'static str = "sg fit";

    /// Records the whole fit: candidates, greedy selection, Adam, NNLS, error.
    fn record(&self, c: &Commands<'_>) {
        let (w, h) = self.plan.grid;
        let n = w * h;
        let j = self.config.lobes as u32;
        let p0 = self.params(0);
        let candidates = self.plan.candidates();
        self.dispatch_threads(c, Kernel::Downsample, n, p0);
        self.dispatch_threads(c, Kernel::Blur, n, p0);
        let hemispheres = self.config.hemisphere > 0.0;
        if hemispheres {
            self.dispatch(c, Kernel::HemiTarget, HEMISPHERE_NORMALS, p0);
        }
        self.dispatch_threads(c, Kernel::Project, candidates, p0);
        for lobe in 0..j {
            let p = self.params(lobe);
            self.dispatch_threads(c, Kernel::Score, candidates, p);
            self.dispatch(c, Kernel::Select, 1, p);
        }
        let steps = self.config.steps;
        for s in 0..steps {
            let mut p = self.params(s);
            // Cosine decay to 5% of the initial rates.
            let progress = s as f32 / steps.max(1) as f32;
            let decay = 0.05 + 0.95 * 0.5 * (1.0 + (std::f32::consts::PI * progress).cos());
            p.adam[0] *= decay;
            p.adam[1] *= decay;
            self.dispatch_threads(c, Kernel::LossGrad, n, p);
            if hemispheres {
                self.dispatch(c, Kernel::HemiResidual, HEMISPHERE_NORMALS, p);
                self.dispatch_threads(c, Kernel::HemiGradient, n, p);
            }
            self.dispatch(c, Kernel::Adam, j, p);
        }
        if hemispheres {
            self.dispatch(c, Kernel::HemiLobes, j * HEMISPHERE_NORMALS, p0);
        }
        self.dispatch_threads(c, Kernel::Gram, j * (j + 1), p0);
        if hemispheres {
            self.dispatch_threads(c, Kernel::HemiGram, j * (j + 1), p0);
        }
        let per_dispatch = nnls_sweeps_per_dispatch(j);
        let mut done = 0;
        while done < NNLS_SWEEPS {
            let sweeps = per_dispatch.min(NNLS_SWEEPS - done);
            self.dispatch(c, Kernel::Nnls, 1, self.params(sweeps));
            done += sweeps;
        }
        self.dispatch(c, Kernel::Error, 1, p0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::reflect::{instructions, literal_string, op, words};
    use std::collections::HashMap;

    /// `Kernel` names exactly the cases of the `switch (KERNEL)` in `glsl/sg_fit.comp`'s
    /// `main`, each case calling the function `Kernel::function` names; `Kernel::ALL` is
    /// in value order (the pipelines are indexed by it).
    #[test]
    fn kernels_match_the_spirv_switch() {
        for (i, k) in Kernel::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i, "{k:?}");
        }
        let code = words("sg_fit", spirv::SG_FIT).unwrap();
        let inst: Vec<(u16, &[u32])> = instructions("sg_fit", &code)
            .collect::<Result<_>>()
            .unwrap();
        let mut names = HashMap::new();
        let mut kernel_id = None;
        for (opcode, o) in &inst {
            match *opcode {
                op::NAME => _ = names.insert(o[0], literal_string(&o[1..])),
                // OpDecorate %id SpecId 1
                op::DECORATE if o[1] == 1 && o[2] == FitSpec::Kernel as u32 => {
                    kernel_id = Some(o[0])
                }
                _ => {}
            }
        }
        let kernel_id = kernel_id.expect("KERNEL has a SpecId");
        let switches: Vec<&[u32]> = inst
            .iter()
            .filter(|(opcode, o)| *opcode == op::SWITCH && o[0] == kernel_id)
            .map(|(_, o)| *o)
            .collect();
        assert_eq!(switches.len(), 1, "one switch on KERNEL");
        // OpSwitch selector default (literal label)*: the function each case's block calls.
        let mut cases: Vec<(u32, String)> = switches[0][2..]
            .chunks_exact(2)
            .map(|case| {
                let block = inst
                    .iter()
                    .position(|(opcode, o)| *opcode == op::LABEL && o[0] == case[1])
                    .expect("the case's block");
                let call = inst[block..]
                    .iter()
                    .find(|(opcode, _)| *opcode == op::FUNCTION_CALL)
                    .expect("a call in the case");
                let name = &names[&call.1[2]];
                (case[0], name.trim_end_matches('(').to_string())
            })
            .collect();
        cases.sort();
        let expected: Vec<(u32, String)> = Kernel::ALL
            .iter()
            .map(|k| (*k as u32, k.function().to_string()))
            .collect();
        assert_eq!(cases, expected);
    }
}
