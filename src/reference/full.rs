//! The full Sadeghi model in f64 (docs/method.md §6): one or two threads, each a set of
//! tilted tangents sampled from its offset curve, shadowing-masking `M`, reweighting `P` and
//! the normalisation `1 / Q`. The ground truth of the full-model passes; with one straight
//! thread of coverage 1 and neither switch it is [`super::model::f_s_terms`] exactly.
//!
//! Per shaded point (normal `n`, G-buffer tangent `T`):
//!
//! ```text
//! n := n / |n|,  t1 := normalize(T - (T . n) n),  t2 := n x t1
//! per thread k, offset alpha of its curve's samples (weight a_k / N_k):
//!   t' = u cos(alpha) + n sin(alpha),  n' = n cos(alpha) - u sin(alpha),  b' = t' x n'
//!   sin(theta) = w . t',  phi = atan2(w . b', w . n'),  psi = atan2(w . t', w . n')
//! L_o = Integral L(w_i) [sum_s w_s f_s(t'_s) M_s P_s cos(theta_i,s)] / Q(w_i) dw_i
//! Q   = sum_s w_s P_s(w_i, w_o) + (1 - sum_k a_k) max(w_o . n, 0)
//! ```
//!
//! `M_s` is 1 without masking, `P_s` and `Q` are 1 without reweighting. With masking, light
//! comes from the upper hemisphere only and a view below the surface renders 0.

use super::integrate::EnvDirections;
use super::model::{dot, f_s_terms, normalize, wrap_angle, FibreFrame};
use crate::envmap::EnvMap;
use crate::fabric::{Fabric, Scattering, TangentRule};
use crate::model::terms::Terms;

use crate::model::visibility::MASKING_BLEND_DEG;

/// One tilted tangent of one thread at a shaded point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentSample {
    /// The thread (0: along `T`, 1: along `n x T`).
    pub thread: usize,
    /// The tilt `alpha`, radians.
    pub alpha: f64,
    /// `a_k` times the node's share of the thread (`a_k / N_k` for each of `N_k` samples).
    pub weight: f64,
    /// `(t', n', b')`.
    pub frame: FibreFrame,
}

/// A fabric's tangent samples at one shaded point, with what the switches need.
#[derive(Clone, Debug)]
pub struct FullFrames {
    /// Every thread's samples, thread 0's first.
    pub samples: Vec<TangentSample>,
    /// The unit surface normal.
    pub normal: [f64; 3],
    /// Each thread's untilted direction `u` (`t1`, then `t2 = n x t1`).
    pub axes: Vec<[f64; 3]>,
    /// Each thread's scattering function.
    scattering: Vec<Scattering>,
    /// `1 - sum_k a_k`: the gaps between threads (in `Q`).
    gap: f64,
    masking: bool,
    reweighting: bool,
}

/// The frame of a tilted tangent: `t' = u cos(alpha) + n sin(alpha)`, the tilted normal
/// `n' = n cos(alpha) - u sin(alpha)` (so that `(t', n')` stays orthonormal, finite at
/// ±90°), `b' = t' x n'` (which is `u x n` for every `alpha`).
pub fn tilted_frame(u: [f64; 3], n: [f64; 3], alpha: f64) -> FibreFrame {
    let (s, c) = alpha.sin_cos();
    let t: [f64; 3] = std::array::from_fn(|k| u[k] * c + n[k] * s);
    let tn: [f64; 3] = std::array::from_fn(|k| n[k] * c - u[k] * s);
    let b = [
        t[1] * tn[2] - t[2] * tn[1],
        t[2] * tn[0] - t[0] * tn[2],
        t[0] * tn[1] - t[1] * tn[0],
    ];
    FibreFrame { t, n: tn, b }
}

impl FullFrames {
    /// The samples of `fabric` at a point with G-buffer tangent `tangent` and normal
    /// `normal` (neither need be unit nor orthogonal; `T` is orthonormalised against `n`).
    /// `None` where the point has no frame (a zero, non-finite or parallel pair).
    pub fn new(fabric: &Fabric, tangent: [f64; 3], normal: [f64; 3]) -> Option<Self> {
        Self::with_rule(fabric, tangent, normal, TangentRule::Samples)
    }

    /// [`FullFrames::new`] with the tangent samples reduced by `rule` (the SG path's nodes,
    /// [`Fabric::tangent_nodes`]); [`TangentRule::Samples`] is the model's sum.
    pub fn with_rule(
        fabric: &Fabric,
        tangent: [f64; 3],
        normal: [f64; 3],
        rule: TangentRule,
    ) -> Option<Self> {
        // FibreFrame::new orthonormalises its second vector against the first: with n first,
        // its `n` is the thread direction t1 and its `b = n x t1` the weft t2.
        let base = FibreFrame::new(normal, tangent)?;
        let (n, t1, t2) = (base.t, base.n, base.b);
        let mut samples = Vec::new();
        let axes: Vec<[f64; 3]> = (0..fabric.threads.len())
            .map(|k| if k == 0 { t1 } else { t2 })
            .collect();
        for (k, thread) in fabric.threads.iter().enumerate() {
            let u = axes[k];
            for node in fabric.tangent_nodes(k, rule) {
                samples.push(TangentSample {
                    thread: k,
                    alpha: node.alpha,
                    weight: thread.coverage * node.weight,
                    frame: tilted_frame(u, n, node.alpha),
                });
            }
        }
        let covered: f64 = fabric.threads.iter().map(|t| t.coverage).sum();
        Some(FullFrames {
            samples,
            normal: n,
            axes,
            scattering: (0..fabric.threads.len())
                .map(|k| fabric.scattering(k))
                .collect(),
            gap: (1.0 - covered).max(0.0),
            masking: fabric.masking,
            reweighting: fabric.reweighting,
        })
    }

    /// The integrand of the full model without the light, per part:
    /// `[sum_s w_s f_s(t'_s) M_s P_s cos(theta_i,s)] / Q` for unit directions `wi` (toward
    /// the light) and `wo` (toward the viewer), so that `L_o = Integral L(w_i) (this) dw_i`.
    /// Zero for light from below with masking, for a view below with masking, and where
    /// `Q = 0`.
    pub fn integrand(&self, wi: [f64; 3], wo: [f64; 3]) -> Terms {
        let mut out = Terms::default();
        if !self.lit(wi, wo) {
            return out;
        }
        let mut q = self.gap * dot(wo, self.normal).max(0.0);
        for s in &self.samples {
            let (m, p) = self.factors(s, wi, wo);
            q += s.weight * p;
            let scale = s.weight * m * p;
            if scale == 0.0 {
                continue;
            }
            let f = &s.frame;
            let (it, in_, ib) = (dot(wi, f.t), dot(wi, f.n), dot(wi, f.b));
            let (ot, on, ob) = (dot(wo, f.t), dot(wo, f.n), dot(wo, f.b));
            let cos_theta_i = in_.hypot(ib);
            let theta_i = it.atan2(cos_theta_i);
            let theta_o = ot.atan2(on.hypot(ob));
            let phi_d = ib.atan2(in_) - ob.atan2(on);
            let terms = f_s_terms(&self.scattering[s.thread], theta_i, theta_o, phi_d);
            let k = scale * cos_theta_i;
            for (sum, part) in out.0.iter_mut().zip(terms.0) {
                for c in 0..3 {
                    sum[c] += k * part[c];
                }
            }
        }
        if self.reweighting {
            if q <= 0.0 {
                return Terms::default();
            }
            for part in out.0.iter_mut() {
                for c in part.iter_mut() {
                    *c /= q;
                }
            }
        }
        out
    }

    /// The integrand over a lat-long texel of unit centre `w` and half extents `half_theta`,
    /// `half_phi` ([`texel_above_horizon`]), per unit of its solid angle: with masking, the
    /// share of the texel above the horizon times the integrand at that part's direction (the
    /// reference's sum, docs/method.md §6.4); without, the integrand at `w`.
    pub fn texel_integrand(
        &self,
        w: [f64; 3],
        half_theta: f64,
        half_phi: f64,
        wo: [f64; 3],
    ) -> Terms {
        if !self.masking {
            return self.integrand(w, wo);
        }
        let (share, d) = texel_above_horizon(w, self.normal, half_theta, half_phi);
        if share <= 0.0 {
            return Terms::default();
        }
        let mut f = self.integrand(d, wo);
        for part in f.0.iter_mut() {
            for v in part.iter_mut() {
                *v *= share;
            }
        }
        f
    }

    /// Whether light from `wi` reaches a view along `wo` at all: always without masking;
    /// with it, both above the surface.
    pub fn lit(&self, wi: [f64; 3], wo: [f64; 3]) -> bool {
        !self.masking || (dot(wi, self.normal) > 0.0 && dot(wo, self.normal) > 0.0)
    }

    /// Whether the fabric has masking (light from the upper hemisphere only).
    pub fn masking(&self) -> bool {
        self.masking
    }

    /// Whether the fabric has masking or reweighting (a visibility factor to approximate).
    pub fn has_visibility(&self) -> bool {
        self.masking || self.reweighting
    }

    /// Thread `k`'s scattering function.
    pub fn scattering(&self, k: usize) -> &Scattering {
        &self.scattering[k]
    }

    /// `(M, P)` of tangent sample `s` for the pair `(wi, wo)`: each 1 when its switch is off.
    pub fn factors(&self, s: &TangentSample, wi: [f64; 3], wo: [f64; 3]) -> (f64, f64) {
        let f = &s.frame;
        let (it, in_, ib) = (dot(wi, f.t), dot(wi, f.n), dot(wi, f.b));
        let (ot, on, ob) = (dot(wo, f.t), dot(wo, f.n), dot(wo, f.b));
        let m = if self.masking {
            let (pi, po) = (ib.atan2(in_), ob.atan2(on));
            pair_factor(pi - po, pi, po)
        } else {
            1.0
        };
        let p = if self.reweighting {
            let (si, so) = (it.atan2(in_), ot.atan2(on));
            pair_factor(si - so, si, so)
        } else {
            1.0
        };
        (m, p)
    }

    /// Whether the fabric has reweighting (`P` and `Q`).
    pub fn reweighting(&self) -> bool {
        self.reweighting
    }

    /// The gaps' share of `Q` for a view along `wo`: `(1 - sum_k a_k) max(w_o . n, 0)`.
    pub fn gaps(&self, wo: [f64; 3]) -> f64 {
        self.gap * dot(wo, self.normal).max(0.0)
    }

    /// `Q(w_i, w_o)` (1 without reweighting).
    pub fn q(&self, wi: [f64; 3], wo: [f64; 3]) -> f64 {
        if !self.reweighting {
            return 1.0;
        }
        self.gaps(wo)
            + self
                .samples
                .iter()
                .map(|s| s.weight * self.factors(s, wi, wo).1)
                .sum::<f64>()
    }
}

/// The single-direction factor `max(cos x, 0)` of `M` (with `phi`) and `P` (with `psi`).
pub fn single_factor(angle: f64) -> f64 {
    angle.cos().max(0.0)
}

/// The pair factor of `M` and `P` (Sadeghi et al. 2013, eq. 17–18):
/// `(1 - u(d)) F(a_i) F(a_o) + u(d) min(F(a_i), F(a_o))`, `F = max(cos, 0)`,
/// `u(d) = exp(-d^2 / (2 (20 deg)^2))` with `d = a_i - a_o` wrapped into `[-pi, pi]`: the
/// product for independent directions, the minimum for nearly equal ones. The sign of `d`
/// does not matter.
pub fn pair_factor(d: f64, a_i: f64, a_o: f64) -> f64 {
    let (fi, fo) = (single_factor(a_i), single_factor(a_o));
    let width = MASKING_BLEND_DEG.to_radians();
    let d = wrap_angle(d);
    let u = (-0.5 * d * d / (width * width)).exp();
    (1.0 - u) * fi * fo + u * fi.min(fo)
}

/// The part of a lat-long texel above the horizon of the unit normal `n` (docs/method.md
/// §6.4): `(share, direction)`, the share of the texel's solid angle where `w . n > 0` and
/// the direction at which that part's integrand is taken. `w` is the texel's unit centre,
/// `half_theta = pi / (2 H)` and `half_phi = pi / W` its half extents in polar angle and
/// longitude. In the tangent plane at `w` the texel is the rectangle `|x| <= a = sin(theta)
/// half_phi` (east), `|y| <= b = half_theta` (south), and the height above the horizon is
/// `h = w.n + x g_x + y g_y` to first order; the share is that of the rectangle where `h > 0`
/// (the sum of two uniform variables: a trapezoid's tail), and the direction is `w` moved
/// along the gradient to the middle `(w.n + r) / 2` of the heights above 0, `r = a |g_x| + b
/// |g_y|`. A texel wholly above (`w.n >= r`) is `(1, w)`, wholly below `(0, w)`.
pub fn texel_above_horizon(
    w: [f64; 3],
    n: [f64; 3],
    half_theta: f64,
    half_phi: f64,
) -> (f64, [f64; 3]) {
    let h0 = dot(w, n);
    // East: (0, 1, 0) x w = (w.z, 0, -w.x), of length sin(theta); south completes the frame.
    let sin_theta = w[0].hypot(w[2]);
    let east = if sin_theta > 0.0 {
        [w[2] / sin_theta, 0.0, -w[0] / sin_theta]
    } else {
        [1.0, 0.0, 0.0]
    };
    let south = [
        w[1] * east[2] - w[2] * east[1],
        w[2] * east[0] - w[0] * east[2],
        w[0] * east[1] - w[1] * east[0],
    ];
    let (gx, gy) = (dot(n, east), dot(n, south));
    let a = gx.abs() * sin_theta * half_phi;
    let b = gy.abs() * half_theta;
    let r = a + b;
    if h0 >= r {
        return (1.0, w);
    }
    if h0 <= -r {
        return (0.0, w);
    }
    (trapezoid_tail(a.max(b), a.min(b), -h0), {
        let shift = 0.5 * (r - h0) / (gx * gx + gy * gy);
        let d: [f64; 3] = std::array::from_fn(|k| w[k] + shift * (gx * east[k] + gy * south[k]));
        normalize(d).unwrap_or(w)
    })
}

/// `P(X + Y > c)` for `X` uniform on `[-big, big]`, `Y` on `[-small, small]`, `big >=
/// small >= 0`, `big > 0`, `|c| < big + small`: 1 minus the trapezoid's rising ramp below
/// `-(big - small)`, linear between, its falling ramp above `big - small`.
pub fn trapezoid_tail(big: f64, small: f64, c: f64) -> f64 {
    let ramp = 8.0 * big * small;
    if c < small - big {
        let e = c + big + small;
        1.0 - e * e / ramp
    } else if c <= big - small {
        0.5 - c / (2.0 * big)
    } else {
        let e = big + small - c;
        e * e / ramp
    }
}

/// `L_o` of the full model at one point, per part: the sum over every texel of `env` of
/// `L(d) integrand(d, w_o) Omega` (the reference pass's sum, [`super::integrate`]'s midpoint
/// rule on the lat-long grid), texels of zero radiance skipped; with masking, a texel that
/// straddles the point's horizon counts its part above it ([`FullFrames::texel_integrand`]).
///
/// # Panics
/// If `dirs` was built for another map size than `env`'s (a caller bug).
pub fn brute_force_env_full(
    dirs: &EnvDirections,
    env: &EnvMap,
    frames: &FullFrames,
    wo: [f64; 3],
) -> Terms {
    assert!(
        dirs.width() == env.width && dirs.height() == env.height,
        "EnvDirections for {}x{} used with a {}x{} map",
        dirs.width(),
        dirs.height(),
        env.width,
        env.height
    );
    let Some(wo) = normalize(wo) else {
        return Terms::default();
    };
    let half_theta = 0.5 * std::f64::consts::PI / env.height as f64;
    let half_phi = std::f64::consts::PI / env.width as f64;
    let mut sums = Terms::default();
    for (d, texel, omega) in dirs.texels().zip(&env.texels).map(|((d, o), t)| (d, t, o)) {
        if texel.iter().all(|&l| l == 0.0) {
            continue;
        }
        let f = frames.texel_integrand(d, half_theta, half_phi, wo);
        for (sum, part) in sums.0.iter_mut().zip(f.0) {
            for c in 0..3 {
                sum[c] += texel[c] as f64 * part[c] * omega;
            }
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;
    use crate::fabric::{OffsetCurve, Scattering};
    use crate::reference::model::f_s_terms_dirs;

    fn unit(v: [f64; 3]) -> [f64; 3] {
        normalize(v).unwrap()
    }

    /// Directions spread over the sphere, deterministic.
    fn directions(n: usize) -> Vec<[f64; 3]> {
        let golden = PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|k| {
                let y = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                let r = (1.0 - y * y).sqrt();
                let a = golden * k as f64;
                [r * a.cos(), y, r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn the_paper_fabric_is_the_paper_model() {
        for s in [Scattering::linen_plain(), Scattering::satin_charmeuse()] {
            let fabric = Fabric::from(s);
            let (t, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
            let frames = FullFrames::new(&fabric, t, n).unwrap();
            assert_eq!(frames.samples.len(), 1);
            let paper = FibreFrame::new(t, n).unwrap();
            assert_eq!(frames.samples[0].frame, paper);
            for wi in directions(200) {
                for wo in directions(7) {
                    let got = frames.integrand(wi, wo);
                    let cos_i = paper.angles(wi).theta.cos();
                    let want = f_s_terms_dirs(&s, &paper, wi, wo);
                    for (g, w) in got.0.iter().flatten().zip(want.0.iter().flatten()) {
                        let w = w * cos_i;
                        assert!((g - w).abs() <= 1e-12 * w.abs().max(1e-300), "{g} vs {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn tilted_frames_are_orthonormal_and_follow_the_conventions() {
        let (u, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        for deg in [-90.0, -55.0, -25.0, 0.0, 18.0, 90.0] {
            let f = tilted_frame(u, n, f64::to_radians(deg));
            for (a, b, want) in [
                (f.t, f.t, 1.0),
                (f.n, f.n, 1.0),
                (f.b, f.b, 1.0),
                (f.t, f.n, 0.0),
                (f.t, f.b, 0.0),
                (f.n, f.b, 0.0),
            ] {
                assert!((dot(a, b) - want).abs() < 1e-15, "{deg}: {f:?}");
            }
            // Positive offsets tilt the tangent toward the normal.
            assert!((dot(f.t, n) - f64::to_radians(deg).sin()).abs() < 1e-15);
            // b' = u x n for every tilt.
            assert!((dot(f.b, [0.0, -1.0, 0.0]) - 1.0).abs() < 1e-15);
        }
        // Thread 2 runs along n x T; T is orthonormalised against n, not n against T.
        let mut fabric = Fabric::preset("sadeghi-linen-plain").unwrap();
        fabric.tangent_samples = 1;
        fabric.threads[0].curve = OffsetCurve::straight();
        fabric.threads[1].curve = OffsetCurve::straight();
        let frames = FullFrames::new(&fabric, [1.0, 0.0, 0.3], [0.0, 0.0, 2.0]).unwrap();
        assert_eq!(frames.normal, [0.0, 0.0, 1.0]);
        assert_eq!(frames.samples[0].frame.t, [1.0, 0.0, 0.0]);
        assert!((dot(frames.samples[1].frame.t, [0.0, 1.0, 0.0]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn pair_factor_is_product_apart_and_minimum_together() {
        let (a, b) = (0.3, -1.2);
        let far = pair_factor(PI, a, b + PI);
        assert!((far - single_factor(a) * single_factor(b + PI)).abs() < 1e-12);
        let together = pair_factor(0.0, a, b);
        assert_eq!(together, single_factor(a).min(single_factor(b)));
        // Symmetric in the sign of d, and in (0, 1].
        assert_eq!(pair_factor(0.4, a, b), pair_factor(-0.4, a, b));
        assert_eq!(pair_factor(0.0, 2.0, 0.0), 0.0);
    }

    #[test]
    fn masking_keeps_the_upper_hemisphere_and_q_normalises() {
        let fabric = Fabric::preset("sadeghi-satin-charmeuse").unwrap();
        let (t, n) = ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        let frames = FullFrames::new(&fabric, t, n).unwrap();
        // 32 warp samples (those of its flat segments merged: 21 nodes) + the straight weft.
        assert_eq!(frames.samples.len(), 22);
        let wo = unit([0.2, 0.3, 0.9]);
        for wi in directions(400) {
            let f = frames.integrand(wi, wo);
            let total: f64 = f.0.iter().flatten().sum();
            assert!(total.is_finite() && total >= 0.0, "{wi:?}: {total}");
            if dot(wi, n) <= 0.0 {
                assert_eq!(total, 0.0, "light from below");
            }
            let q = frames.q(wi, wo);
            assert!((0.0..=1.0 + 1e-12).contains(&q), "{q}");
        }
        // A view below the surface renders 0.
        let below = unit([0.2, 0.3, -0.1]);
        assert!(directions(50).into_iter().all(|wi| frames
            .integrand(wi, below)
            .0
            .iter()
            .flatten()
            .all(|v| *v == 0.0)));
        // With coverage 1, one straight thread and reweighting alone, P / Q = 1 wherever
        // P > 0: the integrand is the paper model's there.
        let mut alone = Fabric::from(Scattering::linen_plain());
        alone.reweighting = true;
        let rw = FullFrames::new(&alone, t, n).unwrap();
        let plain = FullFrames::new(&Fabric::from(Scattering::linen_plain()), t, n).unwrap();
        for wi in directions(100) {
            let (a, b) = (rw.integrand(wi, wo), plain.integrand(wi, wo));
            if rw.q(wi, wo) > 1e-6 {
                for (x, y) in a.0.iter().flatten().zip(b.0.iter().flatten()) {
                    assert!((x - y).abs() <= 1e-9 * y.abs().max(1e-300), "{x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn coverage_zero_and_velvet_extremes_stay_finite() {
        let mut fabric = Fabric::preset("sadeghi-silk-shot").unwrap();
        fabric.threads[1].coverage = 0.0;
        let velvet = Fabric::preset("sadeghi-velvet").unwrap();
        let (t, n) = ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
        for f in [fabric, velvet] {
            let frames = FullFrames::new(&f, t, n).unwrap();
            for wo in directions(9) {
                for wi in directions(300) {
                    let v = frames.integrand(wi, wo);
                    assert!(v.0.iter().flatten().all(|x| x.is_finite() && *x >= 0.0));
                }
            }
        }
    }

    /// The `sub x sub` sub-directions of cell `(i, j)` (column, row) of a `width x height`
    /// lat-long map, each with its solid angle (the cell's §7 solid angle split by rows).
    fn sub_cells(width: u32, height: u32, i: u32, j: u32, sub: u32) -> Vec<([f64; 3], f64)> {
        let mut out = Vec::with_capacity((sub * sub) as usize);
        for b in 0..sub {
            let theta = PI * (j as f64 + (b as f64 + 0.5) / sub as f64) / height as f64;
            for a in 0..sub {
                let phi = 2.0 * PI * (i as f64 + (a as f64 + 0.5) / sub as f64) / width as f64;
                let d = [
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ];
                let omega = 2.0 * PI * PI * theta.sin()
                    / (width as f64 * height as f64 * (sub * sub) as f64);
                out.push((d, omega));
            }
        }
        out
    }

    /// The share of cell `(i, j)` of a `width x height` map where `w.n > 0`, by its
    /// [`sub_cells`].
    fn dense_share(width: u32, height: u32, i: u32, j: u32, n: [f64; 3], sub: u32) -> f64 {
        let cells = sub_cells(width, height, i, j, sub);
        let all: f64 = cells.iter().map(|c| c.1).sum();
        let above: f64 = cells
            .iter()
            .filter(|c| dot(c.0, n) > 0.0)
            .map(|c| c.1)
            .sum();
        above / all
    }

    #[test]
    fn texel_shares_above_the_horizon_match_dense_subcells() {
        // Every texel of a 64 x 32 map (cells of 5.6 degrees) against 40 random normals.
        let (w, h) = (64u32, 32u32);
        let (half_theta, half_phi) = (0.5 * PI / h as f64, PI / w as f64);
        let normals = directions(40);
        // Worst share error by a row's distance from the nearer pole: 0, 1 to 4, more. The
        // rows at the poles are wedges, not rectangles (sin(theta) doubles across row 1), so
        // their shares are cruder; rows 0 to 4 hold 1.2% of the sphere at H = 32, less at
        // finer maps.
        let mut worst = [0.0f64; 3];
        let mut straddling = 0usize;
        for n in &normals {
            for j in 0..h {
                for i in 0..w {
                    let c = EnvMap::direction(w, h, i, j);
                    let (share, d) = texel_above_horizon(c, *n, half_theta, half_phi);
                    assert!((0.0..=1.0).contains(&share), "share {share}");
                    if share > 0.0 {
                        assert!(dot(d, *n) > 0.0, "{c:?} {n:?}: {d:?} below");
                    }
                    if share == 1.0 || share == 0.0 {
                        assert_eq!(d, c);
                    } else {
                        straddling += 1;
                        // The direction stays within the cell's neighbourhood.
                        let apart = dot(d, c).clamp(-1.0, 1.0).acos();
                        assert!(apart < 2.0 * half_theta.max(half_phi), "moved {apart}");
                    }
                    if dot(c, *n).abs() > 0.2 {
                        continue; // wholly on one side: checked by the share's range
                    }
                    let err = (share - dense_share(w, h, i, j, *n, 48)).abs();
                    let band = match j.min(h - 1 - j) {
                        0 => 0,
                        1..=4 => 1,
                        _ => 2,
                    };
                    worst[band] = worst[band].max(err);
                }
            }
        }
        println!(
            "share vs 48 x 48 sub-cells, worst: polar rows {:.4}, next four {:.4}, the rest \
             {:.4} ({straddling} straddling)",
            worst[0], worst[1], worst[2]
        );
        assert!(straddling > 40 * 64, "{straddling} straddling texels");
        assert!(worst[2] < 0.03, "{worst:?}");
        assert!(worst[1] < 0.1, "{worst:?}");
        assert!(worst[0] < 0.3, "{worst:?}");
    }

    #[test]
    fn a_masked_reference_converges_with_the_map_width() {
        // Sky of 0.2 above the horizon and a sun of radius 0.27 degrees (the real sun's),
        // 10^5 times brighter, at 12 degrees of elevation, on a 1024 x 512 map (its texels'
        // coverage of the disc by sub-cells), box-averaged to 512, 256 and 128. Points whose
        // horizon passes within 1 degree of the sun's centre, sadeghi-satin-charmeuse. The
        // reference's sum at each width against the same map integrated with the texels that
        // straddle the horizon on 16 x 16 sub-directions (their radiance constant, as in the
        // sum), and against the 1024-wide map so integrated; beside it the sum that takes
        // every texel whole at its centre.
        let (w, h) = (1024u32, 512u32);
        let elevation = 12f64.to_radians();
        let sun = [elevation.cos(), elevation.sin(), 0.0];
        let radius = 0.27f64.to_radians();
        let mut texels = vec![[0.0f32; 3]; (w * h) as usize];
        for j in 0..h {
            for i in 0..w {
                let c = EnvMap::direction(w, h, i, j);
                let mut l = if c[1] > 0.0 { 0.2 } else { 0.0 };
                if dot(c, sun).acos() < radius + 0.01 {
                    let sub = sub_cells(w, h, i, j, 8);
                    let all: f64 = sub.iter().map(|s| s.1).sum();
                    let inside: f64 = sub
                        .iter()
                        .filter(|(d, _)| dot(*d, sun).acos() < radius)
                        .map(|s| s.1)
                        .sum();
                    l += 2e4 * inside / all;
                }
                texels[(j * w + i) as usize] = [l as f32; 3];
            }
        }
        let fine = EnvMap {
            width: w,
            height: h,
            texels,
            source: Default::default(),
            report: Default::default(),
        };
        let maps: Vec<EnvMap> = [128, 256, 512, 1024]
            .iter()
            .map(|&m| fine.downsample(m))
            .collect();
        let mut fabric = Fabric::preset("sadeghi-satin-charmeuse").unwrap();
        fabric.tangent_samples = 4;
        // Normals at 90 + delta degrees from the sun, turned about it: the sun's centre
        // delta below each point's horizon.
        let p1 = [-elevation.sin(), elevation.cos(), 0.0];
        let p2 = [0.0, 0.0, 1.0];
        let points: Vec<[f64; 3]> = (0..12)
            .map(|k| {
                let delta = (-1.0 + 2.0 * k as f64 / 11.0f64).to_radians();
                let turn = 0.9 * k as f64;
                let (c, s) = ((0.5 * PI + delta).cos(), (0.5 * PI + delta).sin());
                std::array::from_fn(|q| c * sun[q] + s * (turn.cos() * p1[q] + turn.sin() * p2[q]))
            })
            .collect();
        // (clipped, centres, sub-directions) luminance-free sums of RGB.
        let sums = |map: &EnvMap, frames: &FullFrames, n: [f64; 3], wo: [f64; 3]| {
            let dirs = EnvDirections::new(map.width, map.height);
            let clipped: f64 = brute_force_env_full(&dirs, map, frames, wo)
                .total()
                .iter()
                .sum();
            let reach = 2.0 * PI / map.height as f64;
            let (mut centres, mut subs) = (0.0, 0.0);
            for (k, ((d, omega), l)) in dirs.texels().zip(&map.texels).enumerate() {
                let l: f64 = l.iter().map(|&x| x as f64).sum::<f64>() / 3.0;
                if l == 0.0 {
                    continue;
                }
                let whole = frames.integrand(d, wo).total().iter().sum::<f64>() * omega;
                centres += l * whole;
                if dot(d, n).abs() > reach {
                    subs += l * whole;
                    continue;
                }
                let (i, j) = (k as u32 % map.width, k as u32 / map.width);
                for (s, o) in sub_cells(map.width, map.height, i, j, 16) {
                    subs += l * frames.integrand(s, wo).total().iter().sum::<f64>() * o;
                }
            }
            (clipped, centres, subs)
        };
        // [clipped, centres] against the same map's sub-directions, and against the finest.
        let mut same = [[0.0f64; 4]; 2];
        let mut finest = [[0.0f64; 4]; 2];
        for n in &points {
            let helper = if n[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            let t = normalize(std::array::from_fn(|q| helper[q] - dot(helper, *n) * n[q])).unwrap();
            let frames = FullFrames::new(&fabric, t, *n).unwrap();
            let wo = normalize(std::array::from_fn(|q| n[q] + 0.5 * t[q])).unwrap();
            let per_map: Vec<(f64, f64, f64)> =
                maps.iter().map(|m| sums(m, &frames, *n, wo)).collect();
            let truth = per_map[3].2;
            assert!(truth > 0.0);
            for (m, (clipped, centres, subs)) in per_map.iter().enumerate() {
                same[0][m] += ((clipped - subs) / subs).powi(2);
                same[1][m] += ((centres - subs) / subs).powi(2);
                finest[0][m] += ((clipped - truth) / truth).powi(2);
                finest[1][m] += ((centres - truth) / truth).powi(2);
            }
        }
        let rms = |e: [[f64; 4]; 2]| e.map(|r| r.map(|x| 100.0 * (x / points.len() as f64).sqrt()));
        let (same, finest) = (rms(same), rms(finest));
        println!(
            "relative RMSE at widths 128, 256, 512, 1024 against the same map's \
             sub-directions: clipped {:.2?}%, centres {:.2?}%; against the 1024-wide map's: \
             clipped {:.2?}%, centres {:.2?}%",
            same[0], same[1], finest[0], finest[1]
        );
        // Measured: clipped 0.69, 0.25, 0.09, 0.02%; centres 1.9, 2.6, 1.2, 0.61%. Against
        // the finest map the box filter's blur of the sun dominates at coarse widths (6.0,
        // 2.2, 2.0% clipped; 5.6, 1.2, 1.7% centres), which no rule of the sum removes.
        for m in 0..4 {
            assert!(
                same[0][m] < 1.0 && same[0][m] < 0.5 * same[1][m],
                "{same:?}"
            );
        }
        for m in 0..3 {
            assert!(finest[0][m + 1] < finest[0][m], "{finest:?}");
        }
    }
}
