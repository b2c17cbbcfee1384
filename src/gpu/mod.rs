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
pub use context::{Context, ContextOptions, ExternalDevice};
pub use image::Image;
pub use pipeline::{ComputePipeline, DescriptorSets, Pipeline, Program, Specialization};
pub use timestamps::Timestamps;

/// Most loop iterations one shader invocation may run, all loops together. Lavapipe's LLVM
/// backend counts the back-edges of every loop of an invocation in one counter that is never
/// reset, and ends every loop once it reaches 65535 (`LP_MAX_TGSI_LOOP_ITERATIONS`): a
/// longer loop silently stops early. Passes size their work per dispatch to stay within
/// half of that (the reference pass's texel chunks, Monte Carlo's sample chunks, the fit's
/// NNLS sweeps and grid).
pub const MAX_LOOP_ITERATIONS: u32 = 32768;
