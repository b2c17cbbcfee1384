//! What a sequence changes between frames without building the renderer again: the
//! environment's rotation (the lobes turned, never fitted again, and the background with
//! them) and the camera (the G-buffer generated again, nothing else).

use std::sync::Arc;

use super::{Integrator, LobeSource, Renderer};
use crate::cache::CacheUse;
use crate::config::Camera;
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::gpu::Context;
use crate::sg::Lobe;

/// Lobes known before any frame: from the cache, fitted once, or given.
#[derive(Clone, Debug)]
pub struct ResolvedLobes {
    /// The lobes (with [`crate::config::FitConfig::sources`], the sources' lobes last).
    pub lobes: Vec<Lobe>,
    /// The fit's relative error (cached or fitted; none for given lobes).
    pub relative_error: Option<f64>,
    /// What the cache did.
    pub cache: CacheUse,
    /// The fit pass's GPU time, ms, when the lobes were fitted here.
    pub fit_ms: Option<f64>,
}

/// The lobes of `source` for `env`, before any frame: read from the cache, or fitted once
/// ([`super::fit`]) and stored in the cache for [`LobeSource::Cached`], or as given. A
/// renderer built with them as [`LobeSource::Given`] turns them with the map
/// ([`Renderer::set_environment_rotation`]): the fit error is the same in every frame.
pub fn resolve_lobes(
    ctx: &Arc<Context>,
    env: &EnvMap,
    source: &LobeSource,
) -> Result<ResolvedLobes> {
    let (resolved, cache) = crate::cache::resolve(env, source);
    match resolved {
        LobeSource::Given(lobes) => Ok(ResolvedLobes {
            lobes,
            relative_error: match cache {
                CacheUse::Hit { relative_error, .. } => Some(relative_error),
                _ => None,
            },
            cache,
            fit_ms: None,
        }),
        LobeSource::Fit(config) | LobeSource::Cached { fit: config, .. } => {
            let (result, ms) = super::fit(ctx, env, config)?;
            if let (CacheUse::Miss { key }, LobeSource::Cached { dir, .. }) = (cache, source) {
                crate::cache::store_under(dir, key, &result.lobes, result.relative_error);
            }
            Ok(ResolvedLobes {
                lobes: result.lobes,
                relative_error: Some(result.relative_error),
                cache,
                fit_ms: Some(ms),
            })
        }
    }
}

impl Renderer {
    /// Turns the environment about +Y by `rotation_deg` from the map the renderer was built
    /// with (a feature at azimuth `phi` moves to `phi - rotation`, as
    /// [`crate::scene::EnvironmentSpec::rotation_deg`]): the lobes it was given (or fitted
    /// with the sources taken out) are turned ([`Lobe::rotated_about_y`]) and the background
    /// is read turned, so the next frame, [`super::FrameMode::ShadeOnly`] included, shows
    /// the rotated map without a fit. Rotations are absolute, not accumulated. SG method
    /// only, and not for lobes the frame fits: resolve them first ([`resolve_lobes`]).
    pub fn set_environment_rotation(&mut self, rotation_deg: f64) -> Result<()> {
        if !rotation_deg.is_finite() {
            return Err(Error::param(
                "environment rotation",
                rotation_deg,
                "must be finite (degrees)",
            ));
        }
        let Integrator::Sg(sg) = &mut self.integrator else {
            return Err(Error::param(
                "method",
                format!("{:?}", self.method),
                "only the SG method turns the map between frames (rotate the map itself: \
                 scene environment.rotation)",
            ));
        };
        self.lobes.write_rotated(rotation_deg)?;
        sg.background_turns = (rotation_deg / 360.0).rem_euclid(1.0) as f32;
        self.rotation_deg = rotation_deg;
        Ok(())
    }

    /// The environment's rotation, degrees (0 unless set).
    pub fn environment_rotation(&self) -> f64 {
        self.rotation_deg
    }

    /// The pixels each object covers in the G-buffer last generated (coverage > 0; with
    /// several objects, the composite's nearest object), so that a caller can say which
    /// object its camera does not see.
    pub fn object_coverage(&self) -> Result<Vec<usize>> {
        let n = self.geometry.gbuffers.len();
        let mut counts = vec![0; n];
        for t in self.geometry.texels()? {
            if t.normal_coverage[3] > 0.0 {
                let i = if n > 1 { t.tangent[3] as usize } else { 0 };
                if let Some(c) = counts.get_mut(i) {
                    *c += 1;
                }
            }
        }
        Ok(counts)
    }

    /// Moves every object's camera to `camera` (shapes and meshes; a mesh is binned again):
    /// the next frame generates the G-buffer again, [`super::FrameMode::ShadeOnly`] included,
    /// and keeps the table, the lobes and the pipelines. An error, with nothing changed,
    /// when an object is a G-buffer given as texels, or for an invalid camera.
    pub fn set_camera(&mut self, camera: &Camera) -> Result<()> {
        camera.validate()?;
        if let Some(i) = self.geometry.gbuffers.iter().position(|g| !g.is_shape()) {
            return Err(Error::param(
                "camera",
                format!("{camera:?}"),
                format!("object {i} is a G-buffer given as texels, which no camera sees"),
            ));
        }
        // Every G-buffer's move is made before any is applied: all move, or none.
        let moves = self
            .geometry
            .gbuffers
            .iter()
            .map(|g| g.prepare_camera(&self.ctx, camera))
            .collect::<Result<Vec<_>>>()?;
        for (g, m) in self.geometry.gbuffers.iter_mut().zip(moves) {
            g.apply_camera(m);
        }
        self.geometry_stale = true;
        Ok(())
    }
}
