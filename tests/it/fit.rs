//! The SG fit pass: a sun gets its own sharp lobe carrying its energy, the fit is
//! deterministic, more lobes fit better, and every lobe count 1..=64 works.

use crate::common;

use std::f64::consts::PI;

use sgcloth::envmap::EnvMap;
use sgcloth::passes::sg_fit::FitConfig;
use sgcloth::render::fit;

/// A sky gradient with a one-texel sun of radiance 1e5 at texel (sun_i, sun_j).
fn sky_with_sun(w: u32, h: u32, sun_i: u32, sun_j: u32) -> EnvMap {
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let sky = 0.3 + 0.7 * d[1].max(0.0) as f32;
            env.texels[(j * w + i) as usize] = [0.6 * sky, 0.8 * sky, sky];
        }
    }
    env.texels[(sun_j * w + sun_i) as usize] = [1e5, 0.9e5, 0.8e5];
    env
}

fn sg_energy(lambda: f64, mu: f64) -> f64 {
    mu * 2.0 * PI / lambda * (1.0 - (-2.0 * lambda).exp())
}

#[test]
fn a_sun_gets_its_own_lobe() {
    let (w, h) = (256, 128);
    let (si, sj) = (40, 30);
    let env = sky_with_sun(w, h, si, sj);
    let sun_dir = EnvMap::direction(w, h, si, sj);
    let sun_energy = 1e5 * EnvMap::solid_angle(w, h, sj);
    let (result, ms) = common::with_gpu(|ctx| fit(ctx, &env, FitConfig::default()).expect("fit"));
    println!(
        "fit {ms:.1} ms, relative error {:.4}",
        result.relative_error
    );
    let sun = result
        .lobes
        .iter()
        .max_by(|a, b| a.sharpness.total_cmp(&b.sharpness))
        .expect("lobes");
    let cos: f64 = (0..3).map(|k| sun.axis[k] * sun_dir[k]).sum();
    let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
    let energy = sg_energy(sun.sharpness, sun.amplitude[0]);
    println!(
        "sun lobe: {angle:.2} deg off, sharpness {:.0}, energy {:.4} of the sun's",
        sun.sharpness,
        energy / sun_energy
    );
    // The fit grid is 128x64 (2.8 deg texels): the lobe sits within a texel of the sun, and
    // the texel-footprint model keeps its energy (measured on lavapipe: 0.79 deg, energy
    // ratio 1.11, sharpness at the 2e4 bound). The grid L2 error (0.23 measured) is the sun
    // texel's, whose box shape no SG reproduces.
    assert!(angle < 2.0, "sun lobe {angle} deg away");
    assert!(
        sun.sharpness > 300.0,
        "sun lobe too broad: {}",
        sun.sharpness
    );
    assert!(
        (energy / sun_energy - 1.0).abs() < 0.15,
        "sun energy ratio {}",
        energy / sun_energy
    );
    assert!(
        result.relative_error < 0.3,
        "fit error {}",
        result.relative_error
    );
}

/// A smooth map: a sky gradient, a warm horizon band and a broad bright region.
fn smooth_sky(w: u32, h: u32) -> EnvMap {
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let sky = 0.3 + 0.7 * d[1].max(0.0);
            let band = (-(d[1] / 0.15).powi(2)).exp();
            let glow = (8.0 * (0.6 * d[0] + 0.5 * d[1] + 0.62 * d[2] - 1.0)).exp();
            let c = [
                0.6 * sky + 0.8 * band + 3.0 * glow,
                0.8 * sky + 0.5 * band + 2.5 * glow,
                sky + 0.2 * band + 2.0 * glow,
            ];
            env.texels[(j * w + i) as usize] = c.map(|v| v as f32);
        }
    }
    env
}

#[test]
fn fit_is_deterministic_and_improves_with_lobes() {
    let sun = sky_with_sun(128, 64, 100, 20);
    let env = smooth_sky(128, 64);
    let (a, b, errors) = common::with_gpu(|ctx| {
        let a = fit(ctx, &sun, FitConfig::default()).expect("fit").0;
        let b = fit(ctx, &sun, FitConfig::default()).expect("fit").0;
        let errors: Vec<(usize, f64)> =
            [1usize, 4, 16, 64]
                .iter()
                .map(|&j| {
                    let r = fit(
                        ctx,
                        &env,
                        FitConfig {
                            lobes: j,
                            ..FitConfig::default()
                        },
                    )
                    .expect("fit")
                    .0;
                    assert_eq!(r.lobes.len(), j);
                    assert!(r.lobes.iter().all(|l| l.sharpness > 0.0
                        && l.amplitude.iter().all(|m| m.is_finite() && *m >= 0.0)));
                    (j, r.relative_error)
                })
                .collect();
        (a, b, errors)
    });
    assert_eq!(a.lobes, b.lobes, "two fits of one map differ");
    assert_eq!(a.relative_error, b.relative_error);
    println!("errors by lobe count: {errors:?}");
    // Measured on lavapipe: 0.45, 0.16, 0.10, 0.065.
    assert!(
        errors[3].1 < 0.1,
        "64 lobes fit the smooth map to {}",
        errors[3].1
    );
    for w in errors.windows(2) {
        assert!(
            w[1].1 <= w[0].1 * 1.01,
            "error grew from {:?} to {:?}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn tiny_and_constant_maps_fit() {
    common::with_gpu(|ctx| {
        let tiny = EnvMap::constant(2, 1, [1.0, 2.0, 3.0]);
        let r = fit(
            ctx,
            &tiny,
            FitConfig {
                lobes: 3,
                ..FitConfig::default()
            },
        )
        .expect("2x1 fit")
        .0;
        assert!(r.relative_error.is_finite());
        let black = EnvMap::constant(16, 8, [0.0; 3]);
        let r = fit(ctx, &black, FitConfig::default()).expect("black fit").0;
        assert!(
            r.lobes.iter().all(|l| l.amplitude == [0.0; 3]),
            "{:?}",
            r.lobes
        );
    });
}
