//! Shared helpers of the GPU tests: a validated context and the checks that every test
//! touching Vulkan ends with.

#![allow(dead_code)]

use std::sync::Arc;

use sgcloth::gpu::{Context, ContextOptions};

/// A context with the Khronos validation layer (and synchronisation validation) on.
/// Honours `SGCLOTH_TEST_DEVICE` to pick a device by name.
pub fn gpu() -> Arc<Context> {
    let options = ContextOptions {
        device: std::env::var("SGCLOTH_TEST_DEVICE").ok(),
        validation: true,
        print_validation: true,
        verbose_validation: false,
    };
    match Context::new(&options) {
        Ok(c) => c,
        Err(e) => panic!("no Vulkan context for the tests: {e}"),
    }
}

/// Runs `body` on a fresh validated context, drops it (so leaked objects are reported by
/// the layer when the device is destroyed), then fails on any validation message.
pub fn with_gpu<T>(body: impl FnOnce(&Arc<Context>) -> T) -> T {
    let ctx = gpu();
    let log = ctx.validation_log();
    let out = body(&ctx);
    assert_eq!(
        Arc::strong_count(&ctx),
        1,
        "a GPU resource outlived the test body"
    );
    drop(ctx);
    let messages = log.messages();
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages.join("\n")
    );
    out
}

/// Relative difference |a - b| / max(|b|, floor).
pub fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}

/// `v` scaled to unit length.
pub fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

/// A uniformly random unit vector (rejection sampling in the unit ball).
pub fn random_unit(rng: &mut impl rand::Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let l2: f64 = v.iter().map(|x| x * x).sum();
        if (0.01..1.0).contains(&l2) {
            return unit(v);
        }
    }
}

/// Writes a `w` x `h` RGB EXR with texel `(x, y)` = `f(x, y)`.
pub fn write_map(
    path: &std::path::Path,
    w: usize,
    h: usize,
    f: impl Fn(usize, usize) -> [f32; 3] + Sync,
) {
    use exr::prelude::*;
    write_rgb_file(path, w, h, |x, y| {
        let c = f(x, y);
        (c[0], c[1], c[2])
    })
    .expect("write test map");
}

/// Writes a small lat-long sky to `path` (EXR, `width` x `width / 2`): a gradient, a warm
/// horizon band and a broad bright glow (a lobe of sharpness 30, which a coarse grid still
/// resolves), for tests of what the commands write rather than of how well a map is fitted.
/// The fit's cost grows with the map up to its 128-wide grid, so a 64-wide map fits in about a
/// third of the bundled map's time.
pub fn write_small_sky(path: &std::path::Path, width: usize) {
    let height = width / 2;
    let glow_axis = unit([0.5, 0.6, -0.6]);
    write_map(path, width, height, |i, j| {
        let d = sgcloth::envmap::EnvMap::direction(width as u32, height as u32, i as u32, j as u32);
        let sky = 0.3 + 0.7 * d[1].max(0.0);
        let band = (-(d[1] / 0.2).powi(2)).exp();
        let cos: f64 = (0..3).map(|k| d[k] * glow_axis[k]).sum();
        let glow = 40.0 * (30.0 * (cos - 1.0)).exp();
        [
            (0.6 * sky + 0.8 * band + glow) as f32,
            (0.8 * sky + 0.5 * band + 0.9 * glow) as f32,
            (sky + 0.2 * band + 0.8 * glow) as f32,
        ]
    });
}

/// A smooth map that is not a sum of SGs: a sky gradient, a broad cosine-power "sun"
/// (max(0, w.s)^12), a warm horizon band and a blue tint varying with azimuth.
pub fn smooth_map(width: u32, height: u32) -> sgcloth::envmap::EnvMap {
    let mut env = sgcloth::envmap::EnvMap::constant(width, height, [0.0; 3]);
    let s = [0.48, 0.6, -0.64];
    for j in 0..height {
        for i in 0..width {
            let d = sgcloth::envmap::EnvMap::direction(width, height, i, j);
            let sun = (d[0] * s[0] + d[1] * s[1] + d[2] * s[2]).max(0.0).powi(12);
            let sky = 0.4 + 0.6 * d[1].max(0.0);
            let band = (-(d[1] / 0.25).powi(2)).exp();
            let tint = 0.5 + 0.5 * d[0];
            env.texels[(j * width + i) as usize] = [
                (sky * 0.6 + 3.0 * sun + 0.8 * band) as f32,
                (sky * 0.7 + 2.6 * sun + 0.5 * band) as f32,
                (sky * (0.8 + 0.4 * tint) + 2.0 * sun + 0.2 * band) as f32,
            ];
        }
    }
    env
}

/// A fresh directory under the system's temp dir, removed when dropped: `sgcloth-NAME-PID`.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("sgcloth-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        TempDir(d)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
