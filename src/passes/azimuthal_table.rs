//! Azimuthal table pass (`glsl/azimuthal_table.comp`): fills the normalised azimuthal
//! integrals `N_p(lambda_phi, u)`, p = 1..10, and the Fresnel bases' moments into a sampled
//! RGBA32F texture array.
//!
//! Texel mapping (also in the shaders): lambda sample `k` of `W` is
//! `lambda_k = exp(ln lambda_min + k (ln lambda_max - ln lambda_min) / (W - 1))`, u sample
//! `i` of `H` is `u_i = pi i / (H - 1)`; a value `x` in [0, 1] along an axis is read at
//! texture coordinate `(x (W - 1) + 0.5) / W`, so the first and last samples sit exactly at
//! the range ends and linear filtering clamps beyond them.

use std::sync::Arc;

use ash::vk;

use super::{spirv, workgroup_2d};
use crate::config::TableConfig;
use crate::error::Result;
use crate::frame::{Commands, Pass};
use crate::gpu::image::Addressing;
use crate::gpu::pipeline::Resource;
use crate::gpu::{ComputePipeline, Context, Image};
use crate::layouts::TableParams;

/// Table layers: N_1..N_4, N_5..N_8, N_9 N_10, the volume basis's moments M_1..M_4 and the
/// surface basis's (docs/method.md §3.4, [`crate::model::fresnel_basis`]).
pub const TABLE_LAYERS: u32 = 5;
/// The layer of the volume basis's moments (`VOLUME_BASIS_LAYER` in the shaders).
pub const VOLUME_BASIS_LAYER: u32 = 3;
/// The layer of the surface basis's moments (`SURFACE_BASIS_LAYER` in the shaders).
pub const SURFACE_BASIS_LAYER: u32 = 4;
/// Highest power p in the table (the F_t^2 expansion needs c^10).
pub const TABLE_MAX_POWER: u32 = 10;
/// Simpson panels per piece of each texel's integral (f32 accuracy ~1e-6 at 256).
pub const TABLE_PANELS: u32 = 256;

crate::spec_constants! {
    /// Specialization constants of `glsl/azimuthal_table.comp` beside [`super::Workgroup`].
    pub enum TableSpec {
        /// `POWERS`: powers p filled (1..=[`TABLE_MAX_POWER`]).
        Powers = 2,
    }
}

/// The table texture and the pipeline that fills it.
pub struct AzimuthalTable {
    /// The texture array, `SHADER_READ_ONLY_OPTIMAL` after [`AzimuthalTable::record`].
    pub image: Image,
    /// Its size and range.
    pub config: TableConfig,
    pipeline: ComputePipeline,
}

impl AzimuthalTable {
    /// Creates the texture and pipeline (nothing is computed until `record`), filling powers
    /// `1..=powers` (at most [`TABLE_MAX_POWER`]; higher ones are left 0).
    pub fn new(ctx: &Arc<Context>, config: TableConfig, powers: u32) -> Result<Self> {
        config.validate()?;
        let image = Image::new_rgba32f(
            ctx,
            "azimuthal table",
            config.lambda_samples,
            config.u_samples,
            TABLE_LAYERS,
            Addressing::Clamp,
        )?;
        let pipeline = ComputePipeline::new(
            ctx,
            "azimuthal_table",
            spirv::AZIMUTHAL_TABLE,
            &super::basis_chebyshev(workgroup_2d())
                .set(TableSpec::Powers, powers.clamp(1, TABLE_MAX_POWER)),
        )?;
        pipeline.bind(&[("table", Resource::Storage(&image))])?;
        Ok(AzimuthalTable {
            image,
            config,
            pipeline,
        })
    }

    /// Reads the volume basis's moments back: `M_k` at `[k][u_index][lambda_index]` (0 unless
    /// all ten powers are filled).
    pub fn read_volume_basis(&self) -> Result<Vec<Vec<Vec<f32>>>> {
        self.read_channels(4, |k| (VOLUME_BASIS_LAYER as usize, k))
    }

    /// Reads the surface basis's moments back, as [`Self::read_volume_basis`] (0 unless the
    /// six powers of the surface's Fresnel factor are filled).
    pub fn read_surface_basis(&self) -> Result<Vec<Vec<Vec<f32>>>> {
        self.read_channels(4, |k| (SURFACE_BASIS_LAYER as usize, k))
    }

    /// Reads the table back: `N_p` at `[p - 1][u_index][lambda_index]`.
    pub fn read(&self) -> Result<Vec<Vec<Vec<f32>>>> {
        self.read_channels(TABLE_MAX_POWER as usize, |p| (p / 4, p % 4))
    }

    /// `count` channels of the texture at `[n][u_index][lambda_index]`, channel `n` found at
    /// `(layer, component) = at(n)`.
    fn read_channels(
        &self,
        count: usize,
        at: impl Fn(usize) -> (usize, usize),
    ) -> Result<Vec<Vec<Vec<f32>>>> {
        let texels = self
            .image
            .download(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
        let (w, h) = (
            self.config.lambda_samples as usize,
            self.config.u_samples as usize,
        );
        Ok((0..count)
            .map(|n| {
                let (layer, channel) = at(n);
                (0..h)
                    .map(|i| {
                        (0..w)
                            .map(|k| texels[layer * w * h + i * w + k][channel])
                            .collect()
                    })
                    .collect()
            })
            .collect())
    }
}

impl Pass for AzimuthalTable {
    const NAME: &'static str = "azimuthal table";

    /// Records the fill, leaving the texture ready for sampling.
    fn record(&self, c: &Commands<'_>) {
        let cfg = &self.config;
        let params = TableParams {
            lambda_range: cfg.shader_range(),
            sizes: [cfg.lambda_samples, cfg.u_samples, TABLE_PANELS, 0],
        };
        self.image
            .transition(c.cmd, vk::ImageLayout::UNDEFINED, vk::ImageLayout::GENERAL);
        self.pipeline.dispatch_threads(
            c.cmd,
            [cfg.lambda_samples, cfg.u_samples, 1],
            bytemuck::bytes_of(&params),
        );
        self.image.transition(
            c.cmd,
            vk::ImageLayout::GENERAL,
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        );
    }
}
