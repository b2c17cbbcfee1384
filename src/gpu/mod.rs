//! The Vulkan layer: context, memory-owning resources, compute programs reflected from their
//! SPIR-V ([`reflect`]) and their pipelines, command recording and GPU timestamps.
//! Everything here is RAII: dropping a resource frees it, dropping the
//! last handle on the [`Context`] waits idle and tears down in reverse order.

pub mod buffer;
pub mod context;
pub mod image;
pub mod pipeline;
pub mod reflect;
pub mod timestamps;

pub use buffer::Buffer;
pub use context::{Context, ContextOptions};
pub use image::Image;
pub use pipeline::{ComputePipeline, DescriptorSets, Pipeline, Program, Specialization};
pub use timestamps::Timestamps;
