//! Convergence of the SG method's two errors, each against the GPU reference pass on the
//! built-in sphere: the fit's error (SG-reference vs reference) falls as the lobe count grows
//! on a smooth map, and the closed form's error (SG vs SG-reference with the same lobes)
//! falls as the quadrature intervals grow.

use crate::common;

use std::path::PathBuf;

use sgcloth::accuracy::compare;
use sgcloth::config::{Camera, FitConfig, Pieces, ShadeConfig, Shape};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::render::{render, LobeSource, Method, SceneSettings};

fn sphere(size: u32, fabric: Scattering, lobes: LobeSource, intervals: u32) -> SceneSettings {
    SceneSettings::single(
        size,
        size,
        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric,
        lobes,
        ShadeConfig {
            intervals,
            ..ShadeConfig::default()
        },
    )
}

#[test]
fn fit_error_falls_as_lobe_count_grows_on_a_smooth_map() {
    let env = common::smooth_map(256, 128);
    let fabric = Scattering::linen_plain();
    let errors: Vec<(usize, f64)> = common::with_gpu(|ctx| {
        let base = sphere(24, fabric, LobeSource::Fit(FitConfig::default()), 4);
        let reference = render(
            ctx,
            &env,
            &base
                .clone()
                .with_method(Method::Reference(ReferenceSource::Map)),
        )
        .expect("reference");
        [1usize, 2, 4, 8, 16]
            .iter()
            .map(|&j| {
                let settings = SceneSettings {
                    lobes: LobeSource::Fit(FitConfig {
                        lobes: j,
                        ..FitConfig::default()
                    }),
                    ..base.clone()
                };
                let sg_ref = render(
                    ctx,
                    &env,
                    &settings
                        .clone()
                        .with_method(Method::Reference(ReferenceSource::Lobes)),
                )
                .expect("sg-reference");
                (j, compare(&sg_ref.rgba, &reference.rgba).relative_rmse)
            })
            .collect()
    });
    println!("fit error (SG-reference vs reference) by lobe count: {errors:?}");
    for w in errors.windows(2) {
        assert!(
            w[1].1 <= w[0].1 * 1.05,
            "more lobes must not fit worse: {:?} -> {:?}",
            w[0],
            w[1]
        );
    }
    let (first, last) = (errors[0].1, errors[errors.len() - 1].1);
    assert!(
        last < 0.25 * first,
        "16 lobes should cut the error of 1 by 4x or more: {first} -> {last}"
    );
}

#[test]
fn integration_error_falls_as_intervals_grow() {
    // Lobes fitted to the bundled map (a sun included); the SG-reference integrates them over
    // a 1024 x 512 grid of directions (0.35 degree texels), finer than the narrowest lobe.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error).expect("bundled map");
    let grid = EnvMap::constant(1024, 512, [0.0; 3]);
    for (name, fabric) in [
        ("linen", Scattering::linen_plain()),
        ("satin", Scattering::satin_charmeuse()),
    ] {
        let counts = [1u32, 2, 4, 8, 16];
        let errors: Vec<Vec<(u32, f64)>> = common::with_gpu(|ctx| {
            let (fit, _) = sgcloth::render::fit(ctx, &env, FitConfig::default()).expect("fit");
            let lobes = LobeSource::Given(fit.lobes);
            let base = sphere(20, fabric, lobes, 4);
            let sg_ref = render(
                ctx,
                &grid,
                &base
                    .clone()
                    .with_method(Method::Reference(ReferenceSource::Lobes)),
            )
            .expect("sg-reference");
            Pieces::ALL
                .iter()
                .map(|&pieces| {
                    counts
                        .iter()
                        .map(|&k| {
                            let settings = base.clone().with_shade(ShadeConfig {
                                intervals: k,
                                pieces,
                                ..ShadeConfig::default()
                            });
                            let out = render(ctx, &grid, &settings).expect("sg render");
                            (k, compare(&out.rgba, &sg_ref.rgba).relative_rmse)
                        })
                        .collect()
                })
                .collect()
        });
        for (pieces, errors) in Pieces::ALL.iter().zip(&errors) {
            println!(
                "{name}, {} pieces: integration error (SG vs SG-reference) by intervals: \
                 {errors:?}",
                pieces.name()
            );
            for w in errors.windows(2) {
                assert!(
                    w[1].1 <= w[0].1 * 1.05,
                    "{}: more intervals must not integrate worse: {:?} -> {:?}",
                    pieces.name(),
                    w[0],
                    w[1]
                );
            }
        }
        let (quadratic, linear) = (&errors[0], &errors[1]);
        let (first, last) = (linear[0].1, linear[linear.len() - 1].1);
        assert!(
            last < 0.5 * first,
            "16 linear intervals should halve the error of 1 or better: {first} -> {last}"
        );
        // The default (quadratic pieces on 2 intervals) integrates at least as well as the
        // paper's 4 linear intervals (measured: linen 0.095% against 0.19%, satin 0.072%
        // against 0.15%; both kinds level off near 0.05-0.07%, the table's and fp32's floor).
        let default = ShadeConfig::default().intervals;
        let of = |e: &Vec<(u32, f64)>, k: u32| e.iter().find(|p| p.0 == k).map(|p| p.1);
        let (q, l) = (of(quadratic, default), of(linear, 4));
        assert!(
            q <= l,
            "quadratic pieces on {default} intervals {q:?} vs 4 linear intervals {l:?}"
        );
    }
}
