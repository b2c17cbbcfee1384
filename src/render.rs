//! The renderer: the passes of a scene, kept alive across frames, and the recipes of its
//! frames ([`crate::frame`]). The integration method is a mode of the renderer
//! ([`Method`]): every method shares the lobe and geometry steps, and differs in what
//! integrates equation (1) of docs/method.md:
//!
//! - SG: table, lobes (the fit, unless given), G-buffers (one per object, composited by depth
//!   when there are several), then one shade dispatch per material — one submission;
//! - reference and SG reference: lobes (the SG reference's fit), G-buffer, then the
//!   reference pass accumulated over the map's texels ([`crate::frame::accumulate`]), then
//!   the background;
//! - Monte Carlo: G-buffer, then the estimate accumulated over the samples, then the
//!   background;
//! - the steps alone ([`steps`]): the fit ([`StandaloneFit`]) and the G-buffer
//!   ([`gbuffer_texels`]).

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::cache::CacheUse;
use crate::config::{validate_image_size, Effects, ShadeConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::{Fabric, MAX_TANGENT_SAMPLES, MAX_THREADS};
use crate::frame::{submit, Accumulator, Commands, Pass};
use crate::gpu::{Buffer, Context, Image, Timestamps};
use crate::layouts::{GpuFabric, GpuGBufferTexel, GpuTangentSample};
use crate::passes::azimuthal_table::AzimuthalTable;
use crate::passes::background::BackgroundPass;
use crate::passes::gbuffer::GBufferPass;
use crate::passes::monte_carlo::MonteCarloPass;
use crate::passes::reference::{ReferencePass, ReferenceSource};
use crate::passes::shade::{
    lobes_beyond_table, ShadeBindings, ShadeModel, ShadePass, ShadeProgram,
};
use crate::sg::{gpu_lobes, Lobe};
use steps::{env_texture, Geometry, Lobes};

mod motion;
mod settings;
pub mod steps;

pub use crate::frame::FrameTimes;
pub use motion::{resolve_lobes, ResolvedLobes};
pub use settings::{FrameMode, LobeSource, Method, ObjectSettings, RenderOutput, SceneSettings};
pub use steps::{fit, gbuffer_texels, upload_environment, StandaloneFit};

/// Bands of rows (submissions) of a frame's full-model shading, each every this-many-th row
/// so that each samples the whole image: a frame of seconds reports its progress and, from
/// its first band, an estimate of its cost. The texels do not depend on them.
pub const FULL_MODEL_BANDS: u32 = 16;

/// What a shade pipeline is specialised to.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ShadeKey {
    intervals: u32,
    pieces: crate::config::Pieces,
    visibility_points: u32,
    tangent_rule: crate::fabric::TangentRule,
    lambda_phi: crate::config::LambdaPhiMode,
    effects: Effects,
    fresnel: crate::fabric::FresnelMode,
    model: ShadeModel,
}

/// The largest sharpness the lobes of `source` can have: the fit's bound (with sources,
/// the largest a lobe may have), or the given
/// lobes' largest (infinite when one is not finite, so that the safe path is compiled).
fn max_lobe_sharpness(source: &LobeSource) -> f64 {
    match source {
        LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } if c.sources.is_some() => {
            crate::sg::MAX_SHARPNESS
        }
        LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } => c.lambda_max as f64,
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

/// The SG method's passes beside the shared steps.
struct SgShading {
    // Shade settings of each object.
    shade_configs: Vec<ShadeConfig>,
    // One shade pipeline per specialisation met so far (a fabric edit that zeroes a term
    // switches to the pipeline without it); materials share them.
    shades: Vec<(ShadeKey, ShadePass)>,
    // The program and descriptor set every shade pipeline shares.
    program: ShadeProgram,
    table: AzimuthalTable,
    table_powers: u32,
    lobe_count: usize,
    object_material: Buffer,
    // The materials' fabrics (GpuFabric) and tangent samples (GpuTangentSample), written
    // by each frame.
    fabrics: Buffer,
    tangent_samples: Buffer,
    output: Buffer,
    // The last frame's materials, (pipeline, fabric): what each frame's shade step records
    // ([`SgShading::material_passes`]), and [`Renderer::record_shade`] again.
    last_materials: Vec<(usize, Fabric)>,
    // The background's rotation, turns ([`crate::layouts::ShadeParams::fresnel_high`]).
    background_turns: f32,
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
    /// Where a fit is stored after the first frame ([`LobeSource::Cached`]).
    cache_dir: Option<std::path::PathBuf>,
    timestamps: Timestamps,
    lobes: Lobes,
    geometry: Geometry,
    integrator: Integrator,
    _env_image: Option<Image>,
    frames: u64,
    /// The environment's rotation about +Y, degrees ([`Renderer::set_environment_rotation`]).
    rotation_deg: f64,
    /// The camera moved since the G-buffer was last generated ([`Renderer::set_camera`]).
    geometry_stale: bool,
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
                let lobe_buffer = lobes.buffer().expect("the SG method reads lobes");
                let lobe_count = match &lobe_source {
                    LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } => c.lobe_capacity(),
                    LobeSource::Given(l) => gpu_lobes(l).len(),
                };
                let environment = env_texture(ctx, env, &mut env_image)?;
                let inputs = SgInputs {
                    gbuffer: geometry.buffer(),
                    background_env: geometry.gbuffers.iter().any(GBufferPass::shows_map),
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
            cache_dir: match &settings.lobes {
                LobeSource::Cached { dir, .. } => Some(dir.clone()),
                _ => None,
            },
            timestamps: Timestamps::new(ctx),
            lobes,
            geometry,
            integrator,
            _env_image: env_image,
            frames: 0,
            rotation_deg: 0.0,
            geometry_stale: false,
        };
        // The pipelines of the first frame's materials (the SG method's).
        if matches!(renderer.integrator, Integrator::Sg(_)) {
            for o in &settings.objects {
                renderer.shade_pipeline(o.shade, &o.fabric)?;
            }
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
            pieces: config.pieces,
            visibility_points: config.visibility_points,
            tangent_rule: config.tangent_rule,
            lambda_phi: config.lambda_phi,
            effects: config.effects_for_fabric(fabric),
            fresnel: fabric.fresnel,
            model: ShadeModel::of(fabric),
        };
        if let Some(i) = sg.shades.iter().position(|(k, _)| *k == key) {
            return Ok(Some(i));
        }
        let pass = sg
            .program
            .pass(config, key.effects, key.fresnel, key.model)?;
        sg.shades.push((key, pass));
        Ok(Some(sg.shades.len() - 1))
    }

    /// Renders one frame with every object in `fabric`; the first frame always runs every
    /// pass.
    pub fn frame<F: Clone + Into<Fabric>>(
        &mut self,
        fabric: &F,
        mode: FrameMode,
    ) -> Result<FrameTimes> {
        let fabrics = vec![fabric.clone(); self.geometry.gbuffers.len()];
        self.frame_objects(&fabrics, mode)
    }

    /// Renders one frame with object `i` in `fabrics[i]` by the renderer's method; the first
    /// frame always runs every pass. With the SG method, objects with the same fabric and
    /// effective shade settings form one material, shaded by one dispatch.
    pub fn frame_objects<F: Clone + Into<Fabric>>(
        &mut self,
        fabrics: &[F],
        mode: FrameMode,
    ) -> Result<FrameTimes> {
        self.frame_objects_reporting(fabrics, mode, |_, _| {})
    }

    /// As [`Renderer::frame_objects`], with `progress(done, total)` reporting the texels the
    /// reference methods have integrated, the samples Monte Carlo has drawn, or the SG
    /// frame's submissions (the full model's row bands, [`FULL_MODEL_BANDS`]).
    pub fn frame_objects_reporting<F: Clone + Into<Fabric>>(
        &mut self,
        fabrics: &[F],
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
        let fabrics = fabrics
            .iter()
            .map(|f| {
                let f: Fabric = f.clone().into();
                f.validate()?;
                Ok(f)
            })
            .collect::<Result<Vec<Fabric>>>()?;
        let fabrics = fabrics.as_slice();
        let full = mode == FrameMode::Full || self.frames == 0;
        let times = match self.method {
            Method::Sg => self.sg_frame(fabrics, full, progress)?,
            Method::Reference(_) | Method::MonteCarlo { .. } => {
                self.integrated_frame(&fabrics[0], full, progress)?
            }
        };
        if let (0, CacheUse::Miss { key }) = (self.frames, self.cache) {
            if let Some(r) = self.lobes.fitted()? {
                if let Some(dir) = &self.cache_dir {
                    crate::cache::store_under(dir, key, &r.lobes, r.relative_error);
                }
            }
        }
        self.frames += 1;
        Ok(times)
    }

    /// The SG recipe: table, lobes and geometry (full frames), then one shade per material,
    /// in one submission; the full model's materials then follow in bands of rows, one
    /// submission each ([`FULL_MODEL_BANDS`]), `progress(done, total)` counting them.
    fn sg_frame(
        &mut self,
        fabrics: &[Fabric],
        full: bool,
        mut progress: impl FnMut(u64, u64),
    ) -> Result<FrameTimes> {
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
                    materials.push((pipeline, fabric.clone()));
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
        let material_fabrics: Vec<(Fabric, crate::fabric::TangentRule)> = materials
            .iter()
            .map(|(p, f)| (f.clone(), sg.shades[*p].0.tangent_rule))
            .collect();
        let (gpu_fabrics, samples) = GpuFabric::pack(&material_fabrics);
        sg.fabrics.write(bytemuck::cast_slice(&gpu_fabrics))?;
        sg.tangent_samples.write(bytemuck::cast_slice(&samples))?;
        sg.last_materials = materials;
        let (sg, lobes, geometry) = (&**sg, &self.lobes, &self.geometry);
        let with_geometry = full || self.geometry_stale;
        self.geometry_stale = false;
        let passes = sg.material_passes(lobes.first_spot())?;
        // Materials write disjoint pixels, so the full model's may follow the others.
        type Material<'a> = crate::passes::shade::ShadeMaterial<'a>;
        let (banded, first): (Vec<&Material<'_>>, Vec<&Material<'_>>) =
            passes.iter().partition(|p| p.is_full_model());
        let bands = banded
            .first()
            .map_or(0, |p: &&Material<'_>| FULL_MODEL_BANDS.min(p.height()));
        let steps = 1 + (banded.len() as u64) * bands as u64;
        let mut times = submit(&self.ctx, &mut self.timestamps, |rec| {
            if full {
                rec.record(&sg.table)?;
                if let Some(fit) = lobes.fit() {
                    rec.record(fit)?;
                }
            }
            if with_geometry {
                geometry.record(rec)?;
            }
            // Materials write disjoint pixels of one buffer, but the dispatches are ordered
            // anyway by the recorder's barrier (synchronisation validation sees one buffer
            // written twice).
            for pass in &first {
                rec.record(*pass)?;
            }
            Ok(())
        })?;
        progress(1, steps);
        let mut done = 1;
        for pass in banded {
            // One entry per material, as unbanded.
            let mut shade = FrameTimes::default();
            for b in 0..bands {
                let band = pass.band(b, bands);
                let t = submit(&self.ctx, &mut self.timestamps, |rec| rec.record(&band))?;
                shade.wall_s += t.wall_s;
                let ms: f64 = t.pass_ms.iter().map(|p| p.1).sum();
                match shade.pass_ms.first_mut() {
                    Some(entry) => entry.1 += ms,
                    None => shade.pass_ms = t.pass_ms,
                }
                done += 1;
                progress(done, steps);
            }
            times.extend(shade);
        }
        Ok(times)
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
        if full || self.geometry_stale {
            let (lobes, geometry) = (&self.lobes, &self.geometry);
            times = submit(&self.ctx, &mut self.timestamps, |rec| {
                if let Some(fit) = lobes.fit().filter(|_| full) {
                    rec.record(fit)?;
                }
                geometry.record(rec)
            })?;
            self.geometry_stale = false;
        }
        let (integration, background) = match (&mut self.integrator, self.method) {
            (Integrator::Reference(source, integration, env), _) => {
                let Integration { pass, background } = match integration {
                    Some(integration) => integration,
                    None => {
                        let (lobes, _) = self.lobes.read(self.cache, 0.0)?;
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
                pass.run(
                    &mut self.timestamps,
                    fabric,
                    sampling,
                    samples,
                    seed,
                    progress,
                )?,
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
    ///
    /// A frame with a value that is not finite (which no input should cause) is an error
    /// naming the passes that wrote it and the first such pixel, so that nothing is written.
    pub fn image(&self) -> Result<Vec<[f32; 4]>> {
        let n = (self.width * self.height) as usize;
        let (rgba, passes) = match &self.integrator {
            Integrator::Sg(sg) => {
                let rgba: Vec<[f32; 4]> = sg.output.read()?;
                (rgba[..n].to_vec(), "shade pass")
            }
            Integrator::Reference(_, Some(i), _) => {
                (i.pass.result()?, "reference and background passes")
            }
            Integrator::Reference(_, None, _) => (vec![[0.0; 4]; n], "reference pass"),
            Integrator::MonteCarlo(i) => (i.pass.result()?, "Monte Carlo and background passes"),
        };
        let bad = rgba
            .iter()
            .filter(|p| !p.iter().all(|c| c.is_finite()))
            .count();
        if let Some(k) = rgba.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            let w = self.width as usize;
            return Err(Error::NotFinite(format!(
                "the {passes} produced {bad} {} not finite (the first at column {}, row {}: \
                 {:?}); nothing is written",
                if bad == 1 {
                    "pixel that is"
                } else {
                    "pixels that are"
                },
                k % w,
                k / w,
                rgba[k]
            )));
        }
        Ok(rgba)
    }

    /// The lobes in use and, when fitted, the fit's relative error (none for the methods
    /// that read no lobes).
    pub fn lobes(&self) -> Result<(Vec<Lobe>, Option<f64>)> {
        self.lobes.read(self.cache, self.rotation_deg)
    }

    /// Replaces the lobes of a renderer built with given lobes ([`LobeSource::Given`]) by
    /// `lobes`, at most as many (turned by the environment's rotation, if one is set:
    /// [`Renderer::set_environment_rotation`]). The next frame shades with them,
    /// [`FrameMode::ShadeOnly`] included (the G-buffer and the table stay). An error for fitted
    /// lobes and for the methods that read none.
    pub fn set_lobes(&mut self, lobes: &[Lobe]) -> Result<()> {
        let Some(sg) = self.sg() else {
            return Err(Error::param(
                "method",
                format!("{:?}", self.method),
                "only the SG method shades with lobes that can be replaced",
            ));
        };
        let capacity = sg.lobe_count;
        self.lobes.replace(lobes, capacity, self.rotation_deg)
    }

    /// What the lobe cache did for this renderer's lobes.
    pub fn cache_use(&self) -> CacheUse {
        self.cache
    }

    /// Records the last SG frame's shade dispatches (one per material, barriers between
    /// them) into `c`, as the frame recorded them, for an embedding application's command
    /// buffer ([`crate::embed`]): the G-buffer buffer ([`Renderer::gbuffer_buffer`]) must
    /// hold the texels to shade, the shading goes to [`Renderer::output_buffer`]. An error
    /// for the other methods and before the first frame.
    pub fn record_shade(&self, c: &Commands<'_>) -> Result<()> {
        let Some(sg) = self.sg().filter(|_| self.frames > 0) else {
            return Err(Error::param(
                "renderer",
                format!("{:?}", self.method),
                "records shading only for the SG method, after its first frame",
            ));
        };
        for (m, pass) in sg
            .material_passes(self.lobes.first_spot())?
            .iter()
            .enumerate()
        {
            if m > 0 {
                c.barrier();
            }
            pass.record(c);
        }
        Ok(())
    }

    /// The G-buffer the shade pass reads, `width * height` [`GpuGBufferTexel`]s (the
    /// composited one for several objects).
    pub fn gbuffer_buffer(&self) -> &Buffer {
        self.geometry.buffer()
    }

    /// The SG method's output, one RGBA32F (radiance, coverage) per pixel (none for the
    /// other methods).
    pub fn output_buffer(&self) -> Option<&Buffer> {
        self.sg().map(|sg| &sg.output)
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
        self.sg().map_or(0, |sg| sg.last_materials.len())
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
    /// The shade dispatches of the last frame's materials, in order; lobes `first_spot` on are
    /// spot lights.
    fn material_passes(
        &self,
        first_spot: u32,
    ) -> Result<Vec<crate::passes::shade::ShadeMaterial<'_>>> {
        self.last_materials
            .iter()
            .enumerate()
            .map(|(m, (pipeline, fabric))| {
                self.shades[*pipeline].1.material(
                    fabric,
                    self.lobe_count,
                    first_spot,
                    m as u32,
                    self.background_turns,
                )
            })
            .collect()
    }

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
        // Every object its own material at most, each of MAX_THREADS threads with at most
        // MAX_TANGENT_SAMPLES samples.
        let objects = settings.objects.len();
        let fabrics = Buffer::with_data(
            ctx,
            "fabrics",
            &vec![GpuFabric::default(); objects],
            vk::BufferUsageFlags::STORAGE_BUFFER,
        )?;
        let tangent_samples = Buffer::with_data(
            ctx,
            "tangent samples",
            &vec![
                GpuTangentSample::default();
                objects * MAX_THREADS * MAX_TANGENT_SAMPLES as usize
            ],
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
                fabrics: &fabrics,
                tangent_samples: &tangent_samples,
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
            table,
            table_powers,
            lobe_count: inputs.lobe_count,
            object_material,
            fabrics,
            tangent_samples,
            output,
            last_materials: Vec::new(),
            background_turns: 0.0,
        })
    }
}

/// Renders `env` with `settings` by their method; one submission for the SG method.
pub fn render(ctx: &Arc<Context>, env: &EnvMap, settings: &SceneSettings) -> Result<RenderOutput> {
    render_reporting(ctx, env, settings, |_, _| {})
}

/// As [`render`], with `progress(done, total)` reporting its steps
/// ([`Renderer::frame_objects_reporting`]).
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
        object_pixels: renderer.object_coverage()?,
    })
}
