//! G-buffer import (`glsl/gbuffer_import.comp`): an embedding application's G-buffer images
//! into the G-buffer texels the shade passes read, one invocation per pixel
//! ([`crate::embed`]).

use std::sync::Arc;

use ash::vk;

use super::{spirv, ImageIo};
use crate::error::Result;
use crate::frame::Commands;
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets};

/// An application's G-buffer: three `R32G32B32A32_SFLOAT` images of the frame's size, each
/// with `STORAGE` usage, viewed as 2D colour images and in `GENERAL` layout when the
/// shading runs. Each holds the field of the same name of
/// [`GpuGBufferTexel`](crate::layouts::GpuGBufferTexel): the normal and coverage (0 marks a
/// pixel that shows no surface), the thread tangent (w unused), the direction toward the
/// viewer and depth (w, unused by the shading). Vectors need not be unit.
#[derive(Clone, Copy, Debug)]
pub struct GBufferImages {
    /// Normal (xyz) and coverage (w).
    pub normal_coverage: vk::ImageView,
    /// Thread tangent, the warp (xyz).
    pub tangent: vk::ImageView,
    /// Direction toward the viewer (xyz) and depth (w).
    pub view: vk::ImageView,
}

/// The import program, for one frame size.
pub struct GBufferImport(ImageIo);

impl GBufferImport {
    /// The import of `width x height` images.
    pub fn new(ctx: &Arc<Context>, width: u32, height: u32) -> Result<Self> {
        let io = ImageIo::new(ctx, "gbuffer_import", spirv::GBUFFER_IMPORT, width, height)?;
        Ok(GBufferImport(io))
    }

    /// A descriptor set reading `images` into `gbuffer` (at least `width * height` texels).
    pub fn bind(&self, images: &GBufferImages, gbuffer: &Buffer) -> Result<DescriptorSets> {
        self.0.bind(&[
            (
                "normal_coverage",
                Resource::StorageView(images.normal_coverage),
            ),
            ("tangent", Resource::StorageView(images.tangent)),
            ("view", Resource::StorageView(images.view)),
            ("GBufferBuf", Resource::Buffer(gbuffer)),
        ])
    }

    /// Records the import through `sets` ([`GBufferImport::bind`]).
    pub fn record(&self, c: &Commands<'_>, sets: &DescriptorSets) {
        self.0.record(c, sets);
    }
}
