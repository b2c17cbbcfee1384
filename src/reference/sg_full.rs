//! f64 twin of the shade pass's full-model path (docs/method.md §6.3): the SG method applied
//! to every tangent sample of every thread, with the visibility `W = M P / Q` of masking and
//! reweighting averaged over each lobe by a rule of points on a cap around its axis.
//!
//! Without masking or reweighting the full model is a weighted sum of the paper's model over
//! the tangent samples, `L_o = sum_s w_s Integral L f_s(t'_s) cos(theta_i) dw`, and each
//! sample's integral is the closed form of [`super::sg_closed`] in the sample's tilted frame:
//! no approximation beyond the paper's. With them, `W` multiplies the integrand; it is not in
//! closed form, so per lobe `j`, sample `s` and part `p` it is replaced by its average over
//! the lobe weighted by the rest of the part's own integrand,
//!
//! ```text
//! W_sjp = sum_k G_j(x_k) h_sp(x_k) W_s(x_k) / sum_k G_j(x_k) h_sp(x_k)
//! W_s(x) = [x . n > 0] M_s(x, w_o) P_s(x, w_o) / Q(x, w_o)
//! h_sp(x) = g_p(theta_h,s(x)) shape_sp(x)
//! ```
//!
//! over `N` points `x_k` ([`VISIBILITY_POINTS`] by default) spread uniformly in solid angle (a golden-angle
//! spiral) over the cap of angular radius `min(3 / sqrt(lambda), pi)` around the lobe's
//! axis; `g_p` is `exp(-theta_h^2 / (2 gamma^2))` with the part's width (surface `gamma_s`,
//! volume `gamma_v`; the isotropic part has none), `theta_h` in the sample's tilted frame,
//! its square by [`half_angle_square`]; `shape_sp` the part's other factors
//! (`part_shapes`), so that `W_sjp L_sjp` tends to the masked integral of the lobe as the
//! points grow dense.
//! The points and `Q` at them are shared by the samples; the weights are formed relative to
//! their largest, so that a narrow Gaussian does not underflow. Measured against the exact
//! masked integral: docs/method.md §6.3.

use super::full::FullFrames;
use super::model::{dot, normalize};
use super::sg_closed::{shade, Azimuthal, LambdaPhi};
use crate::model::quadrature::Quadrature;
use crate::model::terms::{PerTerm, Term, Terms};
use crate::sg::Lobe;

use super::model::FibreFrame;
#[cfg(any(test, doc))]
use crate::model::visibility::VISIBILITY_POINTS;
use crate::model::visibility::{half_angle_square, CAP_WIDTHS};

/// The rule's `n` points for a lobe of unit `axis` and `sharpness`: `(x_k, ln G(x_k))`, the
/// golden-angle spiral uniform in solid angle over the cap (`x_k` at `z_k = 1 - (1 - cos R)
/// (k + 1/2) / N` along the axis, azimuth `k` times the golden angle from `e1`, a fixed
/// perpendicular of the axis).
pub fn cap_points(axis: [f64; 3], sharpness: f64, n: usize) -> Vec<([f64; 3], f64)> {
    let lambda = sharpness.max(0.0);
    let r = (CAP_WIDTHS / lambda.max(1e-30).sqrt()).min(std::f64::consts::PI);
    let (e1, e2) = super::model::perpendicular_frame(axis);
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (1.0 - r.cos()) * (k as f64 + 0.5) / n as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * k as f64).sin_cos();
            let x = std::array::from_fn(|i| z * axis[i] + rho * (c * e1[i] + s * e2[i]));
            (x, lambda * (z - 1.0))
        })
        .collect()
}

/// `(sin theta, cos theta)` of a unit direction in a fibre frame: `w . t'` and the length of
/// its part normal to `t'`.
fn sin_cos_theta(w: [f64; 3], f: &FibreFrame) -> (f64, f64) {
    (dot(w, f.t), dot(w, f.n).hypot(dot(w, f.b)))
}

/// The factors of each part's integrand `f_p cos(theta_i)` besides its longitudinal
/// Gaussian, for light `x` and view `wo` in the fibre frame `f` (docs/method.md §2), the
/// rule's weights beside the lobe's and the Gaussian's: the surface's
/// `F_r c cos(theta_i) / cos^2(theta_d)`, the volume parts'
/// `F_t^2 cos(theta_i) / ((cos theta_i + cos theta_o) cos^2(theta_d))`, with
/// `c = cos(phi_d / 2)`, `cos^2(theta_d) = (1 + cos(theta_i - theta_o)) / 2` and Schlick's
/// `F_r` of `eta` at `x = cos(theta_d) c` (`F_t = 1 - F_r`; the weights need the shape, not the
/// closed form's polynomial). One denominator `max(cos^2(theta_d) (cos theta_i + cos theta_o),
/// 1e-30)` for both, as the shader takes it.
fn part_shapes(
    x: [f64; 3],
    wo: [f64; 3],
    f: &FibreFrame,
    (sin_i, cos_i): (f64, f64),
    (sin_o, cos_o): (f64, f64),
    eta: f64,
) -> PerTerm<f64> {
    let cos2_d = 0.5 * (1.0 + cos_i * cos_o + sin_i * sin_o);
    // cos(phi_d) from the azimuths' unit vectors in the (n', b') plane (angle 0 for none).
    let unit = |a: f64, b: f64| {
        let r = a.hypot(b);
        if r > 0.0 {
            (a / r, b / r)
        } else {
            (1.0, 0.0)
        }
    };
    let (xn, xb) = unit(dot(x, f.n), dot(x, f.b));
    let (on, ob) = unit(dot(wo, f.n), dot(wo, f.b));
    let c = (0.5 * (1.0 + xn * on + xb * ob)).max(0.0).sqrt();
    let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    let fr = f0 + (1.0 - f0) * (1.0 - cos2_d.max(0.0).sqrt() * c).powi(5);
    let sum = cos_i + cos_o;
    let inverse = 1.0 / (cos2_d * sum).max(1e-30);
    PerTerm::from_fn(|term| match term {
        Term::Surface => fr * c * cos_i * sum * inverse,
        Term::VolumeGaussian | Term::VolumeIsotropic => (1.0 - fr).powi(2) * cos_i * inverse,
    })
}

/// A self-normalised weighted mean accumulated in log weights (no underflow).
#[derive(Clone, Copy, Debug)]
struct LogMean {
    max: f64,
    num: f64,
    den: f64,
}

impl LogMean {
    const EMPTY: LogMean = LogMean {
        max: f64::NEG_INFINITY,
        num: 0.0,
        den: 0.0,
    };

    fn add(&mut self, ln_w: f64, value: f64) {
        if ln_w > self.max {
            let k = (self.max - ln_w).exp();
            self.num *= k;
            self.den *= k;
            self.max = ln_w;
        }
        let w = (ln_w - self.max).exp();
        self.num += w * value;
        self.den += w;
    }

    fn mean(&self) -> f64 {
        if self.den > 0.0 {
            self.num / self.den
        } else {
            0.0
        }
    }
}

/// The visibility `W_sjp` of every tangent sample and part for one lobe by the rule of
/// `points` points (see the module's derivation); all 1 when the fabric has neither masking
/// nor reweighting.
pub fn lobe_visibility(
    frames: &FullFrames,
    lobe: &Lobe,
    wo: [f64; 3],
    points: usize,
) -> Vec<PerTerm<f64>> {
    if !frames.has_visibility() {
        return vec![PerTerm::from_fn(|_| 1.0); frames.samples.len()];
    }
    let points: Vec<([f64; 3], f64, f64)> = cap_points(lobe.axis, lobe.sharpness, points)
        .into_iter()
        .map(|(x, ln_g)| {
            let q = if frames.lit(x, wo) {
                frames.q(x, wo)
            } else {
                0.0
            };
            (x, ln_g, q)
        })
        .collect();
    frames
        .samples
        .iter()
        .map(|s| {
            let scattering = frames.scattering(s.thread);
            let (sin_o, cos_o) = sin_cos_theta(wo, &s.frame);
            let mut means = [LogMean::EMPTY; Term::COUNT];
            for &(x, ln_g, q) in &points {
                let w = if q > 0.0 {
                    let (m, p) = frames.factors(s, x, wo);
                    m * p / q
                } else {
                    0.0
                };
                let (sin_i, cos_i) = sin_cos_theta(x, &s.frame);
                let theta_h2 = half_angle_square(cos_i * cos_o - sin_i * sin_o);
                let shape = part_shapes(
                    x,
                    wo,
                    &s.frame,
                    (sin_i, cos_i),
                    (sin_o, cos_o),
                    scattering.eta,
                );
                for term in Term::ALL {
                    if shape[term] <= 0.0 {
                        continue;
                    }
                    let ln_part = match term {
                        Term::Surface => -0.5 * theta_h2 / scattering.gamma_s.powi(2),
                        Term::VolumeGaussian => -0.5 * theta_h2 / scattering.gamma_v.powi(2),
                        Term::VolumeIsotropic => 0.0,
                    };
                    means[term.index()].add(ln_g + ln_part + shape[term].ln(), w);
                }
            }
            PerTerm::from_fn(|term| means[term.index()].mean())
        })
        .collect()
}

/// SG-integrated radiance toward `wo` of `lobes` on a full-model fabric at a point with
/// tangent samples `frames`: `sum_s w_s sum_j sum_p W_sjp L_sjp`, `L_sjp` part `p` of the
/// closed form of lobe `j`
/// in sample `s`'s tilted frame ([`shade`]), `W_sjp` by the rule of `points` points
/// ([`lobe_visibility`]). Zero for a view below the surface with masking.
pub fn shade_full(
    lobes: &[Lobe],
    frames: &FullFrames,
    wo: [f64; 3],
    quadrature: Quadrature,
    mode: LambdaPhi,
    az: &dyn Azimuthal,
    points: usize,
) -> Terms {
    let mut out = Terms::default();
    let Some(wo) = normalize(wo) else {
        return out;
    };
    if frames.has_visibility() && !frames.lit(frames.normal, wo) {
        return out;
    }
    for lobe in lobes {
        if lobe.source {
            out.add(&super::spot::spot_full(lobe, frames, wo));
            continue;
        }
        let vis = lobe_visibility(frames, lobe, wo, points);
        for (s, v) in frames.samples.iter().zip(vis) {
            if v.iter().all(|(_, w)| *w == 0.0) {
                continue;
            }
            let scattering = frames.scattering(s.thread);
            let terms = shade(
                std::slice::from_ref(lobe),
                scattering,
                &s.frame,
                wo,
                quadrature,
                mode,
                az,
            );
            for term in Term::ALL {
                let k = s.weight * v[term];
                for c in 0..3 {
                    out[term][c] += k * terms[term][c];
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
                source: false,
            },
            Lobe {
                axis: normalize([-0.5, 0.2, 0.3]).unwrap(),
                sharpness: 3.0,
                amplitude: [0.3, 0.4, 0.5],
                source: false,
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
        let full = shade_full(
            &lobes(),
            &frames,
            wo,
            Quadrature::quadratic(4),
            LambdaPhi::PerNode,
            &az,
            VISIBILITY_POINTS,
        );
        let paper = shade(
            &lobes(),
            &s,
            &frame,
            wo,
            Quadrature::quadratic(4),
            LambdaPhi::PerNode,
            &az,
        );
        for (a, b) in full.0.iter().flatten().zip(paper.0.iter().flatten()) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
    }

    #[test]
    fn cap_points_are_unit_and_inside_the_cap() {
        for (axis, lambda) in [
            ([0.0, 0.0, 1.0], 100.0),
            ([0.6, 0.0, 0.8], 0.1),
            ([1.0, 0.0, 0.0], 5.0),
        ] {
            let pts = cap_points(axis, lambda, VISIBILITY_POINTS);
            assert_eq!(pts.len(), VISIBILITY_POINTS);
            let r = (CAP_WIDTHS / f64::sqrt(lambda)).min(std::f64::consts::PI);
            for (x, ln_g) in pts {
                assert!((dot(x, x) - 1.0).abs() < 1e-12);
                assert!(dot(x, axis) >= r.cos() - 1e-12);
                assert!((ln_g - lambda * (dot(x, axis) - 1.0)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn log_mean_matches_the_plain_mean_and_survives_underflow() {
        let mut m = LogMean::EMPTY;
        for (w, v) in [(1.0f64, 2.0), (3.0, 4.0)] {
            m.add(w.ln(), v);
        }
        assert!((m.mean() - 3.5).abs() < 1e-15);
        let mut tiny = LogMean::EMPTY;
        tiny.add(-2000.0, 1.0);
        tiny.add(-2001.0, 0.0);
        assert!((tiny.mean() - 1.0 / (1.0 + (-1f64).exp())).abs() < 1e-12);
        assert_eq!(LogMean::EMPTY.mean(), 0.0);
    }

    #[test]
    fn visibility_lies_in_zero_one_and_vanishes_below() {
        let fabric = Fabric::preset("sadeghi-silk-crepe").unwrap();
        let frames = FullFrames::new(&fabric, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        let wo = normalize([0.2, 0.1, 0.9]).unwrap();
        for lobe in lobes() {
            let vis = lobe_visibility(&frames, &lobe, wo, VISIBILITY_POINTS);
            // Per part, sum_s w_s W_s is a weighted mean of sum_s w_s M_s P_s / Q <= 1 when
            // the weights do not depend on s; with the parts' Gaussians they do, so bound
            // each: M <= 1 and w_s P_s <= Q give W_s <= 1 / w_s.
            for (v, s) in vis.iter().zip(&frames.samples) {
                for (_, w) in v.iter() {
                    assert!((0.0..=1.0 / s.weight + 1e-9).contains(w), "{w}");
                }
            }
        }
        let below = Lobe {
            axis: [0.0, 0.0, -1.0],
            sharpness: 1000.0,
            amplitude: [1.0; 3],
            source: false,
        };
        assert!(lobe_visibility(&frames, &below, wo, VISIBILITY_POINTS)
            .iter()
            .all(|v| v.iter().all(|(_, w)| *w == 0.0)));
    }
}
