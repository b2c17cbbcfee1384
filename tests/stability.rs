//! Hard cases stay finite, non-negative and correct: grazing angles, threads pointing at the
//! camera, sharpness from 1e-4 to 1e6, fabric extremes, table edges, degenerate G-buffers,
//! and random batches (seeded; the seed is printed and `SGCLOTH_SEED` overrides it).
//!
//! Every case is shaded on the GPU one term at a time (the terms are specialization
//! constants) and compared per term with the f64 twin of the shade pass (fp32 and texture
//! error) and with the fine-quadrature SG-lit integral of the same lobes (the method's error).

mod common;

use rand::{Rng, SeedableRng};

use sgcloth::envmap::EnvMap;
use sgcloth::fabric::Fabric;
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::azimuthal_table::TableConfig;
use sgcloth::passes::shade::{ShadeConfig, Terms};
use sgcloth::reference::integrate::{sg_lit_terms, Accuracy};
use sgcloth::reference::model::{self, FibreFrame};
use sgcloth::reference::sg_closed::{self, LambdaPhi, TableAzimuthal};
use sgcloth::render::{render, GBufferInput, LobeSource, RenderSettings};
use sgcloth::sg::Lobe;

const TERM_NAMES: [&str; 3] = ["surface", "volume", "isotropic"];

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

fn random_unit(rng: &mut impl Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let l2: f64 = v.iter().map(|x| x * x).sum();
        if (0.01..1.0).contains(&l2) {
            return unit(v);
        }
    }
}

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
    fabric: Fabric,
}

fn texel(p: &Point) -> GpuGBufferTexel {
    let f = |v: [f64; 3], w: f32| [v[0] as f32, v[1] as f32, v[2] as f32, w];
    GpuGBufferTexel {
        normal_coverage: f(p.n, 1.0),
        tangent: f(p.t, 0.0),
        view: f(p.v, 0.0),
    }
}

/// GPU radiance of every point, per term (surface, volume, isotropic).
fn gpu_terms(ctx: &std::sync::Arc<sgcloth::gpu::Context>, case: &Case) -> Vec<[[f64; 3]; 3]> {
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    let texels: Vec<GpuGBufferTexel> = case.points.iter().map(texel).collect();
    let mut out = vec![[[0.0; 3]; 3]; texels.len()];
    for term in 0..3 {
        let terms = Terms {
            surface: term == 0,
            volume: term == 1,
            isotropic: term == 2,
        };
        let r = render(
            ctx,
            &env,
            &RenderSettings {
                width: texels.len() as u32,
                height: 1,
                gbuffer: GBufferInput::Texels(texels.clone()),
                fabric: case.fabric,
                lobes: LobeSource::Given(case.lobes.clone()),
                shade: ShadeConfig {
                    terms,
                    ..ShadeConfig::default()
                },
                table: TableConfig::default(),
            },
        )
        .expect("render");
        for (i, p) in r.rgba.iter().enumerate() {
            out[i][term] = [p[0] as f64, p[1] as f64, p[2] as f64];
        }
    }
    out
}

fn parts(t: &model::Terms) -> [[f64; 3]; 3] {
    [t.surface, t.volume_gaussian, t.volume_isotropic]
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
                        TERM_NAMES[k]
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
                ShadeConfig::default().intervals,
                LambdaPhi::PerNode,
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
                        TERM_NAMES[k]
                    ));
                }
                if e_method > method_tol {
                    failures.push(format!(
                        "{at}: {} twin {tw:.6e} vs SG-lit {ex:.6e}",
                        TERM_NAMES[k]
                    ));
                }
            }
        }
    }
    for k in 0..3 {
        println!(
            "{:>9}: GPU vs twin worst {:.2e} at {}; method worst {:.2}% at {}",
            TERM_NAMES[k],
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

fn presets() -> [(&'static str, Fabric); 2] {
    [
        ("linen", Fabric::linen_plain()),
        ("satin", Fabric::satin_charmeuse()),
    ]
}

fn lobe(axis: [f64; 3], sharpness: f64) -> Lobe {
    Lobe {
        axis: unit(axis),
        sharpness,
        amplitude: [1.0, 0.8, 0.6],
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
    check(&cases, 2e-3, 0.25);
}
