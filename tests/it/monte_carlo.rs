//! The Monte Carlo baseline: it estimates exactly the reference pass's sum, so its error
//! against the reference falls as 1/sqrt(N); a black map gives exactly 0; bad sample
//! counts are rejected by name.

use crate::common;

use std::path::PathBuf;

use sgcloth::accuracy::compare;
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::passes::azimuthal_table::TableConfig;
use sgcloth::passes::gbuffer::{Camera, Shape};
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::passes::sg_fit::FitConfig;
use sgcloth::passes::shade::ShadeConfig;
use sgcloth::render::{
    render_monte_carlo, render_reference, GBufferInput, LobeSource, RenderSettings,
};

fn sunrise(width: u32) -> EnvMap {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    envmap::load(&path, NonFinitePolicy::Error)
        .expect("bundled map")
        .downsample(width)
}

fn sphere(size: u32, fabric: Fabric) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        gbuffer: GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric,
        lobes: LobeSource::Fit(FitConfig::default()),
        shade: ShadeConfig::default(),
        table: TableConfig::default(),
    }
}

/// Least-squares slope of ln(error) against ln(N).
fn log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x.ln(), b + y.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x.ln() - mx) * (y.ln() - my), b + (x.ln() - mx).powi(2))
    });
    num / den
}

#[test]
fn monte_carlo_error_falls_as_one_over_sqrt_n() {
    let env = sunrise(128);
    for (name, fabric) in [
        ("linen", Fabric::linen_plain()),
        ("satin", Fabric::satin_charmeuse()),
    ] {
        let settings = sphere(24, fabric);
        let points: Vec<(f64, f64)> = common::with_gpu(|ctx| {
            let reference = render_reference(ctx, &env, &settings, ReferenceSource::Map, |_, _| {})
                .expect("reference");
            [16u32, 64, 256, 1024]
                .iter()
                .map(|&n| {
                    // Mean relative RMSE over independent streams.
                    let seeds = 6;
                    let e: f64 = (0..seeds)
                        .map(|s| {
                            let mc = render_monte_carlo(ctx, &env, &settings, n, 100 + s)
                                .expect("monte carlo");
                            assert_eq!(
                                mc.rgba.iter().map(|p| p[3] > 0.0).collect::<Vec<_>>(),
                                reference
                                    .rgba
                                    .iter()
                                    .map(|p| p[3] > 0.0)
                                    .collect::<Vec<_>>(),
                                "coverage"
                            );
                            compare(&mc.rgba, &reference.rgba).relative_rmse
                        })
                        .sum::<f64>()
                        / seeds as f64;
                    (n as f64, e)
                })
                .collect()
        });
        let slope = log_slope(&points);
        println!("{name}: Monte Carlo relative RMSE by N {points:?}, log-log slope {slope:.3}");
        assert!(
            (-0.65..=-0.35).contains(&slope),
            "{name}: error should fall as N^-1/2, slope {slope}"
        );
        for w in points.windows(2) {
            let ratio = w[0].1 / w[1].1;
            assert!(
                (1.4..=2.9).contains(&ratio),
                "{name}: 4x the samples should halve the error: {:?} -> {:?}",
                w[0],
                w[1]
            );
        }
    }
}

#[test]
fn monte_carlo_of_a_black_map_is_zero_and_bad_sample_counts_fail() {
    let env = EnvMap::constant(64, 32, [0.0; 3]);
    let settings = sphere(16, Fabric::linen_plain());
    common::with_gpu(|ctx| {
        let out = render_monte_carlo(ctx, &env, &settings, 64, 1).expect("black map");
        assert!(out
            .rgba
            .iter()
            .filter(|p| p[3] > 0.0)
            .all(|p| p[0] == 0.0 && p[1] == 0.0 && p[2] == 0.0));
        for bad in [0u32, (1 << 20) + 1] {
            let e = render_monte_carlo(ctx, &env, &settings, bad, 1)
                .expect_err("bad sample count must fail")
                .to_string();
            assert!(e.contains("samples") && e.contains(&bad.to_string()), "{e}");
        }
    });
}
