//! The benchmarks behind `sgcloth bench frame`, `bench effects` and `bench fit` (GPU
//! timestamps, statistics over frames after warm-up); the CLI only prints what they return.
//! The accuracy sweep beside them is [`crate::accuracy`].

use std::sync::Arc;

use crate::config::{Camera, Effects, FitConfig, ShadeConfig, Shape, TableConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::gpu::Context;
use crate::passes::gbuffer::GBufferInput;
use crate::render::{FrameMode, LobeSource, RenderSettings, Renderer, StandaloneFit};

/// Minimum, median and 95th percentile, milliseconds.
pub type Spread = (f64, f64, f64);

/// The default scene of the benchmarks: the sphere in linen-plain, fitted lobes, default
/// shade and table settings, at `width` x `height`.
pub fn default_scene(width: u32, height: u32, shade: ShadeConfig) -> RenderSettings {
    RenderSettings {
        width,
        height,
        gbuffer: GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric: Fabric::linen_plain(),
        lobes: LobeSource::Fit(FitConfig::default()),
        shade,
        table: TableConfig::default(),
    }
}

/// What [`frame_timings`] measured.
#[derive(Clone, Debug)]
pub struct FrameBench {
    /// Each pass that ran, in order, with its GPU time.
    pub passes: Vec<(String, Spread)>,
    /// Sum of the passes per frame.
    pub frame_gpu: Spread,
    /// Host time from submit to fence per frame.
    pub wall: Spread,
    /// Pixels the object covers (coverage > 0).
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

fn need_frames(frames: usize) -> Result<()> {
    if frames == 0 {
        return Err(Error::param(
            "frames",
            frames,
            "need at least one timed frame",
        ));
    }
    Ok(())
}

/// Renders the default scene `frames` times in `mode` after a full first frame (which
/// compiles every pipeline) and `warmup` untimed ones; each timed frame edits the fabric's
/// k_d, so the shade pass never sees a constant input.
pub fn frame_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    width: u32,
    height: u32,
    mode: FrameMode,
    frames: usize,
    warmup: usize,
) -> Result<FrameBench> {
    need_frames(frames)?;
    let settings = default_scene(width, height, ShadeConfig::default());
    let fabric = settings.fabric;
    let mut renderer = Renderer::new(ctx, env, &settings)?;
    renderer.frame(&fabric, FrameMode::Full)?;
    for _ in 0..warmup {
        renderer.frame(&fabric, mode)?;
    }
    let mut per_pass: Vec<(String, Vec<f64>)> = Vec::new();
    let (mut frame_gpu, mut wall) = (Vec::new(), Vec::new());
    for k in 0..frames {
        let f = Fabric {
            kd: 0.3 + 0.01 * (k % 10) as f64,
            ..fabric
        };
        let t = renderer.frame(&f, mode)?;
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
) -> Result<EffectsBench> {
    need_frames(frames)?;
    let median = |v: &mut Vec<f64>| percentiles(v).1;
    let (mut rows, mut fit_ms, mut full_frame) = (Vec::new(), Vec::new(), Vec::new());
    for (i, combo) in EFFECT_COMBINATIONS.iter().enumerate() {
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
        let fabric = settings.fabric;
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
) -> Result<Vec<FitTiming>> {
    if runs == 0 {
        return Err(Error::param("runs", runs, "need at least one timed run"));
    }
    let mut out = Vec::new();
    for &j in lobes {
        let config = FitConfig { lobes: j, ..*base };
        config.validate()?;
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
