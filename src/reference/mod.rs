//! f64 CPU references of the model and of the SG integrals: the ground truth the GPU passes
//! are tested against. The data they share with the passes (parts, Fresnel, quadrature rules)
//! is in [`crate::model`].
//!
//! - [`model`]: the microcylinder scattering function (docs/method.md §1–2);
//! - [`full`]: the full Sadeghi model, threads, tangent curves, masking, reweighting (§6);
//! - [`spot`]: the spot lights of a map's sources (§5.1);
//! - [`azimuthal`]: the azimuthal integrals `T_p`, `N_p` and `e^{-x} I0(x)` (§3);
//! - [`integrate`]: equation (1) by brute force over a map, against SG lobes, and under
//!   constant light;
//! - [`prefilter`]: the SG fit's prefiltered map and blurred lobes (§5);
//! - [`sg_closed`]: the f64 twin of the shade pass (the SG method itself);
//! - [`sg_full`]: its full-model path (tangent samples, the visibility rule, §6).

pub mod azimuthal;
pub mod full;
pub mod integrate;
pub mod model;
pub mod prefilter;
pub mod sampling;
pub mod sg_closed;
pub mod sg_full;
pub mod spot;
