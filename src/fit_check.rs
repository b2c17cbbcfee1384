//! A fit judged by the cloth it renders (docs/method.md §5): a test sphere shaded by the SG
//! method with the fitted lobes, against the brute-force reference of the same map (every
//! texel, equation (1) exactly). The reference is computed once per map, fabric and size and
//! serves any number of lobe sets.

use std::sync::Arc;

use crate::accuracy::{compare, ErrorStats};
use crate::config::{Camera, ShadeConfig, Shape};
use crate::envmap::EnvMap;
use crate::error::Result;
use crate::fabric::Scattering;
use crate::gpu::Context;
use crate::passes::gbuffer::GBufferInput;
use crate::passes::reference::ReferenceSource;
use crate::render::{render, LobeSource, Method, SceneSettings};
use crate::sg::Lobe;

/// Default side of the test sphere's image: about 800 covered pixels, whose reference over
/// a 1024 x 512 map takes seconds on lavapipe.
pub const DEFAULT_SIZE: u32 = 32;

/// The reference image of the test sphere under one map, in one fabric.
pub struct SphereReference {
    settings: SceneSettings,
    rgba: Vec<[f32; 4]>,
    /// GPU time of the reference pass, milliseconds.
    pub reference_ms: f64,
}

impl SphereReference {
    /// Renders the reference of a `size` x `size` sphere (default camera) under `env`.
    pub fn new(ctx: &Arc<Context>, env: &EnvMap, fabric: &Scattering, size: u32) -> Result<Self> {
        let settings = SceneSettings::single(
            size,
            size,
            GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
            *fabric,
            LobeSource::Given(Vec::new()),
            ShadeConfig::default(),
        );
        let out = render(
            ctx,
            env,
            &settings
                .clone()
                .with_method(Method::Reference(ReferenceSource::Map)),
        )?;
        let reference_ms = out
            .pass_ms
            .iter()
            .filter(|p| p.0 == "reference")
            .map(|p| p.1)
            .sum();
        Ok(SphereReference {
            settings,
            rgba: out.rgba,
            reference_ms,
        })
    }

    /// Error of the sphere shaded by the SG method (default shade and table settings) with
    /// `lobes` against the reference.
    pub fn error(&self, ctx: &Arc<Context>, env: &EnvMap, lobes: &[Lobe]) -> Result<ErrorStats> {
        let settings = self
            .settings
            .clone()
            .with_lobes(LobeSource::Given(lobes.to_vec()));
        let out = render(ctx, env, &settings)?;
        Ok(compare(&out.rgba, &self.rgba))
    }

    /// Covered pixels of the test sphere.
    pub fn covered_pixels(&self) -> usize {
        self.rgba.iter().filter(|p| p[3] > 0.0).count()
    }
}

/// The check of one preset.
#[derive(Clone, Debug)]
pub struct PresetCheck {
    /// Preset name.
    pub preset: &'static str,
    /// Error of the SG render against the reference.
    pub error: ErrorStats,
    /// Covered pixels of the test sphere.
    pub covered_pixels: usize,
    /// GPU time of the reference pass, milliseconds.
    pub reference_ms: f64,
}

/// The test sphere (`size` x `size`) with `lobes` against the reference over `env`, in
/// each of the paper's presets ([`crate::fabric::PAPER_PRESETS`]).
pub fn check_presets(
    ctx: &Arc<Context>,
    env: &EnvMap,
    lobes: &[Lobe],
    size: u32,
) -> Result<Vec<PresetCheck>> {
    crate::fabric::PAPER_PRESETS
        .iter()
        .map(|&preset| {
            let reference = SphereReference::new(ctx, env, &Scattering::preset(preset)?, size)?;
            Ok(PresetCheck {
                preset,
                error: reference.error(ctx, env, lobes)?,
                covered_pixels: reference.covered_pixels(),
                reference_ms: reference.reference_ms,
            })
        })
        .collect()
}
