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

/// Entries per thread of the SG path's table of `Q` over a direction's angle about the
/// thread ([`crate::reference::sg_full::QTable`]).
pub const Q_TABLE_SIZE: usize = 64;

/// Radius of the rule's cap in lobe widths `1 / sqrt(lambda)` (at most `pi`: a broad lobe's
/// whole sphere).
pub const CAP_WIDTHS: f64 = 3.0;

/// The visibility rule's `theta_h^2` of a direction and the view in a tilted frame, from
/// `cos(theta_i + theta_o) = cos theta_i cos theta_o - sin theta_i sin theta_o`: with
/// `y^2 = sin^2 theta_h = (1 - cos(theta_i + theta_o)) / 2`, the first four terms of
/// `asin(y)^2 = y^2 + y^4 / 3 + 8 y^6 / 45 + 4 y^8 / 35 + ...`. Below `theta_h^2` by at most
/// 1e-4 of it up to 25°, 0.7% at 45° and 34% at 90°, where every band but the broadest has
/// long vanished; increasing in `|theta_h|`; no arctangent (docs/method.md §6.3).
pub fn half_angle_square(cos_sum: f64) -> f64 {
    let y2 = (0.5 * (1.0 - cos_sum)).clamp(0.0, 1.0);
    y2 * (1.0 + y2 * (1.0 / 3.0 + y2 * (8.0 / 45.0 + y2 * (4.0 / 35.0))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_angle_square_follows_theta_h_squared() {
        let mut last = -1.0;
        for k in 0..=900 {
            let theta_h = (k as f64 / 10.0).to_radians();
            // theta_i + theta_o = 2 theta_h.
            let approx = half_angle_square((2.0 * theta_h).cos());
            assert!(approx > last, "not increasing at {theta_h}");
            last = approx;
            let exact = theta_h * theta_h;
            let bound = match theta_h.to_degrees() {
                d if d <= 25.0 => 1e-4,
                d if d <= 45.0 => 7e-3,
                _ => 0.35,
            };
            assert!(
                approx <= exact * (1.0 + 1e-9) && exact - approx <= bound * exact,
                "{}: {approx} vs {exact}",
                theta_h.to_degrees()
            );
        }
    }
}
