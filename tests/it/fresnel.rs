//! `--fresnel exact`: the exact dielectric Fresnel of the f64 model against Snell's law and
//! the s/p formulas written out here, the SG path's fitted polynomial against it, and the
//! passes with it against their twins.

use crate::common;

use sgcloth::fabric::{fit_fresnel_polynomial, FresnelMode, Scattering};
use sgcloth::model::fresnel::{fresnel_r_exact, fresnel_t_exact};

/// The unpolarised reflectance from air into `eta` at incidence cosine `x`, from the angles:
/// Snell's law `sin(t) = sin(i) / eta` and Fresnel's equations for s and p polarisation.
fn fresnel_by_angles(eta: f64, x: f64) -> f64 {
    let i = x.acos();
    let t = (i.sin() / eta).asin();
    if i == 0.0 {
        return ((eta - 1.0) / (eta + 1.0)).powi(2);
    }
    let rs = (i - t).sin() / (i + t).sin();
    let rp = (i - t).tan() / (i + t).tan();
    0.5 * (rs * rs + rp * rp)
}

const ETAS: [f64; 6] = [1.001, 1.345, 1.46, 1.539, 2.0, 3.0];

#[test]
fn exact_fresnel_matches_snell_and_the_s_p_formulas() {
    for eta in ETAS {
        for x in [1e-3, 0.05, 0.2, 0.5, 0.8, 0.99, 1.0] {
            let got = fresnel_r_exact(eta, x);
            let want = fresnel_by_angles(eta, x);
            assert!(
                (got - want).abs() <= 1e-10 * want.max(1e-6),
                "eta {eta} x {x}: F_r {got} vs {want} by angles"
            );
            let sum = got + fresnel_t_exact(eta, x);
            assert!(
                (sum - 1.0).abs() < 1e-15,
                "eta {eta} x {x}: F_r + F_t = {sum}"
            );
        }
        // Limits: F_r(1) = F0, F_r(0) = 1, F_t ~ linear in x with no cancellation.
        let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        let at1 = fresnel_r_exact(eta, 1.0);
        assert!(
            (at1 - f0).abs() <= 1e-14 * f0,
            "eta {eta}: F_r(1) {at1} vs F0 {f0}"
        );
        let at0 = fresnel_r_exact(eta, 0.0);
        assert!((at0 - 1.0).abs() < 1e-15, "eta {eta}: F_r(0) = {at0}");
        assert_eq!(fresnel_t_exact(eta, 0.0), 0.0, "eta {eta}: F_t(0)");
        let (x1, x2) = (1e-12, 2e-12);
        let ratio = fresnel_t_exact(eta, x2) / fresnel_t_exact(eta, x1);
        assert!(
            (ratio - 2.0).abs() < 1e-9,
            "eta {eta}: F_t(2e-12)/F_t(1e-12) = {ratio}"
        );
    }
}

/// Bounds on the fit's error over x in [0, 1] per eta of [`ETAS`], from the measured values
/// (printed by the test): the largest absolute error of F_r, and the largest relative error of
/// F_r and of F_t. At eta = 1.001 F_r falls from 1 to F0 = 2.5e-7 within x ~ 0.05, which no
/// degree-5 polynomial follows (measured 0.72 absolute); the others measured 9.3e-3 .. 1.7e-2
/// absolute and 4.8% .. 13% relative (eta 1.46: 5.4% on F_r, 6.7% on F_t), against Schlick's
/// 30% .. 50% (docs/method.md §6).
const FIT_BOUNDS: [(f64, f64); 6] = [
    (0.75, f64::INFINITY),
    (0.015, 0.09),
    (0.011, 0.075),
    (0.01, 0.075),
    (0.01, 0.08),
    (0.02, 0.14),
];

#[test]
fn fitted_polynomial_is_close_to_the_exact_fresnel() {
    for (eta, (bound, rel_bound)) in ETAS.into_iter().zip(FIT_BOUNDS) {
        let b = fit_fresnel_polynomial(eta);
        assert_eq!(b[0], 1.0, "eta {eta}: b_0");
        let fabric = Scattering {
            eta,
            fresnel: FresnelMode::Exact,
            ..Scattering::linen_plain()
        };
        assert_eq!(
            fabric.fresnel_polynomial(),
            b,
            "eta {eta}: Scattering's polynomial"
        );
        let (mut worst, mut at, mut worst_t, mut worst_r) = (0.0f64, 0.0, 0.0f64, 0.0f64);
        for k in 0..=10_000 {
            let x = k as f64 / 10_000.0;
            let poly = b.iter().rev().fold(0.0, |acc, bk| acc * x + bk);
            let e = (poly - fresnel_r_exact(eta, x)).abs();
            if e > worst {
                (worst, at) = (e, x);
            }
            let ft = fresnel_t_exact(eta, x);
            if ft > 0.0 {
                worst_t = worst_t.max(e / ft);
            }
            worst_r = worst_r.max(e / fresnel_r_exact(eta, x));
        }
        println!(
            "eta {eta}: b = {b:?}; max |F_r error| {worst:.2e} at x = {at:.4}, max relative error of F_r {worst_r:.2e}, of F_t {worst_t:.2e}"
        );
        assert!(
            worst < bound,
            "eta {eta}: fit error {worst:.3e} >= {bound:.1e} at x = {at}"
        );
        assert!(
            worst_r.max(worst_t) < rel_bound,
            "eta {eta}: relative fit error of F_r {worst_r:.3e}, of F_t {worst_t:.3e}, bound {rel_bound}"
        );
    }
    // Schlick's polynomial is its own expansion.
    let linen = Scattering::linen_plain();
    let b = linen.fresnel_polynomial();
    for x in [0.0, 0.3, 0.7, 1.0] {
        let poly = b.iter().rev().fold(0.0, |acc, bk| acc * x + bk);
        let schlick = sgcloth::model::fresnel::fresnel_r(linen.f0(), x);
        assert!(
            (poly - schlick).abs() < 1e-15,
            "Schlick at {x}: {poly} vs {schlick}"
        );
    }
}

/// `sqrt(sum |a - b|^2 / sum |b|^2)` over the pixels `b` covers, RGB.
fn relative_rmse(a: &[[f32; 4]], b: &[[f32; 4]]) -> f64 {
    let (mut err, mut norm) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b).filter(|(_, y)| y[3] > 0.0) {
        for c in 0..3 {
            err += (x[c] as f64 - y[c] as f64).powi(2);
            norm += (y[c] as f64).powi(2);
        }
    }
    (err / norm).sqrt()
}

#[test]
fn exact_fresnel_changes_sphere_renders_and_not_the_sg_error() {
    use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape};
    use sgcloth::envmap::{self, NonFinitePolicy};
    use sgcloth::passes::gbuffer::GBufferInput;
    use sgcloth::passes::reference::ReferenceSource;
    use sgcloth::render::{render, LobeSource, Method, SceneSettings};

    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error)
        .expect("bundled map")
        .downsample(128);
    let size = 32;
    common::with_gpu(|ctx| {
        let sphere = |fabric: Scattering, lobes: LobeSource| {
            SceneSettings::single(
                size,
                size,
                GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
                fabric,
                lobes,
                ShadeConfig::default(),
            )
        };
        let lobes = render(
            ctx,
            &env,
            &sphere(
                Scattering::linen_plain(),
                LobeSource::Fit(FitConfig::default()),
            ),
        )
        .expect("fit")
        .lobes;
        for (name, base) in [
            ("linen", Scattering::linen_plain()),
            ("satin", Scattering::satin_charmeuse()),
        ] {
            // Per mode: SG, the reference over the map, the reference over the lobes.
            let images: Vec<[Vec<[f32; 4]>; 3]> = [FresnelMode::Schlick, FresnelMode::Exact]
                .map(|fresnel| {
                    let s = sphere(
                        Scattering { fresnel, ..base },
                        LobeSource::Given(lobes.clone()),
                    );
                    let run = |m: Option<Method>| {
                        let s = match m {
                            Some(m) => s.clone().with_method(m),
                            None => s.clone(),
                        };
                        render(ctx, &env, &s).expect("render").rgba
                    };
                    [
                        run(None),
                        run(Some(Method::Reference(ReferenceSource::Map))),
                        run(Some(Method::Reference(ReferenceSource::Lobes))),
                    ]
                })
                .into_iter()
                .collect();
            let [schlick, exact] = [&images[0], &images[1]];
            let change_ref = relative_rmse(&exact[1], &schlick[1]);
            let change_sg = relative_rmse(&exact[0], &schlick[0]);
            let sg_error = [
                relative_rmse(&schlick[0], &schlick[1]),
                relative_rmse(&exact[0], &exact[1]),
            ];
            let closed_error = [
                relative_rmse(&schlick[0], &schlick[2]),
                relative_rmse(&exact[0], &exact[2]),
            ];
            println!(
                "{name}: exact vs Schlick: reference {:.2}%, SG {:.2}%; SG vs reference: Schlick {:.2}%, exact {:.2}%; SG vs SG-reference (closed form, and the polynomial with exact): Schlick {:.2}%, exact {:.2}%",
                100.0 * change_ref,
                100.0 * change_sg,
                100.0 * sg_error[0],
                100.0 * sg_error[1],
                100.0 * closed_error[0],
                100.0 * closed_error[1],
            );
            // Measured on lavapipe (32 x 32, the sunrise at 128 x 64, 10 lobes): exact changes
            // linen by 1.6% and satin by 2.2%, the SG images by as much; the SG error against
            // the reference moves by less than 0.05 percentage point, the closed form's (SG vs
            // SG-reference, where the polynomial's error would show) by less than 0.03.
            assert!(
                (0.005..0.1).contains(&change_ref),
                "{name}: exact Fresnel changes the reference by {change_ref}"
            );
            assert!(
                (change_sg - change_ref).abs() < 0.25 * change_ref,
                "{name}: the SG image changes by {change_sg}, the reference by {change_ref}"
            );
            assert!(
                sg_error[1] < sg_error[0] + 0.005 && closed_error[1] < closed_error[0] + 0.005,
                "{name}: SG error with exact Fresnel {sg_error:?} (Schlick first), closed form's {closed_error:?}"
            );
        }
    });
}
