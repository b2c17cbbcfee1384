//! Validation messages are caught, so every GPU test can fail on them. Each context keeps its
//! own log, so the message this test provokes reaches no other test running beside it.

use crate::common;

use ash::vk;

#[test]
fn a_validation_error_is_caught() {
    let ctx = common::gpu();
    let log = ctx.validation_log();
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
    let messages = log.messages();
    assert!(
        messages.iter().any(|m| m.contains("00912")),
        "the layer's message was not collected: {messages:?}"
    );
}
