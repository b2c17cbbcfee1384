//! The whole pipeline in one submission: azimuthal table, SG fit, G-buffer, shade.

use std::sync::Arc;

use ash::vk;

use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::gpu::image::Addressing;
use crate::gpu::pipeline::compute_barrier;
use crate::gpu::{Buffer, Context, Image, Timestamps};
use crate::layouts::{GpuGBufferTexel, GpuLobe};
use crate::mesh::Mesh;
use crate::passes::azimuthal_table::{AzimuthalTable, TableConfig};
use crate::passes::gbuffer::{Camera, GBufferPass, GBufferSource, Shape};
use crate::passes::monte_carlo::MonteCarloPass;
use crate::passes::reference::{ReferencePass, ReferenceSource};
use crate::passes::sg_fit::{FitConfig, SgFit};
use crate::passes::shade::{Effects, ShadeConfig, ShadePass};
use crate::sg::{validate_lobe_count, Lobe};

/// Where the lobes come from.
#[derive(Clone, Debug)]
pub enum LobeSource {
    /// Fitted on the GPU.
    Fit(FitConfig),
    /// Given (e.g. loaded from a lobe file).
    Given(Vec<Lobe>),
}

/// Where the G-buffer comes from.
#[derive(Clone, Debug)]
pub enum GBufferInput {
    /// A built-in shape seen by a camera.
    Shape(Shape, Camera),
    /// Texels given by the user (row-major, row 0 at the top).
    Texels(Vec<GpuGBufferTexel>),
    /// A mesh (world space) seen by a camera, rasterised on the GPU.
    Mesh(Mesh, Camera),
}

/// Everything a render needs besides the map.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The G-buffer.
    pub gbuffer: GBufferInput,
    /// The fabric.
    pub fabric: Fabric,
    /// The lobes.
    pub lobes: LobeSource,
    /// Shade settings.
    pub shade: ShadeConfig,
    /// Table settings.
    pub table: TableConfig,
}

/// What a render produced.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Linear RGB radiance and coverage, row-major, row 0 at the top.
    pub rgba: Vec<[f32; 4]>,
    /// The lobes used.
    pub lobes: Vec<Lobe>,
    /// Relative error of the fit, when fitted.
    pub fit_error: Option<f64>,
    /// GPU time of each pass, milliseconds (timestamp queries).
    pub pass_ms: Vec<(String, f64)>,
    /// Host wall time from submit to completion, seconds.
    pub wall_s: f64,
}

/// Largest image side accepted (the device's storage-buffer range may allow less).
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// Widest map uploaded for the background: wider maps (up to 16384 x 8192) are box-averaged
/// on the host first, which keeps their energy (128 MiB of RGBA32F at 4096 x 2048).
pub const MAX_UPLOAD_WIDTH: u32 = 4096;

/// The map as uploaded: `env` itself, or its box average when wider than
/// [`MAX_UPLOAD_WIDTH`].
pub fn upload_source(env: &EnvMap) -> std::borrow::Cow<'_, EnvMap> {
    if env.width > MAX_UPLOAD_WIDTH {
        std::borrow::Cow::Owned(env.downsample(MAX_UPLOAD_WIDTH))
    } else {
        std::borrow::Cow::Borrowed(env)
    }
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
    } else if crate::passes::sg_fit::halves_to_grid(env.width, env.height, config.grid_width) {
        None
    } else {
        Some(env.downsample(config.grid_width))
    }
}

/// Uploads a map as an RGBA32F texture (u repeats, v clamps).
pub fn upload_environment(ctx: &Arc<Context>, env: &EnvMap) -> Result<Image> {
    let image = Image::new_rgba32f(
        ctx,
        "environment map",
        env.width,
        env.height,
        1,
        Addressing::RepeatU,
    )?;
    let texels: Vec<[f32; 4]> = env.texels.iter().map(|t| [t[0], t[1], t[2], 1.0]).collect();
    image.upload(&texels)?;
    Ok(image)
}

/// Converts lobes to their GPU form.
pub fn gpu_lobes(lobes: &[Lobe]) -> Vec<GpuLobe> {
    lobes
        .iter()
        .map(|l| GpuLobe {
            axis_sharpness: [
                l.axis[0] as f32,
                l.axis[1] as f32,
                l.axis[2] as f32,
                l.sharpness as f32,
            ],
            amplitude: [
                l.amplitude[0] as f32,
                l.amplitude[1] as f32,
                l.amplitude[2] as f32,
                0.0,
            ],
        })
        .collect()
}

/// Checks an image size against [`MAX_IMAGE_SIDE`].
fn check_size(w: u32, h: u32) -> Result<()> {
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(Error::param(
            "size",
            format!("{w}x{h}"),
            format!("each side must lie in 1..={MAX_IMAGE_SIDE}"),
        ));
    }
    Ok(())
}

/// The G-buffer pass of `settings`' input.
pub fn gbuffer_pass(ctx: &Arc<Context>, settings: &RenderSettings) -> Result<GBufferPass> {
    let (w, h) = (settings.width, settings.height);
    let source = match &settings.gbuffer {
        GBufferInput::Shape(shape, camera) => GBufferSource::Shape(*shape, *camera),
        GBufferInput::Texels(t) => GBufferSource::Texels(t),
        GBufferInput::Mesh(mesh, camera) => GBufferSource::Mesh(mesh, *camera),
    };
    GBufferPass::new(ctx, w, h, source)
}

/// Which passes a frame runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameMode {
    /// Every pass, the table and the fit included (what a first frame needs, and what a
    /// benchmark times).
    Full,
    /// Only what changes with the fabric: the shade pass (the paper's interactive editing).
    /// The table, the lobes and the G-buffer of the previous frame are reused.
    ShadeOnly,
}

/// The passes of a render, kept alive so that later frames reuse what does not change.
pub struct Renderer {
    ctx: Arc<Context>,
    width: u32,
    height: u32,
    lobe_count: usize,
    given_lobes: Option<Vec<Lobe>>,
    timestamps: Timestamps,
    shade_config: ShadeConfig,
    // One shade pipeline per effective effect set met so far (a fabric edit that zeroes a
    // term switches to the pipeline without it), and which ran last.
    shades: Vec<(Effects, ShadePass)>,
    last_shade: usize,
    fit: Option<SgFit>,
    gbuffer: GBufferPass,
    table: AzimuthalTable,
    _given_buffer: Option<Buffer>,
    _fit_image: Option<Image>,
    _env_image: Image,
    frames: u64,
}

/// GPU and host time of one frame.
#[derive(Clone, Debug)]
pub struct FrameTimes {
    /// GPU milliseconds of each pass that ran (timestamp queries).
    pub pass_ms: Vec<(String, f64)>,
    /// Host seconds from submit to fence.
    pub wall_s: f64,
}

impl Renderer {
    /// Creates every pass of `settings` for `env` (nothing runs yet).
    pub fn new(ctx: &Arc<Context>, env: &EnvMap, settings: &RenderSettings) -> Result<Self> {
        let (w, h) = (settings.width, settings.height);
        check_size(w, h)?;
        settings.fabric.validate()?;
        settings.shade.validate()?;
        let env = &*upload_source(env);
        let env_image = upload_environment(ctx, env)?;
        let table =
            AzimuthalTable::new(ctx, settings.table, settings.shade.effects.table_powers())?;
        let gbuffer = gbuffer_pass(ctx, settings)?;
        let mut fit_image = None;
        let mut given_buffer = None;
        let mut given_lobes = None;
        let fit = match &settings.lobes {
            LobeSource::Fit(config) => Some(match fit_source(env, config) {
                None => SgFit::new(ctx, env, &env_image, *config)?,
                Some(small) => {
                    let image = fit_image.insert(upload_environment(ctx, &small)?);
                    SgFit::new(ctx, &small, image, *config)?
                }
            }),
            LobeSource::Given(lobes) => {
                validate_lobe_count(lobes.len())?;
                given_buffer = Some(Buffer::with_data(
                    ctx,
                    "given lobes",
                    &gpu_lobes(lobes),
                    vk::BufferUsageFlags::STORAGE_BUFFER,
                )?);
                given_lobes = Some(lobes.clone());
                None
            }
        };
        let lobe_count = match &settings.lobes {
            LobeSource::Fit(c) => c.lobes,
            LobeSource::Given(l) => l.len(),
        };
        let lobe_buffer = match (&fit, &given_buffer) {
            (Some(f), _) => &f.lobes,
            (None, Some(b)) => b,
            (None, None) => unreachable!("one lobe source is always set"),
        };
        let effects = settings.shade.effects_for(&settings.fabric);
        let shade = ShadePass::new(
            ctx,
            settings.shade,
            effects,
            &gbuffer,
            lobe_buffer,
            &table,
            &env_image,
        )?;
        Ok(Renderer {
            ctx: ctx.clone(),
            width: w,
            height: h,
            lobe_count,
            given_lobes,
            timestamps: Timestamps::new(ctx, 8)?,
            shade_config: settings.shade,
            shades: vec![(effects, shade)],
            last_shade: 0,
            fit,
            gbuffer,
            table,
            _given_buffer: given_buffer,
            _fit_image: fit_image,
            _env_image: env_image,
            frames: 0,
        })
    }

    /// Renders one frame with `fabric`; the first frame always runs every pass.
    pub fn frame(&mut self, fabric: &Fabric, mode: FrameMode) -> Result<FrameTimes> {
        fabric.validate()?;
        let full = mode == FrameMode::Full || self.frames == 0;
        let ctx = self.ctx.clone();
        let effects = self.shade_config.effects_for(fabric);
        let index = match self.shades.iter().position(|(e, _)| *e == effects) {
            Some(i) => i,
            None => {
                let lobe_buffer = match (&self.fit, &self._given_buffer) {
                    (Some(f), _) => &f.lobes,
                    (None, Some(b)) => b,
                    (None, None) => unreachable!("one lobe source is always set"),
                };
                let pass = ShadePass::new(
                    &ctx,
                    self.shade_config,
                    effects,
                    &self.gbuffer,
                    lobe_buffer,
                    &self.table,
                    &self._env_image,
                )?;
                self.shades.push((effects, pass));
                self.shades.len() - 1
            }
        };
        self.last_shade = index;
        let shade = &self.shades[index].1;
        let (table, fit, gbuffer) = (&self.table, &self.fit, &self.gbuffer);
        let timestamps = &mut self.timestamps;
        let lobe_count = self.lobe_count;
        let wall_s = ctx.submit_and_wait(|cmd| {
            timestamps.reset(cmd);
            if full {
                table.record(cmd, timestamps);
                if let Some(f) = fit {
                    f.record(&ctx, cmd, timestamps);
                }
                gbuffer.record(cmd, timestamps);
                compute_barrier(&ctx, cmd);
            }
            shade.record(cmd, timestamps, fabric, lobe_count);
            compute_barrier(&ctx, cmd);
            Ok(())
        })?;
        self.frames += 1;
        Ok(FrameTimes {
            pass_ms: self.timestamps.read()?,
            wall_s,
        })
    }

    /// The last frame's image: linear RGB and coverage.
    pub fn image(&self) -> Result<Vec<[f32; 4]>> {
        let rgba: Vec<[f32; 4]> = self.shades[self.last_shade].1.output.read()?;
        Ok(rgba[..(self.width * self.height) as usize].to_vec())
    }

    /// The lobes in use and, when fitted, the fit's relative error.
    pub fn lobes(&self) -> Result<(Vec<Lobe>, Option<f64>)> {
        match (&self.fit, &self.given_lobes) {
            (Some(f), _) => {
                let r = f.result()?;
                Ok((r.lobes, Some(r.relative_error)))
            }
            (None, Some(l)) => Ok((l.clone(), None)),
            (None, None) => unreachable!("one lobe source is always set"),
        }
    }
}

/// Renders `env` with `settings` in one submission.
pub fn render(ctx: &Arc<Context>, env: &EnvMap, settings: &RenderSettings) -> Result<RenderOutput> {
    let mut renderer = Renderer::new(ctx, env, settings)?;
    let times = renderer.frame(&settings.fabric, FrameMode::Full)?;
    let (lobes, fit_error) = renderer.lobes()?;
    Ok(RenderOutput {
        width: settings.width,
        height: settings.height,
        rgba: renderer.image()?,
        lobes,
        fit_error,
        pass_ms: times.pass_ms,
        wall_s: times.wall_s,
    })
}

/// Fits lobes to `env` alone; returns the result and the fit pass's GPU time (ms).
pub fn fit(
    ctx: &Arc<Context>,
    env: &EnvMap,
    config: FitConfig,
) -> Result<(crate::passes::sg_fit::FitResult, f64)> {
    let env = &*upload_source(env);
    let small = fit_source(env, &config);
    let source = small.as_ref().unwrap_or(env);
    let env_image = upload_environment(ctx, source)?;
    let fit = SgFit::new(ctx, source, &env_image, config)?;
    let mut timestamps = Timestamps::new(ctx, 1)?;
    ctx.submit_and_wait(|cmd| {
        timestamps.reset(cmd);
        fit.record(ctx, cmd, &mut timestamps);
        Ok(())
    })?;
    let ms = timestamps.read()?.first().map(|t| t.1).unwrap_or(0.0);
    Ok((fit.result()?, ms))
}

/// Renders with the brute-force reference pass instead of the SG closed form: over the map's
/// texels ([`ReferenceSource::Map`], equation (1) exactly), or over the SG sum fitted to it
/// (or given) evaluated at the same texels ([`ReferenceSource::Lobes`]). `settings.shade`
/// and `settings.table` are not used. `progress(done, total)` reports texels integrated.
pub fn render_reference(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &RenderSettings,
    source: ReferenceSource,
    progress: impl FnMut(u64, u64),
) -> Result<RenderOutput> {
    let (w, h) = (settings.width, settings.height);
    check_size(w, h)?;
    settings.fabric.validate()?;
    let env = &*upload_source(env);
    let gbuffer = gbuffer_pass(ctx, settings)?;
    // Lobes: fitted (on the GPU) or given; a placeholder when integrating the map itself.
    let mut fit_error = None;
    let lobes: Vec<Lobe> = match (source, &settings.lobes) {
        (ReferenceSource::Map, _) => Vec::new(),
        (ReferenceSource::Lobes, LobeSource::Given(l)) => {
            validate_lobe_count(l.len())?;
            l.clone()
        }
        (ReferenceSource::Lobes, LobeSource::Fit(config)) => {
            let (r, _) = fit(ctx, env, *config)?;
            fit_error = Some(r.relative_error);
            r.lobes
        }
    };
    let mut timestamps = Timestamps::new(ctx, 1)?;
    let wall_gbuffer = ctx.submit_and_wait(|cmd| {
        timestamps.reset(cmd);
        gbuffer.record(cmd, &mut timestamps);
        compute_barrier(ctx, cmd);
        Ok(())
    })?;
    let mut pass_ms = timestamps.read()?;
    let reference = ReferencePass::new(ctx, &gbuffer, env, &lobes, source)?;
    let start = std::time::Instant::now();
    let ms = reference.run(&settings.fabric, progress)?;
    let wall_s = wall_gbuffer + start.elapsed().as_secs_f64();
    pass_ms.push((
        match source {
            ReferenceSource::Map => "reference".to_string(),
            ReferenceSource::Lobes => "sg-reference".to_string(),
        },
        ms,
    ));
    let mut rgba = reference.result()?;
    fill_background(&mut rgba, &gbuffer, env)?;
    Ok(RenderOutput {
        width: w,
        height: h,
        rgba,
        lobes,
        fit_error,
        pass_ms,
        wall_s,
    })
}

/// Background pixels of built-in shapes: the map along the camera ray (nearest texel),
/// coverage 0 (what the shade pass shows there).
fn fill_background(rgba: &mut [[f32; 4]], gbuffer: &GBufferPass, env: &EnvMap) -> Result<()> {
    if !gbuffer.is_shape() {
        return Ok(());
    }
    let texels: Vec<GpuGBufferTexel> = gbuffer.buffer.read()?;
    for (p, g) in rgba.iter_mut().zip(&texels) {
        if g.normal_coverage[3] <= 0.0 {
            let d = [-g.view[0] as f64, -g.view[1] as f64, -g.view[2] as f64];
            let (u, v) = EnvMap::uv_of(d);
            let i = ((u * env.width as f64) as u32).min(env.width - 1);
            let j = ((v * env.height as f64) as u32).min(env.height - 1);
            let c = env.texel(i, j);
            *p = [c[0], c[1], c[2], 0.0];
        }
    }
    Ok(())
}

/// Renders with the Monte Carlo baseline: equation (1) estimated with `samples` texels per
/// pixel drawn by importance sampling of the map (random stream `seed`). `settings.lobes`,
/// `settings.shade` and `settings.table` are not used.
pub fn render_monte_carlo(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &RenderSettings,
    samples: u32,
    seed: u32,
) -> Result<RenderOutput> {
    let (w, h) = (settings.width, settings.height);
    check_size(w, h)?;
    settings.fabric.validate()?;
    let env = &*upload_source(env);
    let gbuffer = gbuffer_pass(ctx, settings)?;
    let mut timestamps = Timestamps::new(ctx, 1)?;
    let wall_gbuffer = ctx.submit_and_wait(|cmd| {
        timestamps.reset(cmd);
        gbuffer.record(cmd, &mut timestamps);
        compute_barrier(ctx, cmd);
        Ok(())
    })?;
    let mut pass_ms = timestamps.read()?;
    let mut pass = MonteCarloPass::new(ctx, &gbuffer, env)?;
    let start = std::time::Instant::now();
    let ms = pass.run(&settings.fabric, samples, seed)?;
    let wall_s = wall_gbuffer + start.elapsed().as_secs_f64();
    pass_ms.push(("monte carlo".to_string(), ms));
    let mut rgba = pass.result()?;
    fill_background(&mut rgba, &gbuffer, env)?;
    Ok(RenderOutput {
        width: w,
        height: h,
        rgba,
        lobes: Vec::new(),
        fit_error: None,
        pass_ms,
        wall_s,
    })
}
