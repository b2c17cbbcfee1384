//! The Monte Carlo baseline with each strategy (map, BSDF and MIS sampling): it estimates
//! exactly the reference pass's sum, so the mean over independent streams converges to the
//! reference and the error falls as 1/sqrt(N); a black map gives exactly 0; bad sample counts
//! are rejected by name.

use crate::common;
use common::{random_unit, unit};

use std::path::PathBuf;

use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::{FresnelMode, Scattering};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::monte_carlo::Sampling;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::render::{render, FrameMode, LobeSource, Method, Renderer, SceneSettings};

fn sunrise(width: u32) -> EnvMap {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    envmap::load(&path, NonFinitePolicy::Error)
        .expect("bundled map")
        .downsample(width)
}

fn sphere(size: u32, fabric: Scattering) -> SceneSettings {
    SceneSettings::single(
        size,
        size,
        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric,
        LobeSource::Fit(FitConfig::default()),
        ShadeConfig::default(),
    )
}

/// A 12 x 12 G-buffer of shaded points: random threads, normals and views; among them
/// threads along the map's seam (see below) and, one point in six (`true` in the mask
/// returned), hard views: 0.01 degrees from either end of the thread, at right angles to it,
/// and 1 degree from its normal plane.
fn points(fabric: Scattering) -> (SceneSettings, Vec<bool>) {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let (w, h) = (12u32, 12u32);
    let texels: Vec<GpuGBufferTexel> = (0..w * h)
        .map(|k| {
            // One point in twelve has its thread along +-Z and its view in the XY plane: its
            // lobes (theta_i near 0) lie along the XY great circle, half of which runs on the
            // map's seam (u = 0), where a direction's column wraps.
            let seam = k % 12 == 6;
            let t = match (seam, k % 24 < 12) {
                (true, true) => [0.0, 0.0, 1.0],
                (true, false) => [0.0, 0.0, -1.0],
                _ => random_unit(&mut rng),
            };
            let n = random_unit(&mut rng);
            // A unit vector at right angles to t.
            let q = unit(cross(t, n));
            let at = |deg: f64| {
                let (s, c) = deg.to_radians().sin_cos();
                std::array::from_fn(|i| s * t[i] + c * q[i])
            };
            let v = match k % 24 {
                0 => at(90.0 - 0.01),
                1 => at(-90.0 + 0.01),
                2 => at(0.0),
                3 => at(89.0),
                _ if seam => {
                    let a: f64 = rand::Rng::gen_range(&mut rng, 0.0..std::f64::consts::TAU);
                    [a.cos(), a.sin(), 0.0]
                }
                _ => random_unit(&mut rng),
            };
            let f = |v: [f64; 3], w: f32| [v[0] as f32, v[1] as f32, v[2] as f32, w];
            GpuGBufferTexel {
                normal_coverage: f(n, 1.0),
                tangent: f(t, 0.0),
                view: f(v, 0.0),
                albedo: [0.0; 4],
            }
        })
        .collect();
    let hard = (0..w * h).map(|k| k % 24 < 4).collect();
    let mut settings = SceneSettings {
        width: w,
        height: h,
        ..sphere(w, fabric)
    };
    settings.objects[0].gbuffer = GBufferInput::Texels(texels);
    (settings, hard)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `env` times bands of 4 rows, 1 and 0.2, times 1 in the quarter of the columns from `u = 0`
/// to `u = 1/4` and 0.2 elsewhere (edges at the seam and at `u = 1/4`).
fn checker(mut env: EnvMap) -> EnvMap {
    for j in 0..env.height {
        for i in 0..env.width {
            let k = (j * env.width + i) as usize;
            let band = if (j / 4) % 2 == 0 { 1.0 } else { 0.2 };
            let f = band * if i < env.width / 4 { 1.0 } else { 0.2 };
            env.texels[k] = env.texels[k].map(|x| x * f);
        }
    }
    env
}

/// The Monte Carlo renderer of `settings` under `env` (its estimates: [`estimates`]).
fn monte_carlo(
    ctx: &std::sync::Arc<sgcloth::gpu::Context>,
    env: &EnvMap,
    settings: &SceneSettings,
) -> Renderer {
    let method = Method::MonteCarlo {
        sampling: Sampling::Mis,
        samples: 1,
        seed: 0,
    };
    Renderer::new(ctx, env, &settings.clone().with_method(method)).expect("renderer")
}

/// `seeds` independent estimates of the Monte Carlo renderer `pass` at `samples`
/// directions per pixel.
fn estimates(
    pass: &mut Renderer,
    fabric: &Scattering,
    sampling: Sampling,
    samples: u32,
    seeds: std::ops::Range<u32>,
) -> Vec<Vec<[f32; 4]>> {
    seeds
        .map(|seed| {
            pass.set_method(Method::MonteCarlo {
                sampling,
                samples,
                seed,
            })
            .expect("method");
            pass.frame(fabric, FrameMode::ShadeOnly)
                .expect("monte carlo");
            pass.image().expect("read back")
        })
        .collect()
}

/// Mean and standard error of the mean of `x`.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// What one (map, preset, strategy) case measured.
struct Convergence {
    /// Largest |mean - reference| / standard error over covered pixels and channels, the
    /// mean over `SEEDS` estimates at `HIGH` samples: over the pixels not marked hard, and
    /// over the hard ones.
    worst_z: (f64, f64),
    /// The same for the sum over covered pixels, per channel.
    total_z: f64,
    /// RMS over seeds of the relative RMSE at `LOW` and at `HIGH` samples, over the pixels
    /// not marked hard.
    rms: (f64, f64),
}

const SEEDS: u32 = 64;
const LOW: u32 = 16;
const HIGH: u32 = 16 * LOW;

fn convergence(
    pass: &mut Renderer,
    fabric: &Scattering,
    sampling: Sampling,
    reference: &[[f32; 4]],
    hard: &[bool],
) -> Convergence {
    let covered: Vec<usize> = (0..reference.len())
        .filter(|&p| reference[p][3] > 0.0)
        .collect();
    // sqrt(mean over images of sum |a - b|^2 / sum |b|^2), over covered pixels not hard.
    let rms = |images: &[Vec<[f32; 4]>]| {
        let (mut err, mut norm) = (0.0, 0.0);
        for im in images {
            for &p in covered.iter().filter(|&&p| !hard[p]) {
                for c in 0..3 {
                    let (a, b) = (im[p][c] as f64, reference[p][c] as f64);
                    err += (a - b).powi(2);
                    norm += b * b;
                }
            }
        }
        (err / norm).sqrt()
    };
    let low = estimates(pass, fabric, sampling, LOW, 0..SEEDS);
    let high = estimates(pass, fabric, sampling, HIGH, SEEDS..2 * SEEDS);
    let mut worst_z = (0.0f64, 0.0f64);
    let mut total_z = 0.0f64;
    for c in 0..3 {
        let mut totals = vec![0.0; high.len()];
        let mut want_total = 0.0;
        for &p in &covered {
            let x: Vec<f64> = high.iter().map(|im| im[p][c] as f64).collect();
            for (t, v) in totals.iter_mut().zip(&x) {
                *t += v;
            }
            let want = reference[p][c] as f64;
            want_total += want;
            let (m, se) = mean_se(&x);
            // fp32 rounding of the estimate and of the reference: 1e-5 relative.
            let z = ((m - want).abs() - 1e-5 * want).max(0.0) / se.max(1e-30);
            if hard[p] {
                worst_z.1 = worst_z.1.max(z);
            } else {
                worst_z.0 = worst_z.0.max(z);
            }
        }
        let (m, se) = mean_se(&totals);
        let z = ((m - want_total).abs() - 1e-5 * want_total).max(0.0) / se.max(1e-30);
        total_z = total_z.max(z);
    }
    Convergence {
        worst_z,
        total_z,
        rms: (rms(&low), rms(&high)),
    }
}

#[test]
fn every_strategy_converges_to_the_reference_as_one_over_sqrt_n() {
    // Each strategy and preset at 144 points (see `points`) over two 64 x 32 maps: a smooth one
    // with sharp edges along rows, along columns and at the seam (see `checker`), and the bundled
    // sunrise, whose sun lies in one 5.6-degree texel. 64 streams at N = 16 and 64 more at
    // N = 256 per case.
    //
    // Unbiased: the mean of the 64 estimates at N = 256 lies within 6 standard errors (from
    // their spread) of the reference at every covered pixel and channel, and their sum over
    // the covered pixels within 4.5, each after 1e-5 relative for fp32 rounding. Measured on
    // lavapipe (llvmpipe, 2 cores) over ten sets of streams: at most 4.7 and 2.9. Where an
    // estimator's large values are too rare for 64 estimates to show its standard error, the
    // pixels are not checked, only the sum: BSDF sampling of the sunrise (it finds the sun,
    // one texel, in a few of a pixel's 16384 samples; up to 56 standard errors) and map
    // sampling at the hard views (it seldom draws the texels under the model's peak at the
    // thread axis; up to 13).
    //
    // 1/sqrt(N): the RMS over streams of the relative RMSE over the pixels not marked hard
    // falls by 16^(1/2) = 4 from N = 16 to N = 256, within [3.2, 4.8] (measured 3.81-4.24;
    // BSDF sampling of the sunrise not checked, its error is over 90% at both counts).
    let maps = [
        ("checker", checker(common::smooth_map(64, 32))),
        ("sunrise", sunrise(64)),
    ];
    common::with_gpu(|ctx| {
        for (map_name, env) in &maps {
            for (name, fabric) in [
                ("linen", Scattering::linen_plain()),
                ("satin", Scattering::satin_charmeuse()),
            ] {
                let (settings, hard) = points(fabric);
                let reference = render(
                    ctx,
                    env,
                    &settings
                        .clone()
                        .with_method(Method::Reference(ReferenceSource::Map)),
                )
                .expect("reference");
                let mut pass = monte_carlo(ctx, env, &settings);
                for sampling in Sampling::ALL {
                    let c = convergence(&mut pass, &fabric, sampling, &reference.rgba, &hard);
                    let ratio = c.rms.0 / c.rms.1;
                    println!(
                        "{map_name} / {name} / {sampling}: worst pixel {:.2} (hard views \
                         {:.2}) and sum {:.2} standard errors off; RMS relative error {:.4} at \
                         N = {LOW}, {:.4} at N = {HIGH} (ratio {ratio:.3})",
                        c.worst_z.0, c.worst_z.1, c.total_z, c.rms.0, c.rms.1
                    );
                    let case = format!("{map_name} / {name} / {sampling}");
                    assert!(
                        c.total_z <= 4.5,
                        "{case}: the sum over pixels is {} standard errors off",
                        c.total_z
                    );
                    let sun = *map_name == "sunrise";
                    if sun && sampling == Sampling::Bsdf {
                        continue;
                    }
                    assert!(
                        c.worst_z.0 <= 6.0,
                        "{case}: a pixel is {} standard errors off",
                        c.worst_z.0
                    );
                    assert!(
                        c.worst_z.1 <= 6.0 || sampling == Sampling::Map,
                        "{case}: a hard view is {} standard errors off",
                        c.worst_z.1
                    );
                    assert!(
                        (3.2..=4.8).contains(&ratio),
                        "{case}: 16x the samples should quarter the error: {:?}",
                        c.rms
                    );
                }
            }
        }
    });
}

#[test]
fn monte_carlo_with_exact_fresnel_is_unbiased() {
    // One case of the test above with exact Fresnel (linen, the checker map, MIS): the mean of
    // the estimates at N = 256 within the same bounds of the reference with exact Fresnel.
    let env = checker(common::smooth_map(64, 32));
    let fabric = Scattering {
        fresnel: FresnelMode::Exact,
        ..Scattering::linen_plain()
    };
    common::with_gpu(|ctx| {
        let (settings, hard) = points(fabric);
        let reference = render(
            ctx,
            &env,
            &settings
                .clone()
                .with_method(Method::Reference(ReferenceSource::Map)),
        )
        .expect("reference");
        let mut pass = monte_carlo(ctx, &env, &settings);
        let c = convergence(&mut pass, &fabric, Sampling::Mis, &reference.rgba, &hard);
        println!(
            "checker / linen exact / mis: worst pixel {:.2} (hard views {:.2}) and sum {:.2} \
             standard errors off",
            c.worst_z.0, c.worst_z.1, c.total_z
        );
        assert!(c.total_z <= 4.5, "sum {} standard errors off", c.total_z);
        assert!(
            c.worst_z.0 <= 6.0,
            "a pixel is {} standard errors off",
            c.worst_z.0
        );
        assert!(
            c.worst_z.1 <= 6.0,
            "a hard view is {} standard errors off",
            c.worst_z.1
        );
    });
}

#[test]
fn monte_carlo_of_a_black_map_is_zero_and_bad_sample_counts_fail() {
    // A black map: no map strategy (W = 0); BSDF samples find only black texels.
    let env = EnvMap::constant(64, 32, [0.0; 3]);
    let settings = sphere(16, Scattering::linen_plain());
    common::with_gpu(|ctx| {
        // One pass for every strategy (a pipeline per call would triple the test's time).
        let mut pass = monte_carlo(ctx, &env, &settings);
        let fabric = settings.objects[0]
            .fabric
            .require_single()
            .expect("paper fabric");
        for sampling in Sampling::ALL {
            for n in [1, 64] {
                let out = estimates(&mut pass, &fabric, sampling, n, 1..2).remove(0);
                assert!(
                    out.iter()
                        .all(|p| p[0] == 0.0 && p[1] == 0.0 && p[2] == 0.0),
                    "{sampling}, N = {n}"
                );
            }
        }
        for bad in [0u32, (1 << 20) + 1] {
            let e = render(
                ctx,
                &env,
                &settings.clone().with_method(Method::MonteCarlo {
                    sampling: Sampling::Mis,
                    samples: bad,
                    seed: 1,
                }),
            )
            .expect_err("bad sample count must fail")
            .to_string();
            assert!(e.contains("samples") && e.contains(&bad.to_string()), "{e}");
        }
    });
}
