//! The GPU reference pass against the f64 brute force of equation (1): the same sum over the
//! same texels, so they must agree to 1e-4 relative; and the SG-reference variant against the
//! f64 brute force over a map filled with the same SG sum.

use crate::common;

use common::{random_unit, unit};

use std::path::PathBuf;

use rand::SeedableRng;

use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::{FresnelMode, Scattering};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::reference::integrate::{brute_force_env_terms, EnvDirections};
use sgcloth::reference::model::FibreFrame;
use sgcloth::render::{render, LobeSource, Method, SceneSettings};
use sgcloth::sg::Lobe;

/// Random points, f32-exact so the GPU and the f64 reference see the same vectors.
fn points(n: usize) -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let r = |v: [f64; 3]| v.map(|x| x as f32 as f64);
    (0..n)
        .map(|_| {
            let t = random_unit(&mut rng);
            (r(t), r(random_unit(&mut rng)), r(random_unit(&mut rng)))
        })
        .collect()
}

fn texels(points: &[([f64; 3], [f64; 3], [f64; 3])]) -> Vec<GpuGBufferTexel> {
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

fn compare(
    name: &str,
    env: &EnvMap,
    gpu: &[[f32; 4]],
    pts: &[([f64; 3], [f64; 3], [f64; 3])],
    fabric: &Scattering,
) -> f64 {
    let dirs = EnvDirections::new(env.width, env.height);
    let mut worst = 0.0f64;
    for (i, (t, n, v)) in pts.iter().enumerate() {
        let frame = FibreFrame::new(*t, *n).expect("frame");
        let want = brute_force_env_terms(&dirs, env, fabric, &frame, *v).total();
        for c in 0..3 {
            let e = (gpu[i][c] as f64 - want[c]).abs() / want[c].abs().max(1e-30);
            worst = worst.max(e);
        }
        assert_eq!(gpu[i][3], 1.0, "coverage");
    }
    println!("{name}: GPU reference vs f64 brute force, worst relative {worst:.2e}");
    worst
}

#[test]
fn reference_pass_matches_f64_brute_force() {
    reference_matches_brute_force(&[Scattering::linen_plain(), Scattering::satin_charmeuse()]);
}

/// With exact Fresnel (fresnel_terms of model.glsl against fresnel_r_exact/fresnel_t_exact).
#[test]
fn reference_pass_with_exact_fresnel_matches_f64_brute_force() {
    reference_matches_brute_force(&[Scattering {
        fresnel: FresnelMode::Exact,
        ..Scattering::satin_charmeuse()
    }]);
}

fn reference_matches_brute_force(fabrics: &[Scattering]) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error)
        .expect("bundled map")
        .downsample(256);
    let pts = points(24);
    for &fabric in fabrics {
        let out = common::with_gpu(|ctx| {
            render(
                ctx,
                &env,
                &SceneSettings {
                    table: Default::default(),
                    ..SceneSettings::single(
                        pts.len() as u32,
                        1,
                        GBufferInput::Texels(texels(&pts)),
                        fabric,
                        LobeSource::Given(Vec::new()),
                        Default::default(),
                    )
                }
                .with_method(Method::Reference(ReferenceSource::Map)),
            )
            .expect("reference render")
        });
        let worst = compare("map", &env, &out.rgba, &pts, &fabric);
        // The same sum in fp32 (Kahan-compensated) and f64: measured ~1e-6 on lavapipe.
        assert!(worst < 1e-4, "reference pass differs by {worst:e}");
    }
}

#[test]
fn sg_reference_matches_brute_force_of_the_sg_map() {
    let (w, h) = (128u32, 64u32);
    let lobes = vec![
        Lobe {
            axis: unit([0.3, 0.8, 0.5]),
            sharpness: 40.0,
            amplitude: [20.0, 18.0, 15.0],
            source: false,
        },
        Lobe {
            axis: [0.0, 1.0, 0.0],
            sharpness: 1.0,
            amplitude: [0.5, 0.7, 1.0],
            source: false,
        },
        Lobe {
            axis: unit([-0.5, -0.2, 0.8]),
            sharpness: 5.0,
            amplitude: [0.8, 0.4, 0.2],
            source: false,
        },
    ];
    // The map the SG-reference integrates: the SG sum at every texel centre.
    let mut sg_map = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let mut c = [0.0f64; 3];
            for l in &lobes {
                let v = l.eval(d);
                for k in 0..3 {
                    c[k] += v[k];
                }
            }
            sg_map.texels[(j * w + i) as usize] = c.map(|x| x as f32);
        }
    }
    let pts = points(16);
    let fabric = Scattering::linen_plain();
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &EnvMap::constant(w, h, [0.0; 3]),
            &SceneSettings {
                table: Default::default(),
                ..SceneSettings::single(
                    pts.len() as u32,
                    1,
                    GBufferInput::Texels(texels(&pts)),
                    fabric,
                    LobeSource::Given(lobes.clone()),
                    Default::default(),
                )
            }
            .with_method(Method::Reference(ReferenceSource::Lobes)),
        )
        .expect("sg-reference render")
    });
    let worst = compare("sg", &sg_map, &out.rgba, &pts, &fabric);
    // fp32 SG evaluation per texel on top of the same sum: measured ~1e-6 on lavapipe.
    assert!(worst < 1e-4, "sg-reference differs by {worst:e}");
}

/// A second run of one reference pass integrates anew: the same image, not twice it (the pass
/// once added each run to the previous one).
#[test]
fn a_second_run_of_one_pass_gives_the_same_image() {
    use sgcloth::frame::submit;
    use sgcloth::gpu::Timestamps;
    use sgcloth::passes::gbuffer::GBufferPass;
    use sgcloth::passes::reference::ReferencePass;

    let mut env = EnvMap::constant(16, 8, [0.2, 0.3, 0.4]);
    env.texels[37] = [50.0, 40.0, 30.0];
    let pts = points(8);
    let fabric = Scattering::linen_plain();
    let settings = SceneSettings {
        table: Default::default(),
        ..SceneSettings::single(
            pts.len() as u32,
            1,
            GBufferInput::Texels(texels(&pts)),
            fabric,
            LobeSource::Given(Vec::new()),
            Default::default(),
        )
    };
    let (first, second) = common::with_gpu(|ctx| {
        let (w, h) = (settings.width, settings.height);
        let input = &settings.objects[0].gbuffer;
        let gbuffer = GBufferPass::new(ctx, w, h, input, None).expect("gbuffer");
        let mut timestamps = Timestamps::new(ctx);
        submit(ctx, &mut timestamps, |rec| gbuffer.record(rec)).expect("gbuffer pass");
        let mut pass =
            ReferencePass::new(ctx, &gbuffer, &env, &[], ReferenceSource::Map).expect("pass");
        let fabric = sgcloth::fabric::Fabric::from(fabric);
        pass.run(&mut timestamps, &fabric, |_, _| {})
            .expect("first run");
        let first = pass.result().expect("first result");
        pass.run(&mut timestamps, &fabric, |_, _| {})
            .expect("second run");
        (first, pass.result().expect("second result"))
    });
    assert!(first.iter().any(|p| p[0] > 0.0), "{first:?}");
    assert_eq!(first, second, "the second run differs from the first");
    let worst = compare("map, run twice", &env, &second, &pts, &fabric);
    assert!(
        worst < 1e-4,
        "second run differs from the brute force by {worst:e}"
    );
}
