//! Constants of masking and of the SG path's visibility rule (docs/method.md §6.2–6.3), shared
//! by the passes and the f64 references.

/// Width of the blend between the product and the minimum of the two masking factors,
/// `u(x) = exp(-x^2 / (2 (20 deg)^2))` (Sadeghi et al. 2013, §4.3).
pub const MASKING_BLEND_DEG: f64 = 20.0;

/// Points of the visibility rule per lobe, by default ([`crate::config::ShadeConfig`]'s
/// `visibility_points`).
pub const VISIBILITY_POINTS: usize = 64;

/// The most points per lobe a shade pipeline takes (each invocation keeps `Q` at every
/// point).
pub const MAX_VISIBILITY_POINTS: usize = 256;

/// Radius of the rule's cap in lobe widths `1 / sqrt(lambda)` (at most `pi / 2`).
pub const CAP_WIDTHS: f64 = 3.0;
