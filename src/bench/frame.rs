//! `bench frame`: frames of the default scene (the sphere) or of a user's scene file, timed
//! per pass, in the mode a user's work runs them: every pass, a fabric edit, a turntable of
//! the map or a camera orbit.

use std::sync::Arc;

use super::{
    default_scene, need_frames, percentiles, size_and_frames, Report, Setup, Spread, Tick,
};
use crate::cli::{BenchFrameArgs, FrameModeArg};
use crate::config::{Camera, FitConfig, ShadeConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::{Fabric, TangentRule};
use crate::frame::FrameTimes;
use crate::gpu::Context;
use crate::passes::gbuffer::GBufferInput;
use crate::render::{resolve_lobes, FrameMode, LobeSource, Renderer, SceneSettings};
use crate::request::RenderRequest;

/// What each timed frame of [`scene_timings`] changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchMode {
    /// Every pass: table, fit, G-buffer, shade.
    Full,
    /// A fabric edit: the shade pass only.
    Shade,
    /// The map turned by 360 / frames degrees a frame: the lobes (fitted once) and the
    /// background turned, the shade pass only.
    Turntable,
    /// The camera orbited by 360 / frames degrees a frame: the G-buffer and the shade pass.
    Orbit,
}

impl BenchMode {
    /// The name `--mode` takes.
    pub fn name(self) -> &'static str {
        match self {
            BenchMode::Full => "full",
            BenchMode::Shade => "shade",
            BenchMode::Turntable => "turntable",
            BenchMode::Orbit => "orbit",
        }
    }
}

/// What [`scene_timings`] measured.
#[derive(Clone, Debug)]
pub struct FrameBench {
    /// Each pass that ran, in order, with its GPU time.
    pub passes: Vec<(String, Spread)>,
    /// Sum of the passes per frame.
    pub frame_gpu: Spread,
    /// Host time from submit to fence per frame.
    pub wall: Spread,
    /// Pixels the objects cover (coverage > 0).
    pub covered_pixels: usize,
    /// Lobes shaded per pixel.
    pub lobes: usize,
}

impl FrameBench {
    /// Median shade time per covered pixel and lobe, nanoseconds (None without a shade pass
    /// or coverage).
    pub fn shade_ns_per_pixel_lobe(&self) -> Option<f64> {
        let (_, ms, _) = self.passes.iter().find(|p| p.0 == "shade")?.1;
        let terms = self.covered_pixels * self.lobes;
        (terms > 0).then(|| ms * 1e6 / terms as f64)
    }
}

/// [`scene_timings`] of the default scene (the sphere) in `fabric` with `shade`.
#[allow(clippy::too_many_arguments)]
pub fn frame_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    width: u32,
    height: u32,
    fabric: &Fabric,
    shade: ShadeConfig,
    mode: FrameMode,
    frames: usize,
    warmup: usize,
) -> Result<FrameBench> {
    let settings = default_scene(width, height, shade).with_fabric(fabric.clone());
    let mode = match mode {
        FrameMode::Full => BenchMode::Full,
        FrameMode::ShadeOnly => BenchMode::Shade,
    };
    scene_timings(ctx, env, &settings, mode, frames, warmup, &mut |_| {})
}

/// Renders `settings` `frames` times in `mode` after a full first frame (which compiles
/// every pipeline) and `warmup` untimed ones; each timed frame edits every thread's k_d, so
/// the shade pass never sees a constant input. A turntable resolves the lobes first (one
/// fit, or the cache) and turns them; an orbit needs objects seen by a camera. `tick` is
/// told each frame.
pub fn scene_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    settings: &SceneSettings,
    mode: BenchMode,
    frames: usize,
    warmup: usize,
    tick: Tick,
) -> Result<FrameBench> {
    need_frames(frames)?;
    let given;
    let settings = match (&settings.lobes, mode) {
        (LobeSource::Fit(_) | LobeSource::Cached { .. }, BenchMode::Turntable) => {
            let lobes = resolve_lobes(ctx, env, &settings.lobes)?.lobes;
            given = settings.clone().with_lobes(LobeSource::Given(lobes));
            &given
        }
        _ => settings,
    };
    let camera = settings.objects.iter().find_map(|o| match &o.gbuffer {
        GBufferInput::Shape(_, c) | GBufferInput::Mesh(_, c) => Some(*c),
        GBufferInput::Texels(_) | GBufferInput::Rendered(_) => None,
    });
    let camera: Option<Camera> = match (mode, camera) {
        (BenchMode::Orbit, None) => {
            return Err(Error::param(
                "mode",
                "orbit",
                "the scene's objects are G-buffers given as texels: no camera to orbit",
            ))
        }
        (_, c) => c,
    };
    let base = settings.fabrics();
    let all = 1 + warmup + frames;
    tick(&format!("frame 1 of {all} (compiles the pipelines)"));
    let mut renderer = Renderer::new(ctx, env, settings)?;
    renderer.frame_objects(&base, FrameMode::Full)?;
    let step = 360.0 / (warmup + frames) as f64;
    let frame = |renderer: &mut Renderer, k: usize| -> Result<FrameTimes> {
        let angle = step * (k + 1) as f64;
        match (mode, &camera) {
            (BenchMode::Turntable, _) => renderer.set_environment_rotation(angle)?,
            (BenchMode::Orbit, Some(c)) => renderer.set_camera(&c.orbited(angle))?,
            _ => {}
        }
        let fabrics: Vec<Fabric> = base
            .iter()
            .map(|f| {
                let mut f = f.clone();
                for t in &mut f.threads {
                    t.kd = (t.kd + 0.01 * (k % 10) as f64).min(1.0);
                }
                f
            })
            .collect();
        let frame_mode = match mode {
            BenchMode::Full => FrameMode::Full,
            _ => FrameMode::ShadeOnly,
        };
        renderer.frame_objects(&fabrics, frame_mode)
    };
    for k in 0..warmup {
        tick(&format!("frame {} of {all} (warm-up)", k + 2));
        frame(&mut renderer, k)?;
    }
    let mut per_pass: Vec<(String, Vec<f64>)> = Vec::new();
    let (mut frame_gpu, mut wall) = (Vec::new(), Vec::new());
    for k in 0..frames {
        tick(&format!("frame {} of {all}", warmup + k + 2));
        let t = frame(&mut renderer, warmup + k)?;
        for (name, ms) in &t.pass_ms {
            match per_pass.iter_mut().find(|p| &p.0 == name) {
                Some(p) => p.1.push(*ms),
                None => per_pass.push((name.clone(), vec![*ms])),
            }
        }
        frame_gpu.push(t.pass_ms.iter().map(|p| p.1).sum::<f64>());
        wall.push(t.wall_s * 1e3);
    }
    let covered_pixels = renderer.image()?.iter().filter(|p| p[3] > 0.0).count();
    let (lobes, _) = renderer.lobes()?;
    Ok(FrameBench {
        passes: per_pass
            .into_iter()
            .map(|(name, mut v)| (name, percentiles(&mut v)))
            .collect(),
        frame_gpu: percentiles(&mut frame_gpu),
        wall: percentiles(&mut wall),
        covered_pixels,
        lobes: lobes.len(),
    })
}

/// The request `render --scene PATH` would make with `bench frame`'s options (its size,
/// lobes, map, device, tangent spacing): the same scene, read and checked the same way.
fn scene_request(args: &BenchFrameArgs, path: &std::path::Path) -> Result<RenderRequest> {
    use clap::Parser;
    let mut argv: Vec<std::ffi::OsString> = ["sgcloth", "render", "--scene"]
        .iter()
        .map(Into::into)
        .collect();
    argv.push(path.into());
    // Checked like an output path, never written.
    argv.extend([
        "--out".into(),
        std::env::temp_dir().join("sgcloth-bench.exr").into(),
    ]);
    let mut option = |name: &str, value: Option<String>| {
        if let Some(v) = value {
            argv.extend([name.into(), v.into()]);
        }
    };
    option("--size", args.size.clone());
    option("--lobes", args.lobes.map(|n| n.to_string()));
    option(
        "--env",
        args.env.env.as_ref().map(|p| p.display().to_string()),
    );
    option("--device", args.env.device.clone());
    option(
        "--tangent-spacing",
        args.tangent_spacing.map(|r| match r {
            TangentRule::Samples => "all".to_string(),
            TangentRule::Spaced(c) => c.to_string(),
        }),
    );
    option(
        "--visibility-points",
        args.visibility_points.map(|n| n.to_string()),
    );
    if args.env.fix_nonfinite {
        argv.push("--fix-nonfinite".into());
    }
    let render = match crate::cli::Cli::try_parse_from(argv) {
        Ok(crate::cli::Cli {
            command: crate::cli::Command::Render(r),
        }) => r,
        Ok(_) => return Err(Error::usage("bench frame --scene: not a render")),
        Err(e) => return Err(Error::usage(format!("bench frame --scene: {e}"))),
    };
    RenderRequest::from_args(&render)
}

/// `bench frame`: [`scene_timings`] of the default scene or `--scene`, per fabric of
/// `--fabric` (linen-plain, or the scene's, when none), reported per pass and per frame
/// (min / median / p95), with the GPU/host cross-check, the shade pass's cost per covered
/// pixel-lobe against the first fabric's, and the device memory.
pub fn frame(args: &BenchFrameArgs, setup: Setup, tick: Tick) -> Result<Report> {
    super::frames_option(args.frames)?;
    let mode = match args.mode {
        FrameModeArg::Full => BenchMode::Full,
        FrameModeArg::Shade => BenchMode::Shade,
        FrameModeArg::Turntable => BenchMode::Turntable,
        FrameModeArg::Orbit => BenchMode::Orbit,
    };
    let request = args
        .scene
        .as_deref()
        .map(|p| scene_request(args, p))
        .transpose()?;
    let fabrics: Vec<(String, Option<Fabric>)> = match (&request, args.fabrics.is_empty()) {
        (Some(_), true) => vec![("of the scene".to_string(), None)],
        (None, true) => vec![(
            "linen-plain".to_string(),
            Some(Fabric::named("linen-plain")?),
        )],
        _ => args
            .fabrics
            .iter()
            .map(|n| Ok((n.clone(), Some(Fabric::named(n)?))))
            .collect::<Result<Vec<_>>>()?,
    };
    let base = match &request {
        Some(r) => r.settings.clone(),
        None => {
            let (width, height) =
                size_and_frames(args.size.as_deref().unwrap_or("512x512"), args.frames)?;
            let shade = ShadeConfig {
                tangent_rule: args
                    .tangent_spacing
                    .unwrap_or(ShadeConfig::default().tangent_rule),
                visibility_points: args
                    .visibility_points
                    .unwrap_or(ShadeConfig::default().visibility_points),
                ..ShadeConfig::default()
            };
            shade.validate()?;
            let lobes = args.lobes.unwrap_or(FitConfig::default().lobes);
            crate::sg::validate_lobe_count(lobes)?;
            default_scene(width, height, shade).with_lobes(LobeSource::Fit(FitConfig {
                lobes,
                ..FitConfig::default()
            }))
        }
    };
    let (loaded, ctx) = setup()?;
    let env = request.as_ref().map_or(&loaded, |r| &r.env);
    let ctx = &ctx;
    let (width, height) = (base.width, base.height);
    let mut r = Report::default();
    let what = match &args.scene {
        Some(p) => format!("{} ({} objects)", p.display(), base.objects.len()),
        None => "the sphere".to_string(),
    };
    r.lines.push(format!(
        "{} frames of {width}x{height}, {what}, after {} warm-up, mode {}; milliseconds min / \
         median / p95",
        args.frames,
        args.warmup,
        mode.name()
    ));
    match mode {
        BenchMode::Turntable => r.lines.push(
            "turntable: each frame turns the map (the lobes, fitted once, and the background): \
             the frame is the shade pass"
                .into(),
        ),
        BenchMode::Orbit => r.lines.push(
            "orbit: each frame moves the camera: the frame is the G-buffer and the shade pass"
                .into(),
        ),
        _ => {}
    }
    let mut first_ns = None;
    for (name, fabric) in &fabrics {
        let settings = match fabric {
            Some(f) => base.clone().with_fabric(f.clone()),
            None => base.clone(),
        };
        let mut told = |what: &str| tick(&format!("{name}: {what}"));
        let b = scene_timings(
            ctx,
            env,
            &settings,
            mode,
            args.frames,
            args.warmup,
            &mut told,
        )?;
        r.lines.push(format!("fabric {name}"));
        for (pass, (a, m, c)) in &b.passes {
            r.lines
                .push(format!("gpu {pass:<16} {a:10.3} {m:10.3} {c:10.3}"));
        }
        let (a, gpu, c) = b.frame_gpu;
        r.lines
            .push(format!("gpu frame (sum)      {a:10.3} {gpu:10.3} {c:10.3}"));
        let (wa, wall, wc) = b.wall;
        r.lines.push(format!(
            "host wall            {wa:10.3} {wall:10.3} {wc:10.3}"
        ));
        // Cross-check: on lavapipe, timestamps collapse after any draw call on the device;
        // the GPU sum must stay close to (below) the host's submit-to-fence time.
        let ratio = gpu / wall;
        r.lines.push(format!("gpu/host median ratio {ratio:.3}"));
        if let Some(ns) = b.shade_ns_per_pixel_lobe() {
            let against = match first_ns {
                None => {
                    first_ns = Some((ns, name.clone()));
                    String::new()
                }
                Some((base, ref base_name)) => {
                    format!(", {:.2}x {base_name}'s", ns / base)
                }
            };
            r.lines.push(format!(
                "shade {ns:.1} ns per pixel-lobe ({} covered pixels x {} lobes, median){against}",
                b.covered_pixels, b.lobes
            ));
        }
        if !(0.5..=1.05).contains(&ratio) {
            r.warnings.push(format!(
                "warning: {name}: GPU timestamps ({gpu:.3} ms) and host wall time ({wall:.3} \
                 ms) disagree; trust the host time"
            ));
        }
    }
    let mem = ctx.memory_usage();
    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    r.lines.push(format!(
        "device memory: peak {:.1} MiB reserved by the allocator during the run, {:.1} MiB \
         still allocated at its end (the run's buffers and images are freed by then)",
        mib(mem.peak_reserved),
        mib(mem.allocated)
    ));
    Ok(r)
}
