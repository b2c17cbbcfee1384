//! The disc lights of a map's sources (docs/method.md §5.1): f64 twin of the shade passes'
//! `disc_radiance` (`glsl/include/shade_lobe.glsl`) and `full_disc_radiance`
//! (`glsl/shade_full.comp`), and a dense quadrature of the same uniform disc that the 7-point
//! rule is measured against.
//!
//! A source lobe ([`Lobe::source`]) of sharpness `lambda` is the uniform disc of its spread:
//! radius `r = 2 / sqrt(lambda)` ([`crate::sources::disc_radius`]; `E[theta^2] = r^2 / 2 =
//! 2 / lambda`, the lobe's), the lobe's energy `2 pi mu m(lambda)` spread evenly over it. Its
//! light at a point is the disc's mean of the integrand times that energy: by Stroud's
//! 7-point rule of degree 5 (the centre, weight 1/4, and six points at `sqrt(2/3) r`, 1/8
//! each). With masking a disc that straddles the horizon counts its part above it (the
//! share of a disc beyond a chord), taken at that part's centroid.

use super::full::FullFrames;
use super::model::{dot, f_s_terms, f_s_terms_without_fresnel, perpendicular_frame, FibreFrame};
use crate::fabric::Scattering;
use crate::model::terms::Terms;
use crate::sg::Lobe;
use std::f64::consts::PI;

/// The disc light of a source lobe.
#[derive(Clone, Copy, Debug)]
pub struct Disc {
    /// Unit axis.
    pub axis: [f64; 3],
    /// Unit vectors completing the axis's frame (the GPU's choice).
    pub e1: [f64; 3],
    /// `axis x e1`.
    pub e2: [f64; 3],
    /// Angular radius, radians.
    pub radius: f64,
    /// The energy, per channel: the integral of its radiance over its solid angle.
    pub energy: [f64; 3],
}

/// The rule's points: the centre, then six at this fraction of the radius.
pub const RING: f64 = 0.816_496_580_927_726; // sqrt(2/3)

/// The rule's weights, centre first.
pub const WEIGHTS: [f64; 7] = [0.25, 0.125, 0.125, 0.125, 0.125, 0.125, 0.125];

impl Disc {
    /// The disc of a lobe (its axis taken as unit).
    pub fn of(lobe: &Lobe) -> Disc {
        let axis = normalize(lobe.axis);
        let (e1, e2) = perpendicular_frame(axis);
        Disc {
            axis,
            e1,
            e2,
            radius: crate::sources::disc_radius(lobe.sharpness),
            energy: lobe.energy(),
        }
    }

    /// The direction at angle `rho` from the axis, azimuth `a` from `e1`.
    pub fn direction(&self, rho: f64, a: f64) -> [f64; 3] {
        let (s, c) = rho.sin_cos();
        let (sa, ca) = a.sin_cos();
        normalize(std::array::from_fn(|k| {
            c * self.axis[k] + s * (ca * self.e1[k] + sa * self.e2[k])
        }))
    }

    /// The rule's points with their weights.
    pub fn points(&self) -> [([f64; 3], f64); 7] {
        std::array::from_fn(|k| {
            if k == 0 {
                (self.axis, WEIGHTS[0])
            } else {
                let a = PI / 3.0 * (k - 1) as f64;
                (self.direction(RING * self.radius, a), WEIGHTS[k])
            }
        })
    }

    /// The disc's part above the horizon of the unit normal `n`: `(share, centroid)`, share 1
    /// with the axis when it lies wholly above, 0 when wholly below.
    pub fn above_horizon(&self, n: [f64; 3]) -> (f64, [f64; 3]) {
        let nc = dot(self.axis, n);
        let up = std::array::from_fn::<f64, 3, _>(|k| n[k] - nc * self.axis[k]);
        let up_length = dot(up, up).sqrt();
        let t = nc.atan2(up_length) / self.radius;
        if t >= 1.0 {
            return (1.0, self.axis);
        }
        if t <= -1.0 {
            return (0.0, self.axis);
        }
        let c = (1.0 - t * t).max(0.0).sqrt();
        let area = PI - t.acos() + t * c;
        let offset = 2.0 / 3.0 * c * c * c / area.max(1e-300) * self.radius;
        let toward = if up_length > 0.0 {
            up.map(|x| x / up_length)
        } else {
            self.e1
        };
        let (s, co) = offset.sin_cos();
        let centre = normalize(std::array::from_fn(|k| co * self.axis[k] + s * toward[k]));
        (area / PI, centre)
    }
}

/// The paper's model lit by the disc of a source lobe: the rule over `f_s cos(theta_i)`
/// (the reference's integrand; without `fresnel`, `F_r = F_t = 1`) times the disc's energy,
/// per part.
pub fn disc_paper(
    lobe: &Lobe,
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    fresnel: bool,
) -> Terms {
    let disc = Disc::of(lobe);
    let o = frame.angles(wo);
    let mut out = Terms::default();
    for (x, w) in disc.points() {
        let i = frame.angles(x);
        let cos_theta_i = i.theta.cos();
        let f = if fresnel {
            f_s_terms(fabric, i.theta, o.theta, i.phi - o.phi)
        } else {
            f_s_terms_without_fresnel(fabric, i.theta, o.theta, i.phi - o.phi)
        };
        out.add(&f.scaled([w * cos_theta_i; 3]));
    }
    out.scaled(disc.energy)
}

/// The full model lit by the disc of a source lobe: the rule over the full integrand
/// ([`FullFrames::integrand`]) times the disc's energy; with masking, a straddling disc's part
/// above the horizon at its centroid.
pub fn disc_full(lobe: &Lobe, frames: &FullFrames, wo: [f64; 3]) -> Terms {
    let disc = Disc::of(lobe);
    let mut out = Terms::default();
    let (share, centre) = if frames.masking() {
        disc.above_horizon(frames.normal)
    } else {
        (1.0, disc.axis)
    };
    if share <= 0.0 {
        return out;
    }
    if share < 1.0 {
        out = frames.integrand(centre, wo).scaled([share; 3]);
    } else {
        for (x, w) in disc.points() {
            out.add(&frames.integrand(x, wo).scaled([w; 3]));
        }
    }
    out.scaled(disc.energy)
}

/// The uniform disc of a source lobe integrated densely: `rings x 6 rings` cells, equal in
/// area, each at its centre (the exact mean of `integrand` over the disc to well under the
/// rule's error for smooth integrands), times the disc's energy; `integrand` is 0 where light
/// does not reach (below the horizon with masking), so the cut is resolved by the cells.
pub fn disc_dense(lobe: &Lobe, rings: usize, integrand: impl Fn([f64; 3]) -> Terms) -> Terms {
    let disc = Disc::of(lobe);
    let mut out = Terms::default();
    let mut weight = 0.0;
    for i in 0..rings {
        // Ring i spans radii sqrt(i / rings) .. sqrt((i + 1) / rings) r: equal areas.
        let rho = ((i as f64 + 0.5) / rings as f64).sqrt() * disc.radius;
        let cells = 6 * (2 * i + 1);
        for k in 0..cells {
            let a = 2.0 * PI * (k as f64 + 0.5) / cells as f64;
            let w = 1.0 / cells as f64;
            out.add(&integrand(disc.direction(rho, a)).scaled([w; 3]));
            weight += w;
        }
    }
    out.scaled(disc.energy.map(|e| e / weight))
}

/// `v / |v|`, +z for a zero vector.
fn normalize(v: [f64; 3]) -> [f64; 3] {
    super::model::normalize(v).unwrap_or([0.0, 0.0, 1.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(axis: [f64; 3], sharpness: f64) -> Lobe {
        Lobe {
            axis: normalize(axis),
            sharpness,
            amplitude: [2.0; 3],
            source: true,
        }
    }

    #[test]
    fn the_rule_holds_the_discs_moments() {
        // Degree 5: the mean of x^2, x^4, x^2 y^2 over the unit disc (1/4, 1/8, 1/24).
        let pts: Vec<(f64, f64, f64)> = (0..7)
            .map(|k| {
                if k == 0 {
                    (0.0, 0.0, WEIGHTS[0])
                } else {
                    let a = PI / 3.0 * (k - 1) as f64;
                    (RING * a.cos(), RING * a.sin(), WEIGHTS[k])
                }
            })
            .collect();
        let m = |f: &dyn Fn(f64, f64) -> f64| pts.iter().map(|&(x, y, w)| w * f(x, y)).sum::<f64>();
        assert!((m(&|_, _| 1.0) - 1.0).abs() < 1e-15);
        assert!((m(&|x, _| x * x) - 0.25).abs() < 1e-15);
        assert!((m(&|x, _| x.powi(4)) - 0.125).abs() < 1e-15);
        assert!((m(&|x, y| x * x * y * y) - 1.0 / 24.0).abs() < 1e-15);
        assert!(m(&|x, y| x * y.powi(3)).abs() < 1e-15);
    }

    #[test]
    fn the_share_above_the_horizon_is_the_discs() {
        // Against the dense cells' count above the horizon, for axes from below to above.
        let n = [0.0, 1.0, 0.0];
        for deg in [-2.0f64, -1.0, -0.5, 0.0, 0.3, 0.7, 1.0, 1.5] {
            let e: f64 = deg.to_radians();
            let lobe = source([e.cos(), e.sin(), 0.0], 4.0 / 1.2f64.to_radians().powi(2));
            let disc = Disc::of(&lobe);
            let (share, centre) = disc.above_horizon(n);
            let dense = disc_dense(&lobe, 200, |w| {
                let up = if w[1] > 0.0 { 1.0 } else { 0.0 };
                crate::model::terms::PerTerm([[up, w[1] * up, 0.0], [0.0; 3], [0.0; 3]])
            });
            let e0 = disc.energy[0];
            assert!(
                (dense.0[0][0] / e0 - share).abs() < 2e-3,
                "{deg} deg: share {share} vs {}",
                dense.0[0][0] / e0
            );
            if share > 0.0 {
                // The centroid's height is the part's mean height.
                let mean = dense.0[0][1] / dense.0[0][0];
                assert!(
                    (centre[1] - mean).abs() < 2e-5,
                    "{deg}: {} vs {mean}",
                    centre[1]
                );
            }
        }
    }
}
