//! Background pass (`glsl/background.comp`): the pixels that show no surface get, for a
//! built-in shape or a mesh, the map along the camera ray, coverage 0, as the shade pass
//! writes them, else 0. The reference and Monte Carlo frames record it after their
//! integration, into the accumulator their pass filled ([`crate::frame::accumulate`]).

use std::sync::Arc;

use super::gbuffer::GBufferPass;
use super::{spirv, workgroup_2d};
use crate::error::Result;
use crate::frame::{Accumulator, Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{ComputePipeline, Context, Image};
use crate::layouts::BackgroundParams;

/// The background pipeline, bound to a G-buffer, the map and an accumulator.
pub struct BackgroundPass {
    pipeline: ComputePipeline,
    params: BackgroundParams,
}

impl BackgroundPass {
    /// Prepares the background of `gbuffer`'s pixels from `environment` into `accum`.
    pub fn new(
        ctx: &Arc<Context>,
        gbuffer: &GBufferPass,
        environment: &Image,
        accum: &Accumulator,
    ) -> Result<Self> {
        let pipeline = ComputePipeline::new(ctx, "background", spirv::BACKGROUND, &workgroup_2d())?;
        pipeline.bind(&[
            ("GBufferBuf", Resource::Buffer(&gbuffer.buffer)),
            ("environment", Resource::Sampled(environment)),
            ("AccumBuf", Resource::Buffer(&accum.buffer)),
        ])?;
        Ok(BackgroundPass {
            pipeline,
            params: BackgroundParams {
                dims: [gbuffer.width, gbuffer.height, gbuffer.shows_map() as u32, 0],
            },
        })
    }
}

impl Pass for BackgroundPass {
    const NAME: &'static str = "background";

    fn record(&self, c: &Commands<'_>) {
        let [w, h, _, _] = self.params.dims;
        self.pipeline
            .dispatch_threads(c.cmd, [w, h, 1], bytemuck::bytes_of(&self.params));
    }
}
