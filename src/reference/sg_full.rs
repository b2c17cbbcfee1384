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
//! The points and `Q` at them are shared by the samples, `Q` from a table per view
//! ([`QTable`]); the weights are formed relative to their largest, so that a narrow Gaussian
//! does not underflow. Measured against the exact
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
use crate::model::visibility::{half_angle_square, CAP_WIDTHS, MASKING_BLEND_DEG, Q_TABLE_SIZE};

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

/// `Q` of reweighting as the SG path takes it (`q_table` of `glsl/shade_full.comp`): per
/// thread `k`, a function of a direction's angle `psi = atan2(x . u_k, x . n)` in the thread's
/// `(u, n)` plane alone for a given view, since sample `s`'s `P` sees the angle
/// `psi + alpha_s` and the blend `u(psi_i - psi_o)`:
/// `Q_k(psi) = sum_{s of k} w_s pair(max(cos(psi + alpha_s), 0), F_o,s, u(psi - psi_o))`,
/// tabulated at [`Q_TABLE_SIZE`] angles `h` apart over `[-range, range]` (`pi / 2` with
/// masking, whose lit directions have `x . n > 0`; `pi` without; `h = 2 range / (size - 2)`),
/// one of them at `psi_o`, where every sample's `min(F_i, F_o)` has its kink, and
/// interpolated linearly. A
/// direction (or view) with no part in the plane takes the angle 0 and `F = 1`, as the
/// shader's `unit_or_x`. `Q(x) = gaps + sum_k Q_k(psi_k(x))`; its departure from the exact
/// `Q` is part of the rule's error (docs/method.md §6.3).
pub struct QTable {
    entries: Vec<Vec<f64>>,
    /// Each thread's first angle, `psi_o` less a whole number of steps.
    origins: Vec<f64>,
    step: f64,
    axis: Vec<f64>,
    axes: Vec<[f64; 3]>,
    normal: [f64; 3],
    gaps: f64,
}

/// `(cos, sin)` of a 2D vector's angle, `(1, 0)` for the zero vector.
fn unit_or_x(a: f64, b: f64) -> (f64, f64) {
    let r = a.hypot(b);
    if r > 0.0 {
        (a / r, b / r)
    } else {
        (1.0, 0.0)
    }
}

impl QTable {
    /// The table of `frames` for a view along unit `wo`.
    pub fn new(frames: &FullFrames, wo: [f64; 3]) -> Self {
        let n = frames.normal;
        let range = if frames.masking() {
            0.5 * std::f64::consts::PI
        } else {
            std::f64::consts::PI
        };
        let width = MASKING_BLEND_DEG.to_radians();
        let blend = |a: (f64, f64), b: (f64, f64)| {
            let d = (a.0 * b.1 - a.1 * b.0).atan2(a.0 * b.0 + a.1 * b.1);
            (-0.5 * d * d / (width * width)).exp()
        };
        let threads = frames.axes.len();
        // Per thread: the view's (cos psi_o, sin psi_o) and whether it has a part in the plane.
        let views: Vec<((f64, f64), bool)> = frames
            .axes
            .iter()
            .map(|&u| {
                let (ou, on) = (dot(wo, u), dot(wo, n));
                (unit_or_x(on, ou), ou.hypot(on) > 0.0)
            })
            .collect();
        let share = |k: usize, fi: &dyn Fn(f64) -> f64, b: f64| -> f64 {
            let ((co, so), seen) = views[k];
            frames
                .samples
                .iter()
                .filter(|s| s.thread == k)
                .map(|s| {
                    let (sa, ca) = s.alpha.sin_cos();
                    let fo = if seen {
                        (co * ca - so * sa).max(0.0)
                    } else {
                        1.0
                    };
                    let fi = fi(s.alpha);
                    s.weight * ((1.0 - b) * fi * fo + b * fi.min(fo))
                })
                .sum()
        };
        let size = Q_TABLE_SIZE;
        let step = 2.0 * range / (size - 2) as f64;
        let origins: Vec<f64> = views
            .iter()
            .map(|&((co, so), _)| {
                // psi_o - origin a whole number of steps, origin in (-range - step, -range].
                let shift = (-(so.atan2(co) + range) / step).rem_euclid(1.0);
                -range - step * shift
            })
            .collect();
        let entries = (0..threads)
            .map(|k| {
                (0..size)
                    .map(|i| {
                        let psi = origins[k] + step * i as f64;
                        let ui = (psi.cos(), psi.sin());
                        let fi = |alpha: f64| (psi + alpha).cos().max(0.0);
                        share(k, &fi, blend(ui, views[k].0))
                    })
                    .collect()
            })
            .collect();
        let axis = (0..threads)
            .map(|k| share(k, &|_| 1.0, blend((1.0, 0.0), views[k].0)))
            .collect();
        QTable {
            entries,
            origins,
            step,
            axis,
            axes: frames.axes.clone(),
            normal: n,
            gaps: frames.gaps(wo),
        }
    }

    /// `Q` at the unit direction `x`.
    pub fn q(&self, x: [f64; 3]) -> f64 {
        let size = Q_TABLE_SIZE;
        self.gaps
            + (0..self.axes.len())
                .map(|k| {
                    let (xu, xn) = (dot(x, self.axes[k]), dot(x, self.normal));
                    if xu * xu + xn * xn <= 0.0 {
                        return self.axis[k];
                    }
                    let t = ((xu.atan2(xn) - self.origins[k]) / self.step)
                        .clamp(0.0, (size - 1) as f64);
                    let i = (t as usize).min(size - 2);
                    let f = t - i as f64;
                    let e = &self.entries[k];
                    e[i] + f * (e[i + 1] - e[i])
                })
                .sum::<f64>()
    }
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

/// `Q`'s table for a view along `wo`, where the fabric has reweighting (the argument of
/// [`lobe_visibility`], built once per shaded point for all its lobes).
pub fn q_table(frames: &FullFrames, wo: [f64; 3]) -> Option<QTable> {
    frames.reweighting().then(|| QTable::new(frames, wo))
}

/// The visibility `W_sjp` of every tangent sample and part for one lobe by the rule of
/// `points` points (see the module's derivation), `Q` from `table` ([`q_table`] of the same
/// view); all 1 when the fabric has neither masking nor reweighting.
pub fn lobe_visibility(
    frames: &FullFrames,
    lobe: &Lobe,
    wo: [f64; 3],
    table: Option<&QTable>,
    points: usize,
) -> Vec<PerTerm<f64>> {
    if !frames.has_visibility() {
        return vec![PerTerm::from_fn(|_| 1.0); frames.samples.len()];
    }
    let points: Vec<([f64; 3], f64, f64)> = cap_points(lobe.axis, lobe.sharpness, points)
        .into_iter()
        .map(|(x, ln_g)| {
            let q = match (frames.lit(x, wo), table) {
                (false, _) => 0.0,
                (true, Some(table)) => table.q(x),
                (true, None) => 1.0,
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
    let table = q_table(frames, wo);
    for lobe in lobes {
        if lobe.source {
            out.add(&super::spot::spot_full(lobe, frames, wo));
            continue;
        }
        let vis = lobe_visibility(frames, lobe, wo, table.as_ref(), points);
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
    fn q_table_follows_the_exact_q() {
        // Directions on a spiral over the sphere; views above and at grazing.
        let dirs: Vec<[f64; 3]> = cap_points([0.0, 0.0, 1.0], 0.0, 400)
            .into_iter()
            .map(|(x, _)| x)
            .collect();
        for name in [
            "sadeghi-satin-charmeuse",
            "sadeghi-velvet",
            "sadeghi-linen-plain",
        ] {
            let mut fabric = Fabric::preset(name).unwrap();
            for masking in [true, false] {
                fabric.masking = masking;
                let frames = FullFrames::with_rule(
                    &fabric,
                    [0.8, 0.6, 0.0],
                    [0.0, 0.1, 1.0],
                    crate::fabric::TangentRule::Spaced(1.0),
                )
                .unwrap();
                let n = frames.normal;
                let mut worst = 0.0f64;
                for wo in [[0.3, -0.2, 0.9], [0.9, 0.3, 0.05], [-0.1, 0.7, 0.7]] {
                    let wo = normalize(wo).unwrap();
                    let table = QTable::new(&frames, wo);
                    let lit: Vec<[f64; 3]> = dirs
                        .iter()
                        .copied()
                        .filter(|&x| !masking || dot(x, n) > 0.0)
                        .collect();
                    let scale = lit.iter().map(|&x| frames.q(x, wo)).fold(0.0, f64::max);
                    assert!(scale > 0.0);
                    for x in lit {
                        let e = (table.q(x) - frames.q(x, wo)).abs() / scale;
                        worst = worst.max(e);
                    }
                }
                println!("{name}, masking {masking}: Q table vs exact, worst {worst:.2e} of max Q");
                // Linear interpolation across the kinks of F at psi + alpha_s = +-90 degrees,
                // steps of 2.9 degrees with masking and 5.8 without.
                let bound = if masking { 1e-2 } else { 2.5e-2 };
                assert!(worst < bound, "{name}, masking {masking}: {worst:.3e}");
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
            let table = q_table(&frames, wo);
            let vis = lobe_visibility(&frames, &lobe, wo, table.as_ref(), VISIBILITY_POINTS);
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
        let table = q_table(&frames, wo);
        assert!(
            lobe_visibility(&frames, &below, wo, table.as_ref(), VISIBILITY_POINTS)
                .iter()
                .all(|v| v.iter().all(|(_, w)| *w == 0.0))
        );
    }
}
