//! What accuracy costs: a sweep of every knob of the SG method against the brute-force
//! reference, beside the Monte Carlo baseline (`sgcloth bench accuracy`).
//!
//! For each environment map and fabric preset, one G-buffer (the built-in sphere) is
//! rendered by
//! - the reference pass over the map's texels (equation (1) exactly): the ground truth;
//! - the SG method at each setting, one knob varied at a time around the default setting
//!   (10 lobes, quadratic pieces on 2 intervals, 128 x 64 table, lambda_phi per node with
//!   the table read per part, default fit), plus a few combined settings (the paper's 4
//!   linear intervals among them); its lobes are also integrated by the reference pass
//!   (`sg-reference`), which splits the error into the fit's (SG-reference vs reference) and
//!   the closed form's (SG vs SG-reference);
//! - Monte Carlo at N directions per pixel with each [`Sampling`] strategy: importance
//!   sampling of the map, of the cloth model, and both by MIS.
//!
//! Every timed point is the median of at least ten frames after warm-up (GPU timestamps per
//! pass, host wall time beside them).

use std::collections::HashMap;
use std::sync::Arc;

use serde::Serialize;

use crate::config::{Camera, FitConfig, ShadeConfig, Shape, TableConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::frame::Pass;
use crate::gpu::Context;
use crate::passes::gbuffer::GBufferInput;
use crate::passes::monte_carlo::{MonteCarloChunk, Sampling};
use crate::passes::reference::ReferenceSource;
use crate::render::{gbuffer_texels, render, FrameMode, LobeSource, Method, Renderer};
use crate::render::{ObjectSettings, SceneSettings};
use crate::sg::Lobe;
use crate::subset;

mod knobs;
mod report;
pub use knobs::{Knobs, Setting};
pub use report::*;

/// Error of an image against a reference, over the pixels the reference covers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ErrorStats {
    /// `sqrt(sum |a - b|^2 / sum |b|^2)` over covered pixels and RGB channels.
    pub relative_rmse: f64,
    /// Mean over covered pixels of `|a - b| / max(|b|, 0.01 mean |b|)` (RGB vector norms;
    /// the floor keeps near-black pixels from dominating).
    pub mean_relative: f64,
    /// The same per-pixel relative error at its 99th percentile: the worst 1% of pixels
    /// exceed it.
    pub worst_1pct: f64,
}

/// Compares `test` with `reference` (RGBA, A > 0 where covered): the metrics of
/// [`crate::compare::stats`] with its default floor (1% of the mean reference norm). A NaN or
/// infinite covered pixel makes every metric NaN, so that a broken render cannot look good.
pub fn compare(test: &[[f32; 4]], reference: &[[f32; 4]]) -> ErrorStats {
    let s = crate::compare::stats(test, reference, crate::compare::Options::default().floor);
    if s.covered_nonfinite > 0 {
        return ErrorStats {
            relative_rmse: f64::NAN,
            mean_relative: f64::NAN,
            worst_1pct: f64::NAN,
        };
    }
    ErrorStats {
        relative_rmse: s.rel_rmse,
        mean_relative: s.mean_rel,
        worst_1pct: s.p99,
    }
}

/// How the sweep runs.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Image size (the built-in sphere fills about 60% of it).
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// Timed frames per point (at least 10).
    pub frames: usize,
    /// Untimed frames before them.
    pub warmup: usize,
    /// Box-average the map to this width for the reference, SG-reference and Monte Carlo
    /// (None: every texel of the map, equation (1) exactly).
    pub reference_width: Option<u32>,
    /// The knobs' values.
    pub knobs: Knobs,
    /// Seed of the Monte Carlo streams.
    pub seed: u32,
    /// Take every error on this many covered pixels, a fixed random subset
    /// ([`crate::subset`]); None: every covered pixel. The reference integrates the map
    /// only there; SG and Monte Carlo frames are rendered and timed whole.
    pub error_pixels: Option<usize>,
    /// Monte Carlo estimates per (strategy, sample count); the error is their mean, the time
    /// their median.
    pub monte_carlo_frames: usize,
    /// Also integrate each distinct fit's lobes by the reference pass (the SG reference),
    /// which splits the error into the fit's and the closed form's.
    pub split_errors: bool,
}

/// Seed of the error pixels: the same subset for every method, setting and run.
pub const ERROR_PIXEL_SEED: u64 = 0x5347_636c_6f74_6821;

/// Medians of the timed frames of one point.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timing {
    /// GPU milliseconds of each pass (median over the frames).
    pub pass_ms: Vec<(String, f64)>,
    /// GPU milliseconds of the whole frame (median of the per-frame sums).
    pub frame_ms: f64,
    /// Host milliseconds from submit to fence (median).
    pub wall_ms: f64,
    /// Frames timed.
    pub frames: usize,
}

impl Timing {
    /// GPU milliseconds of a frame that reuses the fit and the table (what every frame after
    /// the first costs while the map and table size stay): the sum of the other passes'
    /// medians (not the frame's median less theirs: the fit's spread alone exceeds a small
    /// image's shade pass).
    pub fn cached_frame_ms(&self) -> f64 {
        self.pass_ms
            .iter()
            .filter(|(n, _)| n != "sg fit" && n != "azimuthal table")
            .map(|(_, ms)| ms)
            .sum()
    }
}

/// One point of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    /// Environment map name.
    pub map: String,
    /// Fabric preset.
    pub preset: String,
    /// `sg` or `monte-carlo`.
    pub method: String,
    /// The knob this point varies (`default`, `lobes`, ..., `samples` for Monte Carlo).
    pub knob: String,
    /// Its value.
    pub value: String,
    /// The SG setting (None for Monte Carlo).
    pub setting: Option<Setting>,
    /// Monte Carlo samples per pixel.
    pub samples: Option<u32>,
    /// The Monte Carlo strategy (None for SG).
    pub sampling: Option<Sampling>,
    /// Times.
    pub timing: Timing,
    /// Error against the reference.
    pub error: ErrorStats,
    /// Error of the fit: SG-reference against the reference (SG only).
    pub fit_error: Option<ErrorStats>,
    /// Error of the closed-form integration: SG against SG-reference (SG only).
    pub integration_error: Option<ErrorStats>,
}

/// The ground truth of one (map, preset) case.
#[derive(Clone, Debug, Serialize)]
pub struct CaseReference {
    /// Environment map name.
    pub map: String,
    /// Fabric preset.
    pub preset: String,
    /// Map size integrated.
    pub map_size: (u32, u32),
    /// Covered pixels of the image.
    pub covered_pixels: usize,
    /// Pixels the errors are taken on (and the reference integrates).
    pub error_pixels: usize,
    /// GPU milliseconds of the reference pass.
    pub reference_ms: f64,
    /// GPU nanoseconds per error pixel and texel.
    pub ns_per_pixel_texel: f64,
}

/// Everything the sweep measured.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    /// Device and driver.
    pub device: String,
    /// Image size.
    pub size: (u32, u32),
    /// Timed frames per point.
    pub frames: usize,
    /// The cases' references.
    pub references: Vec<CaseReference>,
    /// The points.
    pub points: Vec<Point>,
}

/// An SG setting's timing, image and lobes.
type Measured = (Timing, Vec<[f32; 4]>, Vec<Lobe>);

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Medians of per-frame pass times.
fn timing(frames: &[(Vec<(String, f64)>, f64)]) -> Timing {
    let mut names: Vec<String> = Vec::new();
    for (p, _) in frames {
        for (n, _) in p {
            if !names.contains(n) {
                names.push(n.clone());
            }
        }
    }
    let pass_ms = names
        .iter()
        .map(|n| {
            let mut v: Vec<f64> = frames
                .iter()
                .filter_map(|(p, _)| p.iter().find(|x| &x.0 == n).map(|x| x.1))
                .collect();
            (n.clone(), median(&mut v))
        })
        .collect();
    let mut sums: Vec<f64> = frames
        .iter()
        .map(|(p, _)| p.iter().map(|x| x.1).sum())
        .collect();
    let mut wall: Vec<f64> = frames.iter().map(|(_, w)| *w).collect();
    Timing {
        pass_ms,
        frame_ms: median(&mut sums),
        wall_ms: median(&mut wall),
        frames: frames.len(),
    }
}

/// Runs the sweep over `maps` x `presets`; `progress(done, total, what)` after each step.
pub fn run(
    ctx: &Arc<Context>,
    maps: &[(String, EnvMap)],
    presets: &[(String, Fabric)],
    options: &SweepOptions,
    mut progress: impl FnMut(usize, usize, &str),
) -> Result<Sweep> {
    if options.frames < 10 {
        return Err(Error::param(
            "frames",
            options.frames,
            "the sweep times at least 10 frames per point",
        ));
    }
    let (w, h) = (options.width, options.height);
    let points = options.knobs.points();
    let fits: Vec<(usize, u32, u32)> = {
        let mut f: Vec<_> = points.iter().map(|p| p.2.fit_key()).collect();
        f.sort();
        f.dedup();
        f
    };
    // Steps: per case, the reference, each distinct setting, each distinct fit's
    // SG-reference, each (strategy, sample count).
    let mut distinct: Vec<String> = points.iter().map(|p| p.2.key()).collect();
    distinct.sort();
    distinct.dedup();
    let per_case = 1
        + distinct.len()
        + if options.split_errors { fits.len() } else { 0 }
        + options.knobs.samples.len() * options.knobs.sampling.len();
    let total = per_case * maps.len() * presets.len();
    let mut done = 0usize;
    let camera = Camera::default_for(Shape::Sphere);
    let mut out_points = Vec::new();
    let mut references = Vec::new();
    for (map_name, env) in maps {
        let integrated = match options.reference_width {
            Some(rw) if rw < env.width => env.downsample(rw),
            _ => env.clone(),
        };
        for (preset_name, fabric) in presets {
            let base = SceneSettings::single(
                w,
                h,
                GBufferInput::Shape(Shape::Sphere, camera),
                fabric.clone(),
                LobeSource::Fit(FitConfig::default()),
                ShadeConfig::default(),
            );
            let case = format!("{map_name} / {preset_name}");
            progress(done, total, &format!("{case}: reference"));
            // The error pixels and the reference there.
            // One G-buffer per case: its texels pick the error pixels, and Monte Carlo reads it.
            let texels = gbuffer_texels(ctx, &base)?;
            let covered = texels.iter().filter(|t| subset::is_covered(t)).count();
            let pixels = subset::covered_subset(
                &texels,
                options.error_pixels.unwrap_or(usize::MAX),
                ERROR_PIXEL_SEED,
            );
            let on_subset = subset::subset_settings(&base, &texels, &pixels);
            let errors_of = |image: &[[f32; 4]]| subset::pick(image, &pixels);
            let mut reference = render(
                ctx,
                &integrated,
                &on_subset
                    .clone()
                    .with_method(Method::Reference(ReferenceSource::Map)),
            )?;
            reference.rgba.truncate(pixels.len());
            done += 1;
            let ref_ms = reference
                .pass_ms
                .iter()
                .find(|p| p.0 == "reference")
                .map(|p| p.1)
                .unwrap_or(0.0);
            let map_texels = integrated.width as f64 * integrated.height as f64;
            references.push(CaseReference {
                map: map_name.clone(),
                preset: preset_name.clone(),
                map_size: (integrated.width, integrated.height),
                covered_pixels: covered,
                error_pixels: pixels.len(),
                reference_ms: ref_ms,
                ns_per_pixel_texel: ref_ms * 1e6 / (pixels.len().max(1) as f64 * map_texels),
            });
            // SG points, each distinct setting timed once.
            let mut measured: HashMap<String, Measured> = HashMap::new();
            let mut sg_refs: HashMap<(usize, u32, u32), Vec<[f32; 4]>> = HashMap::new();
            for (knob, value, setting) in &points {
                let key = setting.key();
                if !measured.contains_key(&key) {
                    progress(done, total, &format!("{case}: sg {knob} = {value}"));
                    let shade = ShadeConfig {
                        intervals: setting.intervals,
                        pieces: setting.pieces,
                        lambda_phi: setting.lambda_phi,
                        visibility_points: setting.visibility_points,
                        ..ShadeConfig::default()
                    };
                    let sg_fabric = setting.fabric(fabric);
                    let settings = SceneSettings {
                        objects: vec![ObjectSettings {
                            shade,
                            fabric: sg_fabric.clone(),
                            ..base.objects[0].clone()
                        }],
                        // The map's sources as spot lights where the fabric masks, as
                        // `render` takes them (docs/method.md §5.1).
                        lobes: LobeSource::Fit(FitConfig {
                            sources: crate::sources::auto_rule(std::slice::from_ref(&sg_fabric)),
                            hemisphere: crate::sources::auto_hemisphere(std::slice::from_ref(
                                &sg_fabric,
                            )),
                            ..setting.fit_config()
                        }),
                        table: TableConfig {
                            lambda_samples: setting.table_width,
                            u_samples: setting.table_height,
                            ..TableConfig::default()
                        },
                        ..base.clone()
                    };
                    let mut renderer = Renderer::new(ctx, env, &settings)?;
                    for _ in 0..=options.warmup {
                        renderer.frame(&sg_fabric, FrameMode::Full)?;
                    }
                    let mut frames = Vec::with_capacity(options.frames);
                    for _ in 0..options.frames {
                        let t = renderer.frame(&sg_fabric, FrameMode::Full)?;
                        frames.push((t.pass_ms, t.wall_s * 1e3));
                    }
                    let (lobes, _) = renderer.lobes()?;
                    let image = errors_of(&renderer.image()?);
                    measured.insert(key.clone(), (timing(&frames), image, lobes));
                    done += 1;
                }
                let fit_key = setting.fit_key();
                if !options.split_errors {
                    // No SG reference.
                } else if let std::collections::hash_map::Entry::Vacant(slot) =
                    sg_refs.entry(fit_key)
                {
                    progress(
                        done,
                        total,
                        &format!("{case}: sg-reference J = {}", setting.lobes),
                    );
                    let lobes = measured[&key].2.clone();
                    let settings = on_subset
                        .clone()
                        .with_lobes(LobeSource::Given(lobes))
                        .with_method(Method::Reference(ReferenceSource::Lobes));
                    let mut r = render(ctx, &integrated, &settings)?;
                    r.rgba.truncate(pixels.len());
                    slot.insert(r.rgba);
                    done += 1;
                }
                let (timing, image, _) = &measured[&key];
                let sg_ref = sg_refs.get(&fit_key);
                out_points.push(Point {
                    map: map_name.clone(),
                    preset: preset_name.clone(),
                    method: "sg".into(),
                    knob: knob.clone(),
                    value: value.clone(),
                    setting: Some(*setting),
                    samples: None,
                    sampling: None,
                    timing: timing.clone(),
                    error: compare(image, &reference.rgba),
                    fit_error: sg_ref.map(|r| compare(r, &reference.rgba)),
                    integration_error: sg_ref.map(|r| compare(image, r)),
                });
            }
            // Monte Carlo on the same G-buffer: a fresh random stream per frame; the error is
            // the mean over the timed frames (each frame is one estimate).
            let monte_carlo = |sampling, samples, seed| Method::MonteCarlo {
                sampling,
                samples,
                seed,
            };
            let mut mc = Renderer::new(
                ctx,
                &integrated,
                &base.clone().with_method(monte_carlo(Sampling::Mis, 1, 0)),
            )?;
            for &sampling in &options.knobs.sampling {
                for &n in &options.knobs.samples {
                    progress(
                        done,
                        total,
                        &format!("{case}: monte carlo {sampling} N = {n}"),
                    );
                    let mut stream = options.seed.wrapping_mul(7919);
                    for _ in 0..options.warmup {
                        mc.set_method(monte_carlo(sampling, n, stream))?;
                        mc.frame(fabric, FrameMode::ShadeOnly)?;
                        stream = stream.wrapping_add(1);
                    }
                    let mc_frames = options.monte_carlo_frames.max(1);
                    let mut frames = Vec::with_capacity(mc_frames);
                    let mut errors = Vec::with_capacity(mc_frames);
                    for _ in 0..mc_frames {
                        mc.set_method(monte_carlo(sampling, n, stream))?;
                        let mut t = mc.frame(fabric, FrameMode::ShadeOnly)?;
                        stream = stream.wrapping_add(1);
                        // The G-buffer of the renderer's first frame is not Monte Carlo's.
                        t.pass_ms.retain(|p| p.0 == MonteCarloChunk::NAME);
                        frames.push((t.pass_ms, t.wall_s * 1e3));
                        errors.push(compare(&errors_of(&mc.image()?), &reference.rgba));
                    }
                    let k = errors.len() as f64;
                    let error = ErrorStats {
                        relative_rmse: errors.iter().map(|e| e.relative_rmse).sum::<f64>() / k,
                        mean_relative: errors.iter().map(|e| e.mean_relative).sum::<f64>() / k,
                        worst_1pct: errors.iter().map(|e| e.worst_1pct).sum::<f64>() / k,
                    };
                    out_points.push(Point {
                        map: map_name.clone(),
                        preset: preset_name.clone(),
                        method: "monte-carlo".into(),
                        knob: "samples".into(),
                        value: n.to_string(),
                        setting: None,
                        samples: Some(n),
                        sampling: Some(sampling),
                        timing: timing(&frames),
                        error,
                        fit_error: None,
                        integration_error: None,
                    });
                    done += 1;
                }
            }
        }
    }
    progress(total, total, "done");
    Ok(Sweep {
        device: ctx.describe(),
        size: (w, h),
        frames: options.frames,
        references,
        points: out_points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(v: f32) -> [f32; 4] {
        [v, v, v, 1.0]
    }

    #[test]
    fn identical_images_have_zero_error() {
        let a = vec![px(1.0), px(2.0), [0.0, 0.0, 0.0, 0.0]];
        assert_eq!(compare(&a, &a), ErrorStats::default());
    }

    #[test]
    fn uniform_scale_gives_its_relative_error() {
        let r: Vec<[f32; 4]> = (1..=200).map(|k| px(k as f32)).collect();
        let t: Vec<[f32; 4]> = r
            .iter()
            .map(|p| [p[0] * 1.1, p[1] * 1.1, p[2] * 1.1, 1.0])
            .collect();
        let e = compare(&t, &r);
        // The images are f32: 1.1 x k rounds at ~6e-8 relative per value.
        assert!((e.relative_rmse - 0.1).abs() < 1e-5, "{e:?}");
        assert!((e.mean_relative - 0.1).abs() < 1e-5, "{e:?}");
        assert!((e.worst_1pct - 0.1).abs() < 1e-5, "{e:?}");
    }

    #[test]
    fn background_is_ignored_and_worst_percentile_sees_outliers() {
        let mut r: Vec<[f32; 4]> = (0..100).map(|_| px(1.0)).collect();
        let mut t = r.clone();
        for p in t.iter_mut().take(2) {
            *p = px(3.0); // 2% of pixels off by 200%
        }
        r.push([5.0, 5.0, 5.0, 0.0]);
        t.push([0.0, 0.0, 0.0, 0.0]);
        let e = compare(&t, &r);
        assert!((e.worst_1pct - 2.0).abs() < 1e-9, "{e:?}");
        assert!((e.mean_relative - 0.04).abs() < 1e-9, "{e:?}");
    }

    fn point(ms: f64, err: f64, method: &str) -> Point {
        Point {
            map: "m".into(),
            preset: "p".into(),
            method: method.into(),
            knob: "k".into(),
            value: "v".into(),
            setting: None,
            samples: None,
            sampling: Some(Sampling::Mis),
            timing: Timing {
                frame_ms: ms,
                ..Timing::default()
            },
            error: ErrorStats {
                relative_rmse: err,
                ..ErrorStats::default()
            },
            fit_error: None,
            integration_error: None,
        }
    }

    #[test]
    fn line_fit_recovers_a_line() {
        let pts: Vec<(f64, f64)> = (1..6).map(|x| (x as f64, 3.0 + 2.0 * x as f64)).collect();
        let (slope, intercept, r2) = line_fit(&pts);
        assert!((slope - 2.0).abs() < 1e-12 && (intercept - 3.0).abs() < 1e-12);
        assert!((r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn only_varies_the_named_knobs() {
        let names = vec!["visibility_points".to_string(), "lobes".to_string()];
        let points = Knobs::full().only(&names).expect("known knobs").points();
        let knobs: std::collections::BTreeSet<&str> = points.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(
            knobs.into_iter().collect::<Vec<_>>(),
            ["default", "lobes", "visibility_points"]
        );
        assert!(points
            .iter()
            .any(|p| p.0 == "visibility_points" && p.2.visibility_points == 8));
        let e = Knobs::full()
            .only(&["tangents".to_string()])
            .expect_err("unknown knob refused")
            .to_string();
        assert!(
            e.contains("tangents") && e.contains("visibility_points"),
            "{e}"
        );
    }

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let pts = [
            point(1.0, 0.5, "sg"),
            point(2.0, 0.6, "sg"),
            point(3.0, 0.1, "sg"),
            point(4.0, 0.2, "sg"),
        ];
        let refs: Vec<&Point> = pts.iter().collect();
        assert_eq!(pareto_front(&refs), vec![0, 2]);
    }

    #[test]
    fn monte_carlo_error_at_a_time_interpolates_and_extrapolates() {
        let pts = [
            point(1.0, 0.4, "monte-carlo"),
            point(4.0, 0.2, "monte-carlo"),
            point(16.0, 0.1, "monte-carlo"),
        ];
        let refs: Vec<&Point> = pts.iter().collect();
        let (e, x) = monte_carlo_error_at(&refs, Sampling::Mis, 4.0).unwrap();
        assert!((e - 0.2).abs() < 1e-12 && !x, "{e}");
        let (e, x) = monte_carlo_error_at(&refs, Sampling::Mis, 8.0).unwrap();
        assert!((e - 0.2 / 2f64.sqrt()).abs() < 1e-9 && !x, "{e}");
        // Beyond the points, along time^-1/2, flagged.
        let (e, x) = monte_carlo_error_at(&refs, Sampling::Mis, 64.0).unwrap();
        assert!((e - 0.05).abs() < 1e-12 && x, "{e}");
        let (e, x) = monte_carlo_error_at(&refs, Sampling::Mis, 0.25).unwrap();
        assert!((e - 0.8).abs() < 1e-12 && x, "{e}");
        assert_eq!(monte_carlo_error_at(&refs, Sampling::Map, 4.0), None);
        assert_eq!(monte_carlo_error_at(&refs, Sampling::Mis, 0.0), None);
    }

    #[test]
    fn race_takes_the_default_setting_and_the_pareto_point_furthest_ahead() {
        let sg = |knob: &str, ms: f64, err: f64| {
            let mut p = point(ms + 100.0, err, "sg");
            // A fit that costs far more than the rest: the cached frame is the shade pass.
            p.timing.pass_ms = vec![("sg fit".into(), 100.0), ("shade".into(), ms)];
            p.knob = knob.into();
            p.sampling = None;
            p
        };
        // Monte Carlo (MIS): error 0.4 at 1 ms falling as 1/sqrt(t).
        let mc: Vec<Point> = [1.0, 4.0, 16.0, 64.0]
            .iter()
            .map(|&t| point(t, 0.4 / f64::sqrt(t), "monte-carlo"))
            .collect();
        let pts = [
            sg("default", 2.0, 0.1), // MC needs 16 ms: 8x
            sg("lobes", 1.0, 0.2),   // 4 ms: 4x
            sg("lobes", 4.0, 0.05),  // 64 ms: 16x, on the front
            sg("lobes", 8.0, 0.08),  // dominated
        ];
        let mut refs: Vec<&Point> = pts.iter().collect();
        refs.extend(mc.iter());
        let rows = race(&refs);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].label, "default");
        assert!((rows[0].ratio(Sampling::Mis).unwrap() - 8.0).abs() < 1e-9);
        assert_eq!(rows[1].label, "best");
        assert!((rows[1].cached_ms - 4.0).abs() < 1e-12);
        assert!((rows[1].ratio(Sampling::Mis).unwrap() - 16.0).abs() < 1e-9);
        // Equal time: Monte Carlo's error in the default frame's 2 ms.
        let (_, _, at) = rows[0].monte_carlo[0];
        let (e, extrapolated) = at.unwrap();
        assert!((e - 0.4 / 2f64.sqrt()).abs() < 1e-9 && !extrapolated, "{e}");
        // Strategies without points are left out.
        assert_eq!(rows[0].monte_carlo.len(), 1);
    }

    #[test]
    fn monte_carlo_time_interpolates_and_extrapolates() {
        let pts = [
            point(1.0, 0.4, "monte-carlo"),
            point(4.0, 0.2, "monte-carlo"),
            point(16.0, 0.1, "monte-carlo"),
        ];
        let mut other = point(1.0, 0.01, "monte-carlo");
        other.sampling = Some(Sampling::Map);
        let mut refs: Vec<&Point> = pts.iter().collect();
        refs.push(&other);
        let (t, extrapolated) = monte_carlo_time_to(&refs, Sampling::Mis, 0.2).unwrap();
        assert!((t - 4.0).abs() < 1e-9 && !extrapolated);
        let (t, _) = monte_carlo_time_to(&refs, Sampling::Mis, 0.2 / 2f64.sqrt()).unwrap();
        assert!((t - 8.0).abs() < 1e-6, "{t}");
        let (t, extrapolated) = monte_carlo_time_to(&refs, Sampling::Mis, 0.05).unwrap();
        assert!((t - 64.0).abs() < 1e-6 && extrapolated, "{t}");
        // Each strategy alone: the map's one point already beats the target.
        let (t, extrapolated) = monte_carlo_time_to(&refs, Sampling::Map, 0.05).unwrap();
        assert!((t - 1.0).abs() < 1e-9 && !extrapolated, "{t}");
        assert_eq!(monte_carlo_time_to(&refs, Sampling::Bsdf, 0.05), None);
    }
}
