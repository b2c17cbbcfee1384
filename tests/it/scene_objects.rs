//! Scenes of several objects: each object's pixels are what the object renders alone, the
//! nearest surface wins where objects overlap (texels without depth lie behind, ties go to
//! the object listed first), and materials with different effect sets get their own
//! pipelines over one table.

use crate::common;

use std::path::PathBuf;
use std::sync::Arc;

use glam::Vec3;
use sgcloth::config::{Camera, Effects, FitConfig, ShadeConfig, Shape, TableConfig};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::{Fabric, Scattering};
use sgcloth::frame::submit;
use sgcloth::gpu::{Context, Timestamps};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::{GBufferInput, GBufferPass};
use sgcloth::render::{
    fit, render, FrameMode, LobeSource, Method, ObjectSettings, Renderer, SceneSettings,
};
use sgcloth::sg::Lobe;

fn sunrise() -> EnvMap {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    envmap::load(&path, NonFinitePolicy::Error)
        .expect("map")
        .downsample(256)
}

/// Lobes fitted once, so that every render of a test shades with the same ones.
fn lobes(ctx: &Arc<Context>, env: &EnvMap) -> Vec<Lobe> {
    let config = FitConfig {
        lobes: 6,
        ..FitConfig::default()
    };
    fit(ctx, env, config).expect("fit").0.lobes
}

fn object(gbuffer: GBufferInput, fabric: Scattering, effects: Effects) -> ObjectSettings {
    ObjectSettings {
        gbuffer,
        fabric: fabric.into(),
        shade: ShadeConfig {
            effects,
            ..ShadeConfig::default()
        },
        textures: None,
    }
}

fn scene(w: u32, h: u32, objects: Vec<ObjectSettings>, lobes: &[Lobe]) -> SceneSettings {
    SceneSettings {
        width: w,
        height: h,
        objects,
        lobes: LobeSource::Given(lobes.to_vec()),
        table: TableConfig::default(),
        method: Method::Sg,
    }
}

/// Each object alone: the same image size, camera, lobes, fabric and effects.
fn solo(settings: &SceneSettings, k: usize) -> SceneSettings {
    SceneSettings {
        objects: vec![settings.objects[k].clone()],
        ..settings.clone()
    }
}

fn surface_fresnel() -> Effects {
    Effects::parse("surface,fresnel").expect("effects")
}

/// `a` equals `b` to fp32 rounding: relative 1e-6 (in practice they are bit-identical: the
/// same arithmetic, with the material selection compiled in or out).
fn same_pixel(a: [f32; 4], b: [f32; 4]) -> bool {
    (0..4).all(|c| (a[c] - b[c]).abs() <= 1e-6 * b[c].abs().max(1e-6))
}

/// A `w` x `h` G-buffer covering the texels where `covers(x, y)`, at `depth(x, y)` (0: none),
/// with a fixed tangent, normal and view; background elsewhere.
fn texels(
    w: u32,
    h: u32,
    covers: impl Fn(u32, u32) -> bool,
    depth: impl Fn(u32, u32) -> f32,
    tilt: f32,
) -> Vec<GpuGBufferTexel> {
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            out.push(if covers(x, y) {
                GpuGBufferTexel {
                    normal_coverage: [0.0, tilt, 1.0, 1.0],
                    tangent: [1.0, 0.2, -tilt, 0.0],
                    view: [0.1, 0.3, 0.95, depth(x, y)],
                    albedo: [0.0; 4],
                }
            } else {
                GpuGBufferTexel {
                    view: [0.0, 0.0, 1.0, 0.0],
                    albedo: [0.0; 4],
                    ..GpuGBufferTexel::default()
                }
            });
        }
    }
    out
}

/// A camera that sees the unit sphere at the origin on the left and, 2.6 to its right, the
/// second sphere; both whole.
fn wide_camera() -> Camera {
    Camera {
        eye: Vec3::new(1.3, 0.0, 5.0),
        target: Vec3::new(1.3, 0.0, 0.0),
        fov_y_deg: 40.0,
    }
}

#[test]
fn objects_apart_render_what_each_renders_alone() {
    let env = sunrise();
    let (w, h) = (48, 24);
    let camera = wide_camera();
    let mut moved = sgcloth::mesh::uv_sphere(12, 24);
    for p in &mut moved.positions {
        p[0] += 2.6;
    }
    // A G-buffer patch in the top left corner, away from both spheres.
    let patch = texels(w, h, |x, y| x < 5 && y < 4, |_, _| 0.0, 0.3);
    let (scene_rgba, solos, settings) = common::with_gpu(|ctx| {
        let lobes = lobes(ctx, &env);
        let settings = scene(
            w,
            h,
            vec![
                object(
                    GBufferInput::Shape(Shape::Sphere, camera),
                    Scattering::linen_plain(),
                    Effects::ALL,
                ),
                object(
                    GBufferInput::Mesh(moved, camera),
                    Scattering::satin_charmeuse(),
                    surface_fresnel(),
                ),
                object(
                    GBufferInput::Texels(patch),
                    Scattering {
                        kd: 0.8,
                        ..Scattering::satin_charmeuse()
                    },
                    Effects::parse("volume,kd,fresnel").expect("effects"),
                ),
            ],
            &lobes,
        );
        let out = render(ctx, &env, &settings).expect("scene");
        let solos: Vec<Vec<[f32; 4]>> = (0..3)
            .map(|k| render(ctx, &env, &solo(&settings, k)).expect("solo").rgba)
            .collect();
        (out.rgba, solos, settings)
    });
    let mut counts = [0usize; 3];
    for (i, p) in scene_rgba.iter().enumerate() {
        let covering: Vec<usize> = (0..3).filter(|k| solos[*k][i][3] > 0.0).collect();
        assert!(
            covering.len() <= 1,
            "pixel {i}: objects {covering:?} overlap"
        );
        // Background pixels are the map along the camera ray, as the shapes show it alone.
        let k = covering.first().copied().unwrap_or(0);
        if let Some(k) = covering.first() {
            counts[*k] += 1;
        }
        assert!(
            same_pixel(*p, solos[k][i]),
            "pixel {i} (object {k}): scene {p:?} vs alone {:?}",
            solos[k][i]
        );
    }
    println!("covered pixels per object: {counts:?}");
    assert!(counts.iter().all(|c| *c >= 20), "{counts:?}");
    assert_eq!(settings.objects.len(), 3);
}

/// The G-buffer of a built-in shape, as the shape pass writes it.
fn shape_gbuffer(
    ctx: &Arc<Context>,
    shape: Shape,
    camera: Camera,
    w: u32,
    h: u32,
) -> Vec<GpuGBufferTexel> {
    let pass =
        GBufferPass::new(ctx, w, h, &GBufferInput::Shape(shape, camera), None).expect("pass");
    submit(ctx, &mut Timestamps::new(ctx), |rec| pass.record(rec)).expect("submit");
    let t: Vec<GpuGBufferTexel> = pass.buffer.read().expect("read");
    t[..(w * h) as usize].to_vec()
}

fn covered(g: &GpuGBufferTexel) -> bool {
    g.normal_coverage[3] > 0.0 && g.tangent[..3] != [0.0; 3] && g.view[..3] != [0.0; 3]
}

#[test]
fn the_nearer_of_overlapping_shapes_wins() {
    let env = sunrise();
    let (w, h) = (32, 24);
    let camera = Camera::default_for(Shape::Drape);
    // The drape first, the sphere (in front of it at the centre, behind it nowhere: the
    // drape lies within z in [-0.4, 0.3], the sphere reaches z = 1) second, so that the
    // winner at the centre is not simply the first object.
    let (rgba, composited, solos, drape_g, sphere_g) = common::with_gpu(|ctx| {
        let lobes = lobes(ctx, &env);
        let settings = scene(
            w,
            h,
            vec![
                object(
                    GBufferInput::Shape(Shape::Drape, camera),
                    Scattering::satin_charmeuse(),
                    Effects::ALL,
                ),
                object(
                    GBufferInput::Shape(Shape::Sphere, camera),
                    Scattering::linen_plain(),
                    Effects::ALL,
                ),
            ],
            &lobes,
        );
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        let fabrics: Vec<Fabric> = settings.objects.iter().map(|o| o.fabric.clone()).collect();
        let t = r.frame_objects(&fabrics, FrameMode::Full).expect("frame");
        let names: Vec<&str> = t.pass_ms.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "azimuthal table",
                "gbuffer[0]",
                "gbuffer[1]",
                "composite",
                "shade[0]",
                "shade[1]"
            ]
        );
        let solos: Vec<Vec<[f32; 4]>> = (0..2)
            .map(|k| render(ctx, &env, &solo(&settings, k)).expect("solo").rgba)
            .collect();
        (
            r.image().expect("image"),
            r.composited_gbuffer().expect("read").expect("composited"),
            solos,
            shape_gbuffer(ctx, Shape::Drape, camera, w, h),
            shape_gbuffer(ctx, Shape::Sphere, camera, w, h),
        )
    });
    let centre = (h / 2 * w + w / 2) as usize;
    assert!(covered(&drape_g[centre]) && covered(&sphere_g[centre]));
    assert!(sphere_g[centre].view[3] < drape_g[centre].view[3]);
    let mut both = 0;
    let mut drape_only = 0;
    for i in 0..(w * h) as usize {
        let (d, s) = (&drape_g[i], &sphere_g[i]);
        // Nearest wins; a shape's depth is always set where it is covered.
        let winner = match (covered(d), covered(s)) {
            (true, true) => {
                both += 1;
                if s.view[3] < d.view[3] {
                    Some(1)
                } else {
                    Some(0)
                }
            }
            (true, false) => {
                drape_only += 1;
                Some(0)
            }
            (false, true) => Some(1),
            (false, false) => None,
        };
        let g = composited[i];
        match winner {
            Some(k) => {
                let mut want = [*d, *s][k];
                want.tangent[3] = k as f32;
                assert_eq!(g, want, "pixel {i}: composited texel of object {k}");
                assert!(
                    same_pixel(rgba[i], solos[k][i]),
                    "pixel {i} (object {k}): {:?} vs alone {:?}",
                    rgba[i],
                    solos[k][i]
                );
            }
            None => {
                // The first shape initialised the composite: its background texel, the ray.
                assert_eq!(g.view, d.view, "pixel {i}: background view");
                assert!(same_pixel(rgba[i], solos[0][i]), "pixel {i}: background");
            }
        }
    }
    assert_eq!(
        composited[centre].tangent[3], 1.0,
        "the sphere at the centre"
    );
    println!("pixels covered by both: {both}, by the drape only: {drape_only}");
    assert!(both > 50 && drape_only > 50, "{both} {drape_only}");
}

#[test]
fn gbuffer_inputs_composite_by_depth_and_without_depth_lie_behind() {
    let env = EnvMap::constant(8, 4, [0.7, 0.8, 0.9]);
    let (w, h) = (8, 4);
    // 0: rows 0..3, depth 2 on the left half, 5 on the right; 1: rows 0..2, depth 3;
    // 2 and 3: everywhere, no depth (3 is listed after 2 and loses the tie).
    let inputs = [
        texels(
            w,
            h,
            |_, y| y < 3,
            |x, _| if x < 4 { 2.0 } else { 5.0 },
            0.1,
        ),
        texels(w, h, |_, y| y < 2, |_, _| 3.0, 0.5),
        texels(w, h, |_, _| true, |_, _| 0.0, -0.4),
        texels(w, h, |_, _| true, |_, _| -1.0, 0.8),
    ];
    let want = |x: u32, y: u32| match (x < 4, y) {
        (true, 0..=2) => 0,
        (false, 0..=1) => 1,
        (false, 2) => 0,
        _ => 2,
    };
    let fabrics = [
        Scattering::linen_plain(),
        Scattering::satin_charmeuse(),
        Scattering {
            kd: 0.9,
            ..Scattering::linen_plain()
        },
        Scattering {
            eta: 1.2,
            ..Scattering::satin_charmeuse()
        },
    ];
    let lobes = vec![
        Lobe {
            axis: [0.0, 0.6, 0.8],
            sharpness: 20.0,
            amplitude: [1.0, 0.9, 0.8],
            source: false,
        },
        Lobe {
            axis: [0.6, 0.8, 0.0],
            sharpness: 200.0,
            amplitude: [5.0, 5.0, 4.0],
            source: false,
        },
    ];
    let (rgba, composited, solos) = common::with_gpu(|ctx| {
        let objects = inputs
            .iter()
            .zip(fabrics)
            .map(|(t, f)| object(GBufferInput::Texels(t.clone()), f, Effects::ALL))
            .collect();
        let settings = scene(w, h, objects, &lobes);
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        r.frame_objects(&fabrics, FrameMode::Full).expect("frame");
        let solos: Vec<Vec<[f32; 4]>> = (0..4)
            .map(|k| render(ctx, &env, &solo(&settings, k)).expect("solo").rgba)
            .collect();
        (
            r.image().expect("image"),
            r.composited_gbuffer().expect("read").expect("composited"),
            solos,
        )
    });
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let k = want(x, y);
            assert_eq!(
                composited[i].tangent[3], k as f32,
                "pixel ({x}, {y}): object seen"
            );
            assert!(
                same_pixel(rgba[i], solos[k][i]),
                "pixel ({x}, {y}) (object {k}): {:?} vs alone {:?}",
                rgba[i],
                solos[k][i]
            );
        }
    }
}

#[test]
fn materials_get_their_own_pipelines_over_one_table() {
    let env = sunrise();
    let (w, h) = (24, 16);
    let camera = Camera::default_for(Shape::Drape);
    let sphere = GBufferInput::Shape(Shape::Sphere, camera);
    let drape = GBufferInput::Shape(Shape::Drape, camera);
    let linen = Scattering::linen_plain();
    let satin = Scattering::satin_charmeuse();
    common::with_gpu(|ctx| {
        let lobes = lobes(ctx, &env);
        let build = |objects: Vec<ObjectSettings>| {
            let s = scene(w, h, objects, &lobes);
            let r = Renderer::new(ctx, &env, &s).expect("renderer");
            (s, r)
        };
        // Two effect sets: two pipelines, one table holding the union of their powers.
        let (s, mut r) = build(vec![
            object(sphere.clone(), linen, Effects::ALL),
            object(drape.clone(), satin, surface_fresnel()),
        ]);
        assert_eq!(r.pipeline_effects(), vec![Effects::ALL, surface_fresnel()]);
        assert_eq!(r.table_powers(), 10);
        r.frame_objects(&[linen, satin], FrameMode::Full)
            .expect("frame");
        assert_eq!(r.material_count(), 2);
        // A fabric edit re-runs only the shade dispatches and matches a fresh render.
        let dark = Scattering {
            albedo: [0.0; 3],
            ..linen
        };
        let t = r
            .frame_objects(&[dark, satin], FrameMode::ShadeOnly)
            .expect("edit");
        let names: Vec<&str> = t.pass_ms.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(names, ["shade[0]", "shade[1]"]);
        // The dark linen needs only the surface: it shares the drape's pipeline (with its
        // own fabric, so still two materials); no pipeline is added.
        assert_eq!(r.pipeline_effects(), vec![Effects::ALL, surface_fresnel()]);
        assert_eq!(r.material_count(), 2);
        let mut edited = s.clone();
        edited.objects[0].fabric = dark.into();
        let fresh = render(ctx, &env, &edited).expect("fresh");
        assert_eq!(
            r.image().expect("image"),
            fresh.rgba,
            "edit vs fresh render"
        );

        // Same effects, different fabrics: one pipeline, two materials.
        let (_, mut r) = build(vec![
            object(sphere.clone(), linen, Effects::ALL),
            object(drape.clone(), satin, Effects::ALL),
        ]);
        assert_eq!(r.pipeline_effects(), vec![Effects::ALL]);
        r.frame_objects(&[linen, satin], FrameMode::Full)
            .expect("frame");
        assert_eq!(r.material_count(), 2);
        // Every object in one fabric: one material, one dispatch.
        let t = r.frame(&satin, FrameMode::ShadeOnly).expect("frame");
        assert_eq!(r.material_count(), 1);
        let names: Vec<&str> = t.pass_ms.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(names, ["shade"]);

        // Surface-only effect sets: the table holds the powers they need, no more.
        let (_, mut r) = build(vec![
            object(sphere, linen, surface_fresnel()),
            object(drape, satin, Effects::parse("surface").expect("effects")),
        ]);
        assert_eq!(r.table_powers(), 6);
        assert!(
            r.frame_objects(&[linen], FrameMode::Full).is_err(),
            "one fabric per object"
        );
    });
}
