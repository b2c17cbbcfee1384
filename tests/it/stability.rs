//! Hard cases stay finite, non-negative and correct: grazing angles, threads pointing at the
//! camera, sharpness from 1e-4 to 1e6, fabric extremes, table edges, degenerate G-buffers,
//! and random batches (seeded; the seed is printed and `SGCLOTH_SEED` overrides it).
//!
//! Every case is shaded on the GPU one term at a time (the terms are specialization
//! constants) and compared per term with the f64 twin of the shade pass (fp32 and texture
//! error) and with the fine-quadrature SG-lit integral of the same lobes (the method's error).

#![allow(clippy::needless_range_loop)]

use crate::common;

use common::{random_unit, unit};

use rand::{Rng, SeedableRng};

use sgcloth::config::{Effects, ShadeConfig, TableConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::Scattering;
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::model::terms::{PerTerm, Term};
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::reference::integrate::{sg_lit_terms, Accuracy};
use sgcloth::reference::model::FibreFrame;
use sgcloth::reference::sg_closed::{self, TableAzimuthal};
use sgcloth::render::{render, LobeSource, SceneSettings};
use sgcloth::sg::Lobe;

/// GPU against the f64 twin, relative to the term plus 1e-3 of the point's total. The worst
/// measured on lavapipe is 2.1e-3, the surface term at eta = 1.001, where the Fresnel
/// polynomial's alternating coefficients (sum of magnitudes ~32) cancel in fp32; elsewhere
/// below 1.3e-4.
const TWIN_TOL: f64 = 5e-3;
/// The method (f64 twin) against the SG-lit quadrature, relative to the term plus 5% of the
/// point's total. Worst measured: 11.9%, the isotropic term of a lambda = 1 lobe at 0.01 deg
/// from the thread axis with the view 0.005 deg from it; elsewhere below 6.3%.
const METHOD_TOL: f64 = 0.2;

/// `axis` tilted by `deg` degrees toward a direction perpendicular to it.
fn tilt(axis: [f64; 3], deg: f64, toward: [f64; 3]) -> [f64; 3] {
    let d: f64 = (0..3).map(|k| toward[k] * axis[k]).sum();
    let perp = unit(std::array::from_fn(|k| toward[k] - d * axis[k]));
    let a = deg.to_radians();
    std::array::from_fn(|k| a.cos() * axis[k] + a.sin() * perp[k])
}

#[derive(Clone, Copy, Debug)]
struct Point {
    t: [f64; 3],
    n: [f64; 3],
    v: [f64; 3],
}

/// One batch: points shaded with the same lobes and fabric.
struct Case {
    name: String,
    points: Vec<Point>,
    lobes: Vec<Lobe>,
    fabric: Scattering,
}

fn texel(p: &Point) -> GpuGBufferTexel {
    let f = |v: [f64; 3], w: f32| [v[0] as f32, v[1] as f32, v[2] as f32, w];
    GpuGBufferTexel {
        normal_coverage: f(p.n, 1.0),
        tangent: f(p.t, 0.0),
        view: f(p.v, 0.0),
        albedo: [0.0; 4],
    }
}

/// GPU radiance of every point, per term (indexed by [`Term`]).
fn gpu_terms(
    ctx: &std::sync::Arc<sgcloth::gpu::Context>,
    case: &Case,
) -> Vec<[[f64; 3]; Term::COUNT]> {
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    let texels: Vec<GpuGBufferTexel> = case.points.iter().map(texel).collect();
    let mut out = vec![[[0.0; 3]; Term::COUNT]; texels.len()];
    for term in Term::ALL {
        let effects = Effects {
            terms: PerTerm::from_fn(|t| t == term),
            fresnel: true,
        };
        let r = render(
            ctx,
            &env,
            &SceneSettings::single(
                texels.len() as u32,
                1,
                GBufferInput::Texels(texels.clone()),
                case.fabric,
                LobeSource::Given(case.lobes.clone()),
                ShadeConfig {
                    effects,
                    ..ShadeConfig::default()
                },
            ),
        )
        .expect("render");
        for (i, p) in r.rgba.iter().enumerate() {
            out[i][term.index()] = [p[0] as f64, p[1] as f64, p[2] as f64];
        }
    }
    out
}

fn parts(t: &sgcloth::model::terms::Terms) -> [[f64; 3]; Term::COUNT] {
    t.0
}

fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Worst errors found, per term: (relative error, where).
#[derive(Default)]
struct Worst {
    twin: [(f64, String); 3],
    method: [(f64, String); 3],
}

impl Worst {
    fn note(slot: &mut (f64, String), e: f64, at: String) {
        if e > slot.0 {
            *slot = (e, at);
        }
    }
}

/// Runs the cases; checks finiteness and signs always, the GPU against the twin to `twin_tol`
/// and the twin against the SG-lit integral to `method_tol` (both relative to the point's
/// total, so that a term negligible beside the others does not count as a large error).
fn check(cases: &[Case], twin_tol: f64, method_tol: f64) -> Worst {
    let table = TableConfig::default();
    let cpu_table = TableAzimuthal::exact(
        table.lambda_min as f64,
        table.lambda_max as f64,
        table.lambda_samples as usize,
        table.u_samples as usize,
    );
    let gpu: Vec<Vec<[[f64; 3]; 3]>> =
        common::with_gpu(|ctx| cases.iter().map(|c| gpu_terms(ctx, c)).collect());
    let mut worst = Worst::default();
    let mut failures = Vec::new();
    for (case, gpu) in cases.iter().zip(&gpu) {
        for (i, p) in case.points.iter().enumerate() {
            // The references see the GPU's inputs: the f32-rounded vectors.
            let r = |v: [f64; 3]| v.map(|x| x as f32 as f64);
            let p = &Point {
                t: r(p.t),
                n: r(p.n),
                v: r(p.v),
            };
            let at = format!("{} #{i} (t={:.5?}, v={:.5?})", case.name, p.t, p.v);
            for (k, term) in gpu[i].iter().enumerate() {
                if !term.iter().all(|x| x.is_finite() && *x >= 0.0) {
                    failures.push(format!(
                        "{at}: {} not finite/non-negative: {term:?}",
                        Term::ALL[k].name()
                    ));
                }
            }
            let Some(frame) = FibreFrame::new(p.t, p.n) else {
                continue;
            };
            let twin = parts(&sg_closed::shade(
                &case.lobes,
                &case.fabric,
                &frame,
                p.v,
                ShadeConfig::default().quadrature(),
                ShadeConfig::default().lambda_phi.into(),
                &cpu_table,
            ));
            let exact = parts(&sg_lit_terms(
                &case.lobes,
                &case.fabric,
                &frame,
                p.v,
                Accuracy::FAST,
            ));
            let total: f64 = exact.iter().map(|t| lum(*t)).sum();
            let floor = 1e-6 * total + 1e-300;
            for k in 0..3 {
                let (g, tw, ex) = (lum(gpu[i][k]), lum(twin[k]), lum(exact[k]));
                let e_twin = (g - tw).abs() / (tw.abs() + 1e-3 * total).max(floor);
                let e_method = (tw - ex).abs() / (ex.abs() + 0.05 * total).max(floor);
                Worst::note(&mut worst.twin[k], e_twin, at.clone());
                Worst::note(&mut worst.method[k], e_method, at.clone());
                if e_twin > twin_tol {
                    failures.push(format!(
                        "{at}: {} GPU {g:.6e} vs twin {tw:.6e}",
                        Term::ALL[k].name()
                    ));
                }
                if e_method > method_tol {
                    failures.push(format!(
                        "{at}: {} twin {tw:.6e} vs SG-lit {ex:.6e}",
                        Term::ALL[k].name()
                    ));
                }
            }
        }
    }
    for k in 0..3 {
        println!(
            "{:>9}: GPU vs twin worst {:.2e} at {}; method worst {:.2}% at {}",
            Term::ALL[k].name(),
            worst.twin[k].0,
            worst.twin[k].1,
            100.0 * worst.method[k].0,
            worst.method[k].1
        );
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    worst
}

fn presets() -> [(&'static str, Scattering); 2] {
    [
        ("linen", Scattering::linen_plain()),
        ("satin", Scattering::satin_charmeuse()),
    ]
}

fn lobe(axis: [f64; 3], sharpness: f64) -> Lobe {
    Lobe {
        axis: unit(axis),
        sharpness,
        amplitude: [1.0, 0.8, 0.6],
        source: false,
    }
}

#[test]
fn grazing_views_and_lights() {
    let t = unit([0.3, 0.9, -0.2]);
    let n = unit([0.9, -0.3, 0.1]);
    let side = unit([0.2, 0.1, 0.97]);
    let mut cases = Vec::new();
    for (fname, fabric) in presets() {
        for &lambda in &[1.0, 100.0, 1e4] {
            let mut points = Vec::new();
            for sign in [1.0, -1.0] {
                for deg in [0.0, 0.005, 0.01] {
                    let v = tilt(t.map(|x| sign * x), deg, side);
                    points.push(Point { t, n, v });
                }
            }
            // Lobes at 0.01 deg from either end of the thread: both poles at once.
            let lobes = vec![
                lobe(tilt(t, 0.01, n), lambda),
                lobe(tilt(t.map(|x| -x), 0.01, n), lambda),
            ];
            cases.push(Case {
                name: format!("grazing {fname} lambda={lambda}"),
                points,
                lobes,
                fabric,
            });
        }
    }
    check(&cases, TWIN_TOL, METHOD_TOL);
}

fn seed() -> u64 {
    let seed = std::env::var("SGCLOTH_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20261214);
    println!("seed {seed} (set SGCLOTH_SEED to reproduce)");
    seed
}

fn random_points(rng: &mut impl Rng, n: usize) -> Vec<Point> {
    (0..n)
        .map(|_| Point {
            t: random_unit(rng),
            n: random_unit(rng),
            v: random_unit(rng),
        })
        .collect()
}

#[test]
fn sharpness_axes_and_table_edges() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed());
    let t = unit([0.0, 1.0, 0.0]);
    let n = unit([0.0, 0.0, 1.0]);
    let v = unit([0.5, 0.3, 0.81]);
    let mut cases = Vec::new();
    for (fname, fabric) in presets() {
        for &lambda in &[1e-4, 1e-2, 1.0, 1e2, 1e4, 1e6] {
            let mut points = random_points(&mut rng, 6);
            points.push(Point { t, n, v });
            let base = Point { t, n, v };
            // Axis within 0.1 deg of the thread, axis opposite the view, axis at the view's
            // azimuth (u = 0) and opposite it (u = pi), at the same theta.
            let phi_o = v[0].atan2(v[2]);
            let at_azimuth = |phi: f64| unit([phi.sin() * 0.6, 0.8, phi.cos() * 0.6]);
            let lobes = vec![
                lobe(tilt(t, 0.1, n), lambda),
                lobe(v.map(|x| -x), lambda),
                lobe(at_azimuth(phi_o), lambda),
                lobe(at_azimuth(phi_o + std::f64::consts::PI), lambda),
            ];
            let _ = base;
            cases.push(Case {
                name: format!("sharpness {fname} lambda={lambda:e}"),
                points,
                lobes,
                fabric,
            });
        }
    }
    check(&cases, TWIN_TOL, METHOD_TOL);
}

#[test]
fn fabric_extremes() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed() + 1);
    let extremes = [
        (
            "gamma 0.5",
            Scattering::from_degrees(1.5, [0.5; 3], 0.3, 0.5, 0.5),
        ),
        (
            "gamma 60",
            Scattering::from_degrees(1.5, [0.5; 3], 0.3, 60.0, 60.0),
        ),
        (
            "eta 1.001",
            Scattering::from_degrees(1.001, [0.5; 3], 0.3, 12.0, 24.0),
        ),
        (
            "eta 3",
            Scattering::from_degrees(3.0, [0.5; 3], 0.3, 12.0, 24.0),
        ),
        (
            "kd 0",
            Scattering::from_degrees(1.46, [0.5; 3], 0.0, 12.0, 24.0),
        ),
        (
            "kd 1",
            Scattering::from_degrees(1.46, [0.5; 3], 1.0, 12.0, 24.0),
        ),
        (
            "albedo 0",
            Scattering::from_degrees(1.46, [0.0; 3], 0.3, 12.0, 24.0),
        ),
        (
            "albedo 1",
            Scattering::from_degrees(1.46, [1.0; 3], 0.3, 2.5, 5.0),
        ),
    ];
    let mut cases = Vec::new();
    for (name, fabric) in extremes {
        let fabric = fabric.expect("valid extreme fabric");
        let mut points = random_points(&mut rng, 8);
        // Two views near the thread axis.
        for deg in [0.5, 5.0] {
            let t = random_unit(&mut rng);
            let side = random_unit(&mut rng);
            points.push(Point {
                t,
                n: side,
                v: tilt(t, deg, side),
            });
        }
        let lobes: Vec<Lobe> = (0..4)
            .map(|_| lobe(random_unit(&mut rng), 10f64.powf(rng.gen_range(-1.0..3.5))))
            .collect();
        cases.push(Case {
            name: name.to_string(),
            points,
            lobes,
            fabric,
        });
    }
    let worst = check(&cases, TWIN_TOL, METHOD_TOL);
    let _ = worst;
}

#[test]
fn one_and_sixty_four_lobes() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed() + 2);
    let mut cases = Vec::new();
    for (fname, fabric) in presets() {
        for j in [1usize, 64] {
            let lobes: Vec<Lobe> = (0..j)
                .map(|_| lobe(random_unit(&mut rng), 10f64.powf(rng.gen_range(-1.0..3.0))))
                .collect();
            cases.push(Case {
                name: format!("J={j} {fname}"),
                points: random_points(&mut rng, if j == 1 { 24 } else { 4 }),
                lobes,
                fabric,
            });
        }
    }
    check(&cases, TWIN_TOL, METHOD_TOL);
}

#[test]
fn random_fabrics_views_and_lobes() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed() + 3);
    let mut cases = Vec::new();
    for k in 0..6 {
        let fabric = Scattering::from_degrees(
            rng.gen_range(1.01..2.5),
            [
                rng.gen_range(0.0..1.0),
                rng.gen_range(0.0..1.0),
                rng.gen_range(0.0..1.0),
            ],
            rng.gen_range(0.0..1.0),
            rng.gen_range(1.0..40.0),
            rng.gen_range(1.0..50.0),
        )
        .expect("random fabric in range");
        let lobes: Vec<Lobe> = (0..3)
            .map(|_| lobe(random_unit(&mut rng), 10f64.powf(rng.gen_range(-2.0..4.0))))
            .collect();
        cases.push(Case {
            name: format!("random #{k} {fabric:?}"),
            points: random_points(&mut rng, 12),
            lobes,
            fabric,
        });
    }
    check(&cases, TWIN_TOL, METHOD_TOL);
}

/// Degenerate G-buffer texels give a defined result: coverage 0 for a zero, NaN or infinite
/// tangent or view (never NaN); any normal (zero, NaN, parallel to the tangent) gives the
/// same radiance as a perpendicular one, since the model depends on the tangent and view
/// only; huge and tiny finite vectors work; a view along the tangent is finite.
#[test]
fn degenerate_gbuffer_texels() {
    let t = [0.3f32, 0.8, 0.2];
    let v = [0.1f32, 0.2, 0.97];
    let n_good = [0.9f32, -0.3, -0.1];
    let tx = |n: [f32; 3], t: [f32; 3], v: [f32; 3], a: f32| GpuGBufferTexel {
        normal_coverage: [n[0], n[1], n[2], a],
        tangent: [t[0], t[1], t[2], 0.0],
        view: [v[0], v[1], v[2], 0.0],
        albedo: [0.0; 4],
    };
    let nan = f32::NAN;
    let inf = f32::INFINITY;
    let texels = vec![
        tx(n_good, t, v, 1.0),          // 0 reference
        tx([0.0; 3], t, v, 1.0),        // 1 zero normal
        tx([nan, 0.0, 0.0], t, v, 1.0), // 2 NaN normal
        tx(t, t, v, 1.0),               // 3 normal parallel to the tangent
        tx(
            n_good.map(|x| x * 1e20),
            t.map(|x| x * 1e20),
            v.map(|x| x * 1e-20),
            1.0,
        ), // 4 scales
        tx(n_good, [0.0; 3], v, 1.0),   // 5 zero tangent
        tx(n_good, [nan, 1.0, 0.0], v, 1.0), // 6 NaN tangent
        tx(n_good, [inf, 1.0, 0.0], v, 1.0), // 7 infinite tangent
        tx(n_good, t, [0.0; 3], 1.0),   // 8 zero view
        tx(n_good, t, [nan, 0.0, 1.0], 1.0), // 9 NaN view
        tx(n_good, t, v, 0.0),          // 10 coverage 0
        tx(n_good, t, t, 1.0),          // 11 view along the tangent
        tx(n_good, t, t.map(|x| -x), 1.0), // 12 view against the tangent
        tx(n_good, t, v, nan),          // 13 NaN coverage
    ];
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    let lobes = vec![lobe([0.2, 0.9, 0.3], 30.0), lobe([-0.5, 0.1, 0.8], 2.0)];
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &env,
            &SceneSettings::single(
                texels.len() as u32,
                1,
                GBufferInput::Texels(texels.clone()),
                Scattering::linen_plain(),
                LobeSource::Given(lobes),
                ShadeConfig::default(),
            ),
        )
        .expect("render")
    });
    let px = &out.rgba;
    for (i, p) in px.iter().enumerate() {
        assert!(
            p.iter().all(|x| x.is_finite() && *x >= 0.0),
            "texel {i}: {p:?}"
        );
    }
    let reference = px[0];
    assert!(reference[0] > 0.0 && reference[3] == 1.0);
    for i in [1, 2, 3, 4] {
        let d: f32 = (0..3).map(|c| (px[i][c] - reference[c]).abs()).sum();
        let scale: f32 = reference[..3].iter().sum();
        assert!(d <= 2e-5 * scale, "texel {i}: {:?} vs {reference:?}", px[i]);
        assert_eq!(px[i][3], 1.0, "texel {i} coverage");
    }
    for i in [5, 6, 7, 8, 9, 10, 13] {
        assert_eq!(px[i], [0.0; 4], "texel {i} must be background");
    }
    for i in [11, 12] {
        assert!(px[i][0] > 0.0 && px[i][3] == 1.0, "texel {i}: {:?}", px[i]);
    }
}

/// White furnace: under a constant environment of radiance 1 the rendered radiance is the
/// directional albedo `Integral f_s cos(theta_i) dw_i` of the model. The constant is one lobe
/// of sharpness 1e-4 (within 2e-4 of 1 everywhere). The model as specified does not
/// conserve energy (the paper's Table 1 albedos unscaled, `1/cos^2(theta_d)`): its albedo
/// ranges from 2.9 to 20 over these views for the presets, largest with the view along the thread, and is
/// reported, not clamped.
#[test]
fn white_furnace_matches_directional_albedo() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed() + 4);
    let constant = vec![Lobe {
        axis: [0.0, 1.0, 0.0],
        sharpness: 1e-4,
        amplitude: [1.0; 3],
        source: false,
    }];
    let mut points = random_points(&mut rng, 10);
    for deg in [0.01, 1.0, 10.0, 45.0, 89.99] {
        let t = random_unit(&mut rng);
        let side = random_unit(&mut rng);
        points.push(Point {
            t,
            n: side,
            v: tilt(t, deg, side),
        });
    }
    let texels: Vec<GpuGBufferTexel> = points.iter().map(texel).collect();
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    for (name, fabric) in presets() {
        let out = common::with_gpu(|ctx| {
            render(
                ctx,
                &env,
                &SceneSettings::single(
                    texels.len() as u32,
                    1,
                    GBufferInput::Texels(texels.clone()),
                    fabric,
                    LobeSource::Given(constant.clone()),
                    ShadeConfig::default(),
                ),
            )
            .expect("render")
        });
        let mut worst = (0.0f64, 0usize);
        let (mut lo, mut hi) = (f64::MAX, 0.0f64);
        for (i, p) in points.iter().enumerate() {
            let r = |v: [f64; 3]| v.map(|x| x as f32 as f64);
            let frame = FibreFrame::new(r(p.t), r(p.n)).expect("frame");
            let albedo = lum(sgcloth::reference::integrate::directional_albedo(
                &fabric,
                &frame,
                r(p.v),
            ));
            let g = out.rgba[i];
            let got = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
            let e = (got - albedo).abs() / albedo;
            lo = lo.min(albedo);
            hi = hi.max(albedo);
            if e > worst.0 {
                worst = (e, i);
            }
        }
        let d: f64 = (0..3)
            .map(|k| points[worst.1].v[k] * points[worst.1].t[k])
            .sum::<f64>()
            .abs()
            .acos()
            .to_degrees();
        println!(
            "{name}: furnace albedo {lo:.3}..{hi:.3}; GPU vs albedo worst {:.2}% (view {d:.2} deg from the axis)",
            100.0 * worst.0
        );
        // Measured on lavapipe: linen 4.9% (view 0.01 deg from the axis), satin 1.8%.
        assert!(worst.0 < 0.08, "{name}: furnace error {:.3}", worst.0);
    }
}

fn sphere_points() -> Vec<Point> {
    let mut pts = Vec::new();
    for j in 0..6 {
        for i in 0..6 {
            let x = (i as f64 + 0.5) / 6.0 * 2.0 - 1.0;
            let y = 1.0 - (j as f64 + 0.5) / 6.0 * 2.0;
            let r2 = x * x + y * y;
            if r2 < 0.95 {
                let p = [x, y, (1.0 - r2).sqrt()];
                let t = unit([-p[1] * p[0], 1.0 - p[1] * p[1], -p[1] * p[2]]);
                pts.push(Point {
                    t,
                    n: p,
                    v: [0.0, 0.0, 1.0],
                });
            }
        }
    }
    pts
}

/// Hostile maps through the whole pipeline (GPU fit of 10 lobes, table, shade): finite,
/// non-negative radiance, and the relative RMSE against the f64 brute force over the map.
/// Measured on lavapipe (linen, a sphere of 28 points): one hot texel 0.88% (13.2% before
/// the prefiltered fit), constant 4.2%, 2x1 4.2% (fitted as its enlargement), NaN/Inf/negative
/// replaced 3.5% (the last three are the shade pass's own error under broad light: their fit
/// errors are 0.04–0.75%); the black map gives exactly 0.
#[test]
fn hostile_environment_maps() {
    use sgcloth::config::FitConfig;
    use sgcloth::envmap::{load, NonFinitePolicy};
    use sgcloth::reference::integrate::{brute_force_env_terms, EnvDirections};
    let dir = std::env::temp_dir().join(format!("sgcloth-stability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut maps: Vec<(&str, EnvMap, Option<f64>)> = Vec::new();
    // A sun: one texel of 1e5 on black.
    let mut sun = EnvMap::constant(64, 32, [0.0; 3]);
    sun.texels[10 * 64 + 20] = [1e5; 3];
    maps.push(("one hot texel on black", sun, Some(0.02)));
    maps.push((
        "constant (furnace)",
        EnvMap::constant(64, 32, [1.0; 3]),
        Some(0.08),
    ));
    maps.push(("all black", EnvMap::constant(64, 32, [0.0; 3]), None));
    maps.push(("2x1", EnvMap::constant(2, 1, [0.5, 1.0, 2.0]), Some(0.06)));
    // NaN, Inf and negative texels, loaded with the Replace policy.
    let path = dir.join("bad.exr");
    {
        use exr::prelude::*;
        write_rgb_file(&path, 64, 32, |x, y| match (x, y) {
            (3, 3) => (f32::NAN, 1.0, 1.0),
            (7, 9) => (f32::INFINITY, 1.0, 1.0),
            (30, 20) => (-5.0, 1.0, 1.0),
            _ => (1.0, 0.5 + y as f32 / 32.0, 1.0),
        })
        .expect("write map");
    }
    let bad = load(&path, NonFinitePolicy::Replace).expect("Replace loads it");
    assert_eq!(
        (bad.report.nan, bad.report.inf, bad.report.negative),
        (1, 1, 1)
    );
    maps.push(("NaN/Inf/negative, replaced", bad, Some(0.07)));
    let points = sphere_points();
    let texels: Vec<GpuGBufferTexel> = points.iter().map(texel).collect();
    let fabric = Scattering::linen_plain();
    for (name, env, tolerance) in &maps {
        let out = common::with_gpu(|ctx| {
            render(
                ctx,
                env,
                &SceneSettings::single(
                    texels.len() as u32,
                    1,
                    GBufferInput::Texels(texels.clone()),
                    fabric,
                    LobeSource::Fit(FitConfig::default()),
                    ShadeConfig::default(),
                ),
            )
            .expect("render")
        });
        assert!(
            out.rgba
                .iter()
                .all(|p| p.iter().all(|x| x.is_finite() && *x >= 0.0)),
            "{name}: non-finite or negative output"
        );
        // The ground truth of a tiny map is the integral of its piecewise-constant texels, so
        // the brute force runs on its nearest-neighbour enlargement to at least 256 x 128.
        let reference_map = env.enlarge(256);
        let env_ref = &reference_map;
        let dirs = EnvDirections::new(env_ref.width, env_ref.height);
        let (mut sq, mut sq_ref) = (0.0, 0.0);
        for (i, p) in points.iter().enumerate() {
            let r = |v: [f64; 3]| v.map(|x| x as f32 as f64);
            let frame = FibreFrame::new(r(p.t), r(p.n)).expect("frame");
            let reference =
                lum(brute_force_env_terms(&dirs, env_ref, &fabric, &frame, r(p.v)).total());
            let g = out.rgba[i];
            let got = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
            sq += (got - reference).powi(2);
            sq_ref += reference * reference;
        }
        match tolerance {
            None => {
                assert!(
                    out.rgba.iter().all(|p| p[..3] == [0.0; 3]),
                    "{name}: black map lit"
                );
                println!("{name}: all pixels exactly 0");
            }
            Some(tol) => {
                let e = (sq / sq_ref).sqrt();
                println!(
                    "{name}: fit error {:.2}%, render vs brute force relative RMSE {:.2}% (limit {:.0}%)",
                    100.0 * out.fit_error.unwrap_or(f64::NAN),
                    100.0 * e,
                    100.0 * tol
                );
                assert!(e < *tol, "{name}: relative RMSE {e:.3}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A 16384 x 8192 map (the largest accepted) is box-averaged on the host to 4096 x 2048
/// before upload (energy kept), and renders.
#[test]
fn largest_map_is_downsampled_and_renders() {
    use sgcloth::config::FitConfig;
    let (w, h) = (16384u32, 8192u32);
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        let sky = 0.2 + (j as f32 / h as f32);
        for i in 0..w {
            env.texels[(j * w + i) as usize] = [sky, sky, 1.1 * sky];
        }
    }
    env.texels[(2000 * w + 5000) as usize] = [1e6; 3];
    let small = env.for_upload();
    assert_eq!((small.width, small.height), (4096, 2048));
    let rel =
        (small.luminance_integral() - env.luminance_integral()).abs() / env.luminance_integral();
    assert!(rel < 1e-4, "downsampling changed the energy by {rel:e}");
    drop(small);
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &env,
            &SceneSettings::single(
                16,
                16,
                GBufferInput::Shape(
                    sgcloth::config::Shape::Sphere,
                    sgcloth::config::Camera::default_for(sgcloth::config::Shape::Sphere),
                ),
                Scattering::satin_charmeuse(),
                LobeSource::Fit(FitConfig::default()),
                ShadeConfig::default(),
            ),
        )
        .expect("render")
    });
    assert!(out
        .rgba
        .iter()
        .all(|p| p.iter().all(|x| x.is_finite() && *x >= 0.0)));
    assert!(out.rgba.iter().any(|p| p[3] == 1.0), "sphere covers pixels");
}

/// The Monte Carlo pass with every strategy on the hard cases: views within 0.005 degrees of
/// either end of the thread and exactly along it, grazing and degenerate G-buffer texels,
/// fabric extremes (widths 0.01 and 90 degrees, eta 1.001 and 3, k_d 0 and 1, albedo 0), and
/// hostile maps (one hot texel on black, constant, 2 x 1, black), at N = 1, 2 and 257 (MIS
/// with one map sample only, one of each, and an odd count): every output finite and
/// non-negative, background exactly 0, a black map exactly 0.
#[test]
fn monte_carlo_hard_cases_stay_finite() {
    use sgcloth::config::FitConfig;
    use sgcloth::passes::monte_carlo::Sampling;
    use sgcloth::render::{FrameMode, Method, Renderer};
    let t = unit([0.3, 0.9, -0.2]);
    let n = unit([0.9, -0.3, 0.1]);
    let side = unit([0.2, 0.1, 0.97]);
    let mut texels: Vec<GpuGBufferTexel> = Vec::new();
    for sign in [1.0, -1.0] {
        for deg in [0.0, 0.005, 0.5, 89.5, 90.0] {
            let v = tilt(t.map(|x| sign * x), deg, side);
            texels.push(texel(&Point { t, n, v }));
        }
    }
    let nan = f32::NAN;
    let g = |n: [f32; 3], t: [f32; 3], v: [f32; 3], a: f32| GpuGBufferTexel {
        normal_coverage: [n[0], n[1], n[2], a],
        tangent: [t[0], t[1], t[2], 0.0],
        view: [v[0], v[1], v[2], 0.0],
        albedo: [0.0; 4],
    };
    let (t32, v32) = ([0.3f32, 0.8, 0.2], [0.1f32, 0.2, 0.97]);
    let background = texels.len();
    texels.extend([
        g([0.0; 3], t32, v32, 0.0),                                // coverage 0
        g([0.0; 3], [nan, 1.0, 0.0], v32, 1.0),                    // NaN tangent
        g([0.0; 3], t32, [0.0; 3], 1.0),                           // zero view
        g([0.0; 3], t32, v32, 1.0),                                // zero normal
        g(t32, t32, v32, 1.0),                                     // normal along the tangent
        g([0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], 1.0), // thread and view on +Y
    ]);
    let fabrics = [
        Scattering::linen_plain(),
        Scattering::satin_charmeuse(),
        Scattering::from_degrees(1.001, [0.5; 3], 0.0, 0.01, 0.01).expect("valid"),
        Scattering::from_degrees(3.0, [1.0; 3], 1.0, 90.0, 90.0).expect("valid"),
        Scattering::from_degrees(1.46, [0.0; 3], 0.3, 0.01, 90.0).expect("valid"),
    ];
    let mut sun = EnvMap::constant(64, 32, [0.0; 3]);
    sun.texels[10 * 64 + 20] = [1e5; 3];
    let maps = [
        ("one hot texel on black", sun),
        ("constant", EnvMap::constant(64, 32, [1.0; 3])),
        ("2x1", EnvMap::constant(2, 1, [0.5, 1.0, 2.0])),
        ("black", EnvMap::constant(64, 32, [0.0; 3])),
    ];
    let settings = SceneSettings::single(
        texels.len() as u32,
        1,
        GBufferInput::Texels(texels.clone()),
        Scattering::linen_plain(),
        LobeSource::Fit(FitConfig::default()),
        ShadeConfig::default(),
    );
    common::with_gpu(|ctx| {
        for (map, env) in &maps {
            let method = |sampling, samples| Method::MonteCarlo {
                sampling,
                samples,
                seed: 9,
            };
            let mc = settings.clone().with_method(method(Sampling::Mis, 1));
            let mut pass = Renderer::new(ctx, env, &mc).expect("renderer");
            for (f, fabric) in fabrics.iter().enumerate() {
                for sampling in Sampling::ALL {
                    for samples in [1, 2, 257] {
                        pass.set_method(method(sampling, samples)).expect("method");
                        pass.frame(fabric, FrameMode::ShadeOnly).expect("run");
                        let out = pass.image().expect("read back");
                        let case = format!("{map}, fabric {f}, {sampling}, N = {samples}");
                        for (i, p) in out.iter().enumerate() {
                            assert!(
                                p.iter().all(|x| x.is_finite() && *x >= 0.0),
                                "{case}: texel {i} {p:?}"
                            );
                        }
                        for (i, p) in out.iter().enumerate().skip(background).take(3) {
                            assert_eq!(*p, [0.0; 4], "{case}: texel {i} is background");
                        }
                        if *map == "black" {
                            assert!(out.iter().all(|p| p[..3] == [0.0; 3]), "{case}: lit");
                        }
                    }
                }
            }
        }
    });
}
