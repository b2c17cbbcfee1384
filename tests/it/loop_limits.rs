//! Work sized to lavapipe's loop limit (`gpu::MAX_LOOP_ITERATIONS`): lavapipe ends every
//! loop of an invocation once 65535 loop iterations have run in it, all loops together, so a
//! pass that loops longer silently drops work. Each case here runs a pass at the largest
//! size it accepts and checks that no work was dropped.

use crate::common;

use std::path::PathBuf;

use sgcloth::config::{FitConfig, ShadeConfig, MAX_GRID_WIDTH, MAX_INTERVALS};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::monte_carlo::Sampling;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::passes::sg_fit::{HEMISPHERE_FLOOR, HEMISPHERE_NORMALS};
use sgcloth::reference::integrate::{brute_force_env_terms, EnvDirections};
use sgcloth::reference::model::FibreFrame;
use sgcloth::reference::prefilter::{blurred_lobe, PrefilteredGrid};
use sgcloth::render::{render, LobeSource, Method, SceneSettings, StandaloneFit};
use sgcloth::sg::{Lobe, MAX_LOBES};
use sgcloth::sources::DEFAULT_HEMISPHERE_WEIGHT;

fn sunrise() -> EnvMap {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    envmap::load(&path, NonFinitePolicy::Error).expect("bundled map")
}

/// Two shaded points, f32-exact: one facing the camera, one grazing.
fn points() -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
    let r = |v: [f64; 3]| common::unit(v).map(|x| x as f32 as f64);
    vec![
        (r([0.0, 1.0, 0.2]), r([0.0, 0.2, 1.0]), r([0.1, 0.1, 1.0])),
        (r([1.0, 0.3, 0.0]), r([0.0, 0.0, 1.0]), r([0.9, 0.0, 0.3])),
    ]
}

fn texels(points: &[([f64; 3], [f64; 3], [f64; 3])]) -> Vec<GpuGBufferTexel> {
    let f = |v: [f64; 3], w: f32| [v[0] as f32, v[1] as f32, v[2] as f32, w];
    points
        .iter()
        .map(|(t, n, v)| GpuGBufferTexel {
            normal_coverage: f(*n, 1.0),
            tangent: f(*t, 0.0),
            view: f(*v, 0.0),
            albedo: [0.0; 4],
        })
        .collect()
}

fn settings(
    points: &[([f64; 3], [f64; 3], [f64; 3])],
    fabric: Scattering,
    lobes: LobeSource,
) -> SceneSettings {
    SceneSettings::single(
        points.len() as u32,
        1,
        GBufferInput::Texels(texels(points)),
        fabric,
        lobes,
        ShadeConfig::default(),
    )
}

#[test]
fn reference_and_monte_carlo_integrate_every_texel_of_a_full_size_map() {
    // Two pixels over 1024 x 512 texels: one chunk would be 524288 texels per invocation.
    let env = sunrise();
    let pts = points();
    let fabric = Scattering::linen_plain();
    let s = settings(&pts, fabric, LobeSource::Given(Vec::new()));
    let dirs = EnvDirections::new(env.width, env.height);
    let want: Vec<[f64; 3]> = pts
        .iter()
        .map(|(t, n, v)| {
            let frame = FibreFrame::new(*t, *n).expect("frame");
            brute_force_env_terms(&dirs, &env, &fabric, &frame, *v).total()
        })
        .collect();
    let (reference, mc) = common::with_gpu(|ctx| {
        let r = render(
            ctx,
            &env,
            &s.clone()
                .with_method(Method::Reference(ReferenceSource::Map)),
        )
        .expect("ref");
        // 2^18 samples per pixel: eight chunks of MAX_LOOP_ITERATIONS (MIS, the default).
        let m = render(
            ctx,
            &env,
            &s.clone().with_method(Method::MonteCarlo {
                sampling: Sampling::Mis,
                samples: 1 << 18,
                seed: 3,
            }),
        )
        .expect("monte carlo");
        (r.rgba, m.rgba)
    });
    for (i, w) in want.iter().enumerate() {
        for c in 0..3 {
            let e = (reference[i][c] as f64 - w[c]).abs() / w[c];
            assert!(
                e < 1e-4,
                "pixel {i} channel {c}: reference {} vs f64 {}",
                reference[i][c],
                w[c]
            );
            // Monte Carlo: 262144 samples; its noise is well under 5% here.
            let e = (mc[i][c] as f64 - w[c]).abs() / w[c];
            assert!(
                e < 0.05,
                "pixel {i} channel {c}: monte carlo {} vs {}",
                mc[i][c],
                w[c]
            );
        }
    }
}

#[test]
fn shading_evaluates_every_lobe_at_the_most_lobes_and_intervals() {
    // MAX_LOBES copies of one lobe, each 1/MAX_LOBES of its amplitude, shade like the lobe
    // itself; sharp enough that lambda_phi passes the table (the Gauss-Hermite branch).
    let pts = points();
    let one = Lobe {
        axis: common::unit([0.3, 0.2, 1.0]),
        sharpness: 5e4,
        amplitude: [64.0, 32.0, 16.0],
        source: false,
    };
    let broad = Lobe {
        axis: common::unit([-0.5, 0.8, 0.3]),
        sharpness: 2.0,
        amplitude: [2.0, 2.0, 2.0],
        source: false,
    };
    let split = |l: &Lobe, k: usize| -> Vec<Lobe> {
        vec![
            Lobe {
                amplitude: l.amplitude.map(|a| a / k as f64),
                ..*l
            };
            k
        ]
    };
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    for fabric in [Scattering::linen_plain(), Scattering::satin_charmeuse()] {
        for lobe in [one, broad] {
            let (whole, parts) = common::with_gpu(|ctx| {
                let mut s = settings(&pts, fabric, LobeSource::Given(vec![lobe]));
                s.objects[0].shade.intervals = MAX_INTERVALS;
                let whole = render(ctx, &env, &s).expect("one lobe").rgba;
                s.lobes = LobeSource::Given(split(&lobe, MAX_LOBES));
                let parts = render(ctx, &env, &s).expect("many lobes").rgba;
                (whole, parts)
            });
            for (a, b) in whole.iter().zip(&parts) {
                for c in 0..3 {
                    let e = (a[c] - b[c]).abs() / a[c].abs().max(1e-20);
                    assert!(
                        e < 1e-4,
                        "lambda {}: one lobe {a:?} vs {MAX_LOBES} parts {b:?}",
                        lobe.sharpness
                    );
                }
            }
        }
    }
}

/// The hemispheres' term's normals as the fit shader spreads them (`hemisphere_normal`).
fn hemisphere_normals() -> Vec<[f64; 3]> {
    let n = HEMISPHERE_NORMALS as usize;
    (0..n)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.39996323 * k as f64;
            [rho * phi.cos(), z, rho * phi.sin()]
        })
        .collect()
}

#[test]
fn fit_amplitudes_solve_the_nonnegative_least_squares_at_the_most_lobes() {
    // With J lobes the amplitude solve runs 400 J (J + 1) loop iterations; at J = 64 that is
    // 1.7 million, split over dispatches. Its result must satisfy the KKT conditions of
    // min |sum_j mu_j G_j - B|^2 over mu >= 0 on the prefiltered fit grid (G_j the lobes seen
    // through the prefilter): zero gradient where mu > 0, non-negative gradient where mu = 0.
    // With the hemispheres' term the loss adds |B|^2 W sum_n w_n |sum_j mu_j A_nj - E_n|^2
    // (A_nj lobe j's irradiance at normal n, E_n B's); its case runs on the widest grid,
    // where the Gram kernel's loop over every texel and the term's normals is longest.
    let env = sunrise();
    let lum = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    for (lobes, grid_width, hemisphere) in [
        (16usize, MAX_GRID_WIDTH / 2, 0.0),
        (MAX_LOBES, MAX_GRID_WIDTH / 2, 0.0),
        (16, MAX_GRID_WIDTH / 2, DEFAULT_HEMISPHERE_WEIGHT),
        (16, MAX_GRID_WIDTH, DEFAULT_HEMISPHERE_WEIGHT),
    ] {
        let config = FitConfig {
            lobes,
            grid_width,
            hemisphere,
            ..FitConfig::default()
        };
        let (fitted, gpu_error, kappa) = common::with_gpu(|ctx| {
            let mut fit = StandaloneFit::new(ctx, &env, config).expect("fit");
            let (r, _) = fit.run(ctx).expect("run");
            (r.lobes, r.relative_error, fit.pass.plan().kappa as f64)
        });
        // The prefiltered grid on the host, in f64 (the GPU's is never read back).
        let grid = PrefilteredGrid::new(&env, config.grid_width, kappa);
        let j = fitted.len();
        let mut gram = vec![0.0f64; j * j];
        let mut b = vec![[0.0f64; 3]; j];
        for t in &grid.texels {
            // Each lobe's blurred shape per unit amplitude.
            let g: Vec<f64> = fitted
                .iter()
                .map(|l| {
                    let unit = Lobe {
                        amplitude: [1.0; 3],
                        ..*l
                    };
                    blurred_lobe(&unit, kappa, t.direction)[0]
                })
                .collect();
            for i in 0..j {
                for k in 0..j {
                    gram[i * j + k] += t.solid_angle * g[i] * g[k];
                }
                for (bc, r) in b[i].iter_mut().zip(&t.radiance) {
                    *bc += t.solid_angle * r * g[i];
                }
            }
        }
        if hemisphere > 0.0 {
            let normals = hemisphere_normals();
            let cos = |n: [f64; 3], w: [f64; 3]| (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]).max(0.0);
            let norm2: f64 = grid
                .texels
                .iter()
                .map(|t| t.solid_angle * t.radiance.iter().map(|r| r * r).sum::<f64>())
                .sum();
            let target: Vec<[f64; 3]> = normals
                .iter()
                .map(|&n| {
                    let mut e = [0.0; 3];
                    for t in &grid.texels {
                        let c = t.solid_angle * cos(n, t.direction);
                        for (ec, r) in e.iter_mut().zip(&t.radiance) {
                            *ec += c * r;
                        }
                    }
                    e
                })
                .collect();
            let mean = target.iter().map(|&e| lum(e)).sum::<f64>() / normals.len() as f64;
            let weights: Vec<f64> = target
                .iter()
                .map(|&e| {
                    let y = lum(e) + HEMISPHERE_FLOOR as f64 * mean;
                    hemisphere as f64 / (normals.len() as f64 * y * y)
                })
                .collect();
            // a[n][i]: lobe i's blurred irradiance per unit amplitude at normal n.
            let a: Vec<Vec<f64>> = normals
                .iter()
                .map(|&n| {
                    fitted
                        .iter()
                        .map(|l| {
                            let unit = Lobe {
                                amplitude: [1.0; 3],
                                ..*l
                            };
                            grid.texels
                                .iter()
                                .map(|t| {
                                    t.solid_angle
                                        * cos(n, t.direction)
                                        * blurred_lobe(&unit, kappa, t.direction)[0]
                                })
                                .sum()
                        })
                        .collect()
                })
                .collect();
            for (m, row) in a.iter().enumerate() {
                let k = norm2 * weights[m];
                for i in 0..j {
                    for l in 0..j {
                        gram[i * j + l] += k * row[i] * row[l];
                    }
                    for (bc, e) in b[i].iter_mut().zip(&target[m]) {
                        *bc += k * row[i] * e;
                    }
                }
            }
        }
        let host_error = grid.relative_error(&fitted);
        println!(
            "J = {lobes}, grid {grid_width}, hemispheres' term {hemisphere}: fit error \
             {gpu_error:.5} on the GPU, {host_error:.5} by the f64 twin"
        );
        assert!(
            (gpu_error - host_error).abs() < 1e-3 * host_error.max(0.01),
            "J = {lobes}: GPU fit error {gpu_error} vs f64 twin {host_error}"
        );
        let mut worst = 0.0f64;
        for c in 0..3 {
            let scale = b.iter().map(|v| v[c].abs()).fold(0.0, f64::max);
            for i in 0..j {
                let grad: f64 = (0..j)
                    .map(|k| gram[i * j + k] * fitted[k].amplitude[c])
                    .sum::<f64>()
                    - b[i][c];
                let violation = if fitted[i].amplitude[c] > 0.0 {
                    grad.abs()
                } else {
                    (-grad).max(0.0)
                };
                worst = worst.max(violation / scale);
            }
        }
        println!("J = {lobes}: worst KKT violation of the amplitudes {worst:.2e} (of max |b|)");
        assert!(
            worst < 2e-3,
            "J = {lobes}: amplitudes are not the NNLS solution ({worst:.2e})"
        );
    }
}
