//! What a render is asked for ([`SceneSettings`]: the objects, the lobes, the table and
//! the integration [`Method`], the renderer's mode) and what it returns ([`RenderOutput`]).

use crate::cache::CacheUse;
pub use crate::config::LobeSource;
use crate::config::{ShadeConfig, TableConfig};
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::passes::gbuffer::GBufferInput;
use crate::passes::monte_carlo::Sampling;
use crate::passes::reference::ReferenceSource;
use crate::sg::Lobe;
use crate::texture::SurfaceTextures;
use std::sync::Arc;

/// How equation (1) is integrated: the renderer's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// The SG closed form.
    #[default]
    Sg,
    /// The brute-force reference over the map's texels or over the SG sum at the same
    /// texels (which separates the fit's error from the closed form's). One object only;
    /// the shade and table settings are not used, nor the lobes for [`ReferenceSource::Map`].
    Reference(ReferenceSource),
    /// The Monte Carlo baseline: `samples` directions per pixel drawn by `sampling` (random
    /// stream `seed`). One object only; the lobes, shade and table settings are not used.
    MonteCarlo {
        /// What the directions sample.
        sampling: Sampling,
        /// Directions per pixel.
        samples: u32,
        /// Seed of the random streams.
        seed: u32,
    },
}

impl Method {
    /// Whether this method reads the lobes.
    pub(crate) fn uses_lobes(self) -> bool {
        matches!(self, Method::Sg | Method::Reference(ReferenceSource::Lobes))
    }
}

/// One object of a scene: its geometry, its fabric and how it is shaded.
#[derive(Clone, Debug)]
pub struct ObjectSettings {
    /// Its G-buffer (`width` x `height`; shapes and meshes seen by the scene's one camera).
    pub gbuffer: GBufferInput,
    /// Its fabric.
    pub fabric: Fabric,
    /// Its shade settings: its effects, and the intervals and lambda_phi mode of its
    /// pipeline.
    pub shade: ShadeConfig,
    /// Its textures over the UVs of a shape or mesh (none: the fabric as it is).
    pub textures: Option<Arc<SurfaceTextures>>,
}

/// Everything a render of a scene of one or more objects needs besides the map. The
/// objects share the image, the lobes and one azimuthal table.
///
/// Each object gets its own G-buffer; with several objects they are depth-composited on the
/// GPU ([`crate::passes::composite`]: the nearest surface wins, a texel without depth lies
/// behind, ties go to the object listed first), then each material (objects with the same
/// fabric and effective shade settings) is shaded by one dispatch of the pipeline
/// specialised to its effects, writing only its objects' pixels. The table holds the
/// powers the objects' effects need together. Pixels no object covers show the map along
/// the camera ray when any object is a shape or a mesh, else 0.
#[derive(Clone, Debug)]
pub struct SceneSettings {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The objects, at least one.
    pub objects: Vec<ObjectSettings>,
    /// The lobes.
    pub lobes: LobeSource,
    /// Table settings.
    pub table: TableConfig,
    /// The integration method.
    pub method: Method,
}

impl SceneSettings {
    /// A scene of one object, rendered by the SG method with the default table; `fabric` a
    /// [`Fabric`] or the [`crate::fabric::Scattering`] of a one-thread one.
    pub fn single(
        width: u32,
        height: u32,
        gbuffer: GBufferInput,
        fabric: impl Into<Fabric>,
        lobes: LobeSource,
        shade: ShadeConfig,
    ) -> Self {
        SceneSettings {
            width,
            height,
            objects: vec![ObjectSettings {
                gbuffer,
                fabric: fabric.into(),
                shade,
                textures: None,
            }],
            lobes,
            table: TableConfig::default(),
            method: Method::Sg,
        }
    }

    /// These settings rendered by `method`.
    pub fn with_method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }

    /// These settings with `lobes`.
    pub fn with_lobes(mut self, lobes: LobeSource) -> Self {
        self.lobes = lobes;
        self
    }

    /// These settings with every object in `fabric`.
    pub fn with_fabric(mut self, fabric: impl Into<Fabric>) -> Self {
        let fabric = fabric.into();
        for o in &mut self.objects {
            o.fabric = fabric.clone();
        }
        self
    }

    /// These settings with every object shaded with `shade`.
    pub fn with_shade(mut self, shade: ShadeConfig) -> Self {
        for o in &mut self.objects {
            o.shade = shade;
        }
        self
    }

    /// The one object of a scene of one object (what the reference methods render).
    pub fn single_object(&self) -> Result<&ObjectSettings> {
        match self.objects.as_slice() {
            [o] => Ok(o),
            _ => Err(Error::param(
                "objects",
                self.objects.len(),
                "the reference and Monte Carlo methods render exactly one object",
            )),
        }
    }

    /// The fabric of every object.
    pub fn fabrics(&self) -> Vec<Fabric> {
        self.objects.iter().map(|o| o.fabric.clone()).collect()
    }
}

/// What a render produced.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Linear RGB radiance and coverage, row-major, row 0 at the top.
    pub rgba: Vec<[f32; 4]>,
    /// The lobes used (none for the methods that do not read them).
    pub lobes: Vec<Lobe>,
    /// Relative error of the fit, when fitted.
    pub fit_error: Option<f64>,
    /// GPU time of each pass, milliseconds (timestamp queries).
    pub pass_ms: Vec<(String, f64)>,
    /// Host wall time from submit to completion, seconds.
    pub wall_s: f64,
    /// What the lobe cache did ([`LobeSource::Cached`]).
    pub cache: CacheUse,
    /// The pixels each object covers ([`super::Renderer::object_coverage`]).
    pub object_pixels: Vec<usize>,
}

/// Which passes a frame runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameMode {
    /// Every pass, the table and the fit included (what a first frame needs, and what a
    /// benchmark times).
    Full,
    /// Only what changes with the fabric: the shade pass (the paper's interactive editing),
    /// or the reference or Monte Carlo integration. The table, the lobes and the G-buffer of
    /// the previous frame are reused.
    ShadeOnly,
}
