//! The full Sadeghi model (docs/method.md §6.1) in the GPU reference pass against its f64
//! ground truth, `reference::full::brute_force_env_full`: the same sum over the same texels,
//! so every pixel and channel must agree to 1e-4 relative, the relative difference
//! `|gpu - f64| / max(|f64|, 1e-6 * m)` with `m` the largest f64 value of the case (values
//! below a millionth of the case's brightest are compared in absolute terms: where masking
//! or Q make a pixel 0, both are 0). Every case also checks that the GPU output is finite
//! and non-negative with coverage 1. Tolerances set on llvmpipe (LLVM 15.0.6, 256 bits),
//! Mesa 22.3.6 (lavapipe); measured values are printed.
//!
//! Few tangent samples (8 per curve) and a 32x16 map with a sun keep the cases fast; one
//! case runs 128 samples per curve, where the pass's chunks must shrink for lavapipe's loop
//! limit. The Monte Carlo pass's full model (docs/method.md §6.2) is checked for bias with
//! each strategy against the same ground truth.

use crate::common;

use common::{random_unit, unit};

use rand::SeedableRng;

use sgcloth::envmap::EnvMap;
use sgcloth::fabric::{Fabric, OffsetCurve, PRESET_NAMES};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::reference::full::{brute_force_env_full, FullFrames};
use sgcloth::reference::integrate::EnvDirections;
use sgcloth::render::{FrameMode, LobeSource, Method, Renderer, SceneSettings};

/// Tolerance of every comparison (fp32 against f64, Kahan-compensated sums).
const TOLERANCE: f64 = 1e-4;

/// A shaded point: G-buffer tangent, normal and view, f32-exact so that the GPU and the f64
/// reference see the same vectors.
pub type Point = ([f64; 3], [f64; 3], [f64; 3]);

fn f32_exact(v: [f64; 3]) -> [f64; 3] {
    v.map(|x| x as f32 as f64)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Random points; the view is turned into the upper hemisphere of the normal for all but
/// every fourth point (masking renders a view below the surface 0).
pub fn points(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let t = random_unit(&mut rng);
            let normal = random_unit(&mut rng);
            let mut v = random_unit(&mut rng);
            if k % 4 != 0 && dot(v, normal) < 0.0 {
                v = v.map(|x| -x);
            }
            (f32_exact(t), f32_exact(normal), f32_exact(v))
        })
        .collect()
}

pub fn texels(points: &[Point]) -> Vec<GpuGBufferTexel> {
    points
        .iter()
        .map(|(t, n, v)| GpuGBufferTexel {
            normal_coverage: [n[0] as f32, n[1] as f32, n[2] as f32, 1.0],
            tangent: [t[0] as f32, t[1] as f32, t[2] as f32, 0.0],
            view: [v[0] as f32, v[1] as f32, v[2] as f32, 0.0],
            albedo: [0.0; 4],
        })
        .collect()
}

/// A `w` x `w/2` map: a sky brighter toward +Y, dimmer below the horizon, and a sun of 2x2
/// texels, 200 times the sky (a concentrated light, as the bundled maps have).
fn sun_map(w: u32) -> EnvMap {
    let h = w / 2;
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let sky = 0.2 + 0.8 * d[1].max(0.0);
            env.texels[(j * w + i) as usize] = [sky as f32, (0.9 * sky) as f32, 0.7];
        }
    }
    let (si, sj) = (w / 5, h / 4);
    for (i, j) in [(si, sj), (si + 1, sj), (si, sj + 1), (si + 1, sj + 1)] {
        env.texels[(j * w + i) as usize] = [200.0, 180.0, 150.0];
    }
    env
}

/// The reference pass's image of `points` in each of `fabrics`, in order, from one renderer
/// (the full model's pipeline is built once).
fn gpu_images(env: &EnvMap, pts: &[Point], fabrics: &[Fabric]) -> Vec<Vec<[f32; 4]>> {
    let settings = SceneSettings {
        table: Default::default(),
        ..SceneSettings::single(
            pts.len() as u32,
            1,
            GBufferInput::Texels(texels(pts)),
            fabrics[0].clone(),
            LobeSource::Given(Vec::new()),
            Default::default(),
        )
    }
    .with_method(Method::Reference(ReferenceSource::Map));
    common::with_gpu(|ctx| {
        let mut renderer = Renderer::new(ctx, env, &settings).expect("renderer");
        fabrics
            .iter()
            .map(|f| {
                renderer
                    .frame(f, FrameMode::Full)
                    .expect("full-model frame");
                renderer.image().expect("image")
            })
            .collect()
    })
}

/// The worst relative difference of `gpu` from the f64 brute force over `pts` (as the module
/// doc states), after checking that every GPU pixel is finite, non-negative and covered.
/// Points where the f64 model has no frame (a degenerate normal) are only checked so.
fn worst_difference(
    name: &str,
    env: &EnvMap,
    fabric: &Fabric,
    gpu: &[[f32; 4]],
    pts: &[Point],
) -> f64 {
    let dirs = EnvDirections::new(env.width, env.height);
    let wants: Vec<Option<[f64; 3]>> = pts
        .iter()
        .map(|(t, n, v)| {
            FullFrames::new(fabric, *t, *n)
                .map(|frames| brute_force_env_full(&dirs, env, &frames, *v).total())
        })
        .collect();
    let brightest = wants
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let floor = (1e-6 * brightest).max(1e-300);
    let mut worst = 0.0f64;
    for (i, want) in wants.iter().enumerate() {
        let got = gpu[i];
        assert!(
            got[..3].iter().all(|x| x.is_finite() && *x >= 0.0),
            "{name}: pixel {i} = {got:?} at {:?}",
            pts[i]
        );
        assert_eq!(got[3], 1.0, "{name}: coverage of pixel {i}");
        let Some(want) = want else { continue };
        for c in 0..3 {
            let e = (got[c] as f64 - want[c]).abs() / want[c].abs().max(floor);
            if e > worst {
                worst = e;
            }
            assert!(
                e <= TOLERANCE,
                "{name}: pixel {i} channel {c}: GPU {} vs f64 {} (relative {e:.2e}) at {:?}",
                got[c],
                want[c],
                pts[i]
            );
        }
    }
    println!("{name}: full model, GPU reference vs f64 brute force, worst relative {worst:.2e}");
    worst
}

/// Runs every case of `cases` (name, fabric) at `pts` on one renderer and checks each.
fn check_cases(env: &EnvMap, pts: &[Point], cases: &[(String, Fabric)]) {
    let fabrics: Vec<Fabric> = cases.iter().map(|c| c.1.clone()).collect();
    let images = gpu_images(env, pts, &fabrics);
    for ((name, fabric), image) in cases.iter().zip(&images) {
        worst_difference(name, env, fabric, image, pts);
    }
}

pub fn sadeghi(name: &str, tangent_samples: u32) -> Fabric {
    let mut f = Fabric::preset(name).expect("preset");
    f.tangent_samples = tangent_samples;
    f
}

#[test]
fn full_model_reference_matches_f64_for_every_sadeghi_preset() {
    let env = sun_map(32);
    let pts = points(24, 5);
    let cases: Vec<(String, Fabric)> = PRESET_NAMES
        .iter()
        .filter(|n| n.starts_with("sadeghi-"))
        .map(|n| (n.to_string(), sadeghi(n, 8)))
        .collect();
    assert_eq!(cases.len(), 6);
    for (name, f) in &cases {
        assert!(f.as_single().is_none(), "{name} runs the full model");
    }
    check_cases(&env, &pts, &cases);
}

/// The points of the stability cases: axis-aligned frames (exact in fp32) with grazing views
/// n . v = 1e-4 .. 1e-2, the view's tangential part along t1, t2 and between them; a tangent
/// at 30 degrees with views just above the surface; views along the thread and the normal;
/// views where Q is 0 or small for [`edge_fabrics`]' "Q at and near 0"; random points.
pub fn edge_points() -> Vec<Point> {
    let (t, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let mut pts: Vec<Point> = Vec::new();
    for grazing in [1e-4, 1e-3, 1e-2] {
        for dir in [[1.0, 0.0], [0.0, 1.0], [-0.6, 0.8], [0.8, -0.6]] {
            let s = (1.0f64 - grazing * grazing).sqrt();
            pts.push((t, n, f32_exact([s * dir[0], s * dir[1], grazing])));
        }
    }
    // A tangent in the surface plane at 30 degrees, views just above it.
    let t30 = f32_exact([0.75f64.sqrt(), 0.5, 0.0]);
    for v in [[0.3, -0.95, 1e-3], [-0.99, 0.1, 1e-2]] {
        pts.push((t30, n, f32_exact(unit(v))));
    }
    // Views along the thread and the normal.
    pts.push((t, n, [1.0, 0.0, 0.0]));
    pts.push((t, n, [0.0, 0.0, 1.0]));
    pts.extend(points(8, 17));
    // Views for Q near 0: w_o . t1 and w_o . t2 at -0.3 (Q = 0), 1e-3 and 1e-2 (Q small).
    for a in [-0.3, 1e-3, 1e-2] {
        pts.push((t, n, f32_exact(unit([a, a, 0.5]))));
    }
    pts
}

/// The fabrics at the edges of the model's domain, `tangent_samples` per curve: grazing
/// views with masking (velvet, satin), threads of coverage 0 and 1, offsets of ±90 degrees,
/// a jump in a curve (a segment of length 0), Q at and near 0, each switch alone.
pub fn edge_fabrics(tangent_samples: u32) -> Vec<(String, Fabric)> {
    let linen = sadeghi("sadeghi-linen-plain", tangent_samples);
    let with = |f: &Fabric, edit: &dyn Fn(&mut Fabric)| {
        let mut f = f.clone();
        edit(&mut f);
        f
    };
    let curve = |offsets: &[f64], lengths: &[f64]| {
        OffsetCurve::from_degrees(offsets, lengths).expect("curve")
    };
    vec![
        (
            "velvet, grazing".into(),
            sadeghi("sadeghi-velvet", tangent_samples),
        ),
        (
            "satin charmeuse, grazing".into(),
            sadeghi("sadeghi-satin-charmeuse", tangent_samples),
        ),
        (
            "coverage 0 and 1".into(),
            with(&linen, &|f| {
                f.threads[0].coverage = 0.0;
                f.threads[1].coverage = 1.0;
            }),
        ),
        (
            "coverage 1 and 0".into(),
            with(&linen, &|f| {
                f.threads[0].coverage = 1.0;
                f.threads[1].coverage = 0.0;
            }),
        ),
        (
            GAPS_ONLY.into(),
            with(&linen, &|f| {
                f.threads[0].coverage = 0.0;
                f.threads[1].coverage = 0.0;
            }),
        ),
        (
            "offsets -90 .. 90 and constant 90".into(),
            with(&linen, &|f| {
                f.threads[0].curve = curve(&[-90.0, 90.0], &[1.0]);
                f.threads[1].curve = curve(&[90.0, 90.0], &[1.0]);
            }),
        ),
        (
            "a jump (segment of length 0)".into(),
            with(&linen, &|f| {
                f.threads[0].curve = curve(&[-30.0, -30.0, 40.0, 40.0], &[1.0, 0.0, 1.0]);
                f.threads[1].curve = curve(&[0.0, 60.0, -60.0], &[1.0, 0.0]);
            }),
        ),
        (
            // Both threads stand at -90 degrees (t' = -n, n' = u) and cover everything: Q is
            // sum w P(psi), and P_o = 0 for a view with w_o . u <= 0, so Q = 0 there, and
            // near 0 for views just past it.
            "Q at and near 0".into(),
            with(&linen, &|f| {
                f.threads[0].coverage = 0.5;
                f.threads[1].coverage = 0.5;
                f.threads[0].curve = curve(&[-90.0, -90.0], &[1.0]);
                f.threads[1].curve = curve(&[-90.0, -90.0], &[1.0]);
            }),
        ),
        (
            "masking without reweighting".into(),
            with(&linen, &|f| f.reweighting = false),
        ),
        (
            "reweighting without masking".into(),
            with(&linen, &|f| f.masking = false),
        ),
    ]
}

/// Degenerate frames: the tangent along the normal, a zero normal. The f64 model has no
/// frame there; the GPU takes one and stays finite.
pub fn degenerate_points() -> Vec<Point> {
    vec![
        ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], unit([0.3, 0.2, 0.9])),
        ([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], unit([0.3, 0.2, 0.9])),
        ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], unit([0.3, 0.2, -0.9])),
    ]
}

/// The name of [`edge_fabrics`]' case without threads (gaps only: black).
pub const GAPS_ONLY: &str = "coverage 0 and 0 (gaps only: black)";

/// The edges of the model's domain ([`edge_points`], [`edge_fabrics`]), each against the f64
/// brute force; and degenerate frames (finite and non-negative only).
#[test]
fn full_model_reference_is_stable_at_the_edges_of_its_domain() {
    let env = sun_map(32);
    let pts = edge_points();
    let cases = edge_fabrics(8);
    check_cases(&env, &pts, &cases);

    let degenerate = degenerate_points();
    let fabric = sadeghi("sadeghi-velvet", 8);
    let image = gpu_images(&env, &degenerate, std::slice::from_ref(&fabric));
    worst_difference("degenerate frames", &env, &fabric, &image[0], &degenerate);
}

/// 128 tangent samples per curve: every texel loops 257 times, so the pass's chunks hold 127
/// texels; a chunk of the paper model's size (all 2048 texels here) would run past
/// lavapipe's loop limit and silently drop most of the map.
#[test]
fn full_model_chunks_respect_the_loop_limit() {
    let env = sun_map(64);
    let pts = points(4, 23);
    let velvet = sadeghi("sadeghi-velvet", 128);
    let samples: usize = (0..2).map(|k| velvet.tangent_offsets(k).len()).sum();
    assert_eq!(samples, 256);
    check_cases(
        &env,
        &pts,
        &[("velvet, 128 samples per curve".into(), velvet)],
    );
}

/// Mean and standard error of the mean of `x`.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Every Monte Carlo strategy is unbiased for the full model's reference sum: the mean of 64
/// independent estimates at N = 256 lies within 6 standard errors (from their spread) of the
/// f64 brute force at every point and channel, and their sum over the points within 4.5,
/// each after 1e-5 relative for fp32 rounding (the bounds of tests/it/monte_carlo.rs). Where
/// the reference is 0 (views below the surface with masking) every estimate is 0.
#[test]
fn full_model_monte_carlo_is_unbiased_with_every_strategy() {
    use sgcloth::passes::monte_carlo::Sampling;
    const SEEDS: u32 = 64;
    const SAMPLES: u32 = 256;
    let env = sun_map(32);
    let pts = points(16, 29);
    let fabrics = [
        ("velvet", sadeghi("sadeghi-velvet", 8)),
        ("satin charmeuse", sadeghi("sadeghi-satin-charmeuse", 8)),
        (
            "linen, thread 1 of coverage 0",
            with_coverage(sadeghi("sadeghi-linen-plain", 8), [0.0, 0.7]),
        ),
    ];
    let method = |sampling, seed| Method::MonteCarlo {
        sampling,
        samples: SAMPLES,
        seed,
    };
    let settings = SceneSettings {
        table: Default::default(),
        ..SceneSettings::single(
            pts.len() as u32,
            1,
            GBufferInput::Texels(texels(&pts)),
            fabrics[0].1.clone(),
            LobeSource::Given(Vec::new()),
            Default::default(),
        )
    }
    .with_method(method(Sampling::Map, 0));
    // estimates[fabric][strategy][seed]
    let estimates: Vec<Vec<Vec<Vec<[f32; 4]>>>> = common::with_gpu(|ctx| {
        let mut renderer = Renderer::new(ctx, &env, &settings).expect("renderer");
        fabrics
            .iter()
            .map(|(_, f)| {
                Sampling::ALL
                    .iter()
                    .map(|&sampling| {
                        (0..SEEDS)
                            .map(|seed| {
                                renderer.set_method(method(sampling, seed)).expect("method");
                                renderer.frame(f, FrameMode::ShadeOnly).expect("estimate");
                                renderer.image().expect("image")
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect()
    });
    let dirs = EnvDirections::new(env.width, env.height);
    for ((name, fabric), per_strategy) in fabrics.iter().zip(&estimates) {
        let wants: Vec<[f64; 3]> = pts
            .iter()
            .map(|(t, n, v)| {
                let frames = FullFrames::new(fabric, *t, *n).expect("frame");
                brute_force_env_full(&dirs, &env, &frames, *v).total()
            })
            .collect();
        for (sampling, images) in Sampling::ALL.iter().zip(per_strategy) {
            let (mut worst, mut worst_total) = (0.0f64, 0.0f64);
            for c in 0..3 {
                let mut totals = vec![0.0; images.len()];
                let mut want_total = 0.0;
                for (p, want) in wants.iter().enumerate() {
                    let x: Vec<f64> = images.iter().map(|im| im[p][c] as f64).collect();
                    assert!(x.iter().all(|v| v.is_finite() && *v >= 0.0), "{x:?}");
                    for (t, v) in totals.iter_mut().zip(&x) {
                        *t += v;
                    }
                    want_total += want[c];
                    if want[c] == 0.0 {
                        assert!(x.iter().all(|v| *v == 0.0), "point {p}: {x:?} vs 0");
                        continue;
                    }
                    let (m, se) = mean_se(&x);
                    let z = ((m - want[c]).abs() - 1e-5 * want[c]).max(0.0) / se.max(1e-30);
                    assert!(
                        z <= 6.0,
                        "{name}, {sampling}: point {p} channel {c}: mean {m} +- {se} vs {} \
                         ({z:.1} standard errors)",
                        want[c]
                    );
                    worst = worst.max(z);
                }
                let (m, se) = mean_se(&totals);
                let z = ((m - want_total).abs() - 1e-5 * want_total).max(0.0) / se.max(1e-30);
                assert!(
                    z <= 4.5,
                    "{name}, {sampling}: sum, channel {c}: {m} +- {se} vs {want_total}"
                );
                worst_total = worst_total.max(z);
            }
            println!(
                "{name}, {sampling} sampling of the full model: worst {worst:.2} standard \
                 errors per point, {worst_total:.2} on the sum"
            );
        }
    }
}

fn with_coverage(mut f: Fabric, coverage: [f64; 2]) -> Fabric {
    for (t, a) in f.threads.iter_mut().zip(coverage) {
        t.coverage = a;
    }
    f
}

/// 128 tangent samples per curve under MIS: every sample loops up to 1 + 4 x 256 times, so
/// the pass's chunks hold 31 samples; a chunk of N = 256 samples (or one sized for a single
/// loop over the tangent samples) would run past lavapipe's loop limit and silently drop
/// most samples. The mean of 16 estimates lies within 6 standard errors of the f64 brute
/// force at each point and channel (as in the test above).
#[test]
fn full_model_monte_carlo_chunks_respect_the_loop_limit() {
    use sgcloth::passes::monte_carlo::Sampling;
    const SEEDS: u32 = 16;
    let env = sun_map(32);
    let pts = points(4, 31);
    let velvet = sadeghi("sadeghi-velvet", 128);
    let method = |seed| Method::MonteCarlo {
        sampling: Sampling::Mis,
        samples: 256,
        seed,
    };
    let settings = SceneSettings {
        table: Default::default(),
        ..SceneSettings::single(
            pts.len() as u32,
            1,
            GBufferInput::Texels(texels(&pts)),
            velvet.clone(),
            LobeSource::Given(Vec::new()),
            Default::default(),
        )
    }
    .with_method(method(0));
    let images: Vec<Vec<[f32; 4]>> = common::with_gpu(|ctx| {
        let mut renderer = Renderer::new(ctx, &env, &settings).expect("renderer");
        (0..SEEDS)
            .map(|seed| {
                renderer.set_method(method(seed)).expect("method");
                renderer
                    .frame(&velvet, FrameMode::ShadeOnly)
                    .expect("estimate");
                renderer.image().expect("image")
            })
            .collect()
    });
    let dirs = EnvDirections::new(env.width, env.height);
    let mut worst = 0.0f64;
    for (p, (t, n, v)) in pts.iter().enumerate() {
        let frames = FullFrames::new(&velvet, *t, *n).expect("frame");
        let want = brute_force_env_full(&dirs, &env, &frames, *v).total();
        for c in 0..3 {
            let x: Vec<f64> = images.iter().map(|im| im[p][c] as f64).collect();
            if want[c] == 0.0 {
                assert!(x.iter().all(|v| *v == 0.0), "point {p}: {x:?} vs 0");
                continue;
            }
            let (m, se) = mean_se(&x);
            let z = ((m - want[c]).abs() - 1e-5 * want[c]).max(0.0) / se.max(1e-30);
            assert!(
                z <= 6.0,
                "point {p} channel {c}: mean {m} +- {se} vs {} ({z:.1} standard errors)",
                want[c]
            );
            worst = worst.max(z);
        }
    }
    println!("velvet, 128 samples per curve, MIS: worst {worst:.2} standard errors");
}

/// Every Monte Carlo strategy stays finite and non-negative on the full model at degenerate
/// frames (the tangent along the normal, a zero normal), views below and along the surface,
/// a view along the thread, and with every thread of coverage 0 (black: W = 0).
#[test]
fn full_model_monte_carlo_stays_finite_at_hard_points() {
    use sgcloth::passes::monte_carlo::Sampling;
    let env = sun_map(32);
    let (t, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let pts: Vec<Point> = vec![
        ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], unit([0.3, 0.2, 0.9])),
        ([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], unit([0.3, 0.2, 0.9])),
        (t, n, [1.0, 0.0, 0.0]),
        (t, n, [0.0, 1.0, 0.0]),
        (t, n, f32_exact(unit([0.3, 0.2, -0.9]))),
        (t, n, f32_exact([0.0, (1.0f64 - 1e-8).sqrt(), 1e-4])),
        (t, n, [0.0, 0.0, 1.0]),
    ];
    let mut black = sadeghi("sadeghi-silk-shot", 8);
    black.threads.iter_mut().for_each(|t| t.coverage = 0.0);
    let fabrics = [
        sadeghi("sadeghi-velvet", 8),
        sadeghi("sadeghi-satin-back", 8),
        black,
    ];
    let method = |sampling| Method::MonteCarlo {
        sampling,
        samples: 64,
        seed: 3,
    };
    let settings = SceneSettings {
        table: Default::default(),
        ..SceneSettings::single(
            pts.len() as u32,
            1,
            GBufferInput::Texels(texels(&pts)),
            fabrics[0].clone(),
            LobeSource::Given(Vec::new()),
            Default::default(),
        )
    }
    .with_method(method(Sampling::Mis));
    let images: Vec<(usize, Sampling, Vec<[f32; 4]>)> = common::with_gpu(|ctx| {
        let mut renderer = Renderer::new(ctx, &env, &settings).expect("renderer");
        let mut out = Vec::new();
        for (k, f) in fabrics.iter().enumerate() {
            for sampling in Sampling::ALL {
                renderer.set_method(method(sampling)).expect("method");
                renderer.frame(f, FrameMode::ShadeOnly).expect("estimate");
                out.push((k, sampling, renderer.image().expect("image")));
            }
        }
        out
    });
    for (k, sampling, image) in images {
        for (p, px) in image.iter().enumerate() {
            assert!(
                px[..3].iter().all(|x| x.is_finite() && *x >= 0.0) && px[3] == 1.0,
                "fabric {k}, {sampling}: point {p} = {px:?}"
            );
            if k == 2 {
                assert_eq!(px[..3], [0.0; 3], "{sampling}: coverage 0 renders black");
            }
        }
    }
}
