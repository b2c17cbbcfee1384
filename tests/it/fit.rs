//! The SG fit pass: a sun gets its own sharp lobe carrying its energy, the fit is
//! deterministic, more lobes fit better, and every lobe count 1..=64 works.

use crate::common;

use std::f64::consts::PI;

use sgcloth::config::FitConfig;
use sgcloth::envmap::EnvMap;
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
    let angle_to_sun = |l: &sgcloth::sg::Lobe| {
        let cos: f64 = (0..3).map(|k| l.axis[k] * sun_dir[k]).sum();
        cos.clamp(-1.0, 1.0).acos().to_degrees()
    };
    let sun = result
        .lobes
        .iter()
        .max_by(|a, b| a.sharpness.total_cmp(&b.sharpness))
        .expect("lobes");
    // Seen through the 8 degree prefilter, lobes sharper than about 10 kappa look alike, so
    // the sun's energy may be shared by the sharp lobes on it: their sum must be the sun's.
    let on_sun: Vec<&sgcloth::sg::Lobe> = result
        .lobes
        .iter()
        .filter(|l| angle_to_sun(l) < 3.0 && l.sharpness > 50.0)
        .collect();
    let energy: f64 = on_sun.iter().map(|l| l.energy()[0]).sum::<f64>() / sun_energy;
    println!(
        "sharpest lobe: {:.2} deg off the sun, sharpness {:.0}; {} lobes on the sun (sharpness \
         {:?}) carry {energy:.4} of its energy",
        angle_to_sun(sun),
        sun.sharpness,
        on_sun.len(),
        on_sun
            .iter()
            .map(|l| l.sharpness.round())
            .collect::<Vec<_>>()
    );
    assert!(
        angle_to_sun(sun) < 0.5,
        "sharpest lobe {} deg away",
        angle_to_sun(sun)
    );
    assert!(
        sun.sharpness > 300.0,
        "sun lobe too broad: {}",
        sun.sharpness
    );
    assert!((energy - 1.0).abs() < 0.02, "sun energy ratio {energy}");
    assert!(
        result.relative_error < 0.05,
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

fn bundled(name: &str) -> EnvMap {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/envmaps")
        .join(format!("{name}.exr"));
    sgcloth::envmap::load(&path, sgcloth::envmap::NonFinitePolicy::Error).expect("bundled map")
}

/// The fit judged by the cloth: a 32 x 32 sphere shaded with J = 4, 10 and 32 fitted lobes
/// against the brute-force reference over every texel of each bundled map, in both presets.
/// The maps are box-averaged to 512 x 256 (0.7 degree texels, far below the narrowest cloth
/// lobe) and fitted at that size, so that the four references take 11 s instead of 44 s;
/// `sgcloth fit` checks full-size maps (docs/method.md §5 gives both figures).
#[test]
fn rendered_error_is_small_and_falls_with_lobes() {
    use sgcloth::fabric::Scattering;
    use sgcloth::fit_check::SphereReference;
    let mut failures = Vec::new();
    for map in ["sunrise", "studio"] {
        let env = bundled(map).downsample(512);
        common::with_gpu(|ctx| {
            let fits: Vec<(usize, Vec<sgcloth::sg::Lobe>, f64)> = [4usize, 10, 32]
                .iter()
                .map(|&lobes| {
                    let (r, ms) = fit(
                        ctx,
                        &env,
                        FitConfig {
                            lobes,
                            ..FitConfig::default()
                        },
                    )
                    .expect("fit");
                    println!(
                        "{map}: J = {lobes}: fit {ms:.0} ms, map error {:.4}",
                        r.relative_error
                    );
                    (lobes, r.lobes, r.relative_error)
                })
                .collect();
            for (preset, fabric) in [
                ("linen", Scattering::linen_plain()),
                ("satin", Scattering::satin_charmeuse()),
            ] {
                let reference = SphereReference::new(ctx, &env, &fabric, 32).expect("reference");
                let errors: Vec<f64> = fits
                    .iter()
                    .map(|(_, lobes, _)| {
                        reference
                            .error(ctx, &env, lobes)
                            .expect("render")
                            .relative_rmse
                    })
                    .collect();
                println!(
                    "{map} / {preset}: reference {:.0} ms over {} pixels; rendered relative RMSE J=4 {:.2}%, J=10 {:.2}%, J=32 {:.2}%",
                    reference.reference_ms,
                    reference.covered_pixels(),
                    100.0 * errors[0],
                    100.0 * errors[1],
                    100.0 * errors[2]
                );
                let limit10 = if preset == "linen" { 0.02 } else { 0.03 };
                if errors[1] > limit10 {
                    failures.push(format!("{map}/{preset}: J=10 {:.2}%", 100.0 * errors[1]));
                }
                if errors[2] > 0.015 {
                    failures.push(format!("{map}/{preset}: J=32 {:.2}%", 100.0 * errors[2]));
                }
                if errors[1] > errors[0] + 0.002 || errors[2] > errors[1] + 0.002 {
                    failures.push(format!("{map}/{preset}: not monotone {errors:?}"));
                }
            }
        });
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// A lone sun, one texel of 1e5 on black, fitted by one lobe: the lobe keeps the sun's
/// energy (within 1%) and direction, is sharp, and the sphere it lights renders within 2% of
/// the reference over the map, in both presets.
#[test]
fn a_lone_sun_keeps_its_energy_and_renders_right() {
    use sgcloth::fabric::Scattering;
    use sgcloth::fit_check::SphereReference;
    let (w, h) = (512, 256);
    let (si, sj) = (100, 70);
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    env.texels[(sj * w + si) as usize] = [1e5; 3];
    let sun_dir = EnvMap::direction(w, h, si, sj);
    let sun_energy = 1e5 * EnvMap::solid_angle(w, h, sj);
    common::with_gpu(|ctx| {
        let config = FitConfig {
            lobes: 1,
            ..FitConfig::default()
        };
        let (result, _) = fit(ctx, &env, config).expect("fit");
        let sun = result.lobes[0];
        let cos: f64 = (0..3).map(|k| sun.axis[k] * sun_dir[k]).sum();
        let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
        let energy = sun.energy()[0] / sun_energy;
        println!(
            "lone sun: lobe {angle:.3} deg off, sharpness {:.0}, energy {energy:.5} of the sun's, \
             fit error {:.5}",
            sun.sharpness, result.relative_error
        );
        assert!((energy - 1.0).abs() < 0.01, "energy ratio {energy}");
        assert!(angle < 0.1, "lobe {angle} deg from the sun");
        assert!(
            sun.sharpness > 1000.0,
            "sun lobe too broad: {}",
            sun.sharpness
        );
        for (name, fabric) in [
            ("linen", Scattering::linen_plain()),
            ("satin", Scattering::satin_charmeuse()),
        ] {
            let reference = SphereReference::new(ctx, &env, &fabric, 32).expect("reference");
            let e = reference
                .error(ctx, &env, &result.lobes)
                .expect("render")
                .relative_rmse;
            println!(
                "lone sun / {name}: rendered relative RMSE {:.3}%",
                100.0 * e
            );
            assert!(e < 0.02, "{name}: {e}");
        }
    });
}

/// A constant map is one broad lobe's job: with J = 16, one lobe of the lowest sharpness
/// carries the map's energy (to 0.5%); the others only correct the prefilter's error in the
/// two rows at each pole (docs/method.md §5), with a few per mille of the energy together.
#[test]
fn a_constant_map_takes_one_lobe() {
    let env = EnvMap::constant(128, 64, [0.5, 1.0, 2.0]);
    let config = FitConfig {
        lobes: 16,
        ..FitConfig::default()
    };
    let (r, _) = common::with_gpu(|ctx| fit(ctx, &env, config).expect("fit"));
    let used: Vec<&sgcloth::sg::Lobe> = r.lobes.iter().filter(|l| l.is_used()).collect();
    let broad = *used
        .iter()
        .min_by(|a, b| a.sharpness.total_cmp(&b.sharpness))
        .expect("a lobe is used");
    let energy = |l: &sgcloth::sg::Lobe, c: usize| l.energy()[c];
    let shares: Vec<f64> = (0..3)
        .map(|c| {
            let total: f64 = r.lobes.iter().map(|l| energy(l, c)).sum();
            energy(broad, c) / total
        })
        .collect();
    println!(
        "constant map: {} of 16 lobes used; the broadest, of sharpness {:.2e}, carries \
         {shares:.4?} of the fitted energy; fit error {:.5}",
        used.len(),
        broad.sharpness,
        r.relative_error
    );
    assert!(
        broad.sharpness <= 1.01 * config.lambda_min as f64,
        "{}",
        broad.sharpness
    );
    for (c, want) in [0.5, 1.0, 2.0].iter().enumerate() {
        assert!(
            shares[c] > 0.99,
            "channel {c}: the broad lobe carries {}",
            shares[c]
        );
        let total: f64 = r.lobes.iter().map(|l| energy(l, c)).sum();
        let e = total / (4.0 * PI * want);
        assert!((e - 1.0).abs() < 5e-3, "channel {c}: energy ratio {e}");
    }
    assert!(r.relative_error < 5e-3, "error {}", r.relative_error);
}

/// With [`FitConfig::sources`] the sun is taken out as a lobe of its own size and energy,
/// appended to lobes fitted to the rest (docs/method.md §5.1); the fit's cache key tells
/// the two fits apart, and a rule that would pass the lobe limit is refused by name.
#[test]
fn sources_are_taken_out_before_the_fit() {
    use sgcloth::sources::{extract, SourceRule};
    let (w, h) = (256, 128);
    let (si, sj) = (40, 30);
    let env = sky_with_sun(w, h, si, sj);
    let config = FitConfig {
        lobes: 6,
        sources: Some(SourceRule::default()),
        ..FitConfig::default()
    };
    let (result, _) = common::with_gpu(|ctx| fit(ctx, &env, config).expect("fit"));
    let taken = extract(&env, SourceRule::default());
    assert_eq!(taken.lobes.len(), 1);
    assert!(taken.share > 0.5, "the sun's share {}", taken.share);
    // Six fitted lobes, then the sun's, exactly as extracted.
    assert_eq!(result.lobes.len(), 7);
    assert_eq!(result.lobes[6], taken.lobes[0]);
    let sun_dir = EnvMap::direction(w, h, si, sj);
    let cos: f64 = (0..3).map(|k| result.lobes[6].axis[k] * sun_dir[k]).sum();
    assert!(cos > 1.0 - 1e-9, "the sun's lobe off its texel: cos {cos}");
    // A texel's size (1.4 degrees), not the fit's prefiltered width.
    let width = (2.0 / result.lobes[6].sharpness).sqrt().to_degrees();
    assert!(width > 0.3 && width < 1.5, "sun lobe width {width} deg");
    // The fitted lobes see the rest: their energy is the residual's within the fit's error.
    let lum = |e: [f64; 3]| 0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2];
    let fitted: f64 = result.lobes[..6].iter().map(|l| lum(l.energy())).sum();
    let rest = taken.residual.luminance_integral();
    assert!(
        (fitted - rest).abs() < 0.1 * rest,
        "fitted {fitted} vs residual {rest}"
    );
    assert!(result.relative_error.is_finite() && result.relative_error < 0.2);
    assert_ne!(
        sgcloth::cache::key(&env, &config),
        sgcloth::cache::key(
            &env,
            &FitConfig {
                sources: None,
                ..config
            }
        )
    );
    let e = FitConfig {
        lobes: 60,
        ..config
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("lobes") && e.contains("60 + 8 sources"), "{e}");
}

/// The cosine-weighted irradiance of `lum(radiance(w))` at unit `normal`, summed over the
/// texel centres of a `w x h` lat-long grid.
fn irradiance(
    w: u32,
    h: u32,
    normal: [f64; 3],
    radiance: &dyn Fn(u32, u32, [f64; 3]) -> f64,
) -> f64 {
    let mut sum = 0.0;
    for j in 0..h {
        let omega = EnvMap::solid_angle(w, h, j);
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            let c = d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2];
            if c > 0.0 {
                sum += omega * c * radiance(i, j, d);
            }
        }
    }
    sum
}

/// The loss's hemispheres' term (FitConfig::hemisphere, docs/method.md §5) makes the lobes
/// give each normal's hemisphere its irradiance, where the L2 fit leaves the dim ground to
/// the sky's lobes: the lobes fitted to the rest of sunrise (its sun taken out), judged at
/// 100 normals that are not the term's own, in relative RMS error of the irradiance; the
/// L2 error of the map barely moves; without the optimiser's steps (the accuracy sweep's 0)
/// the amplitude solve alone serves the term. A sky over a black ground (the floor of the
/// term's relative errors) fits finite and close.
#[test]
fn the_hemispheres_term_gives_each_normal_its_irradiance() {
    use sgcloth::sources::{extract, SourceRule, DEFAULT_HEMISPHERE_WEIGHT};
    let lum = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let rest = extract(&bundled("sunrise").downsample(512), SourceRule::default()).residual;
    let grid = rest.downsample(128);
    let (gw, gh) = (grid.width, grid.height);
    let normals: Vec<[f64; 3]> = (0..100)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / 100.0;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * k as f64 * 0.381966;
            [rho * phi.cos(), z, rho * phi.sin()]
        })
        .collect();
    let target: Vec<f64> = normals
        .iter()
        .map(|&n| {
            irradiance(gw, gh, n, &|i, j, _| {
                let t = grid.texels[(j * gw + i) as usize];
                lum([t[0] as f64, t[1] as f64, t[2] as f64])
            })
        })
        .collect();
    let error_of = |lobes: &[sgcloth::sg::Lobe]| {
        let sum: f64 = normals
            .iter()
            .zip(&target)
            .map(|(&n, &e)| {
                let fit = irradiance(gw, gh, n, &|_, _, d| {
                    lobes.iter().map(|l| lum(l.eval(d))).sum()
                });
                ((fit - e) / e).powi(2)
            })
            .sum();
        (sum / normals.len() as f64).sqrt()
    };
    let fits: Vec<(f64, f64)> = [0.0, DEFAULT_HEMISPHERE_WEIGHT]
        .iter()
        .map(|&hemisphere| {
            let config = FitConfig {
                hemisphere,
                ..FitConfig::default()
            };
            let (r, _) = common::with_gpu(|ctx| fit(ctx, &rest, config).expect("fit"));
            let e = error_of(&r.lobes);
            println!(
                "sunrise's rest, J = 10, hemisphere weight {hemisphere}: irradiance RMS \
                 relative error {:.2}% over 100 normals, map L2 error {:.2}%",
                100.0 * e,
                100.0 * r.relative_error
            );
            (e, r.relative_error)
        })
        .collect();
    let ((plain, plain_l2), (term, term_l2)) = (fits[0], fits[1]);
    // Measured: 17.6% -> 3.0%, the map's L2 error 9.98% -> 9.87%.
    assert!(
        term < 0.25 * plain,
        "irradiance error {term:.4} vs {plain:.4} without the term"
    );
    assert!(
        term_l2 < plain_l2 + 0.005,
        "map error {term_l2:.4} vs {plain_l2:.4}"
    );

    // Without the optimiser (the accuracy sweep's 0 steps) the amplitudes still solve the
    // term's normal equations from the target alone.
    let (r, _) = common::with_gpu(|ctx| {
        fit(
            ctx,
            &rest,
            FitConfig {
                hemisphere: DEFAULT_HEMISPHERE_WEIGHT,
                steps: 0,
                ..FitConfig::default()
            },
        )
        .expect("fit")
    });
    let e = error_of(&r.lobes);
    println!(
        "0 steps: irradiance error {:.2}%, map error {:.2}%",
        100.0 * e,
        100.0 * r.relative_error
    );
    assert!(e.is_finite() && e < plain, "0 steps: irradiance error {e}");
    assert!(r.relative_error.is_finite() && r.relative_error < 0.5);

    let mut sky = smooth_sky(128, 64);
    for j in 32..64 {
        for i in 0..128 {
            sky.texels[(j * 128 + i) as usize] = [0.0; 3];
        }
    }
    let (r, _) = common::with_gpu(|ctx| {
        fit(
            ctx,
            &sky,
            FitConfig {
                hemisphere: DEFAULT_HEMISPHERE_WEIGHT,
                ..FitConfig::default()
            },
        )
        .expect("fit")
    });
    assert!(r
        .lobes
        .iter()
        .all(|l| l.amplitude.iter().chain(&l.axis).all(|v| v.is_finite())));
    assert!(
        r.relative_error < 0.1,
        "sky over black: map error {}",
        r.relative_error
    );
}
