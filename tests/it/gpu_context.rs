//! The Vulkan context: device selection by name and its description.

use crate::common;

use sgcloth::gpu::{Context, ContextOptions};

#[test]
fn unknown_device_name_is_a_clear_error() {
    let e = Context::new(&ContextOptions {
        device: Some("no-such-gpu-xyz".into()),
        validation: false,
        print_validation: false,
        verbose_validation: false,
    })
    .err()
    .expect("no device should match");
    let text = e.to_string();
    assert!(
        text.contains("no-such-gpu-xyz") && text.contains("devices present"),
        "{text}"
    );
}

#[test]
fn device_is_described_with_driver() {
    common::with_gpu(|ctx| {
        let d = ctx.describe();
        assert!(d.contains("Vulkan 1."), "{d}");
        assert!(!ctx.device_name().is_empty());
    });
}
