//! f64 twin of the shade pass's full-model path (docs/method.md §6.3): the SG method applied
//! to every tangent sample of every thread, with the visibility `W = M P / Q` of masking and
//! reweighting averaged over each lobe by a five-point rule.
//!
//! Without masking or reweighting the full model is a weighted sum of the paper's model over
//! the tangent samples, `L_o = sum_s w_s Integral L f_s(t'_s) cos(theta_i) dw`, and each
//! sample's integral is the closed form of [`super::sg_closed`] in the sample's tilted frame:
//! no approximation beyond the paper's. With them, `W` multiplies the integrand; it is not in
//! closed form, so per lobe `j` and sample `s` it is replaced by its average over the lobe,
//!
//! ```text
//! W_sj = sum_k c_k W_s(x_jk),   W_s(x) = [x . n > 0] M_s(x, w_o) P_s(x, w_o) / Q(x, w_o)
//! ```
//!
//! at the lobe's axis (`c_0 = 1/3`) and four points at the angle `sqrt(3 / lambda)` from it
//! (capped at [`MAX_RING_ANGLE`]; `c_k = 1/6`), toward and across the surface normal: the
//! rule that integrates the lobe's second and fourth angular moments exactly in the
//! small-angle limit. `Q` is shared by the samples at each point.

use super::full::FullFrames;
use super::model::{dot, normalize, Terms};
use super::sg_closed::{shade, Azimuthal, LambdaPhi};
use crate::sg::Lobe;

/// Largest angle of the four outer points from the lobe's axis, radians (60 degrees): wider
/// lobes are represented by a ring that still lies on the lobe's side of the sphere.
pub const MAX_RING_ANGLE: f64 = std::f64::consts::FRAC_PI_3;

/// Weight of the axis point; each of the four outer points has `(1 - AXIS_WEIGHT) / 4`.
pub const AXIS_WEIGHT: f64 = 1.0 / 3.0;

/// The five points and weights of the visibility rule for a lobe of unit `axis` and
/// `sharpness`, the outer points toward (and away from) `normal` and across it.
pub fn visibility_points(axis: [f64; 3], sharpness: f64, normal: [f64; 3]) -> [([f64; 3], f64); 5] {
    let r = (3.0 / sharpness.max(1e-30)).sqrt().min(MAX_RING_ANGLE);
    // e1: the normal's part orthogonal to the axis; any orthogonal vector when parallel.
    let along = dot(normal, axis);
    let e1 = normalize(std::array::from_fn(|k| normal[k] - along * axis[k])).unwrap_or_else(|| {
        let helper = if axis[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let h = dot(helper, axis);
        normalize(std::array::from_fn(|k| helper[k] - h * axis[k])).unwrap_or([0.0, 0.0, 1.0])
    });
    let e2 = [
        axis[1] * e1[2] - axis[2] * e1[1],
        axis[2] * e1[0] - axis[0] * e1[2],
        axis[0] * e1[1] - axis[1] * e1[0],
    ];
    let (s, c) = r.sin_cos();
    let ring = (1.0 - AXIS_WEIGHT) / 4.0;
    let at = |e: [f64; 3], sign: f64| -> ([f64; 3], f64) {
        (std::array::from_fn(|k| c * axis[k] + sign * s * e[k]), ring)
    };
    [
        (axis, AXIS_WEIGHT),
        at(e1, 1.0),
        at(e1, -1.0),
        at(e2, 1.0),
        at(e2, -1.0),
    ]
}

/// The visibility `W_sj` of every tangent sample for one lobe (see the module's derivation);
/// all 1 when the fabric has neither masking nor reweighting.
pub fn lobe_visibility(frames: &FullFrames, lobe: &Lobe, wo: [f64; 3]) -> Vec<f64> {
    let mut vis = vec![0.0; frames.samples.len()];
    if !frames.has_visibility() {
        vis.fill(1.0);
        return vis;
    }
    for (x, c) in visibility_points(lobe.axis, lobe.sharpness, frames.normal) {
        if !frames.lit(x, wo) {
            continue;
        }
        let q = frames.q(x, wo);
        if q <= 0.0 {
            continue;
        }
        for (v, s) in vis.iter_mut().zip(&frames.samples) {
            let (m, p) = frames.factors(s, x, wo);
            *v += c * m * p / q;
        }
    }
    vis
}

/// SG-integrated radiance toward `wo` of `lobes` on a full-model fabric at a point with
/// tangent samples `frames`: `sum_s w_s sum_j W_sj L_sj`, `L_sj` the closed form of lobe `j`
/// in sample `s`'s tilted frame ([`shade`]). Zero for a view below the surface with masking.
pub fn shade_full(
    lobes: &[Lobe],
    frames: &FullFrames,
    wo: [f64; 3],
    intervals: u32,
    mode: LambdaPhi,
    az: &dyn Azimuthal,
) -> Terms {
    let mut out = Terms::default();
    let Some(wo) = normalize(wo) else {
        return out;
    };
    if frames.has_visibility() && !frames.lit(frames.normal, wo) {
        return out;
    }
    for lobe in lobes {
        let vis = lobe_visibility(frames, lobe, wo);
        for (s, v) in frames.samples.iter().zip(vis) {
            let k = s.weight * v;
            if k == 0.0 {
                continue;
            }
            let scattering = frames.scattering(s.thread);
            let terms = shade(
                std::slice::from_ref(lobe),
                scattering,
                &s.frame,
                wo,
                intervals,
                mode,
                az,
            );
            for (sum, part) in out.0.iter_mut().zip(terms.0) {
                for c in 0..3 {
                    sum[c] += k * part[c];
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabric::{Fabric, Scattering};
    use crate::reference::model::FibreFrame;
    use crate::reference::sg_closed::ExactAzimuthal;

    fn lobes() -> Vec<Lobe> {
        vec![
            Lobe {
                axis: normalize([0.3, 0.4, 0.8]).unwrap(),
                sharpness: 40.0,
                amplitude: [2.0, 1.5, 1.0],
            },
            Lobe {
                axis: normalize([-0.5, 0.2, 0.3]).unwrap(),
                sharpness: 3.0,
                amplitude: [0.3, 0.4, 0.5],
            },
        ]
    }

    #[test]
    fn the_paper_fabric_is_the_paper_method() {
        let s = Scattering::satin_charmeuse();
        let (t, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        let frames = FullFrames::new(&Fabric::from(s), t, n).unwrap();
        let frame = FibreFrame::new(t, n).unwrap();
        let wo = normalize([0.1, -0.4, 0.7]).unwrap();
        let az = ExactAzimuthal;
        let full = shade_full(&lobes(), &frames, wo, 4, LambdaPhi::PerNode, &az);
        let paper = shade(&lobes(), &s, &frame, wo, 4, LambdaPhi::PerNode, &az);
        for (a, b) in full.0.iter().flatten().zip(paper.0.iter().flatten()) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
    }

    #[test]
    fn visibility_points_are_unit_and_weighted_to_one() {
        for (axis, lambda) in [
            ([0.0, 0.0, 1.0], 100.0),
            ([0.6, 0.0, 0.8], 0.1),
            ([1.0, 0.0, 0.0], 5.0),
        ] {
            let pts = visibility_points(axis, lambda, [0.0, 0.0, 1.0]);
            let total: f64 = pts.iter().map(|p| p.1).sum();
            assert!((total - 1.0).abs() < 1e-15);
            for (x, _) in pts {
                assert!((dot(x, x) - 1.0).abs() < 1e-12);
            }
            let r = (3.0 / lambda).sqrt().min(MAX_RING_ANGLE);
            assert!((dot(pts[1].0, axis) - r.cos()).abs() < 1e-12);
        }
    }

    #[test]
    fn visibility_lies_in_zero_one_and_vanishes_below() {
        let fabric = Fabric::preset("sadeghi-silk-crepe").unwrap();
        let frames = FullFrames::new(&fabric, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        let wo = normalize([0.2, 0.1, 0.9]).unwrap();
        for lobe in lobes() {
            let vis = lobe_visibility(&frames, &lobe, wo);
            // sum_s w_s W_s = sum_k c_k [sum_s w_s M_s P_s / Q] <= 1 (M <= 1, Q >= sum w P).
            let total: f64 = vis
                .iter()
                .zip(&frames.samples)
                .map(|(v, s)| v * s.weight)
                .sum();
            assert!((0.0..=1.0 + 1e-12).contains(&total), "{total}");
        }
        let below = Lobe {
            axis: [0.0, 0.0, -1.0],
            sharpness: 1000.0,
            amplitude: [1.0; 3],
        };
        assert!(lobe_visibility(&frames, &below, wo)
            .iter()
            .all(|v| *v == 0.0));
    }
}
