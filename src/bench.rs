//! The benchmarks behind `sgcloth bench frame`, `bench effects`, `bench fit` and
//! `bench accuracy` (GPU timestamps, statistics over frames after warm-up), and their
//! reports as text: the CLI only prints what they return. The accuracy sweep itself is
//! [`crate::accuracy`]; this module prepares it from the command line's options and writes
//! its files.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::accuracy::{self, Knobs, Sweep, SweepOptions};
use crate::cli::{parse_size, BenchAccuracyArgs, BenchEffectsArgs, BenchFitArgs};
use crate::config::{Camera, Effects, FitConfig, ShadeConfig, Shape};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::{Fabric, OffsetCurve, Scattering};
use crate::gpu::Context;
use crate::passes::gbuffer::GBufferInput;
use crate::render::{FrameMode, LobeSource, Renderer, SceneSettings, StandaloneFit};
use crate::request::{load_env, BUNDLED_ENV};

mod frame;

pub use frame::{frame, frame_timings, scene_timings, BenchMode, FrameBench};

/// Minimum, median and 95th percentile, milliseconds.
pub type Spread = (f64, f64, f64);

/// The default scene of the benchmarks: the sphere in linen-plain, fitted lobes, default
/// shade and table settings, at `width` x `height`.
pub fn default_scene(width: u32, height: u32, shade: ShadeConfig) -> SceneSettings {
    SceneSettings::single(
        width,
        height,
        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        Scattering::linen_plain(),
        LobeSource::Fit(FitConfig::default()),
        shade,
    )
}

pub(crate) fn need_frames(frames: usize) -> Result<()> {
    if frames == 0 {
        return Err(Error::param(
            "frames",
            frames,
            "need at least one timed frame",
        ));
    }
    Ok(())
}

/// The effect combinations `bench effects` times, all effects first.
pub const EFFECT_COMBINATIONS: [&str; 8] = [
    "surface,volume,kd,fresnel",
    "surface,volume,kd",
    "surface,volume,fresnel",
    "surface,fresnel",
    "surface",
    "volume,kd,fresnel",
    "volume,fresnel",
    "kd,fresnel",
];

/// One effect combination's medians.
#[derive(Clone, Debug)]
pub struct EffectsRow {
    /// The combination, as `--effects` takes it.
    pub effects: &'static str,
    /// Median GPU time of the shade pass, milliseconds.
    pub shade_ms: f64,
    /// Median GPU time of the azimuthal table, milliseconds.
    pub table_ms: f64,
    /// Powers of the table the combination needs.
    pub table_powers: u32,
}

/// What [`effects_timings`] measured.
#[derive(Clone, Debug)]
pub struct EffectsBench {
    /// One row per combination of [`EFFECT_COMBINATIONS`].
    pub rows: Vec<EffectsRow>,
    /// Median fit time (what a lobe-cache hit saves), all effects.
    pub fit_ms: f64,
    /// Median full frame, all effects.
    pub full_frame_ms: f64,
}

/// Full frames of the default scene for each effect combination: `frames` timed after one
/// that compiles every pipeline; medians.
pub fn effects_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    width: u32,
    height: u32,
    frames: usize,
    tick: Tick,
) -> Result<EffectsBench> {
    need_frames(frames)?;
    let median = |v: &mut Vec<f64>| percentiles(v).1;
    let (mut rows, mut fit_ms, mut full_frame) = (Vec::new(), Vec::new(), Vec::new());
    for (i, combo) in EFFECT_COMBINATIONS.iter().enumerate() {
        tick(&format!(
            "effects {combo} ({} of {})",
            i + 1,
            EFFECT_COMBINATIONS.len()
        ));
        let effects = Effects::parse(combo)?;
        let settings = default_scene(
            width,
            height,
            ShadeConfig {
                effects,
                auto_effects: false,
                ..ShadeConfig::default()
            },
        );
        let fabric = settings.objects[0].fabric.clone();
        let mut r = Renderer::new(ctx, env, &settings)?;
        r.frame(&fabric, FrameMode::Full)?;
        let (mut shade, mut table) = (Vec::new(), Vec::new());
        for _ in 0..frames {
            let t = r.frame(&fabric, FrameMode::Full)?;
            for (name, ms) in &t.pass_ms {
                match name.as_str() {
                    "shade" => shade.push(*ms),
                    "azimuthal table" => table.push(*ms),
                    "sg fit" if i == 0 => fit_ms.push(*ms),
                    _ => {}
                }
            }
            if i == 0 {
                full_frame.push(t.pass_ms.iter().map(|p| p.1).sum::<f64>());
            }
        }
        rows.push(EffectsRow {
            effects: combo,
            shade_ms: median(&mut shade),
            table_ms: median(&mut table),
            table_powers: effects.table_powers(),
        });
    }
    Ok(EffectsBench {
        rows,
        fit_ms: median(&mut fit_ms),
        full_frame_ms: median(&mut full_frame),
    })
}

/// The full model's effects timed by [`full_model_timings`]: the fabric, and each variant
/// with one part of the full model taken away.
pub const FULL_MODEL_VARIANTS: [&str; 6] = [
    "full model",
    "no masking",
    "no reweighting",
    "no masking, no reweighting",
    "straight threads",
    "warp only",
];

/// One variant of [`FULL_MODEL_VARIANTS`] of `fabric`.
pub fn full_model_variant(fabric: &Fabric, variant: &str) -> Fabric {
    let mut f = fabric.clone();
    match variant {
        "no masking" => f.masking = false,
        "no reweighting" => f.reweighting = false,
        "no masking, no reweighting" => {
            f.masking = false;
            f.reweighting = false;
        }
        "straight threads" => {
            for t in &mut f.threads {
                t.curve = OffsetCurve::straight();
            }
        }
        "warp only" => {
            f.threads.truncate(1);
            f.threads[0].coverage = 1.0;
        }
        _ => {}
    }
    f
}

/// The shade pass's median GPU time over `frames` frames (after one untimed) of the default
/// scene in `fabric`, then in each of [`FULL_MODEL_VARIANTS`], milliseconds.
pub fn full_model_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    width: u32,
    height: u32,
    frames: usize,
    fabric: &Fabric,
) -> Result<Vec<(&'static str, f64)>> {
    need_frames(frames)?;
    // One renderer for every variant: variants of one specialisation share its pipeline.
    let settings = default_scene(width, height, ShadeConfig::default()).with_fabric(fabric.clone());
    let mut r = Renderer::new(ctx, env, &settings)?;
    r.frame(fabric, FrameMode::Full)?;
    FULL_MODEL_VARIANTS
        .iter()
        .map(|&variant| {
            let f = full_model_variant(fabric, variant);
            // The first frame of a variant compiles its pipeline when it is new.
            r.frame(&f, FrameMode::ShadeOnly)?;
            let mut shade = Vec::new();
            for _ in 0..frames {
                let t = r.frame(&f, FrameMode::ShadeOnly)?;
                shade.extend(t.pass_ms.iter().filter(|p| p.0 == "shade").map(|p| p.1));
            }
            Ok((variant, percentiles(&mut shade).1))
        })
        .collect()
}

/// min, median and 95th percentile of `v` (nearest rank); all NaN when `v` is empty.
pub fn percentiles(v: &mut [f64]) -> Spread {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    (v[0], at(0.5), at(0.95))
}

/// GPU time of the fit at one lobe count.
#[derive(Clone, Debug)]
pub struct FitTiming {
    /// Lobe count J.
    pub lobes: usize,
    /// Minimum, median and 95th percentile over the timed runs, milliseconds.
    pub ms: Spread,
    /// Relative error of the fit (the same every run: the fit is deterministic).
    pub relative_error: f64,
}

/// Times the fit of `env` at each lobe count in `lobes` (other settings from `base`): one
/// pass object per count, `warmup` untimed runs (lavapipe compiles each pipeline at its first
/// dispatch), then `runs` timed ones, each its own submission.
pub fn fit_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    base: &FitConfig,
    lobes: &[usize],
    runs: usize,
    warmup: usize,
    tick: Tick,
) -> Result<Vec<FitTiming>> {
    if runs == 0 {
        return Err(Error::param("runs", runs, "need at least one timed run"));
    }
    let mut out = Vec::new();
    for (i, &j) in lobes.iter().enumerate() {
        tick(&format!("J = {j} ({} of {})", i + 1, lobes.len()));
        // `SgFit::new` checks the settings.
        let config = FitConfig { lobes: j, ..*base };
        let mut fit = StandaloneFit::new(ctx, env, config)?;
        let mut times = Vec::new();
        let mut relative_error = f64::NAN;
        for run in 0..warmup + runs {
            let (result, ms) = fit.run(ctx)?;
            if run >= warmup {
                times.push(ms);
            }
            relative_error = result.relative_error;
        }
        out.push(FitTiming {
            lobes: j,
            ms: percentiles(&mut times),
            relative_error,
        });
    }
    Ok(out)
}

/// What a benchmark prints: its report (standard output) and warnings (standard error).
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// The report, one line each.
    pub lines: Vec<String>,
    /// Warnings, one line each.
    pub warnings: Vec<String>,
}

/// The image size of `--size` and a check of `--frames`, before anything is loaded.
pub fn size_and_frames(size: &str, frames: usize) -> Result<(u32, u32)> {
    frames_option(frames)?;
    parse_size(size, "--size")
}

/// Checks `--frames`: at least one timed frame.
pub(crate) fn frames_option(frames: usize) -> Result<()> {
    if frames == 0 {
        return Err(Error::usage(
            "invalid --frames 0: need at least one timed frame",
        ));
    }
    Ok(())
}

/// The map and the context a benchmark runs on, made by the caller once the options are
/// checked (the CLI loads the map and prints the device).
pub type Setup<'a> = &'a mut dyn FnMut() -> Result<(EnvMap, Arc<Context>)>;

/// Told what a benchmark is doing at each step (`"satin-charmeuse: frame 3 of 22"`), for a
/// progress display (the CLI's, on a terminal).
pub type Tick<'a> = &'a mut dyn FnMut(&str);

/// `bench effects`: [`effects_timings`] as a table, and what each cache saves.
pub fn effects(args: &BenchEffectsArgs, setup: Setup, tick: Tick) -> Result<Report> {
    let (width, height) = size_and_frames(&args.size, args.frames)?;
    let (env, ctx) = setup()?;
    let (env, ctx) = (&env, &ctx);
    let mut r = Report::default();
    r.lines.push(format!(
        "default scene (bundled map, linen-plain, sphere {width}x{height}, 10 lobes); median of \
         {} frames, ms",
        args.frames
    ));
    r.lines.push(format!(
        "{:<28} {:>10} {:>10} {:>8}",
        "effects", "shade", "table", "powers"
    ));
    r.lines.push(
        "(powers: the highest power of cos(phi_d / 2) the azimuthal table holds for them)"
            .to_string(),
    );
    let b = effects_timings(ctx, env, width, height, args.frames, &mut *tick)?;
    for row in &b.rows {
        r.lines.push(format!(
            "{:<28} {:>10.3} {:>10.3} {:>8}",
            row.effects, row.shade_ms, row.table_ms, row.table_powers
        ));
    }
    let all = &b.rows[0];
    r.lines.push("caches (all effects):".to_string());
    r.lines.push(format!(
        "  lobe cache hit saves the fit pass:       {:10.3} ms",
        b.fit_ms
    ));
    r.lines.push(format!(
        "  table reused across frames saves:        {:10.3} ms per frame",
        all.table_ms
    ));
    r.lines.push(format!(
        "  fabric edit: full frame {:.3} ms, only the shade pass re-runs ({:.3} ms)",
        b.full_frame_ms, all.shade_ms
    ));
    let (fw, fh) = parse_size(&args.full_model_size, "--full-model-size")?;
    let mut fabric = Fabric::preset(&args.full_model_fabric)?;
    fabric.tangent_samples = args.tangent_samples;
    fabric.validate()?;
    let paper = Scattering::satin_charmeuse();
    let settings = default_scene(fw, fh, ShadeConfig::default()).with_fabric(paper);
    tick("full model: the paper's satin for comparison");
    let mut renderer = Renderer::new(ctx, env, &settings)?;
    renderer.frame(&paper, FrameMode::Full)?;
    let mut paper_ms = Vec::new();
    for _ in 0..args.frames {
        let t = renderer.frame(&paper, FrameMode::ShadeOnly)?;
        paper_ms.extend(t.pass_ms.iter().filter(|p| p.0 == "shade").map(|p| p.1));
    }
    r.lines.push(format!(
        "full model: {} ({} tangent samples per curved thread), sphere {fw}x{fh}, shade ms:",
        args.full_model_fabric, fabric.tangent_samples
    ));
    r.lines.push(format!(
        "  {:<28} {:>10.3}",
        "the paper's satin (comparison)",
        percentiles(&mut paper_ms).1
    ));
    tick(&format!("full model: {} variants", args.full_model_fabric));
    for (variant, ms) in full_model_timings(ctx, env, fw, fh, args.frames, &fabric)? {
        r.lines.push(format!("  {variant:<28} {ms:>10.3}"));
    }
    Ok(r)
}

/// `bench fit`: [`fit_timings`] at each lobe count of `--lobes`.
pub fn fit(args: &BenchFitArgs, setup: Setup, tick: Tick) -> Result<Report> {
    if args.lobes.is_empty() {
        return Err(Error::usage(
            "invalid --lobes: give at least one lobe count",
        ));
    }
    let (env, ctx) = setup()?;
    let (env, ctx) = (&env, &ctx);
    let base = FitConfig::default();
    let mut r = Report::default();
    r.lines.push(format!(
        "map {}x{}, fit grid at most {}x{}, {} Adam steps, prefilter kappa {}; {} timed runs \
         after {} warm-up",
        env.width,
        env.height,
        base.grid_width,
        base.grid_width / 2,
        base.steps,
        base.prefilter,
        args.frames,
        args.warmup
    ));
    for t in fit_timings(ctx, env, &base, &args.lobes, args.frames, args.warmup, tick)? {
        r.lines.push(format!(
            "J = {:>2}: sg fit min {:.1} ms, median {:.1} ms, p95 {:.1} ms; relative error {:.2}%",
            t.lobes,
            t.ms.0,
            t.ms.1,
            t.ms.2,
            100.0 * t.relative_error
        ));
    }
    Ok(r)
}

/// The sweeps of `bench accuracy`: the maps and presets loaded, one sweep per image size with
/// its output directory.
#[derive(Clone, Debug)]
pub struct AccuracyPlan {
    /// The maps, named by their file stems.
    pub maps: Vec<(String, EnvMap)>,
    /// The fabrics, by name.
    pub presets: Vec<(String, Fabric)>,
    /// Each sweep's options and output directory (`--out`, or `--out/WxH` with several
    /// sizes).
    pub sweeps: Vec<(SweepOptions, PathBuf)>,
    /// Warnings about the maps (non-finite texels replaced), one line each.
    pub notes: Vec<String>,
}

/// The bundled maps (`assets/envmaps/*.exr`), the default map first, the others by name.
pub fn bundled_maps() -> Result<Vec<PathBuf>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps");
    let mut maps: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| Error::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "exr"))
        .collect();
    maps.sort();
    if let Some(i) = maps.iter().position(|p| p == Path::new(BUNDLED_ENV)) {
        let m = maps.remove(i);
        maps.insert(0, m);
    }
    Ok(maps)
}

/// Checks `bench accuracy`'s options, loads its maps and presets and creates `--out`:
/// `--quick` takes the first map and preset, 32 x 32 and a reference map 256 wide; `--race`
/// the race's knobs.
pub fn accuracy_plan(args: &BenchAccuracyArgs) -> Result<AccuracyPlan> {
    if args.frames < 10 {
        return Err(Error::usage(format!(
            "invalid --frames {}: the sweep times at least 10 frames per point",
            args.frames
        )));
    }
    let mut paths = if args.envs.is_empty() {
        bundled_maps()?
    } else {
        args.envs.clone()
    };
    let mut fabrics = if args.fabrics.is_empty() {
        vec!["linen-plain".to_string(), "satin-charmeuse".to_string()]
    } else {
        args.fabrics.clone()
    };
    if args.quick {
        paths.truncate(1);
        fabrics.truncate(1);
    }
    let sizes = if !args.size.is_empty() {
        args.size.clone()
    } else if args.quick {
        vec!["32x32".to_string()]
    } else {
        vec!["256x256".to_string(), "512x512".to_string()]
    };
    let sizes = sizes
        .iter()
        .map(|s| parse_size(s, "--size"))
        .collect::<Result<Vec<_>>>()?;
    if args.mc_frames == 0 {
        return Err(Error::usage(
            "invalid --mc-frames 0: need at least one estimate",
        ));
    }
    if let Some(w) = args.reference_width {
        if w < 2 {
            return Err(Error::usage(format!(
                "invalid --reference-width {w}: must be at least 2"
            )));
        }
    }
    let presets = fabrics
        .iter()
        .map(|f| {
            let fabric = if f.ends_with(".toml") {
                crate::fabric::file::load(Path::new(f))?
            } else {
                Fabric::preset(f)?
            };
            Ok((f.clone(), fabric))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut notes = Vec::new();
    let maps = paths
        .iter()
        .map(|p| {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string());
            Ok((name, load_env(Some(p), args.fix_nonfinite, &mut notes)?))
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let knobs = if args.quick {
        Knobs::quick()
    } else if args.race {
        Knobs::race()
    } else {
        Knobs::full()
    };
    let knobs = if args.knobs.is_empty() {
        knobs
    } else {
        knobs.only(&args.knobs)?
    };
    let sweeps = sizes
        .iter()
        .map(|&(width, height)| {
            let options = SweepOptions {
                width,
                height,
                frames: args.frames,
                warmup: args.warmup,
                reference_width: args.reference_width.or(args.quick.then_some(256)),
                knobs: knobs.clone(),
                seed: args.seed,
                error_pixels: (args.error_pixels > 0).then_some(args.error_pixels),
                monte_carlo_frames: args.mc_frames,
                split_errors: !args.race,
            };
            let out = if sizes.len() > 1 {
                args.out.join(format!("{width}x{height}"))
            } else {
                args.out.clone()
            };
            (options, out)
        })
        .collect();
    Ok(AccuracyPlan {
        maps,
        presets,
        sweeps,
        notes,
    })
}

/// Writes a sweep's files into `dir`: accuracy.csv, accuracy.json, summary.txt and the
/// plots; the report is the summary and the paths written.
pub fn write_accuracy(sweep: &Sweep, dir: &Path) -> Result<Report> {
    let csv = dir.join("accuracy.csv");
    let json = dir.join("accuracy.json");
    accuracy::write_csv(sweep, &csv)?;
    accuracy::write_json(sweep, &json)?;
    let plots = crate::plot::all(sweep, dir)?;
    let summary = accuracy::summary(sweep);
    let summary_path = dir.join("summary.txt");
    std::fs::write(&summary_path, &summary).map_err(|e| Error::io(&summary_path, e))?;
    let mut r = Report::default();
    r.lines.extend(summary.lines().map(str::to_string));
    r.lines.push(format!(
        "wrote {}, {}, {}",
        csv.display(),
        json.display(),
        summary_path.display()
    ));
    r.lines
        .extend(plots.iter().map(|p| format!("wrote {}", p.display())));
    Ok(r)
}
