//! Fabric textures over the UVs of shapes and meshes: a constant albedo texture is the
//! fabric with its albedo scaled in every method (SG, reference, Monte Carlo; the paper's
//! model and the full one), the rotation texture turns the warp about the normal, the UVs
//! are the documented ones (a ramp texture reads them back), and mipmaps average what a
//! pixel covers while magnified textures keep their pattern.

use crate::common;

use std::f64::consts::PI;
use std::sync::Arc;

use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape};
use sgcloth::fabric::{Fabric, Scattering};
use sgcloth::frame::submit;
use sgcloth::gpu::{Context, Timestamps};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::{GBufferInput, GBufferPass};
use sgcloth::passes::monte_carlo::Sampling;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::render::{fit, render, LobeSource, Method, SceneSettings};
use sgcloth::texture::{SurfaceTextures, Texture, TextureKind};

fn textures(albedo: Option<Texture>, rotation: Option<Texture>, scale: f32) -> SurfaceTextures {
    SurfaceTextures {
        albedo,
        rotation,
        scale: [scale; 2],
    }
}

/// The G-buffer `input` writes with `textures`.
fn gbuffer(
    ctx: &Arc<Context>,
    input: &GBufferInput,
    (w, h): (u32, u32),
    textures: Option<&SurfaceTextures>,
) -> Vec<GpuGBufferTexel> {
    let pass = GBufferPass::new(ctx, w, h, input, textures).expect("pass");
    submit(ctx, &mut Timestamps::new(ctx), |rec| pass.record(rec)).expect("submit");
    let t: Vec<GpuGBufferTexel> = pass.buffer.read().expect("read");
    t[..(w * h) as usize].to_vec()
}

fn covered(t: &GpuGBufferTexel) -> bool {
    t.normal_coverage[3] > 0.0
}

/// `fabric` with every thread's volume albedo scaled by `c`.
fn scaled(fabric: &Fabric, c: [f32; 3]) -> Fabric {
    let mut f = fabric.clone();
    for t in &mut f.threads {
        for (a, c) in t.albedo.iter_mut().zip(c) {
            *a *= f64::from(c);
        }
    }
    f
}

#[test]
fn a_constant_albedo_texture_is_the_fabric_scaled_in_every_method() {
    let env = common::smooth_map(32, 16);
    let c = [0.5f32, 0.8, 0.25];
    let constant = textures(
        Some(Texture::constant(
            TextureKind::Albedo,
            [c[0], c[1], c[2], 1.0],
        )),
        None,
        3.0,
    );
    let mut satin = Fabric::preset("sadeghi-satin-charmeuse").expect("preset");
    satin.tangent_samples = 4;
    let fabrics = [Fabric::from(Scattering::linen_plain()), satin];
    let methods = [
        Method::Sg,
        Method::Reference(ReferenceSource::Map),
        // Map sampling draws the same directions whatever the albedo (BSDF sampling would
        // draw by the fabric's shares, which the texture does not change).
        Method::MonteCarlo {
            sampling: Sampling::Map,
            samples: 8,
            seed: 3,
        },
    ];
    let worst = common::with_gpu(|ctx| {
        let lobes = fit(
            ctx,
            &env,
            FitConfig {
                lobes: 4,
                ..FitConfig::default()
            },
        )
        .expect("fit")
        .0
        .lobes;
        let mut worst = 0.0f64;
        for fabric in &fabrics {
            for method in methods {
                let settings = |fabric: &Fabric, t: Option<Arc<SurfaceTextures>>| {
                    let mut s = SceneSettings::single(
                        12,
                        12,
                        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
                        fabric.clone(),
                        LobeSource::Given(lobes.clone()),
                        ShadeConfig::default(),
                    )
                    .with_method(method);
                    s.objects[0].textures = t;
                    s
                };
                let textured = render(
                    ctx,
                    &env,
                    &settings(fabric, Some(Arc::new(constant.clone()))),
                )
                .expect("textured");
                let plain = render(ctx, &env, &settings(&scaled(fabric, c), None)).expect("plain");
                let scale = plain
                    .rgba
                    .iter()
                    .flat_map(|p| p[..3].iter())
                    .fold(0.0f32, |m, v| m.max(v.abs()));
                assert!(scale > 0.0);
                let mut lit = 0;
                for (a, b) in textured.rgba.iter().zip(&plain.rgba) {
                    lit += usize::from(b[3] > 0.0);
                    for k in 0..4 {
                        let d = f64::from((a[k] - b[k]).abs() / scale);
                        worst = worst.max(d);
                        assert!(d <= 1e-5, "{method:?}: {a:?} vs {b:?}");
                    }
                }
                assert!(lit > 50, "{lit} covered pixels");
            }
        }
        worst
    });
    println!("largest difference, relative to the image's largest value: {worst:e}");
}

/// A level-0 texture whose texel centres hold their own (u, v): R = u, G = v (v up),
/// linear, so that bilinear filtering and box-filtered mipmaps read back the coordinate
/// away from the wrap.
fn ramp(side: u32) -> Texture {
    let texels = (0..side * side)
        .map(|k| {
            let (x, y) = (k % side, k / side);
            let u = (f64::from(x) + 0.5) / f64::from(side);
            let v = 1.0 - (f64::from(y) + 0.5) / f64::from(side);
            [u as f32, v as f32, 0.0, 1.0]
        })
        .collect();
    Texture::from_texels(TextureKind::Albedo, side, side, texels)
}

/// The sphere's documented UV of direction `d` from its centre: u = atan2(z, x) / 2 pi (in
/// [0, 1)), v = 1 - acos(y) / pi.
fn sphere_uv(d: [f64; 3]) -> [f64; 2] {
    let d = common::unit(d);
    let u = d[2].atan2(d[0]) / (2.0 * PI);
    [u - u.floor(), 1.0 - d[1].clamp(-1.0, 1.0).acos() / PI]
}

#[test]
fn the_textures_read_the_documented_uvs_of_shapes_and_meshes() {
    let (w, h) = (40, 40);
    let camera = Camera::default_for(Shape::Sphere);
    let t = textures(Some(ramp(256)), None, 1.0);
    let inputs = [
        ("sphere", GBufferInput::Shape(Shape::Sphere, camera)),
        (
            "uv sphere mesh",
            GBufferInput::Mesh(sgcloth::mesh::uv_sphere(64, 128), camera),
        ),
    ];
    let results = common::with_gpu(|ctx| {
        inputs
            .iter()
            .map(|(name, input)| (*name, gbuffer(ctx, input, (w, h), Some(&t))))
            .collect::<Vec<_>>()
    });
    for (name, texels) in results {
        let mut checked = 0;
        let mut worst = 0.0f64;
        for g in texels.iter().filter(|g| covered(g)) {
            assert_eq!(g.albedo[3], 1.0, "{name}: textured texel without factors");
            // The point from the eye along the ray, at the depth.
            let p: [f64; 3] = std::array::from_fn(|k| {
                f64::from(camera.eye[k]) - f64::from(g.view[k]) * f64::from(g.view[3])
            });
            let [u, v] = sphere_uv(p);
            // Away from the wrap in u and the rows of texels at the poles.
            if !(0.02..0.98).contains(&u) || !(0.02..0.98).contains(&v) {
                continue;
            }
            // Near the silhouette a pixel spans much of the texture, whose coarse levels
            // average the ramp toward its middle (as they should).
            let facing: f32 = (0..3).map(|k| g.normal_coverage[k] * g.view[k]).sum();
            if facing < 0.5 {
                continue;
            }
            checked += 1;
            worst = worst
                .max((f64::from(g.albedo[0]) - u).abs())
                .max((f64::from(g.albedo[1]) - v).abs());
        }
        println!("{name}: {checked} texels, largest UV error {worst:.2e}");
        assert!(checked > 400, "{name}: {checked}");
        // Measured 5.0e-5 (shape) and 7.6e-5 (mesh: its facets), the ramp's texels 3.9e-3
        // apart.
        assert!(worst < 5e-4, "{name}: UV off by {worst}");
    }
}

#[test]
fn the_rotation_texture_turns_the_warp_about_the_normal() {
    let (w, h) = (24, 24);
    let input = GBufferInput::Shape(Shape::Drape, Camera::default_for(Shape::Drape));
    let angle = 30.0f64;
    let (cos, sin) = (
        angle.to_radians().cos() as f32,
        angle.to_radians().sin() as f32,
    );
    let turned = textures(
        None,
        Some(Texture::constant(
            TextureKind::Rotation,
            [cos, sin, 0.0, 1.0],
        )),
        1.0,
    );
    let (plain, rotated) = common::with_gpu(|ctx| {
        (
            gbuffer(ctx, &input, (w, h), None),
            gbuffer(ctx, &input, (w, h), Some(&turned)),
        )
    });
    let mut count = 0;
    for (a, b) in plain.iter().zip(&rotated) {
        assert_eq!(a.normal_coverage, b.normal_coverage);
        if !covered(a) {
            continue;
        }
        count += 1;
        let n = glam::Vec3::from_slice(&a.normal_coverage[..3]);
        let t = glam::Vec3::from_slice(&a.tangent[..3]);
        let expected = t * cos + n.cross(t) * sin;
        let got = glam::Vec3::from_slice(&b.tangent[..3]);
        assert!((got - expected).length() < 1e-5, "{got} vs {expected}");
        // No albedo texture: the fabric's albedo.
        assert_eq!(b.albedo[3], 0.0);
    }
    assert!(count > 100, "{count}");
}

/// A checkerboard of `cell` x `cell` black and white squares over a `side` x `side` texture.
fn checker(side: u32, cell: u32) -> Texture {
    let texels = (0..side * side)
        .map(|k| {
            let white = ((k % side) / cell + (k / side) / cell) % 2 == 1;
            let v = f32::from(u8::from(white));
            [v, v, v, 1.0]
        })
        .collect();
    Texture::from_texels(TextureKind::Albedo, side, side, texels)
}

#[test]
fn mipmaps_average_a_pixels_footprint_and_magnified_textures_keep_their_pattern() {
    let (w, h) = (32, 32);
    let input = GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere));
    // One texel per square, 32 repetitions: thousands of texels per pixel.
    let fine = textures(Some(checker(256, 1)), None, 32.0);
    // Squares of 32 texels, 2 across the sphere: a pixel sees one square but at its edges.
    let coarse = textures(Some(checker(64, 32)), None, 1.0);
    let (minified, magnified) = common::with_gpu(|ctx| {
        (
            gbuffer(ctx, &input, (w, h), Some(&fine)),
            gbuffer(ctx, &input, (w, h), Some(&coarse)),
        )
    });
    let grey: Vec<f32> = minified
        .iter()
        .filter(|g| covered(g))
        .map(|g| g.albedo[0])
        .collect();
    let near_half = grey.iter().filter(|a| (**a - 0.5).abs() < 0.02).count();
    println!(
        "minified: {near_half} of {} texels within 0.02 of 0.5",
        grey.len()
    );
    assert!(
        near_half * 10 >= grey.len() * 9,
        "{near_half} of {}",
        grey.len()
    );
    let values: Vec<f32> = magnified
        .iter()
        .filter(|g| covered(g))
        .map(|g| g.albedo[0])
        .collect();
    let pure = values.iter().filter(|a| **a < 0.05 || **a > 0.95).count();
    println!(
        "magnified: {pure} of {} texels black or white",
        values.len()
    );
    assert!(pure * 10 >= values.len() * 7, "{pure} of {}", values.len());
    assert!(values.iter().any(|a| *a < 0.05) && values.iter().any(|a| *a > 0.95));
}

#[test]
fn textures_need_the_uvs_of_a_shape_or_a_mesh() {
    let t = textures(Some(checker(4, 1)), None, 1.0);
    let e = common::with_gpu(|ctx| {
        let texels = vec![GpuGBufferTexel::default(); 4];
        GBufferPass::new(ctx, 2, 2, &GBufferInput::Texels(texels), Some(&t))
            .err()
            .expect("refused")
            .to_string()
    });
    assert!(e.contains("UVs"), "{e}");
}
