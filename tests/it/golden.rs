//! Golden image of a small render: the bundled sunrise map, 10 fitted lobes, linen on the
//! sphere, 48x48.
//!
//! Metric: relative RMSE of luminance over all pixels, and the worst pixel's relative
//! luminance error (floor 1e-3 of the mean). Thresholds 1e-3 and 1e-2, set on
//! llvmpipe (LLVM 15.0.6, 256 bits), Mesa 22.3.6, Vulkan 1.3.230 (lavapipe): the same device
//! reproduces the image bit for bit (the fit and the shading are deterministic); other
//! devices differ by fp32 transcendental and texture-filtering precision.
//!
//! A missing reference is an error. `SGCLOTH_UPDATE_GOLDEN=1` regenerates it. On failure the
//! actual image and a difference image are written to `target/golden-failures/`.

use crate::common;

use std::path::PathBuf;

use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::output::{read_exr_rgba, write_exr_rgba};
use sgcloth::passes::gbuffer::{Camera, Shape};
use sgcloth::render::{render, GBufferInput, LobeSource, RenderSettings};

fn lum(p: [f32; 4]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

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
            &RenderSettings {
                width: w,
                height: h,
                gbuffer: GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
                fabric: Fabric::linen_plain(),
                lobes: LobeSource::Fit(Default::default()),
                shade: Default::default(),
                table: Default::default(),
            },
        )
        .expect("render")
    });
    if std::env::var("SGCLOTH_UPDATE_GOLDEN").as_deref() == Ok("1") {
        write_exr_rgba(&golden, w, h, &out.rgba).expect("write golden");
        println!("regenerated {}", golden.display());
        return;
    }
    let (gw, gh, reference) = read_exr_rgba(&golden).unwrap_or_else(|e| {
        panic!("missing or unreadable golden image ({e}); run with SGCLOTH_UPDATE_GOLDEN=1")
    });
    assert_eq!((gw, gh), (w, h), "golden size");
    let mean = reference.iter().map(|p| lum(*p)).sum::<f64>() / reference.len() as f64;
    let (mut sq, mut sq_ref, mut worst) = (0.0, 0.0, 0.0f64);
    let mut diff = Vec::with_capacity(reference.len());
    for (a, b) in out.rgba.iter().zip(&reference) {
        let (la, lb) = (lum(*a), lum(*b));
        sq += (la - lb).powi(2);
        sq_ref += lb * lb;
        worst = worst.max((la - lb).abs() / lb.abs().max(1e-3 * mean));
        let d = (la - lb).abs() as f32;
        diff.push([d, d, d, 1.0]);
        assert_eq!(a[3], b[3], "coverage differs");
    }
    let rel_rmse = (sq / sq_ref).sqrt();
    println!("golden: relative RMSE {rel_rmse:.2e}, worst pixel {worst:.2e}");
    if rel_rmse > 1e-3 || worst > 1e-2 {
        let dir = root.join("target/golden-failures");
        let _ = std::fs::create_dir_all(&dir);
        let _ = write_exr_rgba(&dir.join("sphere_linen_48-actual.exr"), w, h, &out.rgba);
        let _ = write_exr_rgba(&dir.join("sphere_linen_48-difference.exr"), w, h, &diff);
        panic!(
            "golden mismatch: relative RMSE {rel_rmse:.3e} (limit 1e-3), worst pixel {worst:.3e} \
             (limit 1e-2); images in {}",
            dir.display()
        );
    }
}
