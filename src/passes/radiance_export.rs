//! Radiance export (`glsl/radiance_export.comp`): the shade pass's output, linear RGB
//! radiance and coverage per pixel, into an embedding application's storage image
//! ([`crate::embed`]).

use std::sync::Arc;

use ash::vk;

use super::{spirv, ImageIo};
use crate::error::Result;
use crate::frame::Commands;
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, Context, DescriptorSets};

/// The export program, for one frame size.
pub struct RadianceExport(ImageIo);

impl RadianceExport {
    /// The export into `width x height` images.
    pub fn new(ctx: &Arc<Context>, width: u32, height: u32) -> Result<Self> {
        let io = ImageIo::new(
            ctx,
            "radiance_export",
            spirv::RADIANCE_EXPORT,
            width,
            height,
        )?;
        Ok(RadianceExport(io))
    }

    /// A descriptor set writing `radiance` (one RGBA32F per pixel) into `image`, an
    /// `R32G32B32A32_SFLOAT` 2D view with `STORAGE` usage, in `GENERAL` layout when it runs.
    pub fn bind(&self, radiance: &Buffer, image: vk::ImageView) -> Result<DescriptorSets> {
        self.0.bind(&[
            ("RadianceBuf", Resource::Buffer(radiance)),
            ("image", Resource::StorageView(image)),
        ])
    }

    /// Records the export through `sets` ([`RadianceExport::bind`]).
    pub fn record(&self, c: &Commands<'_>, sets: &DescriptorSets) {
        self.0.record(c, sets);
    }
}
