//! A render as asked for: a scene file and the command line's overrides merged into one
//! [`RenderRequest`], with the precedence and the defaults written once, here.
//!
//! Precedence, for every setting: the command line, then the scene file, then the default
//! (the defaults of [`crate::config`]; the sphere at 512 x 512 in linen-plain under the
//! bundled map with 10 fitted lobes). With a scene of several objects, the fabric options
//! and `--effects` apply to every object and `--shape`, `--mesh` and `--gbuffer` are refused.
//! Every path and value is checked while the request is built, before any GPU work, so a bad
//! input fails without output.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::ValueEnum;

use crate::animation::{self, Animation};
use crate::cli::{
    parse_size, FitOptions, LambdaPhiArg, MethodArg, PiecesArg, RenderArgs, ShapeArg,
};
use crate::config::{
    Camera, Effects, FitConfig, LambdaPhiMode, Pieces, ShadeConfig, Shape, TableConfig, MAX_STEPS,
};
use crate::envmap::{self, EnvMap, NonFinitePolicy};
use crate::error::{Error, Result};
use crate::fabric::{self, Fabric, FresnelMode};
use crate::gpu::Context;
use crate::output::Exposure;
use crate::passes::gbuffer::GBufferInput;
use crate::passes::reference::ReferenceSource;
use crate::render::{
    self, FrameMode, FrameTimes, LobeSource, Method, ObjectSettings, ResolvedLobes,
};
use crate::render::{RenderOutput, Renderer, SceneSettings};
use crate::scene::{self, ObjectSource, Scene};
use crate::sg::{self, Lobe};

/// The environment map used when neither `--env` nor the scene names one.
pub const BUNDLED_ENV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/envmaps/sunrise.exr");

pub use crate::animation::MAX_FRAMES;

/// Everything a `render` needs, loaded and checked.
#[derive(Clone, Debug)]
pub struct RenderRequest {
    /// The map, rotated and scaled as the scene says.
    pub env: EnvMap,
    /// Image size, objects, lobes, table and integration method.
    pub settings: SceneSettings,
    /// For the reference and Monte Carlo methods: box-average the map to at most this width.
    pub reference_width: Option<u32>,
    /// The sequence: its frames (SG only beyond one) and what they animate.
    pub animation: Animation,
    /// The frames to write, `first..=last` (the whole sequence unless `--frame-range`).
    pub frame_range: std::ops::RangeInclusive<usize>,
    /// The camera every object is seen by (none when an object is a G-buffer given as
    /// texels); the animation moves it.
    pub camera: Option<Camera>,
    /// Exposure of the PNG.
    pub exposure: Exposure,
    /// The output EXR (the PNG goes beside it); numbered when there are several frames.
    pub out: PathBuf,
    /// Where the lobes used are saved.
    pub save_lobes: Option<PathBuf>,
    /// Where the frame's G-buffer is saved ([`RenderRequest::save_gbuffer_to`]).
    pub save_gbuffer: Option<PathBuf>,
    /// The Vulkan device asked for (a substring of its name).
    pub device: Option<String>,
    /// Warnings about the inputs (non-finite texels replaced, invalid G-buffer texels), one
    /// line each, for the caller to print.
    pub notes: Vec<String>,
    /// Each object as its source names it (`mesh cloth.obj`), for messages.
    pub object_names: Vec<String>,
}

/// Checks an output path before any work: its directory exists, it is not a directory, and
/// it has the expected extension.
pub fn check_out_path(path: &Path, extension: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(Error::usage(format!(
                "{}: output directory does not exist",
                dir.display()
            )));
        }
    }
    if path.is_dir() {
        return Err(Error::usage(format!(
            "{}: is a directory, expected a .{extension} file",
            path.display()
        )));
    }
    let ok = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(extension));
    if !ok {
        return Err(Error::usage(format!(
            "{}: expected a .{extension} file",
            path.display()
        )));
    }
    Ok(())
}

/// Loads the map at `path` (default: [`BUNDLED_ENV`]); non-finite texels fail unless
/// `fix_nonfinite`. A note on what was replaced goes to `notes`.
pub fn load_env(
    path: Option<&Path>,
    fix_nonfinite: bool,
    notes: &mut Vec<String>,
) -> Result<EnvMap> {
    let path = match path {
        None => Path::new(BUNDLED_ENV).to_path_buf(),
        Some(p) => bundled_map(p).unwrap_or_else(|| p.to_path_buf()),
    };
    let path = path.as_path();
    let policy = if fix_nonfinite {
        NonFinitePolicy::Replace
    } else {
        NonFinitePolicy::Error
    };
    let env = envmap::load(path, policy)?;
    if let Some(summary) = env.report.summary() {
        notes.push(format!("{}: {summary}", path.display()));
    }
    Ok(env)
}

/// The bundled maps, by name (`--env studio`): the files of `assets/envmaps/`.
pub const BUNDLED_MAPS: [&str; 2] = ["sunrise", "studio"];

/// The bundled map a bare name stands for: `NAME` of [`BUNDLED_MAPS`] when no file of that
/// name exists.
fn bundled_map(p: &Path) -> Option<std::path::PathBuf> {
    let name = p.to_str()?;
    if p.exists() || !BUNDLED_MAPS.contains(&name) {
        return None;
    }
    let dir = Path::new(BUNDLED_ENV).parent()?;
    Some(dir.join(format!("{name}.exr")))
}

/// The command line's lobe cache directory ([`crate::cache`]): `$SGCLOTH_CACHE_DIR`, else
/// `$XDG_CACHE_HOME/sgcloth`, else `~/.cache/sgcloth`; none without a home (no cache).
pub fn default_cache_dir() -> Option<std::path::PathBuf> {
    use std::path::PathBuf;
    if let Some(d) = std::env::var_os("SGCLOTH_CACHE_DIR") {
        return Some(PathBuf::from(d));
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return Some(PathBuf::from(d).join("sgcloth"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/sgcloth"))
}

/// The fit settings of `--lobes`, `--fit-steps` and `--fit-grid`, checked by
/// [`FitConfig::validate`]; the command line also refuses 0 steps (a fit without its
/// optimiser is for the accuracy sweep only).
pub fn fit_config(lobes: usize, opts: &FitOptions) -> Result<FitConfig> {
    if opts.fit_steps == 0 {
        return Err(Error::usage(format!(
            "invalid --fit-steps 0: must lie in 1..={MAX_STEPS}"
        )));
    }
    let config = FitConfig {
        lobes,
        steps: opts.fit_steps,
        grid_width: opts.fit_grid,
        sources: opts.sources.and_then(|s| s.0),
        hemisphere: opts.fit_hemisphere.unwrap_or(0.0),
        ..FitConfig::default()
    };
    config.validate()?;
    Ok(config)
}

impl RenderRequest {
    /// Merges `args` over the scene file it names (if any) over the defaults, loading the
    /// map, the lobe file, meshes and G-buffers.
    pub fn from_args(args: &RenderArgs) -> Result<RenderRequest> {
        check_out_path(&args.out, "exr")?;
        if let Some(p) = &args.save_lobes {
            check_out_path(p, "json")?;
        }
        if let Some(p) = &args.save_gbuffer {
            check_out_path(p, "exr")?;
            if p == &args.out {
                return Err(Error::usage(format!(
                    "--save-gbuffer {}: the same file as --out",
                    p.display()
                )));
            }
        }
        let exposure = Exposure::parse(&args.exposure)?;
        let scene = args.scene.as_deref().map(scene::load).transpose()?;
        // A scene of several objects; one object (or none) takes the single-object path.
        // A mesh whose materials map to fabrics is split into an object per fabric.
        let several = scene
            .as_ref()
            .filter(|s| s.objects.len() > 1 || s.objects.iter().any(|o| !o.materials.is_empty()));
        if let (Some(sc), Some(p)) = (several, &args.scene) {
            if args.method != MethodArg::Sg {
                let method = args
                    .method
                    .to_possible_value()
                    .map(|v| v.get_name().to_string())
                    .unwrap_or_default();
                return Err(Error::usage(format!(
                    "{}: {} objects; --method {method} renders one object (--method sg \
                     renders several)",
                    p.display(),
                    sc.objects.len()
                )));
            }
        }
        let object = scene.as_ref().and_then(|s| s.objects.first());
        let quality = scene.as_ref().map(|s| &s.quality);
        let fabric = fabric_from(args, object.map(|o| &o.fabric))?;
        let lobe_count = args
            .lobes
            .or(quality.map(|q| q.lobes))
            .unwrap_or(FitConfig::default().lobes);
        let mut lobes = match &args.lobes_file {
            Some(p) => LobeSource::Given(sg::load_lobes(p)?),
            None => {
                let fit = fit_config(lobe_count, &args.fit)?;
                match default_cache_dir() {
                    Some(dir) if !args.no_cache => LobeSource::Cached { fit, dir },
                    _ => LobeSource::Fit(fit),
                }
            }
        };
        let spec = scene.as_ref().and_then(|s| s.animation.as_ref());
        let frames = args.frames.or(spec.map(|a| a.frames)).unwrap_or(1);
        if !(1..=MAX_FRAMES).contains(&frames) {
            return Err(Error::usage(format!(
                "invalid --frames {frames}: must lie in 1..={MAX_FRAMES}"
            )));
        }
        if frames > 1 && args.method != MethodArg::Sg {
            return Err(Error::usage(
                "a sequence of frames (--frames, a scene's animation) needs --method sg",
            ));
        }
        let animation = sequence(args, spec, frames)?;
        if frames > 1 && args.save_gbuffer.is_some() {
            return Err(Error::usage(
                "--save-gbuffer saves one frame's G-buffer: not with a sequence of frames",
            ));
        }
        let frame_range = match &args.frame_range {
            Some(r) => parse_frame_range(r, frames)?,
            None => 0..=frames - 1,
        };
        let table = match (&args.table_size, quality) {
            (Some(t), _) => {
                let (tw, th) = parse_size(t, "--table-size")?;
                TableConfig {
                    lambda_samples: tw,
                    u_samples: th,
                    ..TableConfig::default()
                }
            }
            (None, Some(q)) => q.table,
            (None, None) => TableConfig::default(),
        };
        table.validate()?;
        if let Some(w) = args.reference_width {
            if w < 2 {
                return Err(Error::usage(format!(
                    "invalid --reference-width {w}: must be at least 2"
                )));
            }
        }
        let shade = ShadeConfig {
            intervals: args
                .intervals
                .or(quality.map(|q| q.intervals))
                .unwrap_or(ShadeConfig::default().intervals),
            pieces: match (args.pieces, quality) {
                (Some(PiecesArg::Quadratic), _) => Pieces::Quadratic,
                (Some(PiecesArg::Linear), _) => Pieces::Linear,
                (None, Some(q)) => q.pieces,
                (None, None) => Pieces::default(),
            },
            lambda_phi: match (args.lambda_phi, quality) {
                (Some(LambdaPhiArg::Interpolated), _) => LambdaPhiMode::Interpolated,
                (Some(LambdaPhiArg::Node), _) => LambdaPhiMode::PerNode,
                (Some(LambdaPhiArg::Frozen), _) => LambdaPhiMode::Frozen,
                (None, Some(q)) => q.lambda_phi,
                (None, None) => LambdaPhiMode::default(),
            },
            effects: match (&args.effects, object) {
                (Some(list), _) => Effects::parse(list)?,
                (None, Some(o)) => o.effects,
                (None, None) => Effects::ALL,
            },
            auto_effects: true,
            visibility_points: args
                .visibility_points
                .unwrap_or(ShadeConfig::default().visibility_points),
            tangent_rule: args
                .tangent_spacing
                .unwrap_or(ShadeConfig::default().tangent_rule),
        };
        shade.validate()?;
        let mut notes = Vec::new();
        let scene_env = scene.as_ref().and_then(|s| s.environment.path.clone());
        let env_path = args.env.env.clone().or(scene_env);
        let mut env = load_env(env_path.as_deref(), args.env.fix_nonfinite, &mut notes)?;
        if let Some(sc) = &scene {
            sc.apply_rotation_intensity(&mut env);
        }
        let (mut objects, object_names, width, height) = match (several, &args.scene) {
            (Some(sc), Some(p)) => scene_objects(args, sc, p, shade, &mut notes)?,
            _ => {
                let (gbuffer, width, height) = gbuffer_input(args, scene.as_ref(), &mut notes)?;
                let textures = textures_from(args, object.map(|o| &o.texture), Some(&gbuffer))?;
                let object = ObjectSettings {
                    gbuffer,
                    fabric,
                    shade,
                    textures,
                };
                let names = object_names(args, scene.as_ref());
                (vec![object], names, width, height)
            }
        };
        let camera = objects
            .iter()
            .map(|o| match &o.gbuffer {
                GBufferInput::Shape(_, c) | GBufferInput::Mesh(_, c) => Some(*c),
                GBufferInput::Texels(_) | GBufferInput::Rendered(_) => None,
            })
            .collect::<Option<Vec<Camera>>>()
            .and_then(|c| c.first().copied());
        let fabrics: Vec<Fabric> = objects.iter().map(|o| o.fabric.clone()).collect();
        if args.fit.sources.is_none() {
            // Without --sources, the map's sources are spot lights where a fabric masks
            // (docs/method.md §5.1).
            if let LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } = &mut lobes {
                c.sources = crate::sources::auto_rule(&fabrics);
            }
        }
        if args.fit.fit_hemisphere.is_none() {
            // Without --fit-hemisphere, the hemispheres' term where a fabric masks.
            if let LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } = &mut lobes {
                c.hemisphere = crate::sources::auto_hemisphere(&fabrics);
            }
        }
        animation
            .check(&fabrics, camera.as_ref())
            .map_err(|e| match (&args.scene, spec) {
                (Some(p), Some(_)) => {
                    Error::file(p, format!("{e} (the file's [animation] and --animate)"))
                }
                _ => e,
            })?;
        if animation.frames == 1 {
            // One frame: its state is the scene's (any method renders it).
            for o in &mut objects {
                o.fabric = animation.fabric_at(&o.fabric, 0);
                if let (GBufferInput::Shape(_, c) | GBufferInput::Mesh(_, c), Some(base)) =
                    (&mut o.gbuffer, &camera)
                {
                    *c = animation.camera_at(base, 0);
                }
            }
            // The map turns; given lobes turn with it (fitted ones are fitted to it).
            let rotation = animation.rotation_at(0);
            env.rotate_and_scale(rotation, 1.0);
            if let LobeSource::Given(l) = &mut lobes {
                *l = l.iter().map(|l| l.rotated_about_y(rotation)).collect();
            }
        }
        let method = match args.method {
            MethodArg::Sg => Method::Sg,
            MethodArg::Reference => Method::Reference(ReferenceSource::Map),
            MethodArg::SgReference => Method::Reference(ReferenceSource::Lobes),
            MethodArg::MonteCarlo => Method::MonteCarlo {
                sampling: args.sampling.into(),
                samples: args.samples,
                seed: args.seed,
            },
        };
        Ok(RenderRequest {
            env,
            settings: SceneSettings {
                width,
                height,
                objects,
                lobes,
                table,
                method,
            },
            reference_width: args.reference_width,
            animation,
            frame_range,
            camera,
            exposure,
            out: args.out.clone(),
            save_lobes: args.save_lobes.clone(),
            save_gbuffer: args.save_gbuffer.clone(),
            device: args.env.device.clone(),
            notes,
            object_names,
        })
    }

    /// Renders one frame by the request's method; `progress(done, total)` reports its steps
    /// ([`Renderer::frame_objects_reporting`]). The reference and Monte Carlo methods
    /// integrate the map box-averaged to [`RenderRequest::reference_width`].
    pub fn render(
        &self,
        ctx: &Arc<Context>,
        progress: impl FnMut(u64, u64),
    ) -> Result<RenderOutput> {
        let env = match (self.settings.method, self.reference_width) {
            (Method::Sg, _) | (_, None) => Cow::Borrowed(&self.env),
            (_, Some(w)) => Cow::Owned(self.env.downsample(w)),
        };
        render::render_reporting(ctx, &env, &self.settings, progress)
    }

    /// Fits the lobes once, or reads them from the cache, for a sequence: the renderer then
    /// takes them as given, turns them with the map in every frame and never fits again.
    /// Returns what was resolved (`None` when the lobes were given already).
    pub fn resolve_lobes(&mut self, ctx: &Arc<Context>) -> Result<Option<ResolvedLobes>> {
        if matches!(self.settings.lobes, LobeSource::Given(_)) {
            return Ok(None);
        }
        let resolved = render::resolve_lobes(ctx, &self.env, &self.settings.lobes)?;
        self.settings.lobes = LobeSource::Given(resolved.lobes.clone());
        Ok(Some(resolved))
    }

    /// Renders the frames `frames` (indices into the sequence, increasing) by the SG method:
    /// the first runs every pass; each later one turns the lobes and the background with
    /// the map, generates the G-buffer again where the camera moved, and shades (one
    /// renderer, table and pipelines throughout). A frame's state depends on its index
    /// alone, so frame `k` is the same in any run that renders it. `progress(k, done,
    /// total)` reports a frame's full-model shading bands; `each(k, times, rgba)` takes
    /// frame `k`. Returns the renderer.
    pub fn render_frames<E: From<Error>>(
        &self,
        ctx: &Arc<Context>,
        frames: impl IntoIterator<Item = usize>,
        mut progress: impl FnMut(usize, u64, u64),
        mut each: impl FnMut(usize, &FrameTimes, Vec<[f32; 4]>) -> std::result::Result<(), E>,
    ) -> std::result::Result<Renderer, E> {
        let a = &self.animation;
        let mut renderer = Renderer::new(ctx, &self.env, &self.settings)?;
        for (i, k) in frames.into_iter().enumerate() {
            if a.turns_environment() {
                renderer.set_environment_rotation(a.rotation_at(k))?;
            }
            if let (true, Some(base)) = (a.moves_camera(), &self.camera) {
                renderer.set_camera(&a.camera_at(base, k))?;
            }
            let fabrics: Vec<Fabric> = self
                .settings
                .objects
                .iter()
                .map(|o| a.fabric_at(&o.fabric, k))
                .collect();
            let mode = if i == 0 {
                FrameMode::Full
            } else {
                FrameMode::ShadeOnly
            };
            let times = renderer
                .frame_objects_reporting(&fabrics, mode, |done, total| progress(k, done, total))?;
            each(k, &times, renderer.image()?)?;
        }
        Ok(renderer)
    }

    /// A warning for each object that covers no pixel (`pixels`: each object's covered
    /// pixels, [`Renderer::object_coverage`]), naming it and what moves the camera.
    pub fn coverage_warnings(&self, pixels: &[usize]) -> Vec<String> {
        let (w, h) = (self.settings.width, self.settings.height);
        pixels
            .iter()
            .zip(&self.object_names)
            .zip(&self.settings.objects)
            .filter(|((n, _), _)| **n == 0)
            .map(|((_, name), object)| {
                let texels = matches!(
                    object.gbuffer,
                    GBufferInput::Texels(_) | GBufferInput::Rendered(_)
                );
                let fix = if !texels {
                    ": place the camera (--camera-position, --camera-target, --fov, the \
                     scene's [camera]), or give none to frame the objects"
                } else {
                    " (its G-buffer has no covered texel)"
                };
                format!("warning: {name} covers no pixel of the {w}x{h} image{fix}")
            })
            .collect()
    }

    /// Writes the G-buffer the request's frame is shaded from (generated again on `ctx`,
    /// [`render::gbuffer_texels`]: the same texels) to `path`, with its background marked as
    /// showing the map where the frame's does ([`crate::gbuffer::GBuffer::save_render`]).
    pub fn save_gbuffer_to(&self, ctx: &Arc<Context>, path: &Path) -> Result<()> {
        let texels = render::gbuffer_texels(ctx, &self.settings)?;
        let shows_map = self
            .settings
            .objects
            .iter()
            .any(|o| !matches!(o.gbuffer, GBufferInput::Texels(_)));
        let g = crate::gbuffer::GBuffer {
            width: self.settings.width,
            height: self.settings.height,
            texels: texels
                .iter()
                .map(crate::gbuffer::GBufferTexel::from_gpu)
                .collect(),
            invalid: 0,
        };
        g.save_render(path, shows_map)
    }

    /// For each material of the full model (SG method), its sampling and the work it costs
    /// per covered pixel, one line each, for the caller to print before the render: the cost
    /// grows with the tangent samples and the visibility points.
    pub fn cost_notes(&self) -> Vec<String> {
        use crate::passes::shade::ShadeModel;
        use crate::passes::shade_full::{
            loop_iterations_per_invocation, loop_iterations_per_lobe, loop_iterations_per_spot,
        };
        if self.settings.method != Method::Sg {
            return Vec::new();
        }
        // Lobes, and the map's sources shaded as spot lights (at most this many).
        let (lobes, spots) = match &self.settings.lobes {
            LobeSource::Fit(c) | LobeSource::Cached { fit: c, .. } => {
                (c.lobes, c.lobe_capacity() - c.lobes)
            }
            LobeSource::Given(l) => {
                let spots = l.iter().filter(|l| l.source).count();
                (l.len() - spots, spots)
            }
        };
        let mut notes: Vec<String> = Vec::new();
        for o in &self.settings.objects {
            let (f, config) = (&o.fabric, &o.shade);
            let model = ShadeModel::of(f);
            if !model.full {
                continue;
            }
            let nodes: Vec<String> = (0..f.threads.len())
                .map(|k| f.tangent_nodes(k, config.tangent_rule).len().to_string())
                .collect();
            let visibility = if f.masking || f.reweighting {
                format!(", {} visibility points per lobe", config.visibility_points)
            } else {
                String::new()
            };
            let per_pixel = loop_iterations_per_invocation(f, config, model)
                + loop_iterations_per_lobe(f, config, model) * lobes as u64
                + loop_iterations_per_spot(f, config) * spots as u64;
            let spots = if spots > 0 {
                format!(" and up to {spots} spot lights")
            } else {
                String::new()
            };
            let note = format!(
                "full model: {} thread(s), {} tangent samples, {} nodes per lobe{visibility}, \
                 {lobes} lobes{spots}: about {per_pixel} loop steps per covered pixel of {}x{} (the \
                 cost grows with --tangent-samples and --visibility-points)",
                f.threads.len(),
                f.tangent_samples,
                nodes.join(" + "),
                self.settings.width,
                self.settings.height
            );
            if !notes.contains(&note) {
                notes.push(note);
            }
        }
        notes
    }

    /// The output path of frame `k` of several: `out.exr` -> `out_0007.exr`.
    pub fn numbered_out(&self, k: usize) -> PathBuf {
        let stem = self
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.out.with_file_name(format!("{stem}_{k:04}.exr"))
    }

    /// Writes an image (the EXR at `path` and the PNG beside it, at the request's exposure)
    /// and, when asked for, the lobe file; all or nothing: the lobe file is written first and
    /// removed again if the images fail. Returns the PNG's path.
    pub fn write(&self, path: &Path, rgba: &[[f32; 4]], lobes: Option<&[Lobe]>) -> Result<PathBuf> {
        self.write_exposed(path, rgba, lobes, self.exposure.for_image(rgba))
    }

    /// [`RenderRequest::write`] with the PNG at `exposure` (a sequence's one exposure).
    pub fn write_exposed(
        &self,
        path: &Path,
        rgba: &[[f32; 4]],
        lobes: Option<&[Lobe]>,
        exposure: f32,
    ) -> Result<PathBuf> {
        let (w, h) = (self.settings.width, self.settings.height);
        let lobe_file = self.save_lobes.as_ref().zip(lobes);
        if let Some((p, lobes)) = lobe_file {
            sg::save_lobes(p, lobes)?;
        }
        crate::output::write_render(path, w, h, rgba, exposure).inspect_err(|_| {
            if let Some((p, _)) = lobe_file {
                let _ = std::fs::remove_file(p);
            }
        })
    }
}

/// An object's textures: `base` (the scene object's `texture`), with `--albedo-texture`,
/// `--rotation-texture` and `--texture-scale` over it, loaded; none when none is named.
/// An error for textures on a given G-buffer, which has no UVs.
fn textures_from(
    args: &RenderArgs,
    base: Option<&crate::texture::TextureSpec>,
    gbuffer: Option<&GBufferInput>,
) -> Result<Option<std::sync::Arc<crate::texture::SurfaceTextures>>> {
    let mut spec = base.cloned().unwrap_or_default();
    if let Some(p) = &args.albedo_texture {
        spec.albedo = Some(p.clone());
    }
    if let Some(p) = &args.rotation_texture {
        spec.rotation = Some(p.clone());
    }
    if let Some(s) = &args.texture_scale {
        spec.scale = match comma_numbers(s).as_slice() {
            [Some(x)] => [*x, *x],
            [Some(u), Some(v)] => [*u, *v],
            _ => {
                return Err(Error::usage(format!(
                    "invalid --texture-scale {s}: expected S or U,V (repetitions per unit of u \
                     and v)"
                )))
            }
        };
        crate::texture::validate_scale(spec.scale)?;
    }
    if spec.any() && gbuffer.is_some_and(|g| !g.has_uvs()) {
        return Err(Error::usage(
            "textures follow a shape's or a mesh's UVs; a G-buffer file has none (a saved \
             render keeps its albedo factors)",
        ));
    }
    spec.load()
}

/// The numbers of a comma-separated option value (`1,2.5,3`), each `None` where it is not one.
fn comma_numbers(v: &str) -> Vec<Option<f32>> {
    v.split(',').map(|c| c.trim().parse().ok()).collect()
}

/// The fabric: `--fabric` (a preset name, or a fabric file's path ending in `.toml`), else
/// `base` (the scene object's), else linen-plain, with the single-parameter options over it
/// (`--eta`, `--fresnel` on the fabric; `--albedo`, `--kd`, `--gamma-s`, `--gamma-v` on its
/// thread, so only on a one-thread fabric).
fn fabric_from(args: &RenderArgs, base: Option<&Fabric>) -> Result<Fabric> {
    let (mut f, name) = match (&args.fabric, base) {
        (Some(name), _) if name.ends_with(".toml") => {
            (fabric::file::load(Path::new(name))?, name.clone())
        }
        (Some(name), _) => (Fabric::preset(name)?, name.clone()),
        (None, Some(b)) => (b.clone(), "the scene's fabric".to_string()),
        (None, None) => (Fabric::preset("linen-plain")?, "linen-plain".to_string()),
    };
    if let Some(eta) = args.eta {
        f.eta = eta;
    }
    if let Some(n) = args.tangent_samples {
        if !(1..=fabric::MAX_TANGENT_SAMPLES).contains(&n) {
            return Err(Error::usage(format!(
                "invalid --tangent-samples {n}: must lie in 1..={}",
                fabric::MAX_TANGENT_SAMPLES
            )));
        }
        f.tangent_samples = n;
    }
    if let Some(mode) = &args.fresnel {
        f.fresnel = FresnelMode::parse(mode).map_err(|_| {
            Error::usage(format!(
                "invalid --fresnel {mode:?}: expected one of {}",
                fabric::FRESNEL_NAMES.join(", ")
            ))
        })?;
    }
    let thread_options = [
        ("--albedo", args.albedo.is_some()),
        ("--kd", args.kd.is_some()),
        ("--gamma-s", args.gamma_s.is_some()),
        ("--gamma-v", args.gamma_v.is_some()),
    ];
    if let Some((option, _)) = thread_options.iter().find(|(_, given)| *given) {
        if f.threads.len() > 1 {
            return Err(Error::usage(format!(
                "{option} sets the thread of a one-thread fabric; {name} has {} threads \
                 (set them in a fabric file, --fabric PATH.toml)",
                f.threads.len()
            )));
        }
    }
    let t = &mut f.threads[0];
    if let Some(a) = &args.albedo {
        let parts: Vec<&str> = a.split(',').collect();
        let values: Option<Vec<f64>> = parts.iter().map(|p| p.trim().parse().ok()).collect();
        match values {
            Some(v) if v.len() == 3 => t.albedo = [v[0], v[1], v[2]],
            _ => {
                return Err(Error::usage(format!(
                    "invalid --albedo {a:?}: expected three numbers R,G,B"
                )))
            }
        }
    }
    if let Some(kd) = args.kd {
        t.kd = kd;
    }
    if let Some(g) = args.gamma_s {
        t.gamma_s = g.to_radians();
    }
    if let Some(g) = args.gamma_v {
        t.gamma_v = g.to_radians();
    }
    f.validate().map_err(|e| match e {
        // The single-thread options keep their names (`kd`, `albedo.G`).
        Error::BadParameter {
            name,
            value,
            message,
        } if f.threads.len() == 1 => Error::BadParameter {
            name: name.trim_start_matches("thread[0].").to_string(),
            value,
            message,
        },
        other => other,
    })?;
    Ok(f)
}

/// A G-buffer file as given texels and its size.
fn load_gbuffer(path: &Path, notes: &mut Vec<String>) -> Result<(GBufferInput, u32, u32)> {
    let (g, rendered) = crate::gbuffer::load_render(path)?;
    if g.invalid > 0 {
        notes.push(format!(
            "{}: {} texels with NaN/Inf vectors treated as background",
            path.display(),
            g.invalid
        ));
    }
    let texels = g.gpu_texels();
    let input = if rendered {
        GBufferInput::Rendered(texels)
    } else {
        GBufferInput::Texels(texels)
    };
    Ok((input, g.width, g.height))
}

/// The objects of a scene of several: each source with the scene's camera, each fabric and
/// effect set overridden by the command line's fabric options and `--effects` (they apply
/// to every object). The image is `--size` or the camera's size; every G-buffer file must
/// have that size.
fn scene_objects(
    args: &RenderArgs,
    scene: &Scene,
    path: &Path,
    shade: ShadeConfig,
    notes: &mut Vec<String>,
) -> Result<(Vec<ObjectSettings>, Vec<String>, u32, u32)> {
    let n = scene.objects.len();
    if args.gbuffer.is_some() || args.shape.is_some() || args.mesh.is_some() {
        return Err(Error::usage(format!(
            "{}: {n} objects; --gbuffer, --shape and --mesh replace the object of a one-object \
             scene only",
            path.display()
        )));
    }
    let effects = args.effects.as_deref().map(Effects::parse).transpose()?;
    // The meshes first: their bounds, with the shapes', frame the camera.
    let loaded = scene
        .objects
        .iter()
        .map(|o| match &o.source {
            ObjectSource::Mesh(p) => crate::mesh::load(p).map(Some),
            _ => Ok(None),
        })
        .collect::<Result<Vec<_>>>()?;
    let file_mesh = loaded.iter().flatten().find(|m| m.camera.is_some());
    let file_camera = file_mesh.and_then(|m| m.camera);
    let (width, height) = image_size(
        args,
        Some(scene),
        file_mesh.and_then(|m| m.camera_aspect),
        notes,
    )?;
    let (meshes, parts): (
        Vec<Option<crate::mesh::Mesh>>,
        Vec<Vec<crate::mesh::MaterialPart>>,
    ) = loaded
        .into_iter()
        .map(|m| match m {
            Some(m) => {
                notes.extend(m.notes);
                (Some(m.mesh), m.parts)
            }
            None => (None, Vec::new()),
        })
        .unzip();
    let bounds = scene
        .objects
        .iter()
        .zip(&meshes)
        .filter_map(|(o, m)| match (&o.source, m) {
            (ObjectSource::Shape(s), _) => Some(s.bounds()),
            (_, Some(m)) => Some(m.bounds()),
            _ => None,
        })
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
    let camera = camera_for(
        args,
        Some(scene),
        file_camera,
        bounds,
        Camera::default_for(Shape::Sphere),
        width,
        height,
    )?;
    let mut objects = Vec::with_capacity(n);
    let mut names = Vec::with_capacity(n);
    for (i, ((o, mesh), parts)) in scene.objects.iter().zip(meshes).zip(parts).enumerate() {
        let shade = ShadeConfig {
            effects: effects.unwrap_or(o.effects),
            ..shade
        };
        if let (Some(mesh), false) = (&mesh, o.materials.is_empty()) {
            // A mesh: the textures follow its UVs.
            let textures = textures_from(args, Some(&o.texture), None)?;
            for (fabric, runs, label) in material_groups(path, i, o, &parts)? {
                objects.push(ObjectSettings {
                    gbuffer: GBufferInput::Mesh(mesh.part(&runs), camera),
                    fabric: fabric_from(args, Some(&fabric))?,
                    shade,
                    textures: textures.clone(),
                });
                names.push(format!("object[{i}] ({}, {label})", source_name(&o.source)));
            }
            continue;
        }
        names.push(format!("object[{i}] ({})", source_name(&o.source)));
        let gbuffer = match (&o.source, mesh) {
            (ObjectSource::Shape(shape), _) => GBufferInput::Shape(*shape, camera),
            (_, Some(mesh)) => GBufferInput::Mesh(mesh, camera),
            (ObjectSource::Mesh(p), None) => GBufferInput::Mesh(crate::mesh::load(p)?.mesh, camera),
            (ObjectSource::GBuffer(p), _) => {
                let (input, w, h) = load_gbuffer(p, notes)?;
                if (w, h) != (width, height) {
                    return Err(Error::file(
                        p,
                        format!(
                            "G-buffer of object[{i}] is {w}x{h}, but the image is \
                             {width}x{height} (camera.size or --size); in a scene of several \
                             objects every G-buffer must have the image's size"
                        ),
                    ));
                }
                input
            }
        };
        let textures = textures_from(args, Some(&o.texture), Some(&gbuffer))?;
        objects.push(ObjectSettings {
            gbuffer,
            fabric: fabric_from(args, Some(&o.fabric))?,
            shade,
            textures,
        });
    }
    Ok((objects, names, width, height))
}

/// A fabric, the runs of triangles `(first, count)` it covers, and a label for messages.
type MaterialGroup = (Fabric, Vec<(usize, usize)>, String);

/// A mesh object's triangles grouped by fabric: each named material of `o.materials` that
/// the mesh has, then the rest in `o.fabric` (if any), with their runs of triangles and a
/// label; an error for a name the mesh does not have, listing the ones it has.
fn material_groups(
    path: &Path,
    i: usize,
    o: &scene::ObjectSpec,
    parts: &[crate::mesh::MaterialPart],
) -> Result<Vec<MaterialGroup>> {
    let has = |name: &str| parts.iter().any(|p| p.0.as_deref() == Some(name));
    if let Some((name, _)) = o.materials.iter().find(|(n, _)| !has(n)) {
        let mut known: Vec<&str> = parts.iter().filter_map(|p| p.0.as_deref()).collect();
        known.sort_unstable();
        known.dedup();
        return Err(Error::file(
            path,
            format!(
                "object[{i}].materials: the mesh has no material '{name}' (its materials: {})",
                if known.is_empty() {
                    "none named".to_string()
                } else {
                    known.join(", ")
                }
            ),
        ));
    }
    let mut groups = Vec::new();
    for (name, fabric) in &o.materials {
        let runs: Vec<(usize, usize)> = parts
            .iter()
            .filter(|p| p.0.as_deref() == Some(name.as_str()))
            .map(|p| (p.1, p.2))
            .collect();
        groups.push((fabric.clone(), runs, format!("material '{name}'")));
    }
    let rest: Vec<(usize, usize)> = parts
        .iter()
        .filter(|p| {
            !p.0.as_ref()
                .is_some_and(|n| o.materials.iter().any(|(m, _)| m == n))
        })
        .map(|p| (p.1, p.2))
        .filter(|r| r.1 > 0)
        .collect();
    if !rest.is_empty() {
        groups.push((o.fabric.clone(), rest, "its other materials".to_string()));
    }
    Ok(groups)
}

/// An object's source, as messages name it: `shape sphere`, `mesh cloth.obj`.
fn source_name(s: &ObjectSource) -> String {
    match s {
        ObjectSource::Shape(Shape::Sphere) => "shape sphere".to_string(),
        ObjectSource::Shape(Shape::Drape) => "shape drape".to_string(),
        ObjectSource::Mesh(p) => format!("mesh {}", p.display()),
        ObjectSource::GBuffer(p) => format!("G-buffer {}", p.display()),
    }
}

/// The G-buffer: `--gbuffer`/`--mesh`/`--shape` first, then the scene's object, then the
/// sphere; the image is `--size`, else the scene camera's size, else 512 x 512. A mesh is
/// framed unless a camera is placed ([`camera_for`]).
fn gbuffer_input(
    args: &RenderArgs,
    scene: Option<&Scene>,
    notes: &mut Vec<String>,
) -> Result<(GBufferInput, u32, u32)> {
    if let Some(path) = &args.gbuffer {
        return load_gbuffer(path, notes);
    }
    let object = scene.and_then(|s| s.objects.first());
    let mesh = match (&args.mesh, args.shape, object.map(|o| &o.source)) {
        (Some(path), _, _) => Some(crate::mesh::load(path)?),
        (None, None, Some(ObjectSource::Mesh(p))) => Some(crate::mesh::load(p)?),
        _ => None,
    };
    let aspect = mesh.as_ref().and_then(|m| m.camera_aspect);
    let (w, h) = image_size(args, scene, aspect, notes)?;
    if let Some(loaded) = mesh {
        notes.extend(loaded.notes);
        let (mesh, file_camera) = (loaded.mesh, loaded.camera);
        let camera = camera_for(
            args,
            scene,
            file_camera,
            Some(mesh.bounds()),
            Camera::default_for(Shape::Drape),
            w,
            h,
        )?;
        return Ok((GBufferInput::Mesh(mesh, camera), w, h));
    }
    let shape = match (args.shape, object.map(|o| &o.source)) {
        (Some(ShapeArg::Sphere), _) => Shape::Sphere,
        (Some(ShapeArg::Drape), _) => Shape::Drape,
        (None, Some(ObjectSource::Shape(s))) => *s,
        (None, Some(ObjectSource::GBuffer(p))) => return load_gbuffer(p, notes),
        (None, _) => Shape::Sphere,
    };
    let camera = camera_for(args, scene, None, None, Camera::default_for(shape), w, h)?;
    Ok((GBufferInput::Shape(shape, camera), w, h))
}

/// The image size: `--size`, else the scene file's `camera.size`, else 512 pixels high (or
/// wide) at the aspect ratio of the mesh file's camera where it gives one (glTF's
/// `aspectRatio`, noted), else 512 x 512.
fn image_size(
    args: &RenderArgs,
    scene: Option<&Scene>,
    aspect: Option<f32>,
    notes: &mut Vec<String>,
) -> Result<(u32, u32)> {
    if let Some(s) = &args.size {
        return parse_size(s, "--size");
    }
    if let Some(sc) = scene.filter(|sc| sc.camera.sized || aspect.is_none()) {
        return Ok((sc.camera.width, sc.camera.height));
    }
    let Some(a) = aspect else {
        return Ok((512, 512));
    };
    let side = |x: f32| (x.round() as u32).clamp(1, crate::config::MAX_IMAGE_SIDE);
    let size = if a >= 1.0 {
        (side(512.0 * a), 512)
    } else {
        (512, side(512.0 / a))
    };
    notes.push(format!(
        "image {}x{}: the mesh file's camera has aspect ratio {a} (--size to choose)",
        size.0, size.1
    ));
    Ok(size)
}

/// The camera: `--camera-position`, `--camera-target` and `--fov` over a base view: the
/// scene's when its file places the camera, else the mesh file's own (a glTF scene's
/// first camera, with the scene file's fov where it gives one), else the framing of `bounds` (a mesh, several objects;
/// [`Camera::framing`]) at the field of view asked for, else `default` (a built-in shape's
/// view).
fn camera_for(
    args: &RenderArgs,
    scene: Option<&Scene>,
    file_camera: Option<Camera>,
    bounds: Option<(glam::Vec3, glam::Vec3)>,
    default: Camera,
    width: u32,
    height: u32,
) -> Result<Camera> {
    let spec = scene.map(|s| &s.camera);
    let placed = spec.filter(|c| c.placed);
    // A field of view the scene file gives, or that of the camera it places, holds over
    // the mesh file's.
    let fov = args
        .fov
        .or(spec.filter(|c| c.placed || c.fov_given).map(|c| c.fov_deg))
        .or(file_camera.map(|c| c.fov_y_deg))
        .unwrap_or(spec.map_or(default.fov_y_deg, |c| c.fov_deg));
    let base = match (placed, file_camera, bounds) {
        (Some(c), _, _) => c.camera(),
        (None, Some(c), _) => c,
        (None, None, Some((lo, hi))) => Camera::framing(lo, hi, fov, width as f32 / height as f32),
        (None, None, None) => default,
    };
    let point = |arg: &Option<String>, name: &str| -> Result<Option<glam::Vec3>> {
        let Some(v) = arg else {
            return Ok(None);
        };
        match comma_numbers(v).as_slice() {
            [Some(x), Some(y), Some(z)] if x.is_finite() && y.is_finite() && z.is_finite() => {
                Ok(Some(glam::Vec3::new(*x, *y, *z)))
            }
            _ => Err(Error::usage(format!(
                "invalid {name} {v:?}: expected X,Y,Z, three finite numbers"
            ))),
        }
    };
    let camera = Camera {
        eye: point(&args.camera_position, "--camera-position")?.unwrap_or(base.eye),
        target: point(&args.camera_target, "--camera-target")?.unwrap_or(base.target),
        fov_y_deg: fov,
    };
    camera.validate().map_err(|e| {
        let from = match (&args.camera_position, &args.camera_target, args.fov) {
            (None, None, None) => "the scene's camera",
            _ => "--camera-position, --camera-target and --fov",
        };
        Error::usage(format!("{from}: {e}"))
    })?;
    Ok(camera)
}

/// The one object's source, as messages name it: `mesh cloth.obj`.
fn object_names(args: &RenderArgs, scene: Option<&Scene>) -> Vec<String> {
    let first = scene.and_then(|s| s.objects.first()).map(|o| &o.source);
    let name = match (&args.gbuffer, &args.mesh, args.shape, first) {
        (Some(p), _, _, _) => format!("G-buffer {}", p.display()),
        (_, Some(p), _, _) => format!("mesh {}", p.display()),
        (_, _, Some(ShapeArg::Sphere), _) => "shape sphere".to_string(),
        (_, _, Some(ShapeArg::Drape), _) => "shape drape".to_string(),
        (_, _, None, Some(s)) => source_name(s),
        (_, _, None, None) => "shape sphere".to_string(),
    };
    vec![name]
}

/// The sequence of `frames` frames: the scene's `[animation]` (if any), each channel given
/// by `--animate` replacing the scene's of the same name.
fn sequence(
    args: &RenderArgs,
    spec: Option<&scene::AnimationSpec>,
    frames: usize,
) -> Result<Animation> {
    let mut tracks = match spec {
        Some(s) => s.animation(frames)?.tracks,
        None => Vec::new(),
    };
    let mut given: Vec<animation::Channel> = Vec::new();
    for a in &args.animate {
        let track = animation::parse_linear(a, frames)?;
        if given.contains(&track.channel) {
            return Err(Error::usage(format!(
                "--animate {a}: {} is animated twice",
                track.channel.name()
            )));
        }
        given.push(track.channel);
        tracks.retain(|t| t.channel != track.channel);
        tracks.push(track);
    }
    Animation::new(frames, tracks, "--animate")
}

/// Parses `--frame-range A..B` (both included) within `frames` frames.
fn parse_frame_range(arg: &str, frames: usize) -> Result<std::ops::RangeInclusive<usize>> {
    let bad = |why: &str| {
        Error::usage(format!(
            "invalid --frame-range {arg:?}: {why} (A..B, both included, within the sequence's \
             frames 0..{})",
            frames - 1
        ))
    };
    let (a, b) = arg.split_once("..").ok_or_else(|| bad("expected A..B"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| bad("A is not a frame number"))?;
    let b: usize = b
        .trim()
        .trim_start_matches('=')
        .parse()
        .map_err(|_| bad("B is not a frame number"))?;
    if a > b {
        return Err(bad("A is after B"));
    }
    if b >= frames {
        return Err(bad("B is past the last frame"));
    }
    Ok(a..=b)
}
