//! The renderer: the passes of a scene, kept alive across frames, and the recipes of its
//! frames ([`crate::frame`]). The integration method is a mode of the renderer
//! ([`Method`]): every method shares the lobe and geometry steps, and differs in what
//! integrates equation (1) of docs/method.md:
//!
//! - SG: table, lobes (the fit, unless given), G-buffers (one per object, composited by depth
//!   when there are several), then one shade dispatch per material — one submission;
//! - reference and SG reference: lobes (the SG reference's fit), G-buffer, then the
//!   reference pass accumulated over the map's texels;
//! - Monte Carlo: G-buffer, then the estimate accumulated over the samples;
//! - the fit alone ([`StandaloneFit`]): the lobe step.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::cache::CacheUse;
use crate::config::{validate_image_size, Effects, FitConfig, ShadeConfig, TableConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
pub use crate::frame::FrameTimes;
use crate::frame::{submit, Accumulator, Recorder};
use crate::gpu::image::Addressing;
use crate::gpu::{Buffer, Context, Image, Timestamps};
use crate::layouts::GpuGBufferTexel;
use crate::passes::azimuthal_table::AzimuthalTable;
use crate::passes::background::BackgroundPass;
use crate::passes::composite::CompositePass;
use crate::passes::gbuffer::{GBufferInput, GBufferPass};
use crate::passes::monte_carlo::{MonteCarloPass, Sampling};
use crate::passes::reference::{ReferencePass, ReferenceSource};
use crate::passes::sg_fit::{fit_source, FitResult, SgFit};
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

/// How equation (1) is integrated: the renderer's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// The SG closed form.
    #[default]
    Sg,
    /// The brute-force reference over the map's texels or over the SG sum at the same
    /// texels (which separates the fit's error from the closed form's). One object only;
    /// the shade and table settings are not used, nor the lobes for [`ReferenceSource::Map`].
    Reference(ReferenceSource),
    /// The Monte Carlo baseline: `samples` directions per pixel drawn by `sampling` (random
    /// stream `seed`). One object only; the lobes, shade and table settings are not used.
    MonteCarlo {
        /// What the directions sample.
        sampling: Sampling,
        /// Directions per pixel.
        samples: u32,
        /// Seed of the random streams.
        seed: u32,
    },
}

impl Method {
    /// Whether this method reads the lobes.
    fn uses_lobes(self) -> bool {
        matches!(self, Method::Sg | Method::Reference(ReferenceSource::Lobes))
    }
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
    /// The integration method.
    pub method: Method,
}

impl SceneSettings {
    /// A scene of one object, rendered by the SG method with the default table.
    pub fn single(
        width: u32,
        height: u32,
        gbuffer: GBufferInput,
        fabric: Fabric,
        lobes: LobeSource,
        shade: ShadeConfig,
    ) -> Self {
        SceneSettings {
            width,
            height,
            objects: vec![ObjectSettings {
                gbuffer,
                fabric,
                shade,
            }],
            lobes,
            table: TableConfig::default(),
            method: Method::Sg,
        }
    }

    /// These settings rendered by `method`.
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }

    /// These settings with `lobes`.
    pub fn with_lobes(mut self, lobes: LobeSource) -> Self {
        self.lobes = lobes;
        self
    }

    /// These settings with every object in `fabric`.
    pub fn with_fabric(mut self, fabric: Fabric) -> Self {
        for o in &mut self.objects {
            o.fabric = fabric;
        }
        self
    }

    /// These settings with every object shaded with `shade`.
    pub fn with_shade(mut self, shade: ShadeConfig) -> Self {
        for o in &mut self.objects {
            o.shade = shade;
        }
        self
    }

    /// The one object of a scene of one object (what the reference methods render).
    pub fn single_object(&self) -> Result<&ObjectSettings> {
        match self.objects.as_slice() {
            [o] => Ok(o),
            _ => Err(Error::param(
                "objects",
                self.objects.len(),
                "the reference and Monte Carlo methods render exactly one object",
            )),
        }
    }

    /// The fabric of every object.
    pub fn fabrics(&self) -> Vec<Fabric> {
        self.objects.iter().map(|o| o.fabric).collect()
    }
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
    /// The lobes used (none for the methods that do not read them).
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

/// Which passes a frame runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameMode {
    /// Every pass, the table and the fit included (what a first frame needs, and what a
    /// benchmark times).
    Full,
    /// Only what changes with the fabric: the shade pass (the paper's interactive editing),
    /// or the reference or Monte Carlo integration. The table, the lobes and the G-buffer of
    /// the previous frame are reused.
    ShadeOnly,
}

/// What a shade pipeline is specialised to.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ShadeKey {
    intervals: u32,
    lambda_phi: crate::config::LambdaPhiMode,
    effects: Effects,
    fresnel: crate::fabric::FresnelMode,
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

/// The lobe step: fitted on the GPU, or given.
enum Lobes {
    /// The fit pass, with the image of the reduced or enlarged map it reads, if any
    /// (dropped after the pass).
    Fit {
        pass: Box<SgFit>,
        _image: Option<Image>,
    },
    /// Given lobes and their GPU copy (for the shade pass).
    Given(Vec<Lobe>, Buffer),
    /// The method reads no lobes.
    Unused,
}

impl Lobes {
    /// The lobes of `source` for `env`; a fit of the map as it is reads `env_image`,
    /// uploaded here when it is not yet.
    fn new(
        ctx: &Arc<Context>,
        env: &EnvMap,
        env_image: &mut Option<Image>,
        source: LobeSource,
    ) -> Result<Self> {
        Ok(match source {
            LobeSource::Fit(config) | LobeSource::Cached(config) => {
                match fit_source(env, &config) {
                    None => {
                        let image = env_texture(ctx, env, env_image)?;
                        Lobes::Fit {
                            pass: Box::new(SgFit::new(ctx, env, image, config)?),
                            _image: None,
                        }
                    }
                    Some(small) => {
                        let image = upload_environment(ctx, &small)?;
                        Lobes::Fit {
                            pass: Box::new(SgFit::new(ctx, &small, &image, config)?),
                            _image: Some(image),
                        }
                    }
                }
            }
            LobeSource::Given(lobes) => {
                validate_lobe_count(lobes.len())?;
                let buffer = Buffer::with_data(
                    ctx,
                    "given lobes",
                    &gpu_lobes(&lobes),
                    vk::BufferUsageFlags::STORAGE_BUFFER,
                )?;
                Lobes::Given(lobes, buffer)
            }
        })
    }

    fn fit(&self) -> Option<&SgFit> {
        match self {
            Lobes::Fit { pass: f, .. } => Some(f),
            _ => None,
        }
    }
}

/// The SG method's passes beside the shared steps.
struct SgShading {
    // Shade settings of each object.
    shade_configs: Vec<ShadeConfig>,
    // One shade pipeline per specialisation met so far (a fabric edit that zeroes a term
    // switches to the pipeline without it); materials share them.
    shades: Vec<(ShadeKey, ShadePass)>,
    // The program and descriptor set every shade pipeline shares.
    program: ShadeProgram,
    materials: usize,
    table: AzimuthalTable,
    table_powers: u32,
    lobe_count: usize,
    object_material: Buffer,
    output: Buffer,
}

/// What integrates equation (1), by method.
enum Integrator {
    Sg(Box<SgShading>),
    /// The reference pass, built by the first frame (the SG reference needs the fitted
    /// lobes), and the map it integrates.
    Reference(
        ReferenceSource,
        Option<Integration<ReferencePass>>,
        Box<EnvMap>,
    ),
    /// The Monte Carlo pass.
    MonteCarlo(Integration<MonteCarloPass>),
}

/// A pass that accumulates the image, and the background pass of its accumulator.
struct Integration<P> {
    pass: Box<P>,
    background: BackgroundPass,
}

impl<P> Integration<P> {
    /// `pass` accumulating into `accum(&pass)`, and the background of `gbuffer` from
    /// `environment`.
    fn new(
        ctx: &Arc<Context>,
        pass: P,
        accum: impl Fn(&P) -> &Accumulator,
        gbuffer: &GBufferPass,
        environment: &Image,
    ) -> Result<Self> {
        let background = BackgroundPass::new(ctx, gbuffer, environment, accum(&pass))?;
        Ok(Integration {
            pass: Box::new(pass),
            background,
        })
    }
}

/// The passes of a render, kept alive so that later frames reuse what does not change.
pub struct Renderer {
    ctx: Arc<Context>,
    width: u32,
    height: u32,
    method: Method,
    cache: CacheUse,
    timestamps: Timestamps,
    lobes: Lobes,
    geometry: Geometry,
    integrator: Integrator,
    _env_image: Option<Image>,
    frames: u64,
}

/// The uploaded map, uploaded into `env_image` unless it is there.
fn env_texture<'a>(
    ctx: &Arc<Context>,
    env: &EnvMap,
    env_image: &'a mut Option<Image>,
) -> Result<&'a Image> {
    Ok(match env_image {
        Some(image) => &*image,
        None => env_image.insert(upload_environment(ctx, env)?),
    })
}

/// The geometry step: every object's G-buffer and, for several objects, their composite.
struct Geometry {
    gbuffers: Vec<GBufferPass>,
    composite: Option<CompositePass>,
}

impl Geometry {
    /// The passes of `settings`' objects (at least one).
    fn new(ctx: &Arc<Context>, settings: &SceneSettings) -> Result<Self> {
        let (w, h) = (settings.width, settings.height);
        validate_image_size(w, h)?;
        if settings.objects.is_empty() {
            return Err(Error::param(
                "objects",
                0,
                "a scene needs at least one object",
            ));
        }
        let gbuffers = settings
            .objects
            .iter()
            .map(|o| GBufferPass::new(ctx, w, h, &o.gbuffer))
            .collect::<Result<Vec<_>>>()?;
        let composite = if gbuffers.len() > 1 {
            // The first shape or mesh goes first: its background texels carry the camera
            // ray.
            let first = gbuffers.iter().position(GBufferPass::is_shape).unwrap_or(0);
            let buffers: Vec<&Buffer> = gbuffers.iter().map(|g| &g.buffer).collect();
            Some(CompositePass::new(ctx, w, h, &buffers, first)?)
        } else {
            None
        };
        Ok(Geometry {
            gbuffers,
            composite,
        })
    }

    /// Records every G-buffer, then the composite.
    fn record(&self, rec: &mut Recorder<'_>) -> Result<()> {
        for g in &self.gbuffers {
            g.record(rec)?;
        }
        if let Some(c) = &self.composite {
            rec.record(c)?;
        }
        Ok(())
    }

    /// The first object's G-buffer pass (the only one of the reference methods).
    fn first(&self) -> &GBufferPass {
        &self.gbuffers[0]
    }

    /// The G-buffer the shading reads: the composite, or the one object's.
    fn buffer(&self) -> &Buffer {
        self.composite
            .as_ref()
            .map_or(&self.first().buffer, |c| &c.buffer)
    }

    /// The texels of [`Geometry::buffer`] after the last submission.
    fn texels(&self) -> Result<Vec<GpuGBufferTexel>> {
        let g = self.first();
        let t: Vec<GpuGBufferTexel> = self.buffer().read()?;
        Ok(t[..(g.width * g.height) as usize].to_vec())
    }
}

impl Renderer {
    /// Creates every pass of the scene `settings` for `env` (nothing runs yet).
    pub fn new(ctx: &Arc<Context>, env: &EnvMap, settings: &SceneSettings) -> Result<Self> {
        let (w, h) = (settings.width, settings.height);
        validate_image_size(w, h)?;
        if settings.method != Method::Sg {
            settings.single_object()?;
        }
        // The shade settings are checked by `ShadeProgram::pass`, the table's by
        // `AzimuthalTable::new`, the fit's by `SgFit::new`.
        for o in &settings.objects {
            o.fabric.validate()?;
        }
        // The cache is keyed by the map as given, before any reduction for the upload.
        let (lobe_source, cache) = if settings.method.uses_lobes() {
            crate::cache::resolve(env, &settings.lobes)
        } else {
            (LobeSource::Given(Vec::new()), CacheUse::Off)
        };
        let env = &*env.for_upload();
        let mut env_image = None;
        let lobes = if settings.method.uses_lobes() {
            Lobes::new(ctx, env, &mut env_image, lobe_source.clone())?
        } else {
            Lobes::Unused
        };
        let geometry = Geometry::new(ctx, settings)?;
        let integrator = match settings.method {
            Method::Sg => {
                let lobe_buffer = match &lobes {
                    Lobes::Fit { pass, .. } => &pass.lobes,
                    Lobes::Given(_, buffer) => buffer,
                    Lobes::Unused => unreachable!("the SG method reads lobes"),
                };
                let lobe_count = match &lobe_source {
                    LobeSource::Fit(c) | LobeSource::Cached(c) => c.lobes,
                    LobeSource::Given(l) => gpu_lobes(l).len(),
                };
                let environment = env_texture(ctx, env, &mut env_image)?;
                let inputs = SgInputs {
                    gbuffer: geometry.buffer(),
                    background_env: geometry.gbuffers.iter().any(GBufferPass::is_shape),
                    select_material: geometry.composite.is_some(),
                    lobes: lobe_buffer,
                    lobe_count,
                    sharp_lobes: lobes_beyond_table(
                        max_lobe_sharpness(&lobe_source),
                        &settings.table,
                    ),
                    environment,
                };
                Integrator::Sg(Box::new(SgShading::new(ctx, settings, &inputs)?))
            }
            Method::Reference(source) => Integrator::Reference(source, None, Box::new(env.clone())),
            Method::MonteCarlo { .. } => Integrator::MonteCarlo(Integration::new(
                ctx,
                MonteCarloPass::new(ctx, geometry.first(), env)?,
                MonteCarloPass::accumulator,
                geometry.first(),
                env_texture(ctx, env, &mut env_image)?,
            )?),
        };
        let mut renderer = Renderer {
            ctx: ctx.clone(),
            width: w,
            height: h,
            method: settings.method,
            cache,
            timestamps: Timestamps::new(ctx),
            lobes,
            geometry,
            integrator,
            _env_image: env_image,
            frames: 0,
        };
        // The pipelines of the first frame's materials.
        for o in &settings.objects {
            renderer.shade_pipeline(o.shade, &o.fabric)?;
        }
        Ok(renderer)
    }

    /// The index in the SG shading's pipelines of the one an object with `config` and
    /// `fabric` uses, created when first met (`None` for the other methods).
    fn shade_pipeline(&mut self, config: ShadeConfig, fabric: &Fabric) -> Result<Option<usize>> {
        let Integrator::Sg(sg) = &mut self.integrator else {
            return Ok(None);
        };
        let key = ShadeKey {
            intervals: config.intervals,
            lambda_phi: config.lambda_phi,
            effects: config.effects_for(fabric),
            fresnel: fabric.fresnel,
        };
        if let Some(i) = sg.shades.iter().position(|(k, _)| *k == key) {
            return Ok(Some(i));
        }
        let pass = sg.program.pass(config, key.effects, key.fresnel)?;
        sg.shades.push((key, pass));
        Ok(Some(sg.shades.len() - 1))
    }

    /// Renders one frame with every object in `fabric`; the first frame always runs every
    /// pass.
    pub fn frame(&mut self, fabric: &Fabric, mode: FrameMode) -> Result<FrameTimes> {
        let fabrics = vec![*fabric; self.geometry.gbuffers.len()];
        self.frame_objects(&fabrics, mode)
    }

    /// Renders one frame with object `i` in `fabrics[i]` by the renderer's method; the first
    /// frame always runs every pass. With the SG method, objects with the same fabric and
    /// effective shade settings form one material, shaded by one dispatch.
    pub fn frame_objects(&mut self, fabrics: &[Fabric], mode: FrameMode) -> Result<FrameTimes> {
        self.frame_objects_reporting(fabrics, mode, |_, _| {})
    }

    /// As [`Renderer::frame_objects`], with `progress(done, total)` reporting the texels the
    /// reference methods have integrated.
    pub fn frame_objects_reporting(
        &mut self,
        fabrics: &[Fabric],
        mode: FrameMode,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        if fabrics.len() != self.geometry.gbuffers.len() {
            return Err(Error::param(
                "fabrics",
                fabrics.len(),
                format!("need one per object ({})", self.geometry.gbuffers.len()),
            ));
        }
        for f in fabrics {
            f.validate()?;
        }
        let full = mode == FrameMode::Full || self.frames == 0;
        let times = match self.method {
            Method::Sg => self.sg_frame(fabrics, full)?,
            Method::Reference(_) | Method::MonteCarlo { .. } => {
                self.integrated_frame(&fabrics[0], full, progress)?
            }
        };
        if let (0, CacheUse::Miss { key }, Some(f)) = (self.frames, self.cache, self.lobes.fit()) {
            let r = f.result()?;
            crate::cache::store_under(key, &r.lobes, r.relative_error);
        }
        self.frames += 1;
        Ok(times)
    }

    /// The SG recipe: table, lobes and geometry (full frames), then one shade per material,
    /// in one submission.
    fn sg_frame(&mut self, fabrics: &[Fabric], full: bool) -> Result<FrameTimes> {
        // Materials in order of first appearance: (pipeline, fabric).
        let mut materials: Vec<(usize, Fabric)> = Vec::new();
        let mut object_material = Vec::with_capacity(fabrics.len());
        let configs = match &self.integrator {
            Integrator::Sg(sg) => sg.shade_configs.clone(),
            _ => Vec::new(),
        };
        for (fabric, config) in fabrics.iter().zip(configs) {
            let Some(pipeline) = self.shade_pipeline(config, fabric)? else {
                break;
            };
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
        let Integrator::Sg(sg) = &mut self.integrator else {
            unreachable!("sg_frame runs for the SG method")
        };
        // No submission is pending: the previous frame waited for its fence.
        sg.object_material
            .write(bytemuck::cast_slice(&object_material))?;
        sg.materials = materials.len();
        let (sg, lobes, geometry) = (&**sg, &self.lobes, &self.geometry);
        submit(&self.ctx, &mut self.timestamps, |rec| {
            if full {
                rec.record(&sg.table)?;
                if let Some(fit) = lobes.fit() {
                    rec.record(fit)?;
                }
                geometry.record(rec)?;
            }
            for (m, (pipeline, fabric)) in materials.iter().enumerate() {
                // Materials write disjoint pixels of one buffer, but the dispatches are
                // ordered anyway by the recorder's barrier (synchronisation validation sees
                // one buffer written twice).
                rec.record(
                    &sg.shades[*pipeline]
                        .1
                        .material(fabric, sg.lobe_count, m as u32),
                )?;
            }
            Ok(())
        })
    }

    /// The reference and Monte Carlo recipes: lobes (the SG reference's fit) and the
    /// G-buffer (full frames), then the integration accumulated over its chunks.
    fn integrated_frame(
        &mut self,
        fabric: &Fabric,
        full: bool,
        progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
        let mut times = FrameTimes::default();
        if full {
            let (lobes, geometry) = (&self.lobes, &self.geometry);
            times = submit(&self.ctx, &mut self.timestamps, |rec| {
                if let Some(fit) = lobes.fit() {
                    rec.record(fit)?;
                }
                geometry.record(rec)
            })?;
        }
        let (integration, background) = match (&mut self.integrator, self.method) {
            (Integrator::Reference(source, integration, env), _) => {
                let Integration { pass, background } = match integration {
                    Some(integration) => integration,
                    None => {
                        let (lobes, _) = self.lobes.read(self.cache)?;
                        let g = self.geometry.first();
                        let pass = ReferencePass::new(&self.ctx, g, env, &lobes, *source)?;
                        let environment = env_texture(&self.ctx, env, &mut self._env_image)?;
                        let accum = ReferencePass::accumulator;
                        integration.insert(Integration::new(
                            &self.ctx,
                            pass,
                            accum,
                            g,
                            environment,
                        )?)
                    }
                };
                (
                    pass.run(&mut self.timestamps, fabric, progress)?,
                    &*background,
                )
            }
            (
                Integrator::MonteCarlo(Integration { pass, background }),
                Method::MonteCarlo {
                    sampling,
                    samples,
                    seed,
                },
            ) => (
                pass.run(&mut self.timestamps, fabric, sampling, samples, seed)?,
                &*background,
            ),
            _ => unreachable!("the integrator follows the method"),
        };
        times.extend(integration);
        times.extend(submit(&self.ctx, &mut self.timestamps, |rec| {
            rec.record(background)
        })?);
        Ok(times)
    }

    /// Switches to `method` when this renderer has its passes: another sample count,
    /// strategy or seed for Monte Carlo; the same method otherwise.
    pub fn set_method(&mut self, method: Method) -> Result<()> {
        let same_passes = match (self.method, method) {
            (Method::MonteCarlo { .. }, Method::MonteCarlo { .. }) => true,
            (a, b) => a == b,
        };
        if !same_passes {
            return Err(Error::param(
                "method",
                format!("{method:?}"),
                format!("this renderer was built for {:?}", self.method),
            ));
        }
        self.method = method;
        Ok(())
    }

    /// The last frame's image: linear RGB and coverage. Every method shows the map along
    /// the camera ray where a shape or mesh covers no pixel (the shade pass, or the
    /// background pass after the reference and Monte Carlo integrations).
    pub fn image(&self) -> Result<Vec<[f32; 4]>> {
        let n = (self.width * self.height) as usize;
        match &self.integrator {
            Integrator::Sg(sg) => {
                let rgba: Vec<[f32; 4]> = sg.output.read()?;
                Ok(rgba[..n].to_vec())
            }
            Integrator::Reference(_, Some(i), _) => i.pass.result(),
            Integrator::Reference(_, None, _) => Ok(vec![[0.0; 4]; n]),
            Integrator::MonteCarlo(i) => i.pass.result(),
        }
    }

    /// The lobes in use and, when fitted, the fit's relative error (none for the methods
    /// that read no lobes).
    pub fn lobes(&self) -> Result<(Vec<Lobe>, Option<f64>)> {
        self.lobes.read(self.cache)
    }

    /// What the lobe cache did for this renderer's lobes.
    pub fn cache_use(&self) -> CacheUse {
        self.cache
    }

    /// The SG shading (none for the other methods).
    fn sg(&self) -> Option<&SgShading> {
        match &self.integrator {
            Integrator::Sg(sg) => Some(sg),
            _ => None,
        }
    }

    /// The azimuthal table every shade pipeline reads (filled by full frames; none for the
    /// methods other than SG).
    pub fn table(&self) -> Option<&AzimuthalTable> {
        self.sg().map(|sg| &sg.table)
    }

    /// The highest power the table is filled with (the union over the objects' effects; 0
    /// without a table).
    pub fn table_powers(&self) -> u32 {
        self.sg().map_or(0, |sg| sg.table_powers)
    }

    /// The effect set of each shade pipeline created so far, in order of creation.
    pub fn pipeline_effects(&self) -> Vec<Effects> {
        self.sg()
            .map(|sg| sg.shades.iter().map(|(k, _)| k.effects).collect())
            .unwrap_or_default()
    }

    /// How many materials (shade dispatches) the last frame had.
    pub fn material_count(&self) -> usize {
        self.sg().map_or(0, |sg| sg.materials)
    }

    /// The composited G-buffer of the last full frame (object index in `tangent.w`), or
    /// `None` for a scene of one object, which needs none.
    pub fn composited_gbuffer(&self) -> Result<Option<Vec<GpuGBufferTexel>>> {
        match &self.geometry.composite {
            Some(_) => Ok(Some(self.geometry.texels()?)),
            None => Ok(None),
        }
    }

    /// The G-buffer of the last full frame: the composite of several objects (object index
    /// in `tangent.w`), or the one object's.
    pub fn gbuffer_texels(&self) -> Result<Vec<GpuGBufferTexel>> {
        self.geometry.texels()
    }
}

impl Lobes {
    /// The lobes and, when fitted (or cached), the fit's relative error.
    fn read(&self, cache: CacheUse) -> Result<(Vec<Lobe>, Option<f64>)> {
        match self {
            Lobes::Fit { pass: f, .. } => {
                let r = f.result()?;
                Ok((r.lobes, Some(r.relative_error)))
            }
            Lobes::Given(l, _) => match cache {
                CacheUse::Hit { relative_error, .. } => Ok((l.clone(), Some(relative_error))),
                _ => Ok((l.clone(), None)),
            },
            Lobes::Unused => Ok((Vec::new(), None)),
        }
    }
}

/// What the SG shading reads besides its own table and buffers.
struct SgInputs<'a> {
    gbuffer: &'a Buffer,
    background_env: bool,
    select_material: bool,
    lobes: &'a Buffer,
    lobe_count: usize,
    sharp_lobes: bool,
    environment: &'a Image,
}

impl SgShading {
    /// The table, the output and the shade program of `settings` reading `inputs`.
    fn new(ctx: &Arc<Context>, settings: &SceneSettings, inputs: &SgInputs<'_>) -> Result<Self> {
        // One table for every object: the union of the powers their effects need (each
        // effect set needs powers 1..=p, so the union is the largest p).
        let table_powers = settings
            .objects
            .iter()
            .map(|o| o.shade.effects.table_powers())
            .max()
            .unwrap_or(0);
        let (w, h) = (settings.width, settings.height);
        let table = AzimuthalTable::new(ctx, settings.table, table_powers)?;
        let object_material = Buffer::with_data(
            ctx,
            "object materials",
            &vec![0u32; settings.objects.len()],
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let output = Buffer::new(
            ctx,
            "shade output",
            w as u64 * h as u64 * 16,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let program = ShadeProgram::new(
            ctx,
            &ShadeBindings {
                gbuffer: inputs.gbuffer,
                width: w,
                height: h,
                background_env: inputs.background_env,
                select_material: inputs.select_material,
                object_material: &object_material,
                lobes: inputs.lobes,
                sharp_lobes: inputs.sharp_lobes,
                table: &table,
                environment: inputs.environment,
                output: &output,
            },
        )?;
        Ok(SgShading {
            shade_configs: settings.objects.iter().map(|o| o.shade).collect(),
            shades: Vec::new(),
            program,
            materials: 0,
            table,
            table_powers,
            lobe_count: inputs.lobe_count,
            object_material,
            output,
        })
    }
}

/// Renders `env` with `settings` by their method; one submission for the SG method.
pub fn render(ctx: &Arc<Context>, env: &EnvMap, settings: &SceneSettings) -> Result<RenderOutput> {
    render_reporting(ctx, env, settings, |_, _| {})
}

/// As [`render`], with `progress(done, total)` reporting the texels the reference methods
/// have integrated.
pub fn render_reporting(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &SceneSettings,
    progress: impl FnMut(u64, u64),
) -> Result<RenderOutput> {
    let mut renderer = Renderer::new(ctx, env, settings)?;
    let times = renderer.frame_objects_reporting(&settings.fabrics(), FrameMode::Full, progress)?;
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

/// The G-buffer recipe on its own: the geometry step of `settings` (without their method),
/// one submission; returns the G-buffer the shading would read (see
/// [`Renderer::gbuffer_texels`]).
pub fn gbuffer_texels(
    ctx: &Arc<Context>,
    settings: &SceneSettings,
) -> Result<Vec<GpuGBufferTexel>> {
    let geometry = Geometry::new(ctx, settings)?;
    submit(ctx, &mut Timestamps::new(ctx), |rec| geometry.record(rec))?;
    geometry.texels()
}

/// The fit recipe on its own: the fit pass, with the image of the map it reads (the
/// uploaded map, box-averaged or enlarged as [`fit_source`] says), for fits outside a frame.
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
            timestamps: Timestamps::new(ctx),
            _image: image,
        })
    }

    /// Runs the fit in one submission; returns the result and the pass's GPU time (ms).
    pub fn run(&mut self, ctx: &Arc<Context>) -> Result<(FitResult, f64)> {
        let pass = &self.pass;
        let times = submit(ctx, &mut self.timestamps, |rec| rec.record(pass))?;
        let ms = times.pass_ms.iter().map(|t| t.1).sum();
        Ok((pass.result()?, ms))
    }
}

/// Fits lobes to `env` alone; returns the result and the fit pass's GPU time (ms).
pub fn fit(ctx: &Arc<Context>, env: &EnvMap, config: FitConfig) -> Result<(FitResult, f64)> {
    StandaloneFit::new(ctx, env, config)?.run(ctx)
}
