//! Ground-truth integrals of equation (1) of docs/method.md,
//! `L_o(w_o) = Integral L_env(w_i) f_s(w_i, w_o) cos(theta_i) dw_i` over the whole sphere,
//! with `cos(theta_i) = sqrt(1 - (w_i . t)^2)` the fibre cosine:
//!
//! - [`brute_force_env`]: a sum over every texel of a lat-long map;
//! - [`sg_lit`]: spherical Gaussian lighting, by fine quadrature in fibre coordinates;
//! - [`directional_albedo`]: constant lighting of radiance 1 (the white furnace).
//!
//! All return RGB in f64; the `_terms` variants return the parts of the model separately
//! ([`Terms`], indexed by [`Term`]).

use std::f64::consts::{FRAC_PI_2, PI};

use super::model::{
    azimuthal_factor, azimuthal_factors, wrap_angle, FibreFrame, Fresnel, Longitudinal,
};
use crate::envmap::EnvMap;
use crate::fabric::Scattering;
use crate::model::quadrature::{for_each_panel, Breaks, GaussLegendre};
use crate::model::terms::{PerTerm, Term, Terms};
use crate::sg::Lobe;

/// Node counts of the fine quadrature of [`sg_lit`] and [`directional_albedo`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Accuracy {
    /// Gauss–Legendre nodes per panel, in both `theta` and `phi` (clamped to `2..=64`).
    pub order: usize,
    /// Every graded panel is split into this many equal parts (clamped to `1..=64`).
    pub split: usize,
}

impl Default for Accuracy {
    /// 12 nodes per panel, no extra splitting: within ~1e-14 relative of 24 nodes on panels
    /// split in two, for both presets, `lambda` from 1e-4 to 1e4 and views down to 0.5 deg
    /// from the thread axis (order 8 is within ~1e-10, order 4 within ~1e-5).
    fn default() -> Self {
        Accuracy {
            order: 12,
            split: 1,
        }
    }
}

impl Accuracy {
    /// 6 nodes per panel: within ~1e-8 relative of the default at about a quarter of the
    /// cost, for comparisons over many pixels.
    pub const FAST: Accuracy = Accuracy { order: 6, split: 1 };

    /// Twice the nodes in each dimension (every panel split in two).
    pub fn doubled(self) -> Self {
        Accuracy {
            split: self.split * 2,
            ..self
        }
    }

    fn rule(&self) -> GaussLegendre {
        GaussLegendre::new(self.order.clamp(2, 64))
    }

    fn split(&self) -> usize {
        self.split.clamp(1, 64)
    }
}

/// Per-texel directions and solid angles of a lat-long map size (docs/method.md §7), computed once
/// and reused by [`brute_force_env_terms`].
#[derive(Clone, Debug)]
pub struct EnvDirections {
    width: u32,
    height: u32,
    /// Row-major unit directions of the texel centres.
    dirs: Vec<[f64; 3]>,
    /// Solid angle of a texel, per row.
    solid_angle: Vec<f64>,
}

impl EnvDirections {
    /// Directions and solid angles of a `width x height` map.
    pub fn new(width: u32, height: u32) -> Self {
        let mut dirs = Vec::with_capacity(width as usize * height as usize);
        for j in 0..height {
            for i in 0..width {
                dirs.push(EnvMap::direction(width, height, i, j));
            }
        }
        let solid_angle = (0..height)
            .map(|j| EnvMap::solid_angle(width, height, j))
            .collect();
        EnvDirections {
            width,
            height,
            dirs,
            solid_angle,
        }
    }

    /// Columns.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Every texel's unit direction and solid angle, row-major.
    pub fn texels(&self) -> impl Iterator<Item = ([f64; 3], f64)> + '_ {
        let width = self.width as usize;
        self.dirs
            .iter()
            .enumerate()
            .map(move |(k, d)| (*d, self.solid_angle[k / width]))
    }
}

/// The outgoing direction in the fibre frame.
#[derive(Clone, Copy, Debug)]
struct View {
    theta: f64,
    phi: f64,
    cos_theta: f64,
    /// Unit `(w . n, w . b) / cos(theta)`; `(1, 0)` on the axis, matching `phi = atan2(0, 0)`.
    perp: [f64; 2],
}

impl View {
    fn new(frame: &FibreFrame, wo: [f64; 3]) -> Self {
        let (wt, wn, wb) = (dot(wo, frame.t), dot(wo, frame.n), dot(wo, frame.b));
        let cos_theta_raw = wn.hypot(wb);
        let theta = wt.atan2(cos_theta_raw);
        let perp = if cos_theta_raw > 0.0 {
            [wn / cos_theta_raw, wb / cos_theta_raw]
        } else {
            [1.0, 0.0]
        };
        View {
            theta,
            phi: wb.atan2(wn),
            cos_theta: theta.cos(),
            perp,
        }
    }
}

// Brute force over an environment map.
//
// Equation (1) discretised by the midpoint rule on the lat-long grid:
//
//     L_o ~ sum_texels L(d_ij) f_s(d_ij, w_o) cos(theta_i(d_ij)) Omega_j,
//     Omega_j = (2 pi / W)(pi / H) sin(theta_j),
//
// which is exactly what a map *means* (piecewise-constant radiance), up to the variation of
// `f_s cos` inside a texel: the midpoint rule's error is O(h^2) in the texel size `h` where
// the integrand is smooth on the scale of a texel. It is not where `f_s` is narrower than a
// texel (satin's 2.5 deg cone on a coarse map), so state the map size with every comparison.
//
// Per texel the fibre angles come from three dot products; `cos(phi_d / 2)` is
// `|p_i + p_o| / 2` for the unit projections `p` of the two directions on the normal plane
// (the half-angle identity `|a + b| = 2 cos(angle / 2)`), so no azimuth is formed. Texels of
// zero radiance are skipped.

/// `Integral L f_s cos(theta_i) dw_i` over a lat-long map `env` by summing every texel (see
/// the derivation above), RGB. Builds the texel directions on every call; use
/// [`brute_force_env_terms`] with an [`EnvDirections`] to reuse them.
pub fn brute_force_env(
    env: &EnvMap,
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
) -> [f64; 3] {
    let dirs = EnvDirections::new(env.width, env.height);
    brute_force_env_terms(&dirs, env, fabric, frame, wo).total()
}

/// The parts of [`brute_force_env`], with texel directions precomputed in `dirs`.
///
/// # Panics
/// If `dirs` was built for another map size than `env`'s (a caller bug).
pub fn brute_force_env_terms(
    dirs: &EnvDirections,
    env: &EnvMap,
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
) -> Terms {
    assert!(
        dirs.width == env.width && dirs.height == env.height && env.texels.len() == dirs.dirs.len(),
        "EnvDirections for {}x{} used with a {}x{} map of {} texels",
        dirs.width,
        dirs.height,
        env.width,
        env.height,
        env.texels.len()
    );
    let view = View::new(frame, wo);
    let fresnel = Fresnel::of(fabric);
    // Accumulated per part and channel: sum L w F_r c (g_s / cos^2 theta_d), and the same
    // with F_t^2 and each volume factor; the albedo is applied at the end.
    let mut sums = Terms::default();
    let width = dirs.width as usize;
    for (idx, (d, texel)) in dirs.dirs.iter().zip(&env.texels).enumerate() {
        if texel.iter().all(|&l| l == 0.0) {
            continue;
        }
        let (wt, wn, wb) = (dot(*d, frame.t), dot(*d, frame.n), dot(*d, frame.b));
        let cos_theta_i = wn.hypot(wb);
        if cos_theta_i == 0.0 {
            continue; // on the thread axis: zero weight
        }
        let theta_i = wt.atan2(cos_theta_i);
        let pi_ = [wn / cos_theta_i, wb / cos_theta_i];
        let c = 0.5 * (pi_[0] + view.perp[0]).hypot(pi_[1] + view.perp[1]);
        let long =
            Longitudinal::with_cosines(fabric, theta_i, view.theta, cos_theta_i, view.cos_theta);
        let factors = azimuthal_factors(&fresnel, long.cos_theta_d, c);
        let weight = cos_theta_i * dirs.solid_angle[idx / width];
        let parts =
            PerTerm::from_fn(|term| weight * azimuthal_factor(term, factors) * long.parts[term]);
        for k in 0..3 {
            let l = texel[k] as f64;
            for term in Term::ALL {
                sums[term][k] += l * parts[term];
            }
        }
    }
    Terms::from_fn(|term| {
        let tint = fabric.tint(term);
        std::array::from_fn(|k| sums[term][k] * tint[k])
    })
}

/// Scalar integrals of one lobe of unit amplitude per part, albedo not applied.
type ScalarTerms = PerTerm<f64>;

/// The Gaussian exponent below which `phi` is cut: `e^-50 ~ 2e-22` of the lobe's peak. In
/// `phi` the rest of the integrand is a polynomial in `cos(phi_d / 2)` of degree <= 11,
/// bounded and vanishing at most like `c^2` at its zero, so the dropped tail is far below
/// 1e-10 of the kept part even for the sharpest lobe centred on that zero.
const PHI_CUTOFF: f64 = 50.0;

/// Widest panel in `theta` and in `phi`.
const MAX_PANEL_THETA: f64 = PI / 16.0;
const MAX_PANEL_PHI: f64 = PI / 8.0;

// Integrating one spherical Gaussian against f_s.
//
// In fibre coordinates dw = cos(theta) dtheta dphi, so the integrand of (1) is
//
//     G(w) f_s(theta, theta_o, phi - phi_o) cos^2(theta).
//
// The SG factorises exactly (docs/method.md §3, from
// w . xi = cos(theta - theta_xi) - cos(theta) cos(theta_xi) (1 - cos(phi - phi_xi))):
//
//     G = mu exp(-2 lambda sin^2((theta - theta_xi) / 2))
//            * exp(-2 lambda_phi(theta) sin^2((phi - phi_xi) / 2)),
//     lambda_phi(theta) = lambda cos(theta) cos(theta_xi),
//
// and f_s depends on phi only through c = |cos((phi - phi_o) / 2)|, as a polynomial in c
// (Fresnel) whose coefficients depend on theta alone (Longitudinal). So
//
//     Integral = mu Integral dtheta  W(theta) [ L_s(theta) I_s(theta) + L_v(theta) I_v(theta) ]
//     W        = exp(-2 lambda sin^2((theta - theta_xi)/2)) cos^2(theta)
//     I_s      = Integral_{-pi..pi} exp(-2 lambda_phi sin^2(y/2)) F_r(x) c dy,   y = phi - phi_xi
//     I_v      = Integral_{-pi..pi} exp(-2 lambda_phi sin^2(y/2)) F_t(x)^2 dy,   x = cos(theta_d) c
//
// with L_s = g(gamma_s, theta_h) / cos^2(theta_d) and L_v the two volume factors.
//
// Outer (theta) rule: composite Gauss–Legendre on [-pi/2, pi/2] with geometrically graded
// panels around every place the integrand changes fast:
//   - theta_xi, scale 1/sqrt(lambda): the lobe;
//   - -theta_o, scales 2 gamma_s and 2 gamma_v: the specular cone (g(gamma, theta_h) is a
//     Gaussian in theta_i of standard deviation 2 gamma about -theta_o);
//   - the peaks of lobe x cone, from the 1D-Gaussian product (centre and width in closed form);
//   - both poles, scale (pi/2 - |theta_o|) / 2: for views near the thread axis 1/cos^2(theta_d)
//     and 1/(cos theta_i + cos theta_o) vary on that scale there.
// No theta range is cut (f_s itself varies by e^-600 across the sphere for satin); only nodes
// where the lobe factor underflows to zero are skipped.
//
// Inner (phi) rule, per theta node: the same, on y in [-pi, pi] (the integrand is 2 pi
// periodic), graded around y = 0 with scale 1/sqrt(lambda_phi(theta)) (lambda_phi evaluated at
// the node, exact), breakpoints at the kink of c (phi_d = pi, where c = |sin((y - y_k)/2)|
// vanishes; written that way, c keeps full relative precision there) and at phi_d = 0, and
// the range cut where the Gaussian is below e^-50 (PHI_CUTOFF).

/// Integrates one lobe (unit amplitude; fibre-frame axis angles, sharpness `lambda >= 0`)
/// against `f_s cos(theta_i)`.
fn integrate_lobe(
    fabric: &Scattering,
    view: &View,
    theta_xi: f64,
    phi_xi: f64,
    lambda: f64,
    rule: &GaussLegendre,
    split: usize,
) -> ScalarTerms {
    let fresnel = Fresnel::of(fabric);
    let cos_theta_xi = theta_xi.cos().max(0.0);
    let theta_breaks = theta_breaks(fabric, view, theta_xi, lambda);
    let y_kink = wrap_angle(view.phi + PI - phi_xi);
    let y_spec = wrap_angle(view.phi - phi_xi);
    let mut out = ScalarTerms::default();
    for_each_panel(&theta_breaks, split, |a, b| {
        rule.for_each_node(a, b, |theta, w_theta| {
            let half = (0.5 * (theta - theta_xi)).sin();
            let lobe_theta = (-2.0 * lambda * half * half).exp();
            if lobe_theta == 0.0 {
                return;
            }
            let cos_theta = theta.cos();
            let weight = w_theta * lobe_theta * cos_theta * cos_theta;
            let long =
                Longitudinal::with_cosines(fabric, theta, view.theta, cos_theta, view.cos_theta);
            let lambda_phi = lambda * cos_theta * cos_theta_xi;
            let (i_s, i_v) = phi_integrals(
                &fresnel,
                long.cos_theta_d,
                lambda_phi,
                y_kink,
                y_spec,
                rule,
                split,
            );
            for term in Term::ALL {
                out[term] += weight * long.parts[term] * azimuthal_factor(term, (i_s, i_v));
            }
        });
    });
    out
}

/// Breakpoints of the `theta` rule of [`integrate_lobe`] (see the derivation above).
fn theta_breaks(fabric: &Scattering, view: &View, theta_xi: f64, lambda: f64) -> Vec<f64> {
    let mut breaks = Breaks::new(-FRAC_PI_2, FRAC_PI_2);
    let spec = -view.theta;
    for gamma in [fabric.gamma_s, fabric.gamma_v] {
        let s_cone = 2.0 * gamma;
        breaks.graded(spec, 0.5 * s_cone, PI);
        if lambda > 0.0 {
            // Product of N(theta_xi, 1/lambda) and N(spec, s_cone^2).
            let v1 = 1.0 / lambda;
            let v2 = s_cone * s_cone;
            let m = (theta_xi * v2 + spec * v1) / (v1 + v2);
            let s3 = (v1 * v2 / (v1 + v2)).sqrt();
            breaks.graded(m, 0.5 * s3, 8.0 * s3);
        }
    }
    if lambda > 0.0 {
        let s_lobe = lambda.sqrt().recip().min(1.0);
        breaks.graded(theta_xi, 0.5 * s_lobe, PI);
    }
    let pole_scale = (0.5 * (FRAC_PI_2 - view.theta.abs())).clamp(1e-7, 0.25);
    breaks.graded(FRAC_PI_2, pole_scale, FRAC_PI_2);
    breaks.graded(-FRAC_PI_2, pole_scale, FRAC_PI_2);
    breaks.finish(MAX_PANEL_THETA)
}

/// `(I_s, I_v)` of the derivation above at one `theta` node.
fn phi_integrals(
    fresnel: &Fresnel,
    cos_theta_d: f64,
    lambda_phi: f64,
    y_kink: f64,
    y_spec: f64,
    rule: &GaussLegendre,
    split: usize,
) -> (f64, f64) {
    let reach = if lambda_phi > 0.5 * PHI_CUTOFF {
        2.0 * (0.5 * PHI_CUTOFF / lambda_phi).sqrt().asin()
    } else {
        PI
    };
    let s = if lambda_phi > 1.0 {
        lambda_phi.sqrt().recip()
    } else {
        1.0
    };
    let mut breaks = Breaks::new(-reach, reach);
    breaks
        .graded(0.0, 0.5 * s, reach)
        .point(y_kink)
        .point(y_spec);
    let breaks = breaks.finish(MAX_PANEL_PHI);
    let (mut i_s, mut i_v) = (0.0, 0.0);
    for_each_panel(&breaks, split, |a, b| {
        rule.for_each_node(a, b, |y, w| {
            let half = (0.5 * y).sin();
            let g = w * (-2.0 * lambda_phi * half * half).exp();
            let c = (0.5 * (y - y_kink)).sin().abs();
            let (frc, ft2) = azimuthal_factors(fresnel, cos_theta_d, c);
            i_s += g * frc;
            i_v += g * ft2;
        });
    });
    (i_s, i_v)
}

/// Assembles RGB parts from a lobe's scalar integrals: `mu` times the surface part, `mu A`
/// times the volume parts.
fn lobe_terms(fabric: &Scattering, s: ScalarTerms, mu: [f64; 3]) -> Terms {
    Terms::from_fn(|term| {
        let tint = fabric.tint(term);
        std::array::from_fn(|k| mu[k] * tint[k] * s[term])
    })
}

/// `Integral (sum_j G_j(w)) f_s(w, w_o) cos(theta_i) dw` over the sphere for world-space SG
/// lobes, by the fine quadrature derived above, RGB.
///
/// With [`Accuracy::default`], converged to ~1e-14 relative (doubling the nodes or raising
/// the order changes nothing above that) for sharpness `1e-4 ..= 1e4` and widths down to
/// satin's 2.5 deg, including views within 0.5 deg of the thread axis; it agrees with an
/// independent integration around the lobe axis to 1.3e-8 for sharp lobes and with sampled-SG
/// maps to their quadrature error (see the tests). Lobe axes need not be unit; `sharpness` must be `>= 0`
/// (negative is treated as 0). `wo` need not be unit; a non-finite `wo` gives NaN.
pub fn sg_lit(
    lobes: &[Lobe],
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    accuracy: Accuracy,
) -> [f64; 3] {
    sg_lit_terms(lobes, fabric, frame, wo, accuracy).total()
}

/// The parts of [`sg_lit`].
pub fn sg_lit_terms(
    lobes: &[Lobe],
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    accuracy: Accuracy,
) -> Terms {
    let view = View::new(frame, wo);
    let rule = accuracy.rule();
    let mut total = Terms::default();
    for lobe in lobes {
        let axis = frame.angles(lobe.axis);
        let lambda = lobe.sharpness.max(0.0);
        let s = integrate_lobe(
            fabric,
            &view,
            axis.theta,
            axis.phi,
            lambda,
            &rule,
            accuracy.split(),
        );
        total.add(&lobe_terms(fabric, s, lobe.amplitude));
    }
    total
}

/// The directional albedo `Integral f_s(w_i, w_o) cos(theta_i) dw_i` over the sphere: what
/// a constant environment of radiance 1 returns (the white furnace), RGB. The quadrature of
/// [`sg_lit`] with a lobe of sharpness 0; converged to ~1e-15 relative, and brute-force sums
/// over constant maps approach it as O(h^2) in the texel size (see the tests).
pub fn directional_albedo(fabric: &Scattering, frame: &FibreFrame, wo: [f64; 3]) -> [f64; 3] {
    directional_albedo_terms(fabric, frame, wo, Accuracy::default()).total()
}

/// The parts of [`directional_albedo`], at a given accuracy.
pub fn directional_albedo_terms(
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    accuracy: Accuracy,
) -> Terms {
    // The white furnace: one lobe of sharpness 0 and amplitude 1 (radiance 1 everywhere),
    // its axis on the view's meridian.
    let constant = Lobe {
        axis: frame.direction(0.0, View::new(frame, wo).phi),
        sharpness: 0.0,
        amplitude: [1.0; 3],
        source: false,
    };
    sg_lit_terms(&[constant], fabric, frame, wo, accuracy)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    /// Asserts `error < tol`; the message says `what` and both numbers.
    fn assert_below(error: f64, tol: f64, what: String) {
        assert!(error < tol, "{what} (error {error:e}, bound {tol:e})");
    }

    use super::super::model::{f_s_terms_dirs, norm};
    use super::*;
    use rand::{Rng, SeedableRng};

    fn presets() -> [(&'static str, Scattering); 2] {
        [
            ("linen-plain", Scattering::linen_plain()),
            ("satin-charmeuse", Scattering::satin_charmeuse()),
        ]
    }

    /// A frame with its tangent along +X and normal along +Y, and views at fibre angle
    /// `theta_o` (degrees) and azimuth `phi_o` (degrees).
    fn frame_and_view(theta_o_deg: f64, phi_o_deg: f64) -> (FibreFrame, [f64; 3]) {
        let frame = FibreFrame::new([0.8, 0.1, -0.6], [0.2, 1.0, 0.3]).unwrap();
        let wo = frame.direction(theta_o_deg.to_radians(), phi_o_deg.to_radians());
        (frame, wo)
    }

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs())
        }
    }

    /// Largest per-channel relative difference, each part measured against the channel's
    /// total (so a negligible part cannot fail on its own rounding).
    fn terms_rel(a: &Terms, b: &Terms) -> f64 {
        let (ta, tb) = (a.total(), b.total());
        let mut worst = 0.0f64;
        for ((_, pa), (_, pb)) in a.parts().iter().zip(b.parts().iter()) {
            for k in 0..3 {
                let scale = ta[k].abs().max(tb[k].abs());
                if scale > 0.0 {
                    worst = worst.max((pa[k] - pb[k]).abs() / scale);
                }
            }
        }
        for k in 0..3 {
            worst = worst.max(rel(ta[k], tb[k]));
        }
        worst
    }

    fn lobe(axis: [f64; 3], sharpness: f64, amplitude: [f64; 3]) -> Lobe {
        let l = norm(axis);
        Lobe {
            axis: axis.map(|a| a / l),
            sharpness,
            amplitude,
            source: false,
        }
    }

    /// A lat-long map filled with `sum_j G_j(d_texel)`.
    fn sampled_sg_map(width: u32, height: u32, lobes: &[Lobe]) -> EnvMap {
        let mut env = EnvMap::constant(width, height, [0.0; 3]);
        for j in 0..height {
            for i in 0..width {
                let d = EnvMap::direction(width, height, i, j);
                let mut l = [0.0f64; 3];
                for lb in lobes {
                    let g = lb.eval(d);
                    for k in 0..3 {
                        l[k] += g[k];
                    }
                }
                env.texels[(j * width + i) as usize] = l.map(|x| x as f32);
            }
        }
        env
    }

    /// Views used throughout: ordinary ones and ones within 10, 2 and 0.5 deg of the axis.
    const VIEWS: [(f64, f64); 7] = [
        (0.0, 0.0),
        (30.0, 40.0),
        (-55.0, 170.0),
        (80.0, -60.0),
        (-85.0, 100.0),
        (88.0, 10.0),
        (-89.5, -135.0),
    ];

    #[test]
    fn brute_force_matches_a_direct_sum_of_the_model() {
        // A small random map (hostile size, 6 x 3) through the fast path and through
        // f_s_terms_dirs texel by texel.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (w, h) = (6, 3);
        let mut env = EnvMap::constant(w, h, [0.0; 3]);
        for t in env.texels.iter_mut() {
            *t = [0, 1, 2].map(|_| rng.gen_range(0.0..4.0f32));
        }
        env.texels[4] = [0.0; 3];
        for (name, fab) in presets() {
            for (to, po) in VIEWS {
                let (frame, wo) = frame_and_view(to, po);
                let got = brute_force_env_terms(&EnvDirections::new(w, h), &env, &fab, &frame, wo);
                let mut want = Terms::default();
                for j in 0..h {
                    for i in 0..w {
                        let d = EnvMap::direction(w, h, i, j);
                        let cos_i = (1.0 - dot(d, frame.t).powi(2)).sqrt();
                        let l = env.texel(i, j).map(|x| x as f64);
                        let wgt = cos_i * EnvMap::solid_angle(w, h, j);
                        want.add(&f_s_terms_dirs(&fab, &frame, d, wo).scaled(l.map(|x| x * wgt)));
                    }
                }
                let r = terms_rel(&got, &want);
                assert!(
                    r < 1e-9,
                    "{name} view {to},{po}: fast {got:?}\n direct {want:?}\n rel {r:e}"
                );
            }
        }
    }

    #[test]
    fn one_hot_texel() {
        let (w, h) = (64, 32);
        let (i, j) = (17, 9);
        let mut env = EnvMap::constant(w, h, [0.0; 3]);
        env.texels[(j * w + i) as usize] = [1e4, 2e4, 3e4];
        let fab = Scattering::linen_plain();
        let (frame, _) = frame_and_view(0.0, 0.0);
        let d = EnvMap::direction(w, h, i, j);
        // View in the specular cone of the hot texel.
        let a = frame.angles(d);
        let wo = frame.direction(-a.theta, a.phi + 0.3);
        let got = brute_force_env(&env, &fab, &frame, wo);
        let wgt = a.theta.cos() * EnvMap::solid_angle(w, h, j);
        let f = f_s_terms_dirs(&fab, &frame, d, wo).total();
        for k in 0..3 {
            let want = f[k] * env.texels[(j * w + i) as usize][k] as f64 * wgt;
            assert_below(
                rel(got[k], want),
                1e-12,
                format!("channel {k}: {} vs {want}", got[k]),
            );
        }
    }

    #[test]
    fn directional_albedo_is_converged() {
        for (name, fab) in presets() {
            for (to, po) in VIEWS {
                let (frame, wo) = frame_and_view(to, po);
                let a = directional_albedo_terms(&fab, &frame, wo, Accuracy::default());
                let b = directional_albedo_terms(&fab, &frame, wo, Accuracy::default().doubled());
                let c = directional_albedo_terms(
                    &fab,
                    &frame,
                    wo,
                    Accuracy {
                        order: 20,
                        split: 3,
                    },
                );
                let (rab, rac) = (terms_rel(&a, &b), terms_rel(&a, &c));
                assert!(
                    rab < 1e-9 && rac < 1e-9,
                    "{name} view ({to}, {po}): default {:?}\n doubled {:?}\n fine {:?}\n rel {rab:e} {rac:e}",
                    a.total(),
                    b.total(),
                    c.total()
                );
            }
        }
    }

    #[test]
    fn constant_map_matches_directional_albedo() {
        // The midpoint rule of the map against the converged quadrature: the difference is
        // the map's own quadrature error. Measured worst relative error over VIEWS (both
        // presets; the worst is always satin viewed 0.5 deg from the thread axis, where f_s
        // varies on a 0.5 deg scale near the opposite pole):
        //   256x128: linen 7.2e-4, satin 3.0e-3;  512x256: 4.8e-5, 1.9e-4;
        //   1024x512: 2.0e-5, 7.9e-5.
        // For ordinary views the error is O(h^2) (4x per doubling: linen at theta_o = 0 gives
        // 3.2e-5, 7.9e-6, 2.0e-6, 4.8e-7, 1.2e-7 from 256 to 4096 columns); near the axis it
        // converges unevenly but reaches ~1e-6 at 4096x2048. Tolerances: about 2x the worst.
        let tolerances = [
            (256u32, 128u32, 6e-3),
            (512, 256, 4e-4),
            (1024, 512, 1.6e-4),
        ];
        for (name, fab) in presets() {
            for (w, h, tol) in tolerances {
                let env = EnvMap::constant(w, h, [1.0; 3]);
                let dirs = EnvDirections::new(w, h);
                let mut worst = 0.0f64;
                for (to, po) in VIEWS {
                    let (frame, wo) = frame_and_view(to, po);
                    let got = brute_force_env_terms(&dirs, &env, &fab, &frame, wo);
                    let want = directional_albedo_terms(&fab, &frame, wo, Accuracy::default());
                    let r = terms_rel(&got, &want);
                    worst = worst.max(r);
                    assert_below(r, tol, format!("{name} {w}x{h} view ({to}, {po}): map {:?}, quadrature {:?}, rel {r:e} > {tol:e}", got.total(), want.total()));
                }
                println!("{name} {w}x{h}: worst rel {worst:.2e}");
            }
        }
    }

    #[test]
    fn very_broad_lobe_is_the_directional_albedo() {
        // G = exp(lambda (w.xi - 1)) lies in [e^{-2 lambda}, 1], so the lit value is bounded
        // by the albedo and e^{-2 lambda} times it.
        let lambda = 1e-4;
        for (name, fab) in presets() {
            for (to, po) in VIEWS {
                let (frame, wo) = frame_and_view(to, po);
                let albedo = directional_albedo(&fab, &frame, wo);
                let lobes = [lobe([0.3, -0.5, 0.8], lambda, [1.0; 3])];
                let lit = sg_lit(&lobes, &fab, &frame, wo, Accuracy::default());
                for k in 0..3 {
                    let lo = albedo[k] * (-2.0 * lambda).exp() * (1.0 - 1e-9);
                    let hi = albedo[k] * (1.0 + 1e-9);
                    assert!(
                        lit[k] >= lo && lit[k] <= hi,
                        "{name} view ({to}, {po}) channel {k}: sg_lit {} not in [{lo}, {hi}] (albedo {})",
                        lit[k],
                        albedo[k]
                    );
                }
            }
        }
    }

    #[test]
    fn sg_lit_matches_brute_force_on_a_sampled_sg_map() {
        // The map is G sampled at texel centres, 512 x 256; its own midpoint error bounds the
        // agreement. Lobes up to lambda = 300 (width 3.3 deg, ~5 texels). Measured worst
        // relative difference over VIEWS and both presets: broad 1.8e-4 (satin, 0.5 deg from
        // the axis; 1e-6 to 5e-5 elsewhere), two lobes 5.3e-5, sharp 6.6e-5 (sharper lobes
        // are resolved better here: f_s is smooth across them). Tolerances: about 3x.
        let (w, h) = (512, 256);
        let dirs = EnvDirections::new(w, h);
        let cases: [(&str, Vec<Lobe>, f64); 3] = [
            (
                "broad",
                vec![lobe([0.2, 1.0, 0.1], 2.0, [1.0, 0.5, 0.25])],
                5e-4,
            ),
            (
                "two lobes",
                vec![
                    lobe([0.5, 0.7, -0.4], 20.0, [3.0, 2.0, 1.0]),
                    lobe([-0.6, 0.2, 0.7], 60.0, [1.0, 1.0, 2.0]),
                ],
                2e-4,
            ),
            (
                "sharp",
                vec![lobe([0.7, 0.3, -0.5], 300.0, [50.0, 40.0, 30.0])],
                2e-4,
            ),
        ];
        for (case, lobes, tol) in &cases {
            let env = sampled_sg_map(w, h, lobes);
            for (name, fab) in presets() {
                for (to, po) in VIEWS {
                    let (frame, wo) = frame_and_view(to, po);
                    let got = sg_lit_terms(lobes, &fab, &frame, wo, Accuracy::default());
                    let want = brute_force_env_terms(&dirs, &env, &fab, &frame, wo);
                    let r = terms_rel(&got, &want);
                    assert_below(r, *tol, format!("{case} {name} view ({to}, {po}): sg_lit {:?}, map {:?}, rel {r:e} > {tol:e}", got.total(), want.total()));
                }
            }
        }
    }

    #[test]
    fn sg_lit_is_converged() {
        // Lobes: broad to sharp, placed at random, in the specular cone of the view and near
        // the thread axis.
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut worst = 0.0f64;
        for (name, fab) in presets() {
            for (to, po) in VIEWS {
                let (frame, wo) = frame_and_view(to, po);
                let cone = frame.direction(-to.to_radians(), po.to_radians() + 0.4);
                let near_axis = frame.direction(87f64.to_radians(), 1.0);
                let random = [0, 1, 2].map(|_| rng.gen_range(-1.0..1.0));
                for lambda in [1e-4, 1.0, 30.0, 2000.0, 1e4] {
                    for axis in [random, cone, near_axis, wo] {
                        let lobes = [lobe(axis, lambda, [1.0; 3])];
                        let a = sg_lit_terms(&lobes, &fab, &frame, wo, Accuracy::default());
                        let b =
                            sg_lit_terms(&lobes, &fab, &frame, wo, Accuracy::default().doubled());
                        let r = terms_rel(&a, &b);
                        worst = worst.max(r);
                        assert_below(r, 1e-5, format!("{name} view ({to}, {po}) lambda {lambda} axis {axis:?}: {:?} vs doubled {:?}, rel {r:e}", a.total(), b.total()));
                        let f = sg_lit_terms(&lobes, &fab, &frame, wo, Accuracy::FAST);
                        let r_fast = terms_rel(&a, &f);
                        assert_below(r_fast, 1e-7, format!("{name} view ({to}, {po}) lambda {lambda} axis {axis:?}: {:?} vs FAST {:?}, rel {r_fast:e}", a.total(), f.total()));
                        // Higher order on the same panels: converges exponentially (order 8
                        // is already within ~1e-10), so a missed feature would show here.
                        let c = sg_lit_terms(
                            &lobes,
                            &fab,
                            &frame,
                            wo,
                            Accuracy {
                                order: 20,
                                split: 1,
                            },
                        );
                        let r = terms_rel(&a, &c);
                        worst = worst.max(r);
                        assert_below(r, 1e-9, format!("{name} view ({to}, {po}) lambda {lambda} axis {axis:?}: {:?} vs order 20 {:?}, rel {r:e}", a.total(), c.total()));
                    }
                }
            }
        }
        println!("sg_lit worst relative change on doubling: {worst:.2e}");
    }

    #[test]
    fn sg_lit_is_rotation_invariant_and_linear() {
        // Rotating the frame, the view and the lobes together changes nothing; lobes add.
        let (frame, wo) = frame_and_view(35.0, 20.0);
        let lobes = [
            lobe([0.1, 0.9, 0.3], 15.0, [1.0, 2.0, 3.0]),
            lobe([-0.7, 0.1, 0.3], 400.0, [5.0, 1.0, 0.5]),
        ];
        let rot = |v: [f64; 3]| {
            let (s, c) = 0.7f64.sin_cos();
            [c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]]
        };
        let frame_r = FibreFrame::new(rot(frame.t), rot(frame.n)).unwrap();
        let lobes_r = lobes.map(|l| Lobe {
            axis: rot(l.axis),
            ..l
        });
        for (name, fab) in presets() {
            let a = sg_lit(&lobes, &fab, &frame, wo, Accuracy::default());
            let b = sg_lit(&lobes_r, &fab, &frame_r, rot(wo), Accuracy::default());
            let sum: Vec<[f64; 3]> = lobes
                .iter()
                .map(|l| {
                    sg_lit(
                        std::slice::from_ref(l),
                        &fab,
                        &frame,
                        wo,
                        Accuracy::default(),
                    )
                })
                .collect();
            for k in 0..3 {
                let what = format!("{name}[{k}]: {} vs rotated {}", a[k], b[k]);
                assert_below(rel(a[k], b[k]), 1e-9, what);
                let s = sum[0][k] + sum[1][k];
                let what = format!("{name}[{k}]: {} vs sum of lobes {s}", a[k]);
                assert_below(rel(a[k], s), 1e-12, what);
            }
        }
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let fab = Scattering::satin_charmeuse();
        let (frame, _) = frame_and_view(0.0, 0.0);
        let lobes = [lobe([0.0, 1.0, 0.0], 10.0, [1.0; 3])];
        // View exactly along the thread: still finite (the integrand stays bounded).
        let on_axis = sg_lit(&lobes, &fab, &frame, frame.t, Accuracy::default());
        assert!(
            on_axis.iter().all(|x| x.is_finite() && *x >= 0.0),
            "{on_axis:?}"
        );
        let nan = sg_lit(
            &lobes,
            &fab,
            &frame,
            [f64::NAN, 0.0, 0.0],
            Accuracy::default(),
        );
        assert!(nan.iter().all(|x| x.is_nan()), "{nan:?}");
        let silly = Accuracy { order: 0, split: 0 };
        let v = sg_lit(&lobes, &fab, &frame, [0.0, 0.0, 1.0], silly);
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
        assert_eq!(
            sg_lit(&[], &fab, &frame, [0.0, 0.0, 1.0], Accuracy::default()),
            [0.0; 3]
        );
    }

    /// `Integral G f_s cos(theta_i) dw` for one lobe in coordinates centred on its axis,
    /// `w = cos(a) xi + sin(a) (cos(b) e1 + sin(b) e2)`, `dw = sin(a) da db`, with `f_s`
    /// from the model's direct path ([`f_s_terms_dirs`]): independent of the fibre-frame
    /// factorisation, and efficient only for sharp lobes (the range of `a` is cut where
    /// `lambda (1 - cos a) > 60`).
    fn sharp_lobe_in_own_frame(
        l: &Lobe,
        fab: &Scattering,
        frame: &FibreFrame,
        wo: [f64; 3],
    ) -> Terms {
        let xi = l.axis;
        let helper = if xi[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = FibreFrame::new(xi, helper).unwrap().n;
        let e2 = FibreFrame::new(xi, helper).unwrap().b;
        let a_max = (1.0 - 60.0 / l.sharpness).acos();
        let s = l.sharpness.sqrt().recip();
        let mut breaks = Breaks::new(0.0, a_max);
        breaks.graded(0.0, 0.25 * s, a_max);
        let breaks = breaks.finish(0.5 * s);
        let rule = GaussLegendre::new(24);
        let nb = 720;
        let mut out = Terms::default();
        for_each_panel(&breaks, 1, |lo, hi| {
            rule.for_each_node(lo, hi, |a, wa| {
                let g = (-2.0 * l.sharpness * (0.5 * a).sin().powi(2)).exp();
                for kb in 0..nb {
                    let b = 2.0 * PI * kb as f64 / nb as f64;
                    let (sa, ca) = a.sin_cos();
                    let (sb, cb) = b.sin_cos();
                    let w: [f64; 3] =
                        std::array::from_fn(|k| ca * xi[k] + sa * (cb * e1[k] + sb * e2[k]));
                    let cos_i = frame.angles(w).theta.cos();
                    let weight = wa * (2.0 * PI / nb as f64) * sa * g * cos_i;
                    let f = f_s_terms_dirs(fab, frame, w, wo);
                    out.add(&f.scaled(l.amplitude.map(|m| m * weight)));
                }
            });
        });
        out
    }

    #[test]
    fn sharp_lobes_match_integration_around_their_axis() {
        let mut worst = 0.0f64;
        for (name, fab) in presets() {
            for (to, po) in [(30.0, 40.0), (-85.0, 100.0), (88.0, 10.0)] {
                let (frame, wo) = frame_and_view(to, po);
                let cone = frame.direction(-to.to_radians() + 0.01, po.to_radians() + 0.4);
                let near_axis = frame.direction(87f64.to_radians(), 1.0);
                let other = frame.direction(-0.3, 2.0);
                for lambda in [2000.0, 1e4] {
                    for axis in [cone, near_axis, other] {
                        let l = lobe(axis, lambda, [1.0, 2.0, 0.5]);
                        let got = sg_lit_terms(&[l], &fab, &frame, wo, Accuracy::default());
                        let want = sharp_lobe_in_own_frame(&l, &fab, &frame, wo);
                        let r = terms_rel(&got, &want);
                        worst = worst.max(r);
                        // Measured worst: 1.3e-8 (the own-frame rule's error).
                        assert_below(r, 1e-7, format!("{name} view ({to}, {po}) lambda {lambda} axis {axis:?}: sg_lit {:?}, own frame {:?}, rel {r:e}", got.total(), want.total()));
                    }
                }
            }
        }
        println!("sharp lobes vs own-frame integration: worst rel {worst:.2e}");
    }

    /// Timings (run with `--ignored --nocapture`).
    #[test]
    #[ignore]
    fn timing_report() {
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for k in 0..1000 {
            acc += super::super::azimuthal::n_p(5, 10f64.powf(k as f64 * 6e-3), 0.003 * k as f64);
        }
        println!(
            "n_p: {:.1} us/call ({acc:.3})",
            t.elapsed().as_secs_f64() * 1e3
        );
        let env = EnvMap::constant(256, 128, [1.0; 3]);
        let dirs = EnvDirections::new(256, 128);
        for (name, fab) in presets() {
            let (frame, wo) = frame_and_view(30.0, 40.0);
            let t = std::time::Instant::now();
            let n = 20;
            let mut acc = 0.0;
            for _ in 0..n {
                acc += brute_force_env_terms(&dirs, &env, &fab, &frame, wo).total()[0];
            }
            println!(
                "{name}: brute_force_env 256x128 {:.2} ms/call ({acc:.3})",
                t.elapsed().as_secs_f64() * 1e3 / n as f64
            );
            for lambda in [1e-4, 30.0, 2000.0] {
                for (to, po) in [(30.0, 40.0), (85.0, 10.0)] {
                    let (frame, wo) = frame_and_view(to, po);
                    let lobes = [lobe([0.3, 0.8, -0.2], lambda, [1.0; 3])];
                    let t = std::time::Instant::now();
                    let v = sg_lit(&lobes, &fab, &frame, wo, Accuracy::default());
                    println!(
                        "{name}: sg_lit lambda {lambda} view ({to}, {po}) {:.2} ms/lobe ({:.4e})",
                        t.elapsed().as_secs_f64() * 1e3,
                        v[0]
                    );
                }
            }
            let lobes = [lobe([0.3, 0.8, -0.2], 30.0, [1.0; 3])];
            let t = std::time::Instant::now();
            let v = sg_lit(&lobes, &fab, &frame, wo, Accuracy::FAST);
            println!(
                "{name}: sg_lit FAST lambda 30 {:.2} ms/lobe ({:.4e})",
                t.elapsed().as_secs_f64() * 1e3,
                v[0]
            );
            let t = std::time::Instant::now();
            let v = directional_albedo(&fab, &frame, wo);
            println!(
                "{name}: directional_albedo {:.2} ms ({:.4e})",
                t.elapsed().as_secs_f64() * 1e3,
                v[0]
            );
        }
    }
}
