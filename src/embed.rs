//! Cloth shading as a step of an application's own Vulkan frame: the application keeps its
//! instance, device, queue and G-buffer; sgcloth records the shading into the application's
//! command buffer and writes the radiance into the application's image.
//!
//! 1. A [`Context`] on the application's device: [`Context::from_external`] (it owns and
//!    destroys none of the application's objects; memory through the application's
//!    gpu-allocator or one of its own).
//! 2. [`ClothShading::new`]: what does not change between frames, built once — the
//!    azimuthal table, the lobes (fitted to the map, or given), the pipelines. This is the
//!    only work sgcloth submits itself (to the context's queue, waited for).
//! 3. [`ClothShading::target`]: descriptor sets for one set of the application's images
//!    ([`GBufferImages`] in, one radiance image out), made once per set of images.
//! 4. [`ClothShading::record`] each frame, into a command buffer the application records
//!    and submits.
//!
//! # Images, layouts and barriers
//!
//! Every image is 2D, `R32G32B32A32_SFLOAT`, of the shading's `width x height`, with
//! `STORAGE` usage, and in `GENERAL` layout while the recorded commands run. The G-buffer
//! images hold the fields of [`GpuGBufferTexel`] in world
//! space ([`GBufferImages`]); the output gets linear RGB radiance and the coverage in alpha
//! (0 with coverage 0 where no surface is).
//!
//! - **Before** [`ClothShading::record`], the application makes its writes to the G-buffer
//!   images available to compute-shader reads (`dstStageMask` `COMPUTE_SHADER`,
//!   `dstAccessMask` `SHADER_READ`) and finishes its own accesses to the output image
//!   before compute-shader writes (`dstAccessMask` `SHADER_WRITE`), both in `GENERAL`.
//! - **Inside**, sgcloth orders its own work: a compute-to-compute barrier first (its
//!   buffers are reused by every frame), then the G-buffer import, the shade dispatches
//!   and the export, with a barrier between each.
//! - **After**, the output image has been written by compute-shader writes
//!   (`srcStageMask` `COMPUTE_SHADER`, `srcAccessMask` `SHADER_WRITE`): the application
//!   barriers from there before it reads the image.
//!
//! One frame of a [`ClothShading`] may be in flight at a time (its buffers are shared by
//! every frame): the application waits for a frame's submission before it submits the
//! next, or makes one `ClothShading` per frame in flight. Everything sgcloth created is
//! destroyed when the [`ClothShading`], its targets and the context are dropped, which the
//! application does after the work that uses them has completed and before it destroys its
//! device.

use std::sync::Arc;

use ash::vk;

use crate::config::{FitConfig, LobeSource, ShadeConfig, TableConfig};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::frame::Commands;
use crate::gpu::{Context, DescriptorSets};
use crate::layouts::GpuGBufferTexel;
use crate::passes::gbuffer::GBufferInput;
pub use crate::passes::gbuffer_import::GBufferImages;
use crate::passes::gbuffer_import::GBufferImport;
use crate::passes::radiance_export::RadianceExport;
use crate::render::{FrameMode, Renderer, SceneSettings};
use crate::sg::Lobe;

/// What a [`ClothShading`] shades with.
#[derive(Clone, Debug)]
pub struct ShadingSettings {
    /// Image width, in pixels.
    pub width: u32,
    /// Image height, in pixels.
    pub height: u32,
    /// The cloth's fabric (every covered pixel).
    pub fabric: Fabric,
    /// The lobes: fitted to the map on the GPU ([`LobeSource::Fit`], the default), or
    /// given (a lobe file, a fit of an earlier run, lobes rotated with the map).
    pub lobes: LobeSource,
    /// The shade pass's settings.
    pub shade: ShadeConfig,
    /// The azimuthal table's settings.
    pub table: TableConfig,
}

impl ShadingSettings {
    /// `fabric` over `width x height` pixels, lobes fitted by default, default shading.
    pub fn new(width: u32, height: u32, fabric: impl Into<Fabric>) -> Self {
        ShadingSettings {
            width,
            height,
            fabric: fabric.into(),
            lobes: LobeSource::Fit(FitConfig::default()),
            shade: ShadeConfig::default(),
            table: TableConfig::default(),
        }
    }
}

/// The cloth shading of an application's G-buffer (see the module documentation).
pub struct ClothShading {
    ctx: Arc<Context>,
    renderer: Renderer,
    import: GBufferImport,
    export: RadianceExport,
}

/// The descriptor sets of one set of an application's images ([`ClothShading::target`]).
pub struct ShadingTarget {
    import: DescriptorSets,
    export: DescriptorSets,
}

impl ClothShading {
    /// Builds the shading of `settings` under `env` on `ctx`: the table, the lobes (the fit
    /// runs here when they are fitted) and the pipelines, in one submission to the
    /// context's queue, waited for.
    pub fn new(ctx: &Arc<Context>, env: &EnvMap, settings: &ShadingSettings) -> Result<Self> {
        let (w, h) = (settings.width, settings.height);
        crate::config::validate_image_size(w, h)?;
        // The renderer's G-buffer is the import's destination: it starts as background.
        let texels = vec![GpuGBufferTexel::default(); w as usize * h as usize];
        let scene = SceneSettings {
            table: settings.table,
            ..SceneSettings::single(
                w,
                h,
                GBufferInput::Texels(texels),
                settings.fabric.clone(),
                settings.lobes.clone(),
                settings.shade,
            )
        };
        let mut renderer = Renderer::new(ctx, env, &scene)?;
        renderer.frame(&settings.fabric, FrameMode::Full)?;
        Ok(ClothShading {
            ctx: ctx.clone(),
            renderer,
            import: GBufferImport::new(ctx, w, h)?,
            export: RadianceExport::new(ctx, w, h)?,
        })
    }

    /// The descriptor sets that read `gbuffer` and write `output` (an image of the format,
    /// size and usage of the module documentation), for [`ClothShading::record`]. The
    /// views must outlive the target's use.
    pub fn target(&self, gbuffer: &GBufferImages, output: vk::ImageView) -> Result<ShadingTarget> {
        let radiance = self.renderer.output_buffer().ok_or_else(|| {
            Error::param(
                "renderer",
                "not SG",
                "the embedded shading is the SG method",
            )
        })?;
        Ok(ShadingTarget {
            import: self.import.bind(gbuffer, self.renderer.gbuffer_buffer())?,
            export: self.export.bind(radiance, output)?,
        })
    }

    /// Records one frame of the shading of `target`'s G-buffer into `cmd` (a primary or
    /// secondary command buffer of the context's device, recording, outside a render
    /// pass), with the barriers of the module documentation.
    pub fn record(&self, cmd: vk::CommandBuffer, target: &ShadingTarget) -> Result<()> {
        let c = Commands {
            ctx: &self.ctx,
            cmd,
        };
        self.ctx.begin_label(cmd, "sgcloth");
        // The previous frame's shade and export read the buffers this frame's import and
        // shade write.
        c.barrier();
        self.import.record(&c, &target.import);
        c.barrier();
        self.renderer.record_shade(&c)?;
        c.barrier();
        self.export.record(&c, &target.export);
        self.ctx.end_label(cmd);
        Ok(())
    }

    /// Replaces given lobes ([`LobeSource::Given`]) by `lobes`, at most as many: the same
    /// fit rotated with the map ([`Lobe::rotated_about_y`]) for a turntable, never fitted
    /// again. Written on the host: no recorded frame of this shading may be pending.
    pub fn set_lobes(&mut self, lobes: &[Lobe]) -> Result<()> {
        self.renderer.set_lobes(lobes)
    }

    /// Turns the environment by `rotation_deg` about +Y for the next recorded frames
    /// ([`Renderer::set_environment_rotation`]): the lobes given at creation and the
    /// background turn with the map, never fitted again. Written on the host: no recorded
    /// frame of this shading may be pending.
    pub fn set_environment_rotation(&mut self, rotation_deg: f64) -> Result<()> {
        self.renderer.set_environment_rotation(rotation_deg)
    }

    /// The lobes the shading uses and, when fitted, the fit's relative error.
    pub fn lobes(&self) -> Result<(Vec<Lobe>, Option<f64>)> {
        self.renderer.lobes()
    }
}
