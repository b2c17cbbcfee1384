//! The shade pass on the GPU against its f64 twin and against the fine-quadrature SG-lit
//! integral (same lobes), for both presets, over random tangent/view pairs, a fifth of them
//! within 10 degrees of the thread axis.

use crate::common;

use common::{random_unit, unit};

use rand::{Rng, SeedableRng};

use sgcloth::config::{LambdaPhiMode, Pieces, Quadrature, ShadeConfig, TableConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::{FresnelMode, Scattering};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::reference::integrate::{sg_lit, Accuracy};
use sgcloth::reference::model::FibreFrame;
use sgcloth::reference::sg_closed::{self, LambdaPhi, TableAzimuthal};
use sgcloth::render::{render, LobeSource, SceneSettings};
use sgcloth::sg::Lobe;

/// A direction within `max_deg` of `axis` (either sign).
fn near(rng: &mut impl Rng, axis: [f64; 3], max_deg: f64) -> [f64; 3] {
    let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
    let r = random_unit(rng);
    let angle = rng.gen_range(0.0..max_deg).to_radians();
    let d: f64 = (0..3).map(|k| r[k] * axis[k]).sum();
    let perp = unit(std::array::from_fn(|k| r[k] - d * axis[k]));
    std::array::from_fn(|k| sign * (angle.cos() * axis[k] + angle.sin() * perp[k]))
}

pub struct Case {
    pub tangent: [f64; 3],
    pub normal: [f64; 3],
    pub view: [f64; 3],
    pub near_axis: bool,
}

pub fn cases(seed: u64, n: usize) -> Vec<Case> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let tangent = random_unit(&mut rng);
            let normal = random_unit(&mut rng);
            let near_axis = i % 5 == 0;
            let view = if near_axis {
                near(&mut rng, tangent, 10.0)
            } else {
                random_unit(&mut rng)
            };
            Case {
                tangent,
                normal,
                view,
                near_axis,
            }
        })
        .collect()
}

pub fn lobes(seed: u64) -> Vec<Lobe> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut lobes: Vec<Lobe> = (0..6)
        .map(|_| Lobe {
            axis: random_unit(&mut rng),
            sharpness: 10f64.powf(rng.gen_range(-0.5..3.0)),
            amplitude: [
                rng.gen_range(0.2..2.0),
                rng.gen_range(0.2..2.0),
                rng.gen_range(0.2..2.0),
            ],
            source: false,
        })
        .collect();
    // A sun.
    lobes.push(Lobe {
        axis: unit([0.3, 0.8, 0.5]),
        sharpness: 3000.0,
        amplitude: [400.0, 380.0, 350.0],
        source: false,
    });
    lobes
}

fn texels(cases: &[Case]) -> Vec<GpuGBufferTexel> {
    cases
        .iter()
        .map(|c| {
            let f = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32, 1.0];
            GpuGBufferTexel {
                normal_coverage: f(c.normal),
                tangent: f(c.tangent),
                view: f(c.view),
                albedo: [0.0; 4],
            }
        })
        .collect()
}

fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

#[test]
fn gpu_shading_matches_twin_and_sg_lit_integral() {
    check_against_twin_and_sg_lit(&[Scattering::linen_plain(), Scattering::satin_charmeuse()]);
}

/// The shade pass with exact Fresnel (the fitted polynomial) against the twin, which uses the
/// same polynomial, and against the SG-lit quadrature, which uses the exact term itself: the
/// same bounds as with Schlick, the fit's error being small beside the method's.
#[test]
fn gpu_shading_with_exact_fresnel_matches_twin_and_sg_lit_integral() {
    check_against_twin_and_sg_lit(&[Scattering {
        fresnel: FresnelMode::Exact,
        ..Scattering::linen_plain()
    }]);
}

fn check_against_twin_and_sg_lit(fabrics: &[Scattering]) {
    let seed = 7;
    let cases = cases(seed, 150);
    let lobes = lobes(seed + 1);
    let table = TableConfig::default();
    let cpu_table = TableAzimuthal::exact(
        table.lambda_min as f64,
        table.lambda_max as f64,
        table.lambda_samples as usize,
        table.u_samples as usize,
    );
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    // The default (the table read at three points per part) and the paper's reads at every
    // node: each against its twin, both against the same exact integral.
    // Both at the default quadrature, and the interpolated reads at the paper's (4 linear
    // intervals).
    let modes = [
        (
            LambdaPhiMode::Interpolated,
            LambdaPhi::Interpolated,
            ShadeConfig::default().quadrature(),
        ),
        (
            LambdaPhiMode::PerNode,
            LambdaPhi::PerNode,
            ShadeConfig::default().quadrature(),
        ),
        (
            LambdaPhiMode::Interpolated,
            LambdaPhi::Interpolated,
            Quadrature::linear(4),
        ),
    ];
    for &fabric in fabrics {
        let exact: Vec<[f64; 3]> = cases
            .iter()
            .map(|c| {
                let frame = FibreFrame::new(c.tangent, c.normal).expect("frame");
                sg_lit(&lobes, &fabric, &frame, c.view, Accuracy::default())
            })
            .collect();
        for &(gpu_mode, twin_mode, quadrature) in &modes {
            check_mode(
                &cases, &lobes, &table, &cpu_table, &env, &fabric, &exact, gpu_mode, twin_mode,
                quadrature,
            );
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn check_mode(
    cases: &[Case],
    lobes: &[Lobe],
    table: &TableConfig,
    cpu_table: &TableAzimuthal,
    env: &EnvMap,
    fabric: &Scattering,
    exact: &[[f64; 3]],
    gpu_mode: LambdaPhiMode,
    twin_mode: LambdaPhi,
    quadrature: Quadrature,
) {
    let (table, fabric) = (*table, *fabric);
    {
        let gpu = common::with_gpu(|ctx| {
            let settings = SceneSettings {
                table,
                ..SceneSettings::single(
                    cases.len() as u32,
                    1,
                    GBufferInput::Texels(texels(cases)),
                    fabric,
                    LobeSource::Given(lobes.to_vec()),
                    ShadeConfig {
                        intervals: quadrature.intervals,
                        pieces: quadrature.pieces,
                        lambda_phi: gpu_mode,
                        ..ShadeConfig::default()
                    },
                )
            };
            render(ctx, env, &settings).expect("render")
        });
        let mut worst_twin = (0.0f64, 0usize);
        let mut worst_method = (0.0f64, 0usize);
        let mut sq_method = 0.0;
        for (i, c) in cases.iter().enumerate() {
            let frame = FibreFrame::new(c.tangent, c.normal).expect("frame");
            let twin = sg_closed::shade(
                lobes, &fabric, &frame, c.view, quadrature, twin_mode, cpu_table,
            )
            .total();
            let exact = exact[i];
            let g = gpu.rgba[i];
            let g = [g[0] as f64, g[1] as f64, g[2] as f64];
            assert!(
                g.iter().all(|v| v.is_finite() && *v >= 0.0),
                "case {i}: {g:?}"
            );
            let e_twin = common::rel(lum(g), lum(twin), 1e-6 + 1e-4 * lum(twin));
            let e_method = common::rel(lum(twin), lum(exact), 1e-6);
            sq_method += e_method * e_method;
            if e_twin > worst_twin.0 {
                worst_twin = (e_twin, i);
            }
            if e_method > worst_method.0 {
                worst_method = (e_method, i);
            }
        }
        let rmse = (sq_method / cases.len() as f64).sqrt();
        let describe = |i: usize| {
            let c = &cases[i];
            let d: f64 = (0..3).map(|k| c.view[k] * c.tangent[k]).sum();
            format!(
                "case {i}: view at {:.2} deg from the thread axis, near_axis={}",
                d.abs().acos().to_degrees(),
                c.near_axis
            )
        };
        println!(
            "{fabric:?}, {gpu_mode:?}, {quadrature:?}\n  GPU vs f64 twin: worst {:.2e} ({})\n  twin vs SG-lit quadrature: RMSE {:.2}%, worst {:.2}% ({})",
            worst_twin.0,
            describe(worst_twin.1),
            100.0 * rmse,
            100.0 * worst_method.0,
            describe(worst_method.1)
        );
        // fp32 arithmetic, A&S erf/Bessel, texture filtering: measured worst 6.4e-5 on lavapipe.
        assert!(
            worst_twin.0 < 2e-3,
            "GPU vs twin {:.3e} at {}",
            worst_twin.0,
            describe(worst_twin.1)
        );
        // The method's own error (docs/method.md §3.7), measured: quadratic pieces on 2
        // intervals, linen RMSE 0.31%, worst 0.99%; satin 0.46%, 1.80%. The paper's 4 linear
        // intervals: linen 1.54%, 2.36%; satin 1.48%, 2.69% (uniform breakpoints near the
        // axis gave 11.7% and 32%).
        let (rmse_bound, worst_bound) = match quadrature.pieces {
            Pieces::Quadratic => (0.01, 0.03),
            Pieces::Linear => (0.03, 0.05),
        };
        assert!(rmse < rmse_bound, "SG method RMSE {:.3}", rmse);
        assert!(
            worst_method.0 < worst_bound,
            "SG method worst {:.3} at {}",
            worst_method.0,
            describe(worst_method.1)
        );
    }
}
