//! The steps the renderer's recipes share — the lobes (fitted or given) and the geometry
//! (G-buffers and their composite) — and the recipes that run a step alone: the fit
//! ([`StandaloneFit`], [`fit`]) and the G-buffer ([`gbuffer_texels`]).

use std::sync::Arc;

use ash::vk;

use super::{LobeSource, SceneSettings};
use crate::cache::CacheUse;
use crate::config::{validate_image_size, FitConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::frame::{submit, Recorder};
use crate::gpu::image::Addressing;
use crate::gpu::{Buffer, Context, Image, Timestamps};
use crate::layouts::GpuGBufferTexel;
use crate::passes::composite::CompositePass;
use crate::passes::gbuffer::GBufferPass;
use crate::passes::sg_fit::{fit_source, FitResult, SgFit};
use crate::sg::{gpu_lobe_block, validate_lobe_count, Lobe};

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

/// The uploaded map, uploaded into `env_image` unless it is there.
pub(super) fn env_texture<'a>(
    ctx: &Arc<Context>,
    env: &EnvMap,
    env_image: &'a mut Option<Image>,
) -> Result<&'a Image> {
    Ok(match env_image {
        Some(image) => &*image,
        None => env_image.insert(upload_environment(ctx, env)?),
    })
}

/// The lobe step: fitted on the GPU, or given.
pub(super) enum Lobes {
    /// The fit pass, with the image of the reduced or enlarged map it reads, if any
    /// (dropped after the pass).
    Fit {
        pass: Box<SgFit>,
        _image: Option<Image>,
    },
    /// Given lobes and their GPU copy (for the shade pass).
    Given(Vec<Lobe>, Buffer),
    /// Lobes fitted with the map's sources taken out ([`fit`]) before the frame, and their
    /// GPU copy.
    Extracted(FitResult, Buffer),
    /// The method reads no lobes.
    Unused,
}

impl Lobes {
    /// The lobes of `source` for `env`; a fit of the map as it is reads `env_image`,
    /// uploaded here when it is not yet.
    pub(super) fn new(
        ctx: &Arc<Context>,
        env: &EnvMap,
        env_image: &mut Option<Image>,
        source: LobeSource,
    ) -> Result<Self> {
        Ok(match source {
            LobeSource::Fit(config) | LobeSource::Cached { fit: config, .. }
                if config.sources.is_some() =>
            {
                let (result, _) = fit(ctx, env, config)?;
                let buffer = Buffer::with_data(
                    ctx,
                    "fitted lobes and sources",
                    &gpu_lobe_block(&result.lobes),
                    vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_BUFFER,
                )?;
                Lobes::Extracted(result, buffer)
            }
            LobeSource::Fit(config) | LobeSource::Cached { fit: config, .. } => {
                check_fit_range(env)?;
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
                    &gpu_lobe_block(&lobes),
                    vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_BUFFER,
                )?;
                Lobes::Given(lobes, buffer)
            }
        })
    }

    /// Replaces given lobes by `lobes` (at most as many as the renderer shades), written
    /// turned by `rotation_deg` about +Y, on the host: no submission reading them may be
    /// pending. An error for fitted lobes.
    pub(super) fn replace(
        &mut self,
        lobes: &[Lobe],
        capacity: usize,
        rotation_deg: f64,
    ) -> Result<()> {
        let Lobes::Given(given, _) = self else {
            return Err(Error::param(
                "lobes",
                "fitted",
                "only given lobes can be replaced: fit once (render::resolve_lobes) and give \
                 them",
            ));
        };
        if lobes.len() > capacity {
            return Err(Error::param(
                "lobes",
                lobes.len(),
                format!("this renderer shades at most {capacity}"),
            ));
        }
        crate::sg::validate_lobes(lobes, std::path::Path::new("replaced lobes"))?;
        *given = lobes.to_vec();
        self.write_rotated(rotation_deg)
    }

    /// Writes the lobes known before the frame (given, replaced or fitted with the sources
    /// taken out) turned by `rotation_deg` about +Y ([`Lobe::rotated_about_y`]) into the
    /// buffer the shade pass reads; they stay as they were, so turns never accumulate. No
    /// submission reading them may be pending. An error for lobes the frame fits.
    pub(super) fn write_rotated(&mut self, rotation_deg: f64) -> Result<()> {
        let (lobes, buffer) = match self {
            Lobes::Given(lobes, buffer) => (&*lobes, buffer),
            Lobes::Extracted(result, buffer) => (&result.lobes, buffer),
            Lobes::Fit { .. } | Lobes::Unused => {
                return Err(Error::param(
                    "lobes",
                    "fitted in the frame",
                    "only lobes known before the frame turn with the map: fit once \
                     (render::resolve_lobes) and give them",
                ))
            }
        };
        let turned: Vec<Lobe> = lobes
            .iter()
            .map(|l| l.rotated_about_y(rotation_deg))
            .collect();
        buffer.write(bytemuck::cast_slice(&gpu_lobe_block(&turned)))
    }

    pub(super) fn fit(&self) -> Option<&SgFit> {
        match self {
            Lobes::Fit { pass: f, .. } => Some(f),
            _ => None,
        }
    }

    /// The fit's result, when the lobes were fitted (by the pass or before the frame).
    pub(super) fn fitted(&self) -> Result<Option<FitResult>> {
        Ok(match self {
            Lobes::Fit { pass: f, .. } => Some(f.result()?),
            Lobes::Extracted(r, _) => Some(r.clone()),
            _ => None,
        })
    }

    /// The index of the first spot light among the lobes the shade pass reads
    /// ([`crate::sg::gpu_lobes`] puts the sources last); [`MAX_LOBES`] without any.
    ///
    /// [`MAX_LOBES`]: crate::sg::MAX_LOBES
    pub(super) fn first_spot(&self) -> u32 {
        let lobes = match self {
            Lobes::Given(lobes, _) => lobes,
            Lobes::Extracted(result, _) => &result.lobes,
            Lobes::Fit { .. } | Lobes::Unused => return crate::sg::MAX_LOBES as u32,
        };
        if !lobes.iter().any(|l| l.source && l.is_used()) {
            return crate::sg::MAX_LOBES as u32;
        }
        lobes.iter().filter(|l| l.is_used() && !l.source).count() as u32
    }

    /// The GPU copy of the lobes the shade pass reads; `None` without lobes.
    pub(super) fn buffer(&self) -> Option<&Buffer> {
        match self {
            Lobes::Fit { pass, .. } => Some(&pass.lobes),
            Lobes::Given(_, buffer) | Lobes::Extracted(_, buffer) => Some(buffer),
            Lobes::Unused => None,
        }
    }
}

impl Lobes {
    /// The lobes as the shade pass reads them (turned by `rotation_deg`) and, when fitted
    /// (or cached), the fit's relative error.
    pub(super) fn read(
        &self,
        cache: CacheUse,
        rotation_deg: f64,
    ) -> Result<(Vec<Lobe>, Option<f64>)> {
        let (lobes, error) = self.read_unturned(cache)?;
        if rotation_deg == 0.0 {
            return Ok((lobes, error));
        }
        let turned = lobes.iter().map(|l| l.rotated_about_y(rotation_deg));
        Ok((turned.collect(), error))
    }

    fn read_unturned(&self, cache: CacheUse) -> Result<(Vec<Lobe>, Option<f64>)> {
        match self {
            Lobes::Fit { pass: f, .. } => {
                let r = f.result()?;
                Ok((r.lobes, Some(r.relative_error)))
            }
            Lobes::Extracted(r, _) => Ok((r.lobes.clone(), Some(r.relative_error))),
            Lobes::Given(l, _) => match cache {
                CacheUse::Hit { relative_error, .. } => Ok((l.clone(), Some(relative_error))),
                _ => Ok((l.clone(), None)),
            },
            Lobes::Unused => Ok((Vec::new(), None)),
        }
    }
}

/// The geometry step: every object's G-buffer and, for several objects, their composite.
pub(super) struct Geometry {
    pub(super) gbuffers: Vec<GBufferPass>,
    pub(super) composite: Option<CompositePass>,
}

impl Geometry {
    /// The passes of `settings`' objects (at least one).
    pub(super) fn new(ctx: &Arc<Context>, settings: &SceneSettings) -> Result<Self> {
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
            .map(|o| GBufferPass::new(ctx, w, h, &o.gbuffer, o.textures.as_deref()))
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
    pub(super) fn record(&self, rec: &mut Recorder<'_>) -> Result<()> {
        for g in &self.gbuffers {
            g.record(rec)?;
        }
        if let Some(c) = &self.composite {
            rec.record(c)?;
        }
        Ok(())
    }

    /// The first object's G-buffer pass (the only one of the reference methods).
    pub(super) fn first(&self) -> &GBufferPass {
        &self.gbuffers[0]
    }

    /// The G-buffer the shading reads: the composite, or the one object's.
    pub(super) fn buffer(&self) -> &Buffer {
        self.composite
            .as_ref()
            .map_or(&self.first().buffer, |c| &c.buffer)
    }

    /// The texels of [`Geometry::buffer`] after the last submission.
    pub(super) fn texels(&self) -> Result<Vec<GpuGBufferTexel>> {
        let g = self.first();
        let t: Vec<GpuGBufferTexel> = self.buffer().read()?;
        Ok(t[..(g.width * g.height) as usize].to_vec())
    }
}

/// The G-buffer recipe on its own: the geometry step of `settings` (without their method),
/// one submission; returns the G-buffer the shading would read (see
/// [`super::Renderer::gbuffer_texels`]).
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

/// The brightest texel luminance the fit takes: it sums squared radiance in fp32, which
/// overflows from about 1e19 (measured on the bundled studio map: finite up to 1e18 times
/// its radiance, NaN from 1e19).
pub const MAX_FIT_LUMINANCE: f64 = 1e15;

/// Refuses a map brighter than [`MAX_FIT_LUMINANCE`], naming its brightest texel.
pub fn check_fit_range(env: &EnvMap) -> Result<()> {
    let Some((k, y)) = env
        .texels
        .iter()
        .map(|t| crate::envmap::luminance(*t))
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
    else {
        return Ok(());
    };
    if y <= MAX_FIT_LUMINANCE {
        return Ok(());
    }
    let w = env.width as usize;
    let origin = if env.source.as_os_str().is_empty() {
        "the map".to_string()
    } else {
        env.source.display().to_string()
    };
    Err(Error::param(
        "environment radiance",
        format!(
            "{y:e} at texel (column {}, row {}) of {origin}",
            k % w,
            k / w
        ),
        format!(
            "the SG fit takes texel luminances up to {MAX_FIT_LUMINANCE:e}: scale the map \
             (or the scene's environment.intensity) down"
        ),
    ))
}

/// Fits lobes to `env` alone; returns the result and the fit pass's GPU time (ms). With
/// [`FitConfig::sources`] the map's sources are taken out first
/// ([`crate::sources::extract`]), the lobes fitted to the rest (the relative error is that
/// fit's) and the sources' lobes appended.
pub fn fit(ctx: &Arc<Context>, env: &EnvMap, config: FitConfig) -> Result<(FitResult, f64)> {
    check_fit_range(env)?;
    let Some(rule) = config.sources else {
        return StandaloneFit::new(ctx, env, config)?.run(ctx);
    };
    let sources = crate::sources::extract(env, rule);
    let rest = FitConfig {
        sources: None,
        ..config
    };
    let (mut result, ms) = StandaloneFit::new(ctx, &sources.residual, rest)?.run(ctx)?;
    result.lobes.extend(sources.lobes);
    Ok((result, ms))
}
