//! The shade pass's full-model path (docs/method.md §6.3) on the GPU against its f64 twin
//! (`reference::sg_full`), for Sadeghi's six fabrics over random tangent/normal/view triples,
//! and the twin's error against the exact masked integral of the same lobes.

use crate::common;
use crate::shade::{cases, Case};

use sgcloth::config::{LambdaPhiMode, ShadeConfig, TableConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::Fabric;
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::reference::full::{brute_force_env_full, FullFrames};
use sgcloth::reference::integrate::EnvDirections;
use sgcloth::reference::sg_closed::{LambdaPhi, TableAzimuthal};
use sgcloth::reference::sg_full::shade_full;
use sgcloth::render::{FrameMode, LobeSource, Renderer, SceneSettings};
use sgcloth::sg::Lobe;

pub const SADEGHI: [&str; 6] = [
    "sadeghi-linen-plain",
    "sadeghi-silk-crepe",
    "sadeghi-satin-charmeuse",
    "sadeghi-satin-back",
    "sadeghi-silk-shot",
    "sadeghi-velvet",
];

fn texels(cases: &[Case]) -> Vec<GpuGBufferTexel> {
    cases
        .iter()
        .map(|c| {
            let f = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32, 1.0];
            GpuGBufferTexel {
                normal_coverage: f(c.normal),
                tangent: f(c.tangent),
                view: f(c.view),
            }
        })
        .collect()
}

pub fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Broad lobes and a sharp one, none sharper than a 256 x 128 map resolves (so that the
/// brute force over such a map is the exact integral to well under the method's error).
pub fn lobes() -> Vec<Lobe> {
    let mut l = crate::shade::lobes(11);
    l.retain(|l| l.sharpness < 300.0);
    l.push(Lobe {
        axis: common::unit([0.3, 0.8, 0.5]),
        sharpness: 200.0,
        amplitude: [40.0, 38.0, 35.0],
    });
    l
}

/// The lobes as a lat-long map.
pub fn lobe_map(lobes: &[Lobe], width: u32) -> EnvMap {
    let height = width / 2;
    let mut texels = Vec::with_capacity((width * height) as usize);
    for j in 0..height {
        for i in 0..width {
            let d = EnvMap::direction(width, height, i, j);
            let l = lobes.iter().fold([0.0f64; 3], |acc, lobe| {
                let v = lobe.eval(d);
                [acc[0] + v[0], acc[1] + v[1], acc[2] + v[2]]
            });
            texels.push(l.map(|x| x as f32));
        }
    }
    let mut map = EnvMap::constant(width, height, [0.0; 3]);
    map.texels = texels;
    map
}

#[test]
fn full_model_shading_matches_twin() {
    let cases = cases(21, 60);
    let lobes = lobes();
    let table = TableConfig::default();
    let cpu_table = TableAzimuthal::exact(
        table.lambda_min as f64,
        table.lambda_max as f64,
        table.lambda_samples as usize,
        table.u_samples as usize,
    );
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    let exact_map = lobe_map(&lobes, 256);
    let dirs = EnvDirections::new(exact_map.width, exact_map.height);
    let fabrics: Vec<Fabric> = SADEGHI
        .iter()
        .map(|name| {
            let mut f = Fabric::preset(name).expect("preset");
            f.tangent_samples = 4;
            f
        })
        .collect();
    // One renderer, a frame per fabric: the fabrics share one shade pipeline.
    let images = common::with_gpu(|ctx| {
        let settings = SceneSettings {
            table,
            ..SceneSettings::single(
                cases.len() as u32,
                1,
                GBufferInput::Texels(texels(&cases)),
                fabrics[0].clone(),
                LobeSource::Given(lobes.clone()),
                ShadeConfig {
                    intervals: 4,
                    lambda_phi: LambdaPhiMode::PerNode,
                    ..ShadeConfig::default()
                },
            )
        };
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        fabrics
            .iter()
            .map(|fabric| {
                r.frame(fabric, FrameMode::Full).expect("frame");
                r.image().expect("image")
            })
            .collect::<Vec<_>>()
    });
    for ((name, fabric), gpu) in SADEGHI.iter().zip(&fabrics).zip(&images) {
        let mut worst_twin = (0.0f64, 0usize);
        let (mut sq, mut n) = (0.0, 0usize);
        for (i, c) in cases.iter().enumerate() {
            let frames = FullFrames::new(fabric, c.tangent, c.normal).expect("frame");
            let twin = shade_full(&lobes, &frames, c.view, 4, LambdaPhi::PerNode, &cpu_table);
            let g = gpu[i];
            let g = [g[0] as f64, g[1] as f64, g[2] as f64];
            assert!(
                g.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{name} case {i}: {g:?}"
            );
            let t = lum(twin.total());
            let e = common::rel(lum(g), t, 1e-6 + 1e-4 * t);
            if e > worst_twin.0 {
                worst_twin = (e, i);
            }
            let exact = lum(brute_force_env_full(&dirs, &exact_map, &frames, c.view).total());
            if exact > 1e-3 {
                let r = (t - exact) / exact;
                sq += r * r;
                n += 1;
            }
        }
        let rmse = (sq / n.max(1) as f64).sqrt();
        println!(
            "{name}: GPU vs twin worst {:.2e} (case {}); twin vs exact masked integral \
             (same lobes, 4 tangent samples): RMSE {:.1}% over {n} lit cases",
            worst_twin.0,
            worst_twin.1,
            100.0 * rmse
        );
        assert!(
            worst_twin.0 < 1e-3,
            "{name}: GPU vs twin {:.3e} at case {}",
            worst_twin.0,
            worst_twin.1
        );
        assert!(n > cases.len() / 4, "{name}: only {n} lit cases");
        // The visibility rule's error (measured on this machine, 60 cases, 4 tangent
        // samples, exact integral over a 256 x 128 map): 5.4-7.5% RMSE for five fabrics, 11.9% for velvet, whose pile threads
        // stand along the normal, so that M's azimuth turns fast across every lobe near the
        // zenith (docs/method.md §6.3); the five-point lobe average it replaced gave 12-20%
        // and 161%. Without masking and reweighting the same comparison gives 0.4-0.8%: the
        // closed form in the tilted frames is exact to the paper's error.
        let bound = if *name == "sadeghi-velvet" { 0.18 } else { 0.1 };
        assert!(
            rmse < bound,
            "{name}: SG vs exact masked integral RMSE {rmse:.3}"
        );
    }
}

/// Without masking and reweighting the full model is a weighted sum of the paper's model
/// over tangent samples, so the SG path's only error is the paper method's: the twin against
/// the exact integral of the same lobes (measured 0.44-0.82% RMSE on these cases).
#[test]
fn without_visibility_the_full_model_is_exact_to_the_method() {
    use sgcloth::reference::sg_closed::ExactAzimuthal;
    let cases = cases(23, 24);
    let lobes = lobes();
    let map = lobe_map(&lobes, 256);
    let dirs = EnvDirections::new(map.width, map.height);
    for name in SADEGHI {
        let mut f = Fabric::preset(name).expect("preset");
        f.tangent_samples = 4;
        f.masking = false;
        f.reweighting = false;
        let (mut sq, mut n) = (0.0, 0usize);
        for c in &cases {
            let frames = FullFrames::new(&f, c.tangent, c.normal).expect("frame");
            let sg = shade_full(
                &lobes,
                &frames,
                c.view,
                4,
                LambdaPhi::PerNode,
                &ExactAzimuthal,
            );
            let t = lum(sg.total());
            let e = lum(brute_force_env_full(&dirs, &map, &frames, c.view).total());
            if e > 1e-3 {
                sq += ((t - e) / e).powi(2);
                n += 1;
            }
        }
        let rmse = (sq / n.max(1) as f64).sqrt();
        println!(
            "{name} without visibility: SG vs exact RMSE {:.2}% ({n} cases)",
            100.0 * rmse
        );
        assert!(n >= cases.len() / 2, "{name}: {n} lit cases");
        assert!(rmse < 0.02, "{name}: RMSE {rmse:.4}");
    }
}
