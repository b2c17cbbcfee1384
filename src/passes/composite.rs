//! Composite pass (`glsl/composite.comp`): the G-buffers of a scene's objects, all seen by
//! one camera and of one size, depth-composited into one G-buffer that records, per texel,
//! the object seen (its index in `tangent.w`).
//!
//! The nearest surface wins: depth is `view.w`, the distance from the eye (the shape and
//! raster passes write it; G-buffer files carry it in an optional `Z` channel); a texel
//! without a depth lies behind every surface that has one; at equal depths (two G-buffers
//! without depth) the object listed first wins. One dispatch per object, in the order given
//! to [`CompositePass::new`]: the first initialises every texel, so background texels keep
//! its view (the shade pass shows the map along it).

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{spirv, workgroup_2d};
use crate::error::{Error, Result};
use crate::frame::{Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, ComputePipeline, Context};
use crate::layouts::{CompositeParams, GpuGBufferTexel};

/// The composited G-buffer and the pipeline (one descriptor set per object) that fills it.
pub struct CompositePass {
    pipeline: ComputePipeline,
    /// The composited texels: each the texel of the object seen, with the object's index in
    /// `tangent.w`.
    pub buffer: Buffer,
    width: u32,
    height: u32,
    // Object indices in dispatch order.
    order: Vec<u32>,
}

impl CompositePass {
    /// Prepares compositing of `objects` (object `i`'s G-buffer, `width * height` texels
    /// each), dispatching object `first` first: its texels fill the pixels no object covers.
    pub fn new(
        ctx: &Arc<Context>,
        width: u32,
        height: u32,
        objects: &[&Buffer],
        first: usize,
    ) -> Result<Self> {
        assert!(
            first < objects.len(),
            "composite: first object out of range"
        );
        let texel_bytes = std::mem::size_of::<GpuGBufferTexel>() as u64;
        let size = width as u64 * height as u64 * texel_bytes;
        if let Some(b) = objects.iter().find(|b| b.size < size) {
            return Err(Error::param(
                "composite",
                b.name(),
                format!("G-buffer smaller than {width}x{height} texels"),
            ));
        }
        let buffer = Buffer::new(
            ctx,
            "composited gbuffer",
            size,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let pipeline = ComputePipeline::with_sets(
            ctx,
            "composite",
            spirv::COMPOSITE,
            &workgroup_2d(),
            objects.len() as u32,
        )?;
        for (i, b) in objects.iter().enumerate() {
            pipeline.bind_set(
                i,
                &[
                    ("ObjectBuf", Resource::Buffer(b)),
                    ("SceneBuf", Resource::Buffer(&buffer)),
                ],
            )?;
        }
        let order = std::iter::once(first)
            .chain((0..objects.len()).filter(|i| *i != first))
            .map(|i| i as u32)
            .collect();
        Ok(CompositePass {
            pipeline,
            buffer,
            width,
            height,
            order,
        })
    }
}

impl Pass for CompositePass {
    const NAME: &'static str = "composite";

    /// Records the dispatches, a barrier after each: every one reads and writes the
    /// composited G-buffer.
    fn record(&self, c: &Commands<'_>) {
        for (k, object) in self.order.iter().enumerate() {
            let params = CompositeParams {
                dims: [self.width, self.height, *object, (k == 0) as u32],
            };
            self.pipeline.dispatch_threads_set(
                c.cmd,
                *object as usize,
                [self.width, self.height, 1],
                bytemuck::bytes_of(&params),
            );
            c.barrier();
        }
    }
}
