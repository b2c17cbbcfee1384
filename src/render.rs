//! The whole pipeline in one submission: azimuthal table, SG fit, G-buffers (one per
//! object, composited by depth when there are several), shade (one dispatch per material).

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::cache::CacheUse;
use crate::config::{validate_image_size, Effects, FitConfig, ShadeConfig, TableConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::gpu::image::Addressing;
use crate::gpu::pipeline::compute_barrier;
use crate::gpu::{Buffer, Context, Image, Timestamps};
use crate::layouts::GpuGBufferTexel;
use crate::passes::azimuthal_table::AzimuthalTable;
use crate::passes::composite::CompositePass;
use crate::passes::gbuffer::{GBufferInput, GBufferPass};
use crate::passes::monte_carlo::{MonteCarloPass, Sampling};
use crate::passes::reference::{ReferencePass, ReferenceSource};
use crate::passes::sg_fit::{fit_source, SgFit};
use crate::passes::shade::{lobes_beyond_table, ShadeBindings, ShadePass, ShadeProgram};
use crate::sg::{gpu_lobes, validate_lobe_count, Lobe};

/// Where the lobes come from.
#[derive(Clone, Debug)]
pub enum LobeSource {
    /// Fitted on the GPU.
    Fit(FitConfig),
    /// Fitted on the GPU unless the on-disk cache ([`crate::cache`]) holds this fit of the
    /// map; a fit is stored there after the first frame.
    Cached(FitConfig),
    /// Given (e.g. loaded from a lobe file).
    Given(Vec<Lobe>),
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
    /// What the lobe cache did ([`LobeSource::Cached`]).
    pub cache: CacheUse,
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

/// The G-buffer pass of one object's input at `width` x `height`.
fn object_gbuffer_pass(
    ctx: &Arc<Context>,
    width: u32,
    height: u32,
    input: &GBufferInput,
) -> Result<GBufferPass> {
    GBufferPass::new(ctx, width, height, input)
}

/// The G-buffer pass of `settings`' input.
pub fn gbuffer_pass(ctx: &Arc<Context>, settings: &RenderSettings) -> Result<GBufferPass> {
    object_gbuffer_pass(ctx, settings.width, settings.height, &settings.gbuffer)
}

/// One object of a scene: its geometry, its fabric and how it is shaded.
#[derive(Clone, Debug)]
pub struct ObjectSettings {
    /// Its G-buffer (`width` x `height`; shapes and meshes seen by the scene's one camera).
    pub gbuffer: GBufferInput,
    /// Its fabric.
    pub fabric: Fabric,
    /// Its shade settings: its effects, and the intervals and lambda_phi mode of its
    /// pipeline.
    pub shade: ShadeConfig,
}

/// Everything a render of a scene of one or more objects needs besides the map. The
/// objects share the image, the lobes and one azimuthal table.
///
/// Each object gets its own G-buffer; with several objects they are depth-composited on the
/// GPU ([`crate::passes::composite`]: the nearest surface wins, a texel without depth lies
/// behind, ties go to the object listed first), then each material (objects with the same
/// fabric and effective shade settings) is shaded by one dispatch of the pipeline
/// specialised to its effects, writing only its objects' pixels. The table holds the
/// powers the objects' effects need together. Pixels no object covers show the map along
/// the camera ray when any object is a shape or a mesh, else 0.
#[derive(Clone, Debug)]
pub struct SceneSettings {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The objects, at least one.
    pub objects: Vec<ObjectSettings>,
    /// The lobes.
    pub lobes: LobeSource,
    /// Table settings.
    pub table: TableConfig,
}

impl RenderSettings {
    /// The same render as a scene of one object.
    pub fn scene(&self) -> SceneSettings {
        SceneSettings {
            width: self.width,
            height: self.height,
            objects: vec![ObjectSettings {
                gbuffer: self.gbuffer.clone(),
                fabric: self.fabric,
                shade: self.shade,
            }],
            lobes: self.lobes.clone(),
            table: self.table,
        }
    }
}

impl SceneSettings {
    /// The scene as the settings of its one object, for the passes that render one object
    /// (the reference methods); `None` for several objects.
    pub fn single_object(&self) -> Option<RenderSettings> {
        match self.objects.as_slice() {
            [o] => Some(RenderSettings {
                width: self.width,
                height: self.height,
                gbuffer: o.gbuffer.clone(),
                fabric: o.fabric,
                lobes: self.lobes.clone(),
                shade: o.shade,
                table: self.table,
            }),
            _ => None,
        }
    }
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

/// What a shade pipeline is specialised to.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ShadeKey {
    intervals: u32,
    lambda_phi: crate::config::LambdaPhiMode,
    effects: Effects,
}

/// The largest sharpness the lobes of `source` can have: the fit's bound, or the given
/// lobes' largest (infinite when one is not finite, so that the safe path is compiled).
fn max_lobe_sharpness(source: &LobeSource) -> f64 {
    match source {
        LobeSource::Fit(c) | LobeSource::Cached(c) => c.lambda_max as f64,
        LobeSource::Given(lobes) => lobes
            .iter()
            .map(|l| {
                if l.sharpness.is_finite() {
                    l.sharpness
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max),
    }
}

/// The passes of a render, kept alive so that later frames reuse what does not change.
pub struct Renderer {
    ctx: Arc<Context>,
    width: u32,
    height: u32,
    lobe_count: usize,
    given_lobes: Option<Vec<Lobe>>,
    cache: CacheUse,
    timestamps: Timestamps,
    // Shade settings of each object.
    shade_configs: Vec<ShadeConfig>,
    background_env: bool,
    // One shade pipeline per specialisation met so far (a fabric edit that zeroes a term
    // switches to the pipeline without it); materials share them.
    shades: Vec<(ShadeKey, ShadePass)>,
    // The program and descriptor set every shade pipeline shares, built with the first.
    shade_program: Option<ShadeProgram>,
    materials: usize,
    fit: Option<SgFit>,
    gbuffers: Vec<GBufferPass>,
    composite: Option<CompositePass>,
    table: AzimuthalTable,
    table_powers: u32,
    // Some lobe may be sharper than the table's last column.
    sharp_lobes: bool,
    object_material: Buffer,
    output: Buffer,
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
        Self::new_scene(ctx, env, &settings.scene())
    }

    /// Creates every pass of the scene `settings` for `env` (nothing runs yet).
    pub fn new_scene(ctx: &Arc<Context>, env: &EnvMap, settings: &SceneSettings) -> Result<Self> {
        let (w, h) = (settings.width, settings.height);
        validate_image_size(w, h)?;
        if settings.objects.is_empty() {
            return Err(Error::param(
                "objects",
                0,
                "a scene needs at least one object",
            ));
        }
        // The shade settings are checked by `ShadeProgram::pass`, the table's by
        // `AzimuthalTable::new`, the fit's by `SgFit::new`.
        for o in &settings.objects {
            o.fabric.validate()?;
        }
        // The cache is keyed by the map as given, before any reduction for the upload.
        let (lobe_source, cache) = crate::cache::resolve(env, &settings.lobes);
        let env = &*env.for_upload();
        let env_image = upload_environment(ctx, env)?;
        // One table for every object: the union of the powers their effects need (each
        // effect set needs powers 1..=p, so the union is the largest p).
        let table_powers = settings
            .objects
            .iter()
            .map(|o| o.shade.effects.table_powers())
            .max()
            .unwrap_or(0);
        let table = AzimuthalTable::new(ctx, settings.table, table_powers)?;
        let gbuffers = settings
            .objects
            .iter()
            .map(|o| object_gbuffer_pass(ctx, w, h, &o.gbuffer))
            .collect::<Result<Vec<_>>>()?;
        let background_env = gbuffers.iter().any(GBufferPass::is_shape);
        let composite = if gbuffers.len() > 1 {
            // The first shape or mesh goes first: its background texels carry the camera ray.
            let first = gbuffers.iter().position(GBufferPass::is_shape).unwrap_or(0);
            let buffers: Vec<&Buffer> = gbuffers.iter().map(|g| &g.buffer).collect();
            Some(CompositePass::new(ctx, w, h, &buffers, first)?)
        } else {
            None
        };
        let mut fit_image = None;
        let mut given_buffer = None;
        let mut given_lobes = None;
        let mut given_count = 0;
        let fit = match &lobe_source {
            LobeSource::Fit(config) | LobeSource::Cached(config) => {
                Some(match fit_source(env, config) {
                    None => SgFit::new(ctx, env, &env_image, *config)?,
                    Some(small) => {
                        let image = fit_image.insert(upload_environment(ctx, &small)?);
                        SgFit::new(ctx, &small, image, *config)?
                    }
                })
            }
            LobeSource::Given(lobes) => {
                validate_lobe_count(lobes.len())?;
                let shaded = gpu_lobes(lobes);
                given_count = shaded.len();
                given_buffer = Some(Buffer::with_data(
                    ctx,
                    "given lobes",
                    &shaded,
                    vk::BufferUsageFlags::STORAGE_BUFFER,
                )?);
                given_lobes = Some(lobes.clone());
                None
            }
        };
        let lobe_count = match &lobe_source {
            LobeSource::Fit(c) | LobeSource::Cached(c) => c.lobes,
            LobeSource::Given(_) => given_count,
        };
        let n = settings.objects.len();
        let object_material = Buffer::with_data(
            ctx,
            "object materials",
            &vec![0u32; n],
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let output = Buffer::new(
            ctx,
            "shade output",
            w as u64 * h as u64 * 16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let mut renderer = Renderer {
            ctx: ctx.clone(),
            width: w,
            height: h,
            lobe_count,
            given_lobes,
            cache,
            // Table, fit, one G-buffer per object, composite, at most one shade per object.
            timestamps: Timestamps::new(ctx, 3 + 2 * n as u32)?,
            shade_configs: settings.objects.iter().map(|o| o.shade).collect(),
            background_env,
            shades: Vec::new(),
            shade_program: None,
            materials: 0,
            fit,
            gbuffers,
            composite,
            sharp_lobes: lobes_beyond_table(max_lobe_sharpness(&lobe_source), &settings.table),
            table,
            table_powers,
            object_material,
            output,
            _given_buffer: given_buffer,
            _fit_image: fit_image,
            _env_image: env_image,
            frames: 0,
        };
        // The pipelines of the first frame's materials.
        for o in &settings.objects {
            renderer.pipeline_for(o.shade, &o.fabric)?;
        }
        Ok(renderer)
    }

    /// The index in `shades` of the pipeline an object with `config` and `fabric` uses,
    /// created when first met.
    fn pipeline_for(&mut self, config: ShadeConfig, fabric: &Fabric) -> Result<usize> {
        let key = ShadeKey {
            intervals: config.intervals,
            lambda_phi: config.lambda_phi,
            effects: config.effects_for(fabric),
        };
        if let Some(i) = self.shades.iter().position(|(k, _)| *k == key) {
            return Ok(i);
        }
        let program = match self.shade_program.take() {
            Some(program) => program,
            None => self.new_shade_program()?,
        };
        let pass = program.pass(config, key.effects);
        self.shade_program = Some(program);
        self.shades.push((key, pass?));
        Ok(self.shades.len() - 1)
    }

    /// The shade program bound to this renderer's G-buffer, lobes, table, map and output.
    fn new_shade_program(&self) -> Result<ShadeProgram> {
        let lobes = match (&self.fit, &self._given_buffer) {
            (Some(f), _) => &f.lobes,
            (None, Some(b)) => b,
            (None, None) => unreachable!("one lobe source is always set"),
        };
        let gbuffer = match &self.composite {
            Some(c) => &c.buffer,
            None => &self.gbuffers[0].buffer,
        };
        let bindings = ShadeBindings {
            gbuffer,
            width: self.width,
            height: self.height,
            background_env: self.background_env,
            select_material: self.composite.is_some(),
            object_material: &self.object_material,
            lobes,
            sharp_lobes: self.sharp_lobes,
            table: &self.table,
            environment: &self._env_image,
            output: &self.output,
        };
        ShadeProgram::new(&self.ctx, &bindings)
    }

    /// Renders one frame with every object in `fabric`; the first frame always runs every
    /// pass.
    pub fn frame(&mut self, fabric: &Fabric, mode: FrameMode) -> Result<FrameTimes> {
        let fabrics = vec![*fabric; self.gbuffers.len()];
        self.frame_objects(&fabrics, mode)
    }

    /// Renders one frame with object `i` in `fabrics[i]`; the first frame always runs every
    /// pass. Objects with the same fabric and effective shade settings form one material,
    /// shaded by one dispatch.
    pub fn frame_objects(&mut self, fabrics: &[Fabric], mode: FrameMode) -> Result<FrameTimes> {
        if fabrics.len() != self.gbuffers.len() {
            return Err(Error::param(
                "fabrics",
                fabrics.len(),
                format!("need one per object ({})", self.gbuffers.len()),
            ));
        }
        for f in fabrics {
            f.validate()?;
        }
        let full = mode == FrameMode::Full || self.frames == 0;
        // Materials in order of first appearance: (pipeline, fabric).
        let mut materials: Vec<(usize, Fabric)> = Vec::new();
        let mut object_material = Vec::with_capacity(fabrics.len());
        for (k, fabric) in fabrics.iter().enumerate() {
            let pipeline = self.pipeline_for(self.shade_configs[k], fabric)?;
            let m = match materials
                .iter()
                .position(|(p, f)| *p == pipeline && f == fabric)
            {
                Some(m) => m,
                None => {
                    materials.push((pipeline, *fabric));
                    materials.len() - 1
                }
            };
            object_material.push(m as u32);
        }
        // No submission is pending: the previous frame waited for its fence.
        self.object_material
            .write(bytemuck::cast_slice(&object_material))?;
        self.materials = materials.len();
        let ctx = self.ctx.clone();
        let (table, fit, gbuffers, composite) =
            (&self.table, &self.fit, &self.gbuffers, &self.composite);
        let shades = &self.shades;
        let timestamps = &mut self.timestamps;
        let lobe_count = self.lobe_count;
        let wall_s = ctx.submit_and_wait(|cmd| {
            timestamps.reset(cmd);
            if full {
                table.record(cmd, timestamps);
                if let Some(f) = fit {
                    f.record(&ctx, cmd, timestamps);
                }
                for g in gbuffers {
                    g.record(cmd, timestamps);
                }
                compute_barrier(&ctx, cmd);
                if let Some(c) = composite {
                    c.record(&ctx, cmd, timestamps);
                }
            }
            for (m, (pipeline, fabric)) in materials.iter().enumerate() {
                let label = if materials.len() == 1 {
                    "shade".to_string()
                } else {
                    format!("shade[{m}]")
                };
                shades[*pipeline]
                    .1
                    .record_material(cmd, timestamps, &label, fabric, lobe_count, m as u32);
                // Materials write disjoint pixels of one buffer, but the dispatches are
                // ordered anyway (synchronisation validation sees one buffer written twice).
                compute_barrier(&ctx, cmd);
            }
            Ok(())
        })?;
        if let (0, CacheUse::Miss { key }, Some(f)) = (self.frames, self.cache, &self.fit) {
            let r = f.result()?;
            crate::cache::store_under(key, &r.lobes, r.relative_error);
        }
        self.frames += 1;
        Ok(FrameTimes {
            pass_ms: self.timestamps.read()?,
            wall_s,
        })
    }

    /// The last frame's image: linear RGB and coverage.
    pub fn image(&self) -> Result<Vec<[f32; 4]>> {
        let rgba: Vec<[f32; 4]> = self.output.read()?;
        Ok(rgba[..(self.width * self.height) as usize].to_vec())
    }

    /// The lobes in use and, when fitted, the fit's relative error.
    pub fn lobes(&self) -> Result<(Vec<Lobe>, Option<f64>)> {
        match (&self.fit, &self.given_lobes) {
            (Some(f), _) => {
                let r = f.result()?;
                Ok((r.lobes, Some(r.relative_error)))
            }
            (None, Some(l)) => match self.cache {
                CacheUse::Hit { relative_error, .. } => Ok((l.clone(), Some(relative_error))),
                _ => Ok((l.clone(), None)),
            },
            (None, None) => unreachable!("one lobe source is always set"),
        }
    }

    /// What the lobe cache did for this renderer's lobes.
    pub fn cache_use(&self) -> CacheUse {
        self.cache
    }

    /// The azimuthal table every shade pipeline reads (filled by full frames).
    pub fn table(&self) -> &AzimuthalTable {
        &self.table
    }

    /// The highest power the table is filled with (the union over the objects' effects).
    pub fn table_powers(&self) -> u32 {
        self.table_powers
    }

    /// The effect set of each shade pipeline created so far, in order of creation.
    pub fn pipeline_effects(&self) -> Vec<Effects> {
        self.shades.iter().map(|(k, _)| k.effects).collect()
    }

    /// How many materials (shade dispatches) the last frame had.
    pub fn material_count(&self) -> usize {
        self.materials
    }

    /// The composited G-buffer of the last full frame (object index in `tangent.w`), or
    /// `None` for a scene of one object, which needs none.
    pub fn composited_gbuffer(&self) -> Result<Option<Vec<GpuGBufferTexel>>> {
        match &self.composite {
            Some(c) => {
                let t: Vec<GpuGBufferTexel> = c.buffer.read()?;
                Ok(Some(t[..(self.width * self.height) as usize].to_vec()))
            }
            None => Ok(None),
        }
    }
}

/// Renders `env` with `settings` in one submission.
pub fn render(ctx: &Arc<Context>, env: &EnvMap, settings: &RenderSettings) -> Result<RenderOutput> {
    render_scene(ctx, env, &settings.scene())
}

/// Renders `env` with the scene `settings` in one submission.
pub fn render_scene(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &SceneSettings,
) -> Result<RenderOutput> {
    let mut renderer = Renderer::new_scene(ctx, env, settings)?;
    let fabrics: Vec<Fabric> = settings.objects.iter().map(|o| o.fabric).collect();
    let times = renderer.frame_objects(&fabrics, FrameMode::Full)?;
    let (lobes, fit_error) = renderer.lobes()?;
    Ok(RenderOutput {
        width: settings.width,
        height: settings.height,
        rgba: renderer.image()?,
        lobes,
        fit_error,
        pass_ms: times.pass_ms,
        wall_s: times.wall_s,
        cache: renderer.cache_use(),
    })
}

/// A fit pass on its own, with the image of the map it reads (the uploaded map, box-averaged
/// or enlarged as [`fit_source`] says), for fits outside a frame.
pub struct StandaloneFit {
    /// The pass (dropped before the image it reads).
    pub pass: SgFit,
    timestamps: Timestamps,
    _image: Image,
}

impl StandaloneFit {
    /// Uploads what the fit of `env` with `config` reads and prepares the pass.
    pub fn new(ctx: &Arc<Context>, env: &EnvMap, config: FitConfig) -> Result<Self> {
        let env = &*env.for_upload();
        let small = fit_source(env, &config);
        let source = small.as_ref().unwrap_or(env);
        let image = upload_environment(ctx, source)?;
        Ok(StandaloneFit {
            pass: SgFit::new(ctx, source, &image, config)?,
            timestamps: Timestamps::new(ctx, 1)?,
            _image: image,
        })
    }

    /// Runs the fit in one submission; returns the result and the pass's GPU time (ms).
    pub fn run(&mut self, ctx: &Arc<Context>) -> Result<(crate::passes::sg_fit::FitResult, f64)> {
        let (pass, timestamps) = (&self.pass, &mut self.timestamps);
        ctx.submit_and_wait(|cmd| {
            timestamps.reset(cmd);
            pass.record(ctx, cmd, timestamps);
            Ok(())
        })?;
        let ms = timestamps.read()?.first().map(|t| t.1).unwrap_or(0.0);
        Ok((pass.result()?, ms))
    }
}

/// Fits lobes to `env` alone; returns the result and the fit pass's GPU time (ms).
pub fn fit(
    ctx: &Arc<Context>,
    env: &EnvMap,
    config: FitConfig,
) -> Result<(crate::passes::sg_fit::FitResult, f64)> {
    StandaloneFit::new(ctx, env, config)?.run(ctx)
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
    validate_image_size(w, h)?;
    settings.fabric.validate()?;
    let (lobe_source, cache) = match source {
        ReferenceSource::Map => (LobeSource::Given(Vec::new()), CacheUse::Off),
        ReferenceSource::Lobes => crate::cache::resolve(env, &settings.lobes),
    };
    let env = &*env.for_upload();
    let gbuffer = gbuffer_pass(ctx, settings)?;
    // Lobes: fitted (on the GPU) or given; a placeholder when integrating the map itself.
    let (lobes, fit_error) = match (source, lobe_source) {
        (ReferenceSource::Map, _) => (Vec::new(), None),
        (ReferenceSource::Lobes, LobeSource::Given(l)) => {
            validate_lobe_count(l.len())?;
            let e = match cache {
                CacheUse::Hit { relative_error, .. } => Some(relative_error),
                _ => None,
            };
            (l, e)
        }
        (ReferenceSource::Lobes, LobeSource::Fit(config) | LobeSource::Cached(config)) => {
            let (r, _) = fit(ctx, env, config)?;
            if let CacheUse::Miss { key } = cache {
                crate::cache::store_under(key, &r.lobes, r.relative_error);
            }
            (r.lobes, Some(r.relative_error))
        }
    };
    let (mut pass_ms, wall_gbuffer) = run_gbuffer(ctx, &gbuffer)?;
    let mut reference = ReferencePass::new(ctx, &gbuffer, env, &lobes, source)?;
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
        cache,
    })
}

/// Fills `gbuffer` (one submission); returns its GPU times per pass and the host seconds
/// from submit to fence. The ground-truth passes read the G-buffer this leaves.
pub fn run_gbuffer(ctx: &Arc<Context>, gbuffer: &GBufferPass) -> Result<(Vec<(String, f64)>, f64)> {
    let mut timestamps = Timestamps::new(ctx, 1)?;
    let wall = ctx.submit_and_wait(|cmd| {
        timestamps.reset(cmd);
        gbuffer.record(cmd, &mut timestamps);
        compute_barrier(ctx, cmd);
        Ok(())
    })?;
    Ok((timestamps.read()?, wall))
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

/// Renders with the Monte Carlo baseline: equation (1) estimated with `samples` directions
/// per pixel drawn by `sampling` (importance sampling of the map, of the cloth model, or both
/// by MIS; random stream `seed`). `settings.lobes`, `settings.shade` and `settings.table` are
/// not used.
pub fn render_monte_carlo(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &RenderSettings,
    sampling: Sampling,
    samples: u32,
    seed: u32,
) -> Result<RenderOutput> {
    let (w, h) = (settings.width, settings.height);
    validate_image_size(w, h)?;
    settings.fabric.validate()?;
    let env = &*env.for_upload();
    let gbuffer = gbuffer_pass(ctx, settings)?;
    let (mut pass_ms, wall_gbuffer) = run_gbuffer(ctx, &gbuffer)?;
    let mut pass = MonteCarloPass::new(ctx, &gbuffer, env)?;
    let start = std::time::Instant::now();
    let ms = pass.run(&settings.fabric, sampling, samples, seed)?;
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
        cache: CacheUse::Off,
    })
}
