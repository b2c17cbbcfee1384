//! The spot lights of a map's sources (docs/method.md §5.1): both shade programs against
//! their f64 twin (`reference::spot`, through `sg_closed::shade` and `sg_full::shade_full`),
//! spots wholly above, across and below each point's horizon; and the 7-point rule against a
//! dense quadrature of the source lobe itself.

use crate::common;
use crate::sg_full::{cpu_table, lum, sg_images, texels, SADEGHI};
use crate::shade::{cases, Case};

use sgcloth::config::ShadeConfig;
use sgcloth::fabric::Fabric;
use sgcloth::model::terms::Terms;
use sgcloth::model::visibility::VISIBILITY_POINTS;
use sgcloth::reference::full::FullFrames;
use sgcloth::reference::model::FibreFrame;
use sgcloth::reference::sg_closed;
use sgcloth::reference::sg_full::shade_full;
use sgcloth::reference::spot::{spot_dense, spot_full, spot_paper, Spot};
use sgcloth::sg::Lobe;

/// Two sources (deviations 0.57 and 1.5 degrees) and a broad lobe between them, in that order (the
/// shade pass takes the sources after the lobes).
fn lights() -> Vec<Lobe> {
    vec![
        Lobe {
            axis: common::unit([0.3, 0.8, 0.5]),
            sharpness: 1e4,
            amplitude: [4e3, 3.5e3, 3e3],
            source: true,
        },
        Lobe {
            axis: [0.0, 1.0, 0.0],
            sharpness: 3.0,
            amplitude: [0.5, 0.6, 0.7],
            source: false,
        },
        Lobe {
            axis: common::unit([-0.6, 0.2, 0.7]),
            sharpness: 1500.0,
            amplitude: [300.0, 200.0, 100.0],
            source: true,
        },
    ]
}

/// Random points, and points whose horizon passes `t` deviations below to above the first
/// source's axis (t in -3.5 .. 3.5), each with a view above it.
fn spot_cases(source: &Lobe) -> Vec<Case> {
    let mut out = cases(31, 40);
    let spot = Spot::of(source);
    for (k, t) in [-3.5, -2.5, -1.0, -0.3, 0.0, 0.5, 1.5, 2.9, 3.5]
        .into_iter()
        .enumerate()
    {
        let h: f64 = t * spot.sigma;
        let a = k as f64 * 0.7;
        let p: [f64; 3] = std::array::from_fn(|i| a.cos() * spot.e1[i] + a.sin() * spot.e2[i]);
        let normal: [f64; 3] = std::array::from_fn(|i| h.sin() * spot.axis[i] + h.cos() * p[i]);
        // Perpendicular to the axis and to p, so to the normal.
        let x = spot.axis;
        let side = [
            x[1] * p[2] - x[2] * p[1],
            x[2] * p[0] - x[0] * p[2],
            x[0] * p[1] - x[1] * p[0],
        ];
        let tangent = common::unit(std::array::from_fn(|i| side[i] + 0.3 * x[i]));
        let view = common::unit(std::array::from_fn(|i| {
            normal[i] + 0.4 * side[i] - 0.3 * x[i]
        }));
        out.push(Case {
            tangent,
            normal,
            view,
            near_axis: false,
        });
    }
    out
}

/// The worst relative difference of the GPU's luminance from the twin's over the cases, and
/// its case.
fn worst(gpu: &[[f32; 4]], twin: &[Terms]) -> (f64, usize) {
    let mut w = (0.0f64, 0usize);
    for (i, (g, t)) in gpu.iter().zip(twin).enumerate() {
        assert!(
            g[..3].iter().all(|v| v.is_finite() && *v >= 0.0),
            "case {i}: {g:?}"
        );
        let t = lum(t.total());
        let g = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
        let e = common::rel(g, t, 1e-6 + 1e-4 * t);
        if e > w.0 {
            w = (e, i);
        }
    }
    w
}

#[test]
fn spot_lights_match_their_twin() {
    let lights = lights();
    let cases = spot_cases(&lights[0]);
    let table = cpu_table();
    let config = ShadeConfig::default();
    let mode = config.lambda_phi.into();
    // The paper's model (shade.comp).
    let names = ["linen-plain", "satin-charmeuse"];
    let paper: Vec<Fabric> = names
        .iter()
        .map(|n| Fabric::preset(n).expect("preset"))
        .collect();
    let gpu = sg_images(texels(&cases), &lights, &paper, config);
    for ((name, fabric), gpu) in names.iter().zip(&paper).zip(&gpu) {
        let s = fabric.scattering(0);
        let twin: Vec<Terms> = cases
            .iter()
            .map(|c| {
                let frame = FibreFrame::new(c.tangent, c.normal).expect("frame");
                sg_closed::shade(
                    &lights,
                    &s,
                    &frame,
                    c.view,
                    config.quadrature(),
                    mode,
                    &table,
                )
            })
            .collect();
        let (e, i) = worst(gpu, &twin);
        println!("{}: GPU vs twin worst {e:.2e} (case {i})", name);
        assert!(e < 1e-3, "{}: GPU vs twin {e:.3e} at case {i}", name);
    }
    // The full model (shade_full.comp), straddling discs included.
    let full: Vec<Fabric> = SADEGHI
        .iter()
        .map(|n| {
            let mut f = Fabric::preset(n).expect("preset");
            f.tangent_samples = 4;
            f
        })
        .collect();
    let gpu = sg_images(texels(&cases), &lights, &full, config);
    for ((name, fabric), gpu) in SADEGHI.iter().zip(&full).zip(&gpu) {
        let twin: Vec<Terms> = cases
            .iter()
            .map(|c| {
                let frames =
                    FullFrames::with_rule(fabric, c.tangent, c.normal, config.tangent_rule)
                        .expect("frame");
                shade_full(
                    &lights,
                    &frames,
                    c.view,
                    config.quadrature(),
                    mode,
                    &table,
                    VISIBILITY_POINTS,
                )
            })
            .collect();
        let (e, i) = worst(gpu, &twin);
        println!("{}: GPU vs twin worst {e:.2e} (case {i})", name);
        assert!(e < 1e-3, "{}: GPU vs twin {e:.3e} at case {i}", name);
        // A spot far below the horizon lights nothing: the twin of the first source alone is
        // 0 at the first crafted case (t = -3.5).
        let c = &cases[40];
        let frames =
            FullFrames::with_rule(fabric, c.tangent, c.normal, config.tangent_rule).expect("frame");
        assert_eq!(spot_full(&lights[0], &frames, c.view).total(), [0.0; 3]);
    }
}

/// The rule against the dense quadrature of the source lobe itself (80 rings of cells out to
/// 6 deviations, 38 400 cells, each cut by the horizon at its centre): the rule's own error,
/// per fabric, over random points and those near the horizon, for lobes of deviation 0.25,
/// 0.75 and 1.5 degrees.
#[test]
fn the_spot_rule_integrates_the_source_lobe() {
    let base = lights()[0];
    for sigma_deg in [0.25f64, 0.75, 1.5] {
        let lobe = Lobe {
            sharpness: 1.0 / sigma_deg.to_radians().powi(2),
            ..base
        };
        let cases = spot_cases(&lobe);
        let mut names: Vec<&str> = vec!["linen-plain", "satin-charmeuse"];
        names.extend(SADEGHI);
        for name in names {
            let mut fabric = Fabric::preset(name).expect("preset");
            fabric.tangent_samples = 8;
            let (mut sq, mut norm) = (0.0, 0.0);
            for c in &cases {
                let (rule, dense) = if fabric.as_single().is_some() {
                    let s = fabric.scattering(0);
                    let frame = FibreFrame::new(c.tangent, c.normal).expect("frame");
                    let rule = spot_paper(&lobe, &s, &frame, c.view, true);
                    let dense = spot_dense(&lobe, 80, |w| {
                        let cos = frame.angles(w).theta.cos();
                        let o = frame.angles(c.view);
                        let i = frame.angles(w);
                        sgcloth::reference::model::f_s_terms(&s, i.theta, o.theta, i.phi - o.phi)
                            .scaled([cos; 3])
                    });
                    (rule, dense)
                } else {
                    let frames = FullFrames::new(&fabric, c.tangent, c.normal).expect("frame");
                    let rule = spot_full(&lobe, &frames, c.view);
                    let dense = spot_dense(&lobe, 80, |w| frames.integrand(w, c.view));
                    (rule, dense)
                };
                let (r, d) = (lum(rule.total()), lum(dense.total()));
                sq += (r - d) * (r - d);
                norm += d * d;
            }
            let e = (sq / norm.max(1e-300)).sqrt();
            println!("{name}, spot of {sigma_deg} deg: rule vs dense, normalised RMSE {e:.2e}");
            // Measured: at most 5.7e-4, 2.7e-3 (satin back) and 1.6e-2 (the paper's linen).
            let bound = match sigma_deg {
                s if s < 0.5 => 1e-3,
                s if s < 1.0 => 4e-3,
                _ => 2.5e-2,
            };
            assert!(e < bound, "{name}, {sigma_deg} deg: {e:.3e}");
        }
    }
}
