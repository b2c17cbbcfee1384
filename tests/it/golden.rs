//! Golden image of a small render: the bundled sunrise map, 10 fitted lobes, linen on the
//! sphere, 48x48.
//!
//! Metrics (`sgcloth::compare`, as `sgcloth compare` computes them): relative RMSE and the
//! worst pixel's relative error (`max-rel`, floor 1e-3 of the mean) over the covered pixels,
//! RGB vector norms; coverage equal at every pixel and uncovered pixels equal too; no
//! non-finite pixel. Thresholds 1e-3 and 1e-2, set on
//! llvmpipe (LLVM 15.0.6, 256 bits), Mesa 22.3.6, Vulkan 1.3.230 (lavapipe): the same device
//! reproduces the image bit for bit (the fit and the shading are deterministic); other
//! devices differ by fp32 transcendental and texture-filtering precision.
//!
//! A missing reference is an error. `SGCLOTH_UPDATE_GOLDEN=1` regenerates it. On failure the
//! actual EXR, a heat map of the per-pixel error and both images as PNGs are written to
//! `target/golden-failures/`.

use crate::common;

use std::path::PathBuf;

use sgcloth::compare::{compare, write_diff, Image, Limit, Metric, Options, Space};
use sgcloth::config::{Camera, Shape};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::output::write_exr_rgba;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::render::{render, LobeSource, SceneSettings};

#[test]
fn sphere_linen_matches_golden() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let golden = root.join("tests/golden/sphere_linen_48.exr");
    let env = envmap::load(
        &root.join("assets/envmaps/sunrise.exr"),
        NonFinitePolicy::Error,
    )
    .expect("bundled map");
    let (w, h) = (48, 48);
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &env,
            &SceneSettings {
                table: Default::default(),
                ..SceneSettings::single(
                    w,
                    h,
                    GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
                    Scattering::linen_plain(),
                    LobeSource::Fit(Default::default()),
                    Default::default(),
                )
            },
        )
        .expect("render")
    });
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
        flip: false,
        ..Options::default()
    };
    let report = compare(&actual, &expected, &options).expect("comparable images");
    // Stricter than the metrics, which see covered pixels only: coverage equal everywhere,
    // and uncovered pixels equal too.
    let mut extra = Vec::new();
    for (k, (a, b)) in actual.rgba.iter().zip(&expected.rgba).enumerate() {
        if a[3] != b[3] {
            extra.push(format!(
                "coverage {} instead of {} at pixel {k}",
                a[3], b[3]
            ));
        } else if b[3] == 0.0 && a != b {
            extra.push(format!("uncovered pixel {k} is {a:?} instead of {b:?}"));
        }
    }
    let limits = [
        Limit {
            metric: Metric::RelRmse,
            max: 1e-3,
        },
        Limit {
            metric: Metric::MaxRel,
            max: 1e-2,
        },
    ];
    println!(
        "golden: relative RMSE {:.2e}, worst pixel {:.2e}",
        report.stats.rel_rmse, report.stats.max_rel
    );
    let mut failures: Vec<String> = report
        .failures(&limits)
        .iter()
        .map(|f| f.to_string())
        .collect();
    failures.extend(extra);
    if !failures.is_empty() {
        let dir = root.join("target/golden-failures");
        let _ = std::fs::create_dir_all(&dir);
        let _ = write_exr_rgba(&dir.join("sphere_linen_48-actual.exr"), w, h, &actual.rgba);
        let _ = write_diff(
            &dir.join("sphere_linen_48-difference.png"),
            &actual,
            &expected,
            &report,
            options.floor,
        );
        panic!(
            "golden mismatch: {}; images in {}",
            failures.join("; "),
            dir.display()
        );
    }
}
