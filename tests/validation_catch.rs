//! Validation messages are caught, so every GPU test can fail on them. In its own test
//! binary: the message it provokes must not reach the other tests of a binary.

mod common;

use ash::vk;

#[test]
fn a_validation_error_is_caught() {
    let ctx = common::gpu();
    let before = sgcloth::gpu::context::validation_messages().len();
    // A zero-sized buffer violates VUID-VkBufferCreateInfo-size-00912.
    let info = vk::BufferCreateInfo::default()
        .size(0)
        .usage(vk::BufferUsageFlags::STORAGE_BUFFER);
    // SAFETY: deliberately invalid create info; the handle (if any) is destroyed at once.
    unsafe {
        if let Ok(b) = ctx.device.create_buffer(&info, None) {
            ctx.device.destroy_buffer(b, None);
        }
    }
    let after = sgcloth::gpu::context::validation_messages();
    assert!(
        after[before..].iter().any(|m| m.contains("00912")),
        "the layer's message was not collected: {:?}",
        &after[before..]
    );
}
