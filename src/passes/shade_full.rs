//! Shade pass of the full Sadeghi model (`glsl/shade_full.comp`, docs/method.md §6.3): each
//! material's threads and tangent samples from the fabric buffers, the SG closed form in each
//! sample's tilted frame, weighted by the visibility rule of masking and reweighting. It
//! shares [`super::shade`]'s bindings, push constants and constants ([`ShadeSpec`]); its own
//! constants are [`ShadeFullSpec`]. Its pipelines come from [`super::shade::ShadeProgram`],
//! which picks this program for a [`ShadeModel`] with `full` set.

use super::shade::ShadeModel;
#[cfg(doc)]
use super::shade::ShadeSpec;
use crate::gpu::pipeline::Specialization;
use crate::reference::{full, sg_full};

crate::spec_constants! {
    /// Specialization constants of `glsl/shade_full.comp` beside [`ShadeSpec`].
    pub enum ShadeFullSpec {
        /// `VISIBILITY` ([`ShadeModel::visibility`]).
        Visibility = 13,
        /// `MASKING_BLEND`: [`full::MASKING_BLEND_DEG`] in radians.
        MaskingBlend = 14,
        /// `VISIBILITY_POINTS`: [`sg_full::VISIBILITY_POINTS`].
        VisibilityPoints = 15,
        /// `CAP_WIDTHS`: [`sg_full::CAP_WIDTHS`].
        CapWidths = 16,
    }
}

/// `shared` (the [`ShadeSpec`] values) with the full model's constants for `model`.
pub fn specialise(shared: Specialization, model: ShadeModel) -> Specialization {
    shared
        .set(ShadeFullSpec::Visibility, model.visibility)
        .set(
            ShadeFullSpec::MaskingBlend,
            full::MASKING_BLEND_DEG.to_radians() as f32,
        )
        .set(
            ShadeFullSpec::VisibilityPoints,
            sg_full::VISIBILITY_POINTS as u32,
        )
        .set(ShadeFullSpec::CapWidths, sg_full::CAP_WIDTHS as f32)
}
