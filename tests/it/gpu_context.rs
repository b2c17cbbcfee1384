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

/// Resources are bound by the names the shader gives its bindings (reflected from SPIR-V),
/// in any order; an unknown name, a name given twice and a binding left out are errors that
/// name them.
#[test]
fn bindings_are_matched_by_name() {
    use ash::vk;
    use gpu_allocator::MemoryLocation;
    use sgcloth::gpu::pipeline::Resource;
    use sgcloth::gpu::{Buffer, ComputePipeline};
    use sgcloth::passes::{spirv, workgroup_2d};
    common::with_gpu(|ctx| {
        let buffer = |name: &str| {
            Buffer::new(
                ctx,
                name,
                64,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::GpuOnly,
            )
            .expect("buffer")
        };
        let (a, b) = (buffer("a"), buffer("b"));
        let pipeline = ComputePipeline::new(ctx, "composite", spirv::COMPOSITE, &workgroup_2d())
            .expect("pipeline");
        // Any order.
        pipeline
            .bind(&[
                ("SceneBuf", Resource::Buffer(&b)),
                ("ObjectBuf", Resource::Buffer(&a)),
            ])
            .expect("bound by name");
        let err = |r: &[(&str, Resource)]| pipeline.bind(r).expect_err("refused").to_string();
        let e = err(&[
            ("ObjectBuf", Resource::Buffer(&a)),
            ("Scene", Resource::Buffer(&b)),
        ]);
        assert!(
            e.contains("no binding named Scene") && e.contains("SceneBuf"),
            "{e}"
        );
        let e = err(&[
            ("ObjectBuf", Resource::Buffer(&a)),
            ("ObjectBuf", Resource::Buffer(&b)),
        ]);
        assert!(e.contains("ObjectBuf given twice"), "{e}");
        let e = err(&[("ObjectBuf", Resource::Buffer(&a))]);
        assert!(e.contains("SceneBuf") && e.contains("not given"), "{e}");
    });
}
