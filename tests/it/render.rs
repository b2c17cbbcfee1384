//! The whole pipeline: fit on the GPU, table on the GPU, shading of a G-buffer, against the
//! f64 brute-force integral of equation (1) over every texel of the map; a golden image of a
//! small render; fit properties.

use crate::common;

use std::path::PathBuf;

use sgcloth::config::{FitConfig, ShadeConfig};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::reference::integrate::{brute_force_env_terms, EnvDirections};
use sgcloth::reference::model::FibreFrame;
use sgcloth::render::{render, LobeSource, SceneSettings};

fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/envmaps")
        .join(name)
}

fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// A grid of points on the visible half of a sphere seen from +Z, tangent along meridians.
fn sphere_points(n: usize) -> Vec<([f64; 3], [f64; 3], [f64; 3])> {
    let mut out = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let x = (i as f64 + 0.5) / n as f64 * 2.0 - 1.0;
            let y = 1.0 - (j as f64 + 0.5) / n as f64 * 2.0;
            let r2 = x * x + y * y;
            if r2 >= 0.98 {
                continue;
            }
            let p = [x, y, (1.0 - r2).sqrt()];
            let theta = p[1].acos();
            let phi = p[2].atan2(p[0]);
            let t = [
                theta.cos() * phi.cos(),
                -theta.sin(),
                theta.cos() * phi.sin(),
            ];
            out.push((p, t, [0.0, 0.0, 1.0]));
        }
    }
    out
}

#[test]
fn render_matches_brute_force_over_the_map() {
    // The real map with a sun, averaged to 256x128 so the f64 brute force stays fast; the
    // GPU fits and renders from the same averaged map.
    let full = envmap::load(&asset("sunrise.exr"), NonFinitePolicy::Error).expect("map");
    let env = full.downsample(256);
    let points = sphere_points(12);
    let texels: Vec<GpuGBufferTexel> = points
        .iter()
        .map(|(n, t, v)| GpuGBufferTexel {
            normal_coverage: [n[0] as f32, n[1] as f32, n[2] as f32, 1.0],
            tangent: [t[0] as f32, t[1] as f32, t[2] as f32, 0.0],
            view: [v[0] as f32, v[1] as f32, v[2] as f32, 0.0],
            albedo: [0.0; 4],
        })
        .collect();
    let dirs = EnvDirections::new(env.width, env.height);
    for fabric in [Scattering::linen_plain(), Scattering::satin_charmeuse()] {
        let out = common::with_gpu(|ctx| {
            render(
                ctx,
                &env,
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
        let mut sq = 0.0;
        let mut sq_ref = 0.0;
        let mut worst = 0.0f64;
        for (i, (n, t, v)) in points.iter().enumerate() {
            let frame = FibreFrame::new(*t, *n).expect("frame");
            let reference = lum(brute_force_env_terms(&dirs, &env, &fabric, &frame, *v).total());
            let g = out.rgba[i];
            let got = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
            assert!(got.is_finite() && got >= 0.0);
            sq += (got - reference).powi(2);
            sq_ref += reference * reference;
            worst = worst.max(common::rel(got, reference, 1e-3));
        }
        let rel_rmse = (sq / sq_ref).sqrt();
        println!(
            "{fabric:?}: fit error {:.2}%, render vs brute force: relative RMSE {:.2}%, worst pixel {:.2}%",
            100.0 * out.fit_error.unwrap_or(f64::NAN),
            100.0 * rel_rmse,
            100.0 * worst
        );
        // Fit error (10 lobes) plus the integration error, measured on lavapipe: linen RMSE
        // 1.41% (worst pixel 5.2%), satin 1.45% (25.8%: satin's 2.5 deg highlight sees the
        // sun lobe's shape). Before the prefiltered fit: 3.5% (6.3%) and 11.7% (37%).
        assert!(rel_rmse < 0.03, "relative RMSE {rel_rmse:.3}");
        assert!(worst < 0.4, "worst pixel {worst:.3}");
    }
}

/// A fabric edit re-runs only the shade pass and gives the image a full render gives.
#[test]
fn shade_only_frames_match_full_renders() {
    use sgcloth::config::{Camera, Shape};
    use sgcloth::render::{FrameMode, Renderer};
    let env = envmap::load(&asset("sunrise.exr"), NonFinitePolicy::Error)
        .expect("map")
        .downsample(256);
    let settings = SceneSettings::single(
        24,
        24,
        GBufferInput::Shape(Shape::Drape, Camera::default_for(Shape::Drape)),
        Scattering::linen_plain(),
        LobeSource::Fit(FitConfig::default()),
        ShadeConfig::default(),
    );
    let satin = Scattering::satin_charmeuse();
    let (edited, passes, full) = common::with_gpu(|ctx| {
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        r.frame(&settings.objects[0].fabric, FrameMode::Full)
            .expect("first frame");
        let t = r.frame(&satin, FrameMode::ShadeOnly).expect("edit");
        let edited = r.image().expect("image");
        let full = render(ctx, &env, &settings.clone().with_fabric(satin)).expect("full render");
        (edited, t.pass_ms, full.rgba)
    });
    let names: Vec<&str> = passes.iter().map(|p| p.0.as_str()).collect();
    assert_eq!(names, ["shade"], "a fabric edit runs only the shade pass");
    assert_eq!(
        edited, full,
        "reused table, lobes and G-buffer give the same image"
    );
}

/// A turntable of the map without fitting again: the map's fit, given once, turned with the
/// map by `set_environment_rotation` on the same renderer, each frame shade-only, equals a
/// fresh render of the rotated map (a whole-texel shift) with the turned lobes: the covered
/// pixels bit for bit, the background (the map read at a shifted u) to float rounding.
/// Lobes the frame fits cannot be turned.
#[test]
fn a_turntable_rotates_the_fit_without_fitting_again() {
    use sgcloth::config::{Camera, Shape};
    use sgcloth::render::{fit, FrameMode, Renderer};
    let env = envmap::load(&asset("sunrise.exr"), NonFinitePolicy::Error)
        .expect("map")
        .downsample(256);
    let (frames, refused) = common::with_gpu(|ctx| {
        let (fitted, _) = fit(ctx, &env, FitConfig::default()).expect("fit");
        let settings = |lobes: Vec<sgcloth::sg::Lobe>| {
            SceneSettings::single(
                24,
                24,
                GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
                Scattering::satin_charmeuse(),
                LobeSource::Given(lobes),
                ShadeConfig::default(),
            )
        };
        let mut r = Renderer::new(ctx, &env, &settings(fitted.lobes.clone())).expect("renderer");
        r.frame(&Scattering::satin_charmeuse(), FrameMode::Full)
            .expect("first frame");
        let mut frames = Vec::new();
        // 90 and 225 degrees shift the 256-texel rows by 64 and 160 texels.
        for rotation in [0.0, 90.0, 225.0, -135.0] {
            r.set_environment_rotation(rotation).expect("rotation");
            let t = r
                .frame(&Scattering::satin_charmeuse(), FrameMode::ShadeOnly)
                .expect("frame");
            let names: Vec<String> = t.pass_ms.iter().map(|p| p.0.clone()).collect();
            let lobes: Vec<_> = fitted
                .lobes
                .iter()
                .map(|l| l.rotated_about_y(rotation))
                .collect();
            assert_eq!(
                r.lobes().expect("lobes").0,
                lobes,
                "{rotation} deg: lobes in use"
            );
            let mut rotated = env.clone();
            rotated.rotate_and_scale(rotation, 1.0);
            let fresh = render(ctx, &rotated, &settings(lobes)).expect("fresh render");
            frames.push((rotation, names, r.image().expect("image"), fresh.rgba));
        }
        let mut fitting = Renderer::new(
            ctx,
            &env,
            &settings(Vec::new()).with_lobes(LobeSource::Fit(FitConfig::default())),
        )
        .expect("renderer");
        fitting
            .frame(&Scattering::satin_charmeuse(), FrameMode::Full)
            .expect("frame");
        let refused = fitting.set_environment_rotation(30.0).err();
        (frames, refused)
    });
    for (rotation, names, turned, fresh) in &frames {
        assert_eq!(
            names,
            &["shade"],
            "{rotation} deg: only the shade pass runs"
        );
        let mut background = 0;
        for (a, b) in turned.iter().zip(fresh) {
            if b[3] > 0.0 {
                assert_eq!(a, b, "{rotation} deg: a covered pixel differs");
            } else {
                background += 1;
                for c in 0..3 {
                    let tol = 1e-3 * b[c].abs().max(1e-3);
                    assert!(
                        (a[c] - b[c]).abs() <= tol,
                        "{rotation} deg: background {a:?} against {b:?}"
                    );
                }
            }
        }
        assert!(
            background > 50,
            "{rotation} deg: {background} background pixels"
        );
    }
    assert_ne!(frames[0].2, frames[1].2, "the rotation changes the image");
    let e = refused.expect("fitted lobes refused");
    assert!(e.to_string().contains("resolve_lobes"), "{e}");
}

/// Orbiting the camera and turning the map by the same angle turns the whole scene rigidly:
/// the sphere (symmetric about +Y, threads along its meridians) looks as before, its
/// background too. `set_camera` generates the G-buffer again in a shade-only frame (and
/// nothing else runs); a G-buffer given as texels has no camera to move.
#[test]
fn an_orbit_with_the_map_turned_alike_leaves_the_sphere_as_it_was() {
    use sgcloth::config::{Camera, Shape};
    use sgcloth::render::{fit, FrameMode, Renderer};
    let env = envmap::load(&asset("sunrise.exr"), NonFinitePolicy::Error)
        .expect("map")
        .downsample(256);
    let camera = Camera::default_for(Shape::Sphere);
    let (base, turned, refused) = common::with_gpu(|ctx| {
        let (fitted, _) = fit(ctx, &env, FitConfig::default()).expect("fit");
        let settings = SceneSettings::single(
            32,
            32,
            GBufferInput::Shape(Shape::Sphere, camera),
            Scattering::satin_charmeuse(),
            LobeSource::Given(fitted.lobes.clone()),
            ShadeConfig::default(),
        );
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        r.frame(&Scattering::satin_charmeuse(), FrameMode::Full)
            .expect("first frame");
        let base = r.image().expect("image");
        let mut turned = Vec::new();
        for angle in [40.0, 130.0, -75.0] {
            r.set_camera(&camera.orbited(angle)).expect("camera");
            r.set_environment_rotation(angle).expect("rotation");
            let t = r
                .frame(&Scattering::satin_charmeuse(), FrameMode::ShadeOnly)
                .expect("frame");
            let names: Vec<String> = t.pass_ms.iter().map(|p| p.0.clone()).collect();
            turned.push((angle, names, r.image().expect("image")));
        }
        let texels = vec![GpuGBufferTexel::default(); 4];
        let given = SceneSettings::single(
            2,
            2,
            GBufferInput::Texels(texels),
            Scattering::satin_charmeuse(),
            LobeSource::Given(fitted.lobes),
            ShadeConfig::default(),
        );
        let mut g = Renderer::new(ctx, &env, &given).expect("renderer");
        let refused = g.set_camera(&camera.orbited(10.0)).err();
        (base, turned, refused)
    });
    let lum = |p: &[f32; 4]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    for (angle, names, image) in &turned {
        assert_eq!(names, &["gbuffer", "shade"], "{angle} deg: passes");
        let (mut num, mut den, mut worst) = (0.0f64, 0.0f64, 0.0f32);
        let mut coverage_changed = 0;
        for (a, b) in image.iter().zip(&base) {
            if (a[3] > 0.0) != (b[3] > 0.0) {
                coverage_changed += 1;
                continue;
            }
            let (la, lb) = (lum(a), lum(b));
            num += ((la - lb) as f64).powi(2);
            den += (lb as f64).powi(2);
            worst = worst.max((la - lb).abs() / lb.max(1e-3));
        }
        let rmse = (num / den).sqrt();
        eprintln!("{angle} deg: relative RMSE {rmse:.2e}, worst {worst:.2e}, {coverage_changed} coverage changes");
        assert!(
            coverage_changed <= 2,
            "{angle} deg: {coverage_changed} pixels changed coverage"
        );
        assert!(
            rmse < 1e-4,
            "{angle} deg: relative RMSE {rmse:e} from the unturned frame"
        );
        assert!(worst < 1e-3, "{angle} deg: worst pixel {worst:e} off");
    }
    let e = refused.expect("a given G-buffer has no camera");
    assert!(e.to_string().contains("no camera"), "{e}");
}
