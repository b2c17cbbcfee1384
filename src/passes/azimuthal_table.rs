//! Azimuthal table pass (`glsl/azimuthal_table.comp`): fills the normalised azimuthal
//! integrals `N_p(lambda_phi, u)`, p = 1..10, into a sampled RGBA32F texture array.
//!
//! Texel mapping (also in the shaders): lambda sample `k` of `W` is
//! `lambda_k = exp(ln lambda_min + k (ln lambda_max - ln lambda_min) / (W - 1))`, u sample
//! `i` of `H` is `u_i = pi i / (H - 1)`; a value `x` in [0, 1] along an axis is read at
//! texture coordinate `(x (W - 1) + 0.5) / W`, so the first and last samples sit exactly at
//! the range ends and linear filtering clamps beyond them.

use std::sync::Arc;

use ash::vk;

use super::{groups, spirv, workgroup_2d_constants, WORKGROUP_2D};
use crate::error::{Error, Result};
use crate::gpu::image::Addressing;
use crate::gpu::pipeline::Resource;
use crate::gpu::{Binding, ComputePipeline, Context, Image, Timestamps};
use crate::layouts::TableParams;

/// Table layers: N_1..N_4, N_5..N_8, N_9 N_10.
pub const TABLE_LAYERS: u32 = 3;
/// Highest power p in the table (the F_t^2 expansion needs c^10).
pub const TABLE_MAX_POWER: u32 = 10;
/// Simpson panels per piece of each texel's integral (f32 accuracy ~1e-6 at 256).
pub const TABLE_PANELS: u32 = 256;

/// Size and range of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableConfig {
    /// Samples of lambda_phi (texture width).
    pub lambda_samples: u32,
    /// Samples of u in [0, pi] (texture height).
    pub u_samples: u32,
    /// Smallest tabulated lambda_phi (below it N_p is within ~lambda of its lambda = 0 limit).
    pub lambda_min: f32,
    /// Largest tabulated lambda_phi (above it N_p is within ~1/lambda of |cos(u/2)|^p).
    pub lambda_max: f32,
}

impl Default for TableConfig {
    /// The paper's 128 x 64 table over lambda in [1e-4, 1e4].
    fn default() -> Self {
        TableConfig {
            lambda_samples: 128,
            u_samples: 64,
            lambda_min: 1e-4,
            lambda_max: 1e4,
        }
    }
}

impl TableConfig {
    /// Checks the sizes and range.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("table lambda samples", self.lambda_samples),
            ("table u samples", self.u_samples),
        ] {
            if !(2..=4096).contains(&v) {
                return Err(Error::param(name, v, "must lie in 2..=4096"));
            }
        }
        if !(self.lambda_min > 0.0
            && self.lambda_max > self.lambda_min
            && self.lambda_max.is_finite())
        {
            return Err(Error::param(
                "table lambda range",
                format!("[{}, {}]", self.lambda_min, self.lambda_max),
                "need 0 < lambda_min < lambda_max < inf",
            ));
        }
        Ok(())
    }

    /// `[ln lambda_min, ln lambda_max, width, height]` as the shaders take it.
    pub fn shader_range(&self) -> [f32; 4] {
        [
            self.lambda_min.ln(),
            self.lambda_max.ln(),
            self.lambda_samples as f32,
            self.u_samples as f32,
        ]
    }

    /// lambda of sample `k`.
    pub fn lambda_at(&self, k: u32) -> f64 {
        let (a, b) = ((self.lambda_min as f64).ln(), (self.lambda_max as f64).ln());
        (a + k as f64 * (b - a) / (self.lambda_samples - 1) as f64).exp()
    }

    /// u of sample `i`.
    pub fn u_at(&self, i: u32) -> f64 {
        std::f64::consts::PI * i as f64 / (self.u_samples - 1) as f64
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
            &[Binding::StorageImage],
            std::mem::size_of::<TableParams>() as u32,
            &[
                workgroup_2d_constants()[0],
                workgroup_2d_constants()[1],
                (2, powers.clamp(1, TABLE_MAX_POWER)),
            ],
        )?;
        pipeline.bind(&[Resource::Storage(&image)])?;
        Ok(AzimuthalTable {
            image,
            config,
            pipeline,
        })
    }

    /// Records the fill, leaving the texture ready for sampling.
    pub fn record(&self, cmd: vk::CommandBuffer, timestamps: &mut Timestamps) {
        let c = &self.config;
        let params = TableParams {
            lambda_range: c.shader_range(),
            sizes: [c.lambda_samples, c.u_samples, TABLE_PANELS, 0],
        };
        timestamps.begin(cmd, "azimuthal table");
        self.image
            .transition(cmd, vk::ImageLayout::UNDEFINED, vk::ImageLayout::GENERAL);
        self.pipeline.dispatch(
            cmd,
            [
                groups(c.lambda_samples, WORKGROUP_2D[0]),
                groups(c.u_samples, WORKGROUP_2D[1]),
                1,
            ],
            bytemuck::bytes_of(&params),
        );
        self.image.transition(
            cmd,
            vk::ImageLayout::GENERAL,
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        );
        timestamps.end(cmd);
    }

    /// Reads the table back: `N_p` at `[p - 1][u_index][lambda_index]`.
    pub fn read(&self) -> Result<Vec<Vec<Vec<f32>>>> {
        let texels = self
            .image
            .download(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
        let (w, h) = (
            self.config.lambda_samples as usize,
            self.config.u_samples as usize,
        );
        let mut out = vec![vec![vec![0.0f32; w]; h]; TABLE_MAX_POWER as usize];
        for (p, rows) in out.iter_mut().enumerate() {
            let (layer, channel) = (p / 4, p % 4);
            for (i, row) in rows.iter_mut().enumerate() {
                for (k, v) in row.iter_mut().enumerate() {
                    *v = texels[layer * w * h + i * w + k][channel];
                }
            }
        }
        Ok(out)
    }
}
