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
    let before = sgcloth::gpu::context::validation_messages().len();
    let out = body(&ctx);
    assert_eq!(
        Arc::strong_count(&ctx),
        1,
        "a GPU resource outlived the test body"
    );
    drop(ctx);
    let messages = sgcloth::gpu::context::validation_messages();
    assert!(
        messages.len() == before,
        "validation messages:\n{}",
        messages[before..].join("\n")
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
