//! Golden images of small renders, one per kind of frame the product makes: the paper's
//! linen on the sphere (48 x 48), the full model (sadeghi-satin-charmeuse, with the map's
//! sources as spot lights), a glTF mesh with an albedo texture, a scene of two objects (a
//! shape and an OBJ mesh, two fabrics), and seeded Monte Carlo (MIS). Each renders the
//! bundled sunrise map (box-averaged to 256 x 128 but for the first, which fits the full
//! map).
//!
//! Metrics (`sgcloth::compare`, as `sgcloth compare` computes them), over the covered
//! pixels, RGB vector norms: relative RMSE, the worst pixel's relative error (`max-rel`,
//! floor 1e-3 of the mean) and mean FLIP (display space, the reference's automatic
//! exposure); coverage equal at every pixel and uncovered pixels equal too; no non-finite
//! pixel. Thresholds: relative RMSE 1e-3, max-rel 1e-2 and FLIP 1e-3 for the deterministic
//! methods; Monte Carlo 2e-3, 5e-2 and 2e-3 (its directions depend on fp32 comparisons a
//! device may round the other way). Set on llvmpipe (LLVM 15.0.6, 256 bits), Mesa 22.3.6,
//! Vulkan 1.3.230 (lavapipe), which reproduces every image bit for bit (the fits, the
//! shading and the seeded random streams are deterministic); other devices differ by fp32
//! transcendental and texture-filtering precision.
//!
//! A missing reference is an error. `SGCLOTH_UPDATE_GOLDEN=1` regenerates them. On failure
//! the actual EXR and a heat map of the per-pixel error are written to
//! `target/golden-failures/`.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec3;
use sgcloth::compare::{compare, write_diff, Image, Limit, Metric, Options, Space};
use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape, TableConfig};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::{Fabric, Scattering};
use sgcloth::output::write_exr_rgba;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::monte_carlo::Sampling;
use sgcloth::render::{render, LobeSource, Method, ObjectSettings, SceneSettings};
use sgcloth::texture::SurfaceTextures;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sunrise() -> EnvMap {
    envmap::load(
        &root().join("assets/envmaps/sunrise.exr"),
        NonFinitePolicy::Error,
    )
    .expect("bundled map")
}

/// The deterministic methods' limits.
const EXACT: [Limit; 3] = [
    Limit {
        metric: Metric::RelRmse,
        max: 1e-3,
    },
    Limit {
        metric: Metric::MaxRel,
        max: 1e-2,
    },
    Limit {
        metric: Metric::Flip,
        max: 1e-3,
    },
];

/// Renders `settings` under `env` and compares the image with `tests/golden/NAME.exr`
/// within `limits` (or writes it, with `SGCLOTH_UPDATE_GOLDEN=1`).
fn check(name: &str, env: &EnvMap, settings: &SceneSettings, limits: &[Limit]) {
    let golden = root().join(format!("tests/golden/{name}.exr"));
    let (w, h) = (settings.width, settings.height);
    let out = common::with_gpu(|ctx| render(ctx, env, settings).expect("render"));
    if std::env::var("SGCLOTH_UPDATE_GOLDEN").as_deref() == Ok("1") {
        write_exr_rgba(&golden, w, h, &out.rgba).expect("write golden");
        println!("regenerated {}", golden.display());
        return;
    }
    let expected = Image::load(&golden).unwrap_or_else(|e| {
        panic!("missing or unreadable golden image ({e}); run with SGCLOTH_UPDATE_GOLDEN=1")
    });
    let actual = Image {
        width: w,
        height: h,
        rgba: out.rgba,
        space: Space::Linear,
    };
    let options = Options {
        floor: 1e-3,
        flip: true,
        ..Options::default()
    };
    let report = compare(&actual, &expected, &options).expect("comparable images");
    // Stricter than the metrics, which see covered pixels only: coverage equal everywhere,
    // and uncovered pixels equal too.
    let mut failures: Vec<String> = report
        .failures(limits)
        .iter()
        .map(|f| f.to_string())
        .collect();
    for (k, (a, b)) in actual.rgba.iter().zip(&expected.rgba).enumerate() {
        if a[3] != b[3] {
            failures.push(format!(
                "coverage {} instead of {} at pixel {k}",
                a[3], b[3]
            ));
        } else if b[3] == 0.0 && a != b {
            failures.push(format!("uncovered pixel {k} is {a:?} instead of {b:?}"));
        }
    }
    let covered = expected.rgba.iter().filter(|p| p[3] > 0.0).count();
    println!(
        "{name}: {covered} covered pixels, relative RMSE {:.2e}, worst pixel {:.2e}, FLIP {:.2e}",
        report.stats.rel_rmse,
        report.stats.max_rel,
        report.flip.unwrap_or(f64::NAN)
    );
    assert!(
        covered * 5 >= (w * h) as usize,
        "{name}: {covered} covered pixels"
    );
    if !failures.is_empty() {
        let dir = root().join("target/golden-failures");
        let _ = std::fs::create_dir_all(&dir);
        let _ = write_exr_rgba(&dir.join(format!("{name}-actual.exr")), w, h, &actual.rgba);
        let _ = write_diff(
            &dir.join(format!("{name}-difference.png")),
            &actual,
            &expected,
            &report,
            options.floor,
        );
        panic!(
            "{name}: golden mismatch: {}; images in {}",
            failures.join("; "),
            dir.display()
        );
    }
}

fn object(gbuffer: GBufferInput, fabric: impl Into<Fabric>) -> ObjectSettings {
    ObjectSettings {
        gbuffer,
        fabric: fabric.into(),
        shade: ShadeConfig::default(),
        textures: None,
    }
}

fn scene(w: u32, h: u32, objects: Vec<ObjectSettings>, lobes: LobeSource) -> SceneSettings {
    SceneSettings {
        width: w,
        height: h,
        objects,
        lobes,
        table: TableConfig::default(),
        method: Method::Sg,
    }
}

fn fitted(lobes: usize, fabrics: &[Fabric]) -> LobeSource {
    LobeSource::Fit(FitConfig {
        lobes,
        sources: sgcloth::sources::auto_rule(fabrics),
        hemisphere: sgcloth::sources::auto_hemisphere(fabrics),
        ..FitConfig::default()
    })
}

fn sphere() -> GBufferInput {
    GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere))
}

#[test]
fn sphere_linen_matches_golden() {
    let settings = scene(
        48,
        48,
        vec![object(sphere(), Scattering::linen_plain())],
        LobeSource::Fit(Default::default()),
    );
    check("sphere_linen_48", &sunrise(), &settings, &EXACT);
}

#[test]
fn full_model_matches_golden() {
    let satin = Fabric::preset("sadeghi-satin-charmeuse").expect("preset");
    let lobes = fitted(6, std::slice::from_ref(&satin));
    let settings = scene(32, 32, vec![object(sphere(), satin)], lobes);
    check(
        "sphere_sadeghi_satin_32",
        &sunrise().downsample(256),
        &settings,
        &EXACT,
    );
}

#[test]
fn textured_gltf_mesh_matches_golden() {
    let data = root().join("tests/data/gltf");
    let loaded = sgcloth::mesh::load(data.join("BoxTextured.gltf")).expect("box");
    let (min, max) = loaded.mesh.bounds();
    let camera = Camera::framing(min, max, 40.0, 1.0);
    let textures = SurfaceTextures::load(
        Some(Path::new(&data.join("CesiumLogoFlat.png"))),
        None,
        [1.0, 1.0],
    )
    .expect("texture");
    let mut box_object = object(
        GBufferInput::Mesh(loaded.mesh, camera),
        Scattering::satin_charmeuse(),
    );
    box_object.textures = Some(Arc::new(textures));
    let settings = scene(32, 32, vec![box_object], fitted(6, &[]));
    check(
        "gltf_box_textured_32",
        &sunrise().downsample(256),
        &settings,
        &EXACT,
    );
}

#[test]
fn two_objects_match_golden() {
    let drape = sgcloth::mesh::load(root().join("assets/meshes/drape.obj")).expect("drape");
    let camera = Camera {
        eye: Vec3::new(0.6, 0.3, 3.4),
        target: Vec3::new(0.0, -0.05, 0.0),
        fov_y_deg: 40.0,
    };
    let mut ball = object(
        GBufferInput::Shape(Shape::Sphere, camera),
        Scattering {
            kd: 0.6,
            ..Scattering::linen_plain()
        },
    );
    ball.shade.effects = sgcloth::config::Effects::parse("surface,volume,kd").expect("effects");
    let settings = scene(
        48,
        36,
        vec![
            object(
                GBufferInput::Mesh(drape.mesh, camera),
                Scattering::satin_charmeuse(),
            ),
            ball,
        ],
        fitted(6, &[]),
    );
    check(
        "two_objects_48x36",
        &sunrise().downsample(256),
        &settings,
        &EXACT,
    );
}

#[test]
fn seeded_monte_carlo_matches_golden() {
    let settings = scene(
        32,
        32,
        vec![object(sphere(), Scattering::satin_charmeuse())],
        LobeSource::Given(Vec::new()),
    )
    .with_method(Method::MonteCarlo {
        sampling: Sampling::Mis,
        samples: 16,
        seed: 7,
    });
    let limits = [
        Limit {
            metric: Metric::RelRmse,
            max: 2e-3,
        },
        Limit {
            metric: Metric::MaxRel,
            max: 5e-2,
        },
        Limit {
            metric: Metric::Flip,
            max: 2e-3,
        },
    ];
    check(
        "monte_carlo_satin_32",
        &sunrise().downsample(256),
        &settings,
        &limits,
    );
}
