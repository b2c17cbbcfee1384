//! Device memory of a 1024 x 1024 frame on the bundled defaults stays under 256 MiB (the
//! allocator's peak reservation, uploads included).

use crate::common;

use std::path::PathBuf;

use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::render::{render, LobeSource, SceneSettings};

#[test]
fn a_1024_square_frame_needs_under_256_mib() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error).expect("bundled map");
    let settings = SceneSettings::single(
        1024,
        1024,
        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        Scattering::linen_plain(),
        LobeSource::Fit(FitConfig::default()),
        ShadeConfig::default(),
    );
    let usage = common::with_gpu(|ctx| {
        let before = ctx.memory_usage();
        let out = render(ctx, &env, &settings).expect("render");
        assert_eq!(out.rgba.len(), 1024 * 1024);
        (before, ctx.memory_usage())
    });
    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    println!(
        "1024x1024 frame: peak {:.1} MiB reserved (context alone {:.1} MiB)",
        mib(usage.1.peak_reserved),
        mib(usage.0.peak_reserved)
    );
    // The frame's buffers are known: G-buffer 48 MiB, output 16 MiB, map 8 MiB (+ 8 MiB
    // staging), table and fit under 2 MiB; the peak must cover them and stay under 256 MiB.
    assert!(usage.1.peak_reserved >= 72 << 20, "{usage:?}");
    assert!(usage.1.peak_reserved < 256 << 20, "{usage:?}");
}
