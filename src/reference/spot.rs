//! The spot lights of a map's sources (docs/method.md §5.1): f64 twin of the shade passes'
//! `spot_radiance` (`glsl/include/shade_lobe.glsl`) and `full_spot_radiance`
//! (`glsl/shade_full.comp`), and a dense quadrature of the source lobe itself that the
//! 7-point rule is measured against.
//!
//! A source lobe ([`Lobe::source`]) `mu exp(lambda (w . xi - 1))` is sharp: about its axis it
//! is the 2D Gaussian of deviation `sigma = 1 / sqrt(lambda)` per axis of the tangent plane,
//! of energy `2 pi mu m(lambda)`. Its light at a point is that energy times the integrand's
//! mean under the profile, by the 7-point rule of degree 5 for the 2D Gaussian (the centre
//! with weight 1/2, six points at `2 sigma`, 1/12 each). With masking a spot whose axis lies
//! `h` above the horizon, `|h| < 3 sigma`, counts its part above it, `Phi(h / sigma)`, taken
//! at that part's centroid, `sigma phi(h / sigma) / Phi(h / sigma)` from the axis toward the
//! normal; one lower adds nothing.

use super::full::FullFrames;
use super::model::{dot, f_s_terms, f_s_terms_without_fresnel, perpendicular_frame, FibreFrame};
use crate::fabric::Scattering;
use crate::model::terms::Terms;
use crate::sg::Lobe;
use std::f64::consts::PI;

/// The spot light of a source lobe.
#[derive(Clone, Copy, Debug)]
pub struct Spot {
    /// Unit axis.
    pub axis: [f64; 3],
    /// Unit vectors completing the axis's frame (the GPU's choice).
    pub e1: [f64; 3],
    /// `axis x e1`.
    pub e2: [f64; 3],
    /// The profile's deviation per axis, radians: `1 / sqrt(lambda)`.
    pub sigma: f64,
    /// The energy, per channel: the lobe's integral over the sphere.
    pub energy: [f64; 3],
    /// The lobe's sharpness.
    pub lambda: f64,
}

/// The rule's outer points lie at this many deviations.
pub const RING: f64 = 2.0;

/// The rule's weights, centre first.
pub const WEIGHTS: [f64; 7] = [
    0.5,
    1.0 / 12.0,
    1.0 / 12.0,
    1.0 / 12.0,
    1.0 / 12.0,
    1.0 / 12.0,
    1.0 / 12.0,
];

/// With masking, a spot whose axis lies at least this many deviations above the horizon is
/// taken whole, one as far below adds nothing (`SPOT_HORIZON` of the shaders).
pub const HORIZON: f64 = 3.0;

impl Spot {
    /// The spot of a lobe (its axis taken as unit).
    pub fn of(lobe: &Lobe) -> Spot {
        let axis = normalize(lobe.axis);
        let (e1, e2) = perpendicular_frame(axis);
        let lambda = lobe.sharpness.max(1e-6);
        Spot {
            axis,
            e1,
            e2,
            sigma: 1.0 / lambda.sqrt(),
            energy: lobe.energy(),
            lambda,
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
                (self.direction(RING * self.sigma, a), WEIGHTS[k])
            }
        })
    }

    /// The spot's part above the horizon of the unit normal `n`: `(share, centroid)`, share 1
    /// with the axis at least [`HORIZON`] deviations above, 0 as far below.
    pub fn above_horizon(&self, n: [f64; 3]) -> (f64, [f64; 3]) {
        let nc = dot(self.axis, n);
        let up = std::array::from_fn::<f64, 3, _>(|k| n[k] - nc * self.axis[k]);
        let up_length = dot(up, up).sqrt();
        let t = nc.atan2(up_length) / self.sigma;
        if t >= HORIZON {
            return (1.0, self.axis);
        }
        if t <= -HORIZON {
            return (0.0, self.axis);
        }
        let share = 0.5 * libm::erfc(-t / std::f64::consts::SQRT_2);
        let density = (-0.5 * t * t).exp() / (2.0 * PI).sqrt();
        let offset = self.sigma * density / share.max(1e-300);
        let toward = if up_length > 0.0 {
            up.map(|x| x / up_length)
        } else {
            self.e1
        };
        let (s, co) = offset.sin_cos();
        let centre = normalize(std::array::from_fn(|k| co * self.axis[k] + s * toward[k]));
        (share, centre)
    }
}

/// The paper's model lit by the spot of a source lobe: the rule over `f_s cos(theta_i)`
/// (the reference's integrand; without `fresnel`, `F_r = F_t = 1`) times the spot's energy,
/// per part.
pub fn spot_paper(
    lobe: &Lobe,
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    fresnel: bool,
) -> Terms {
    let spot = Spot::of(lobe);
    let o = frame.angles(wo);
    let mut out = Terms::default();
    for (x, w) in spot.points() {
        let i = frame.angles(x);
        let cos_theta_i = i.theta.cos();
        let f = if fresnel {
            f_s_terms(fabric, i.theta, o.theta, i.phi - o.phi)
        } else {
            f_s_terms_without_fresnel(fabric, i.theta, o.theta, i.phi - o.phi)
        };
        out.add(&f.scaled([w * cos_theta_i; 3]));
    }
    out.scaled(spot.energy)
}

/// The full model lit by the spot of a source lobe: the rule over the full integrand
/// ([`FullFrames::integrand`]) times the spot's energy; with masking, a spot near the horizon
/// by its part above it at that part's centroid.
pub fn spot_full(lobe: &Lobe, frames: &FullFrames, wo: [f64; 3]) -> Terms {
    let spot = Spot::of(lobe);
    let mut out = Terms::default();
    let (share, centre) = if frames.masking() {
        spot.above_horizon(frames.normal)
    } else {
        (1.0, spot.axis)
    };
    if share <= 0.0 {
        return out;
    }
    if share < 1.0 {
        out = frames.integrand(centre, wo).scaled([share; 3]);
    } else {
        for (x, w) in spot.points() {
            out.add(&frames.integrand(x, wo).scaled([w; 3]));
        }
    }
    out.scaled(spot.energy)
}

/// The source lobe itself, `mu exp(lambda (w . xi - 1))`, integrated against `integrand`
/// densely: `rings` rings of cells out to 6 deviations, `6 (2 i + 1)` cells in ring `i`, each
/// weighted by the lobe at its centre and its solid angle (`integrand` is 0 where light does
/// not reach, below the horizon with masking, so the cells resolve the cut). The exact light
/// of the lobe to well under the rule's error for smooth integrands.
pub fn spot_dense(lobe: &Lobe, rings: usize, integrand: impl Fn([f64; 3]) -> Terms) -> Terms {
    let spot = Spot::of(lobe);
    let mut out = Terms::default();
    let outer = 6.0 * spot.sigma;
    let step = outer / rings as f64;
    for i in 0..rings {
        let rho = (i as f64 + 0.5) * step;
        let cells = 6 * (2 * i + 1);
        let lobe_value = (spot.lambda * (rho.cos() - 1.0)).exp();
        for k in 0..cells {
            let a = 2.0 * PI * (k as f64 + 0.5) / cells as f64;
            let omega = rho.sin() * step * 2.0 * PI / cells as f64;
            out.add(&integrand(spot.direction(rho, a)).scaled([lobe_value * omega; 3]));
        }
    }
    out.scaled(lobe.amplitude)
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
    fn the_rule_holds_the_gaussians_moments() {
        // Degree 5 for the unit 2D Gaussian: E[x^2] = 1, E[x^4] = 3, E[x^2 y^2] = 1.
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
        assert!((m(&|x, _| x * x) - 1.0).abs() < 1e-14);
        assert!((m(&|x, _| x.powi(4)) - 3.0).abs() < 1e-14);
        assert!((m(&|x, y| x * x * y * y) - 1.0).abs() < 1e-14);
        assert!(m(&|x, y| x * y.powi(3)).abs() < 1e-14);
    }

    #[test]
    fn the_share_above_the_horizon_is_the_lobes() {
        // Against the dense cells of the lobe above the horizon, for axes from below to
        // above it; the energy against the lobe's.
        let n = [0.0, 1.0, 0.0];
        let lambda = 1.0 / 0.6f64.to_radians().powi(2);
        for deg in [-2.0f64, -1.0, -0.5, 0.0, 0.3, 0.7, 1.0, 1.5, 2.0] {
            let e: f64 = deg.to_radians();
            let lobe = source([e.cos(), e.sin(), 0.0], lambda);
            let spot = Spot::of(&lobe);
            let (share, centre) = spot.above_horizon(n);
            let dense = spot_dense(&lobe, 300, |w| {
                let up = if w[1] > 0.0 { 1.0 } else { 0.0 };
                crate::model::terms::PerTerm([[up, w[1] * up, 1.0], [0.0; 3], [0.0; 3]])
            });
            let energy = spot.energy[0];
            assert!(
                (dense.0[0][2] / energy - 1.0).abs() < 1e-4,
                "{deg}: dense energy {} vs {energy}",
                dense.0[0][2]
            );
            let dense_share = dense.0[0][0] / energy;
            let tolerance = if share == 0.0 || share == 1.0 {
                2e-3
            } else {
                1e-3
            };
            assert!(
                (dense_share - share).abs() < tolerance,
                "{deg} deg: share {share} vs {dense_share}"
            );
            if share > 0.0 && share < 1.0 {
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
