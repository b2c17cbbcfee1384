//! The microcylinder scattering function of docs/method.md §1–2, in f64.
//!
//! Sadeghi, Bisker, De Deken, Jensen: "A Practical Microcylinder Appearance Model for Cloth
//! Rendering", ACM TOG 32(2), 2013 (§4 of that paper: "Scattering from a single thread").
//! One thread's scattering function (the sgcloth paper's setting); threads, tangent curves
//! and shadowing-masking build on it in [`super::full`].
//!
//! Angles are measured in the fibre frame of [`FibreFrame`]: `theta` from the normal plane of
//! the thread (`sin theta = w . t`), `phi` around the thread, 0 at `n`. The model depends on
//! the azimuth only through `c = cos(phi_d / 2) >= 0`; the functions taking `phi_d` wrap it
//! into `[-pi, pi]` first, so any representative of the angle gives the same value.

use std::f64::consts::PI;

use crate::fabric::{FresnelMode, Scattering};
use crate::model::fresnel::{fresnel_r, fresnel_r_exact, fresnel_t, fresnel_t_exact};
use crate::model::terms::{PerTerm, Term, Terms};

/// An orthonormal frame around a thread: unit tangent `t`, unit normal `n` orthogonal to
/// `t`, and `b = t x n` (docs/method.md §1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FibreFrame {
    /// Unit thread tangent.
    pub t: [f64; 3],
    /// Unit surface normal made orthogonal to `t`; `phi = 0` here.
    pub n: [f64; 3],
    /// `t x n`; `phi = pi / 2` here.
    pub b: [f64; 3],
}

/// Fibre-frame angles of a direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Angles {
    /// Longitudinal angle from the normal plane, `asin(w . t)`, in `[-pi/2, pi/2]`.
    pub theta: f64,
    /// Azimuth `atan2(w . b, w . n)`, in `[-pi, pi]`.
    pub phi: f64,
}

/// Smallest `|n_perp| / |n|` accepted: below it the normal is taken as parallel to the
/// tangent, where its orthogonal part is mostly rounding error.
const MIN_NORMAL_SINE: f64 = 1e-6;

impl FibreFrame {
    /// Orthonormalises a tangent and a normal, neither of which need be unit or orthogonal:
    /// `t := t / |t|`, `n := normalize(n - (n . t) t)`, `b = t x n`. `None` when either is
    /// zero or not finite, or when the normal is (within `1e-6` in sine) parallel to the
    /// tangent.
    pub fn new(tangent: [f64; 3], normal: [f64; 3]) -> Option<Self> {
        let t = normalize(tangent)?;
        let n_len = norm(normal);
        if !(n_len.is_finite() && n_len > 0.0) {
            return None;
        }
        let n_unit = normal.map(|x| x / n_len);
        // Gram–Schmidt twice: the second pass removes the rounding left by the first when the
        // two vectors are nearly parallel.
        let mut n_perp = sub(n_unit, scale(t, dot(n_unit, t)));
        if norm(n_perp) < MIN_NORMAL_SINE {
            return None;
        }
        n_perp = sub(n_perp, scale(t, dot(n_perp, t)));
        let n = normalize(n_perp)?;
        let b = cross(t, n);
        Some(FibreFrame { t, n, b })
    }

    /// Fibre angles of a direction `w`. `w` need not be unit: `theta` is computed as
    /// `atan2(w . t, |w - (w . t) t|)`, which equals `asin(w . t)` for unit `w` and keeps full
    /// precision near the thread axis. A zero vector gives `theta = phi = 0`; a non-finite
    /// one gives NaN.
    pub fn angles(&self, w: [f64; 3]) -> Angles {
        let (wt, wn, wb) = (dot(w, self.t), dot(w, self.n), dot(w, self.b));
        Angles {
            theta: wt.atan2(wn.hypot(wb)),
            phi: wb.atan2(wn),
        }
    }

    /// The unit direction with fibre angles `(theta, phi)`:
    /// `sin(theta) t + cos(theta) (cos(phi) n + sin(phi) b)`.
    pub fn direction(&self, theta: f64, phi: f64) -> [f64; 3] {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        let mut w = [0.0; 3];
        for (k, wk) in w.iter_mut().enumerate() {
            *wk = st * self.t[k] + ct * (cp * self.n[k] + sp * self.b[k]);
        }
        w
    }
}

/// Wraps an angle into `[-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    if (-PI..=PI).contains(&a) {
        a
    } else {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }
}

/// `c = cos(phi_d / 2)` for `phi_d` wrapped into `[-pi, pi]`, hence `c >= 0`.
pub fn cos_half_phi_d(phi_d: f64) -> f64 {
    (0.5 * wrap_angle(phi_d)).cos().max(0.0)
}

/// Unit-area Gaussian `g(gamma, a) = exp(-a^2 / (2 gamma^2)) / (sqrt(2 pi) gamma)`, `gamma`
/// the standard deviation in radians (Sadeghi et al. 2013, eq. 6 and 11).
pub fn gaussian(gamma: f64, a: f64) -> f64 {
    (-a * a / (2.0 * gamma * gamma)).exp() / ((2.0 * PI).sqrt() * gamma)
}

/// A fabric's Fresnel term, ready to evaluate at incidence cosines `x`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fresnel {
    mode: FresnelMode,
    eta: f64,
    f0: f64,
}

impl Fresnel {
    /// The Fresnel term of `fabric` ([`Scattering::fresnel`]).
    pub fn of(fabric: &Scattering) -> Self {
        Fresnel {
            mode: fabric.fresnel,
            eta: fabric.eta,
            f0: fabric.f0(),
        }
    }

    /// Reflectance `F_r(x)`.
    #[inline]
    pub fn r(&self, x: f64) -> f64 {
        match self.mode {
            FresnelMode::Schlick => fresnel_r(self.f0, x),
            FresnelMode::Exact => fresnel_r_exact(self.eta, x),
        }
    }

    /// Transmittance `F_t(x) = 1 - F_r(x)`, precise near grazing incidence.
    #[inline]
    pub fn t(&self, x: f64) -> f64 {
        match self.mode {
            FresnelMode::Schlick => fresnel_t(self.f0, x),
            FresnelMode::Exact => fresnel_t_exact(self.eta, x),
        }
    }
}

/// The parts of the model that depend only on `(theta_i, theta_o)`, so that integrators can
/// evaluate them once per longitudinal node and sweep the azimuth cheaply.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Longitudinal {
    /// `cos(theta_d)`.
    pub cos_theta_d: f64,
    /// Per part, what multiplies its azimuthal factor (`F_r c` for the surface, `F_t^2` for
    /// the volume parts, [`azimuthal_factors`]) and its tint: `g(gamma_s, theta_h) /
    /// cos^2(theta_d)`, `(1 - k_d) g(gamma_v, theta_h) / (cos theta_i + cos theta_o) /
    /// cos^2(theta_d)` and `k_d / (cos theta_i + cos theta_o) / cos^2(theta_d)`.
    pub parts: PerTerm<f64>,
}

impl Longitudinal {
    /// Factors for incident `theta_i` and outgoing `theta_o`, given their cosines.
    pub fn with_cosines(
        fabric: &Scattering,
        theta_i: f64,
        theta_o: f64,
        cos_theta_i: f64,
        cos_theta_o: f64,
    ) -> Self {
        let theta_h = 0.5 * (theta_i + theta_o);
        let theta_d = 0.5 * (theta_i - theta_o);
        let cos_theta_d = theta_d.cos();
        let inv_cos2_d = 1.0 / (cos_theta_d * cos_theta_d);
        let inv_sum = 1.0 / (cos_theta_i + cos_theta_o);
        Longitudinal {
            cos_theta_d,
            parts: PerTerm::from_fn(|term| match term {
                Term::Surface => gaussian(fabric.gamma_s, theta_h) * inv_cos2_d,
                Term::VolumeGaussian => {
                    (1.0 - fabric.kd) * gaussian(fabric.gamma_v, theta_h) * inv_sum * inv_cos2_d
                }
                Term::VolumeIsotropic => fabric.kd * inv_sum * inv_cos2_d,
            }),
        }
    }
}

/// The azimuthal factors at `c = cos(phi_d / 2)`: `(F_r c, F_t^2)` with `x = cos(theta_d) c`.
#[inline]
pub(crate) fn azimuthal_factors(fresnel: &Fresnel, cos_theta_d: f64, c: f64) -> (f64, f64) {
    let x = cos_theta_d * c;
    let ft = fresnel.t(x);
    (fresnel.r(x) * c, ft * ft)
}

/// Of the azimuthal factors `(F_r c, F_t^2)` of [`azimuthal_factors`] (or of their
/// integrals), the one that multiplies `term`: `F_r c` the surface, `F_t^2` the volume parts.
#[inline]
pub(crate) fn azimuthal_factor(term: Term, (surface, volume): (f64, f64)) -> f64 {
    if term.is_volume() {
        volume
    } else {
        surface
    }
}

/// Surface reflection `f_rs = F_r(eta, x) cos(phi_d / 2) g(gamma_s, theta_h)` (Sadeghi et
/// al. 2013, eq. 6: specular reflection off the cylinder's surface, with the `cos(phi_d/2)`
/// factor of the cylinder's azimuthal distribution of normals). Not yet divided by
/// `cos^2(theta_d)`.
pub fn f_rs(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> f64 {
    let c = cos_half_phi_d(phi_d);
    let theta_h = 0.5 * (theta_i + theta_o);
    let x = (0.5 * (theta_i - theta_o)).cos() * c;
    Fresnel::of(fabric).r(x) * c * gaussian(fabric.gamma_s, theta_h)
}

/// Common factor of the volume parts: `F_t^2 A / (cos theta_i + cos theta_o)`.
fn volume_common(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> [f64; 3] {
    let c = cos_half_phi_d(phi_d);
    let x = (0.5 * (theta_i - theta_o)).cos() * c;
    let ft = Fresnel::of(fabric).t(x);
    let s = ft * ft / (theta_i.cos() + theta_o.cos());
    fabric.albedo.map(|a| a * s)
}

/// Gaussian part of volume scattering,
/// `F_t^2 (1 - k_d) g(gamma_v, theta_h) A / (cos theta_i + cos theta_o)` (Sadeghi et al.
/// 2013, eq. 11: light refracted into the thread, forward-scattered in a lobe of width
/// `gamma_v`, refracted out). Not yet divided by `cos^2(theta_d)`.
pub fn f_rv_gaussian(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> [f64; 3] {
    let g = (1.0 - fabric.kd) * gaussian(fabric.gamma_v, 0.5 * (theta_i + theta_o));
    volume_common(fabric, theta_i, theta_o, phi_d).map(|v| v * g)
}

/// Isotropic part of volume scattering, `F_t^2 k_d A / (cos theta_i + cos theta_o)` (Sadeghi
/// et al. 2013, eq. 11: the fraction `k_d` scattered isotropically inside the thread). Not
/// yet divided by `cos^2(theta_d)`.
pub fn f_rv_isotropic(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> [f64; 3] {
    volume_common(fabric, theta_i, theta_o, phi_d).map(|v| v * fabric.kd)
}

/// Volume scattering `f_rv = F_t^2 ((1 - k_d) g(gamma_v, theta_h) + k_d) A /
/// (cos theta_i + cos theta_o)` (Sadeghi et al. 2013, eq. 11). Not yet divided by
/// `cos^2(theta_d)`.
pub fn f_rv(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> [f64; 3] {
    let g = (1.0 - fabric.kd) * gaussian(fabric.gamma_v, 0.5 * (theta_i + theta_o)) + fabric.kd;
    volume_common(fabric, theta_i, theta_o, phi_d).map(|v| v * g)
}

/// The parts of `f_s`, each divided by `cos^2(theta_d)` (see [`Term`]).
pub fn f_s_terms(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> Terms {
    let inv_cos2_d = 1.0 / (0.5 * (theta_i - theta_o)).cos().powi(2);
    Terms::from_fn(|term| match term {
        Term::Surface => [f_rs(fabric, theta_i, theta_o, phi_d) * inv_cos2_d; 3],
        Term::VolumeGaussian => {
            f_rv_gaussian(fabric, theta_i, theta_o, phi_d).map(|v| v * inv_cos2_d)
        }
        Term::VolumeIsotropic => {
            f_rv_isotropic(fabric, theta_i, theta_o, phi_d).map(|v| v * inv_cos2_d)
        }
    })
}

/// [`f_s_terms`] with `F_r = F_t = 1` (the fresnel effect off).
pub fn f_s_terms_without_fresnel(
    fabric: &Scattering,
    theta_i: f64,
    theta_o: f64,
    phi_d: f64,
) -> Terms {
    let inv_cos2_d = 1.0 / (0.5 * (theta_i - theta_o)).cos().powi(2);
    let c = cos_half_phi_d(phi_d);
    let theta_h = 0.5 * (theta_i + theta_o);
    let volume = inv_cos2_d / (theta_i.cos() + theta_o.cos());
    Terms::from_fn(|term| match term {
        Term::Surface => [c * gaussian(fabric.gamma_s, theta_h) * inv_cos2_d; 3],
        Term::VolumeGaussian => {
            let g = (1.0 - fabric.kd) * gaussian(fabric.gamma_v, theta_h) * volume;
            fabric.albedo.map(|a| a * g)
        }
        Term::VolumeIsotropic => fabric.albedo.map(|a| a * fabric.kd * volume),
    })
}

/// The scattering function `f_s = (f_rs + f_rv) / cos^2(theta_d)` (Sadeghi et al. 2013,
/// eq. 4), RGB.
///
/// Finite and non-negative for every pair of directions except where
/// `cos theta_i + cos theta_o = 0` (both on the thread axis) or `cos theta_d = 0` (the two
/// ends of the axis), where it is infinite. The integrand of equation (1), `f_s cos^2 theta_i`
/// in `(theta, phi)`, stays bounded as long as `theta_o` is not on the axis.
pub fn f_s(fabric: &Scattering, theta_i: f64, theta_o: f64, phi_d: f64) -> [f64; 3] {
    f_s_terms(fabric, theta_i, theta_o, phi_d).total()
}

/// The parts of `f_s` between world-space directions `wi` (toward the light) and `wo` (toward
/// the viewer) in the fibre frame `frame`.
pub fn f_s_terms_dirs(
    fabric: &Scattering,
    frame: &FibreFrame,
    wi: [f64; 3],
    wo: [f64; 3],
) -> Terms {
    let i = frame.angles(wi);
    let o = frame.angles(wo);
    f_s_terms(fabric, i.theta, o.theta, i.phi - o.phi)
}

/// `f_s` between world-space directions `wi` (toward the light) and `wo` (toward the viewer)
/// in the fibre frame `frame`; neither need be unit.
pub fn f_s_dirs(fabric: &Scattering, frame: &FibreFrame, wi: [f64; 3], wo: [f64; 3]) -> [f64; 3] {
    f_s_terms_dirs(fabric, frame, wi, wo).total()
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    a[0].hypot(a[1]).hypot(a[2])
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|x| x * s)
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Two unit vectors `(e1, e2)` completing the unit `axis` to a right-handed frame, `e1` the
/// component of x (or of y, near the x axis) perpendicular to it, `e2 = axis x e1`: the
/// shaders' choice (`any_perpendicular` of `glsl/include/common.glsl`).
pub(crate) fn perpendicular_frame(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if axis[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let h = dot(helper, axis);
    let e1 = normalize(std::array::from_fn(|k| helper[k] - h * axis[k])).unwrap_or([0.0, 0.0, 1.0]);
    (e1, cross(axis, e1))
}

/// `a / |a|`, or `None` for a zero or non-finite vector.
pub(crate) fn normalize(a: [f64; 3]) -> Option<[f64; 3]> {
    let len = norm(a);
    if len.is_finite() && len > 0.0 {
        let u = a.map(|x| x / len);
        u.iter().all(|x| x.is_finite()).then_some(u)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn fabrics() -> [(&'static str, Scattering); 2] {
        [
            ("linen-plain", Scattering::linen_plain()),
            ("satin-charmeuse", Scattering::satin_charmeuse()),
        ]
    }

    fn random_unit(rng: &mut impl Rng) -> [f64; 3] {
        loop {
            let v = [0, 1, 2].map(|_| rng.gen_range(-1.0..1.0));
            let l = norm(v);
            if l > 0.1 && l <= 1.0 {
                return v.map(|x| x / l);
            }
        }
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()) || (a - b).abs() < 1e-300
    }

    #[test]
    fn glsl_term_indices_match_the_enum() {
        let source = include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/glsl/include/terms.glsl"
        ));
        let defines: Vec<(&str, usize)> = source
            .lines()
            .filter_map(|line| {
                let mut words = line.strip_prefix("#define TERM_")?.split_whitespace();
                let name = words.next()?;
                let value = words.next()?.parse().ok()?;
                Some((name, value))
            })
            .collect();
        let mut want: Vec<(String, usize)> = Term::ALL
            .iter()
            .map(|t| (t.name().to_uppercase(), t.index()))
            .collect();
        want.push(("COUNT".to_owned(), Term::COUNT));
        let got: Vec<(String, usize)> = defines
            .iter()
            .map(|(name, value)| (name.to_string(), *value))
            .collect();
        assert_eq!(got, want, "TERM_* of glsl/include/terms.glsl against Term");
    }

    #[test]
    fn terms_are_indexed_by_term() {
        for (k, term) in Term::ALL.into_iter().enumerate() {
            assert_eq!(term.index(), k, "{term:?}");
        }
        let t = Terms::from_fn(|term| [term.index() as f64 + 1.0; 3]);
        assert_eq!(t.total(), [6.0; 3]);
        assert_eq!(t[Term::VolumeGaussian], [2.0; 3]);
        assert_eq!(
            t.scaled([1.0, 2.0, 0.5])[Term::VolumeIsotropic],
            [3.0, 6.0, 1.5]
        );
        let mut sum = t;
        sum.add(&t);
        assert_eq!(sum.parts()[2], ("volume_isotropic", [6.0; 3]));
    }

    #[test]
    fn frame_is_orthonormal_and_right_handed() {
        let f = FibreFrame::new([2.0, 0.1, 0.0], [0.3, 5.0, 0.2]).unwrap();
        for (name, v) in [("t", f.t), ("n", f.n), ("b", f.b)] {
            assert!((norm(v) - 1.0).abs() < 1e-15, "|{name}| = {}", norm(v));
        }
        assert!(dot(f.t, f.n).abs() < 1e-15, "t.n = {}", dot(f.t, f.n));
        assert!(dot(f.t, f.b).abs() < 1e-15, "t.b = {}", dot(f.t, f.b));
        assert!(dot(f.n, f.b).abs() < 1e-15, "n.b = {}", dot(f.n, f.b));
        assert!(dot(cross(f.t, f.n), f.b) > 0.999_999);
        // Nearly parallel but accepted: the frame is still orthonormal.
        let f = FibreFrame::new([1.0, 0.0, 0.0], [1.0, 1e-5, 0.0]).unwrap();
        assert!(
            dot(f.t, f.n).abs() < 1e-15 && (f.n[1] - 1.0).abs() < 1e-15,
            "{f:?}"
        );
    }

    #[test]
    fn degenerate_frames_are_rejected() {
        let cases = [
            ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            ([1.0, 0.0, 0.0], [3.0, 0.0, 0.0]),
            ([1.0, 0.0, 0.0], [-1.0, 1e-9, 0.0]),
            ([f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([1.0, 0.0, 0.0], [0.0, f64::INFINITY, 0.0]),
            ([f64::MAX, f64::MAX, 0.0], [0.0, 0.0, 1.0]),
        ];
        for (t, n) in cases {
            assert!(
                FibreFrame::new(t, n).is_none(),
                "t={t:?} n={n:?} gave {:?}",
                FibreFrame::new(t, n)
            );
        }
        // Tiny but valid vectors are fine.
        assert!(FibreFrame::new([1e-200, 0.0, 0.0], [0.0, 1e-200, 0.0]).is_some());
    }

    #[test]
    fn angles_round_trip_through_direction() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let f = FibreFrame::new([0.3, 0.9, -0.2], [0.0, 0.1, 1.0]).unwrap();
        for _ in 0..1000 {
            let w = random_unit(&mut rng);
            let a = f.angles(w);
            assert!((a.theta - dot(w, f.t).clamp(-1.0, 1.0).asin()).abs() < 1e-12);
            let back = f.direction(a.theta, a.phi);
            for k in 0..3 {
                assert!((back[k] - w[k]).abs() < 1e-14, "w={w:?} back={back:?}");
            }
        }
        let a = f.angles(f.n);
        assert!(a.theta.abs() < 1e-15 && a.phi.abs() < 1e-15, "{a:?}");
        let a = f.angles(f.b);
        assert!((a.phi - PI / 2.0).abs() < 1e-15, "{a:?}");
    }

    #[test]
    fn phi_d_is_wrapped() {
        let fab = Scattering::linen_plain();
        for phi_d in [0.3, 2.9, -3.1] {
            let a = f_s(&fab, 0.2, -0.4, phi_d);
            for k in [-2.0, -1.0, 1.0, 3.0] {
                let b = f_s(&fab, 0.2, -0.4, phi_d + 2.0 * PI * k);
                for c in 0..3 {
                    assert!(
                        close(a[c], b[c], 1e-12),
                        "phi_d={phi_d} k={k}: {a:?} vs {b:?}"
                    );
                }
            }
        }
        assert!((wrap_angle(3.0 * PI + 0.25) - (-PI + 0.25)).abs() < 1e-14);
        assert!(cos_half_phi_d(PI) >= 0.0 && cos_half_phi_d(-PI) >= 0.0);
    }

    #[test]
    fn terms_sum_to_f_s_and_match_the_formula() {
        for (name, fab) in fabrics() {
            let (ti, to, pd) = (0.3f64, -0.1f64, 0.7f64);
            let t = f_s_terms(&fab, ti, to, pd);
            // Written out from docs/method.md §2, independently of the helpers.
            let c = (pd / 2.0).cos();
            let td = (ti - to) / 2.0;
            let th = (ti + to) / 2.0;
            let x = td.cos() * c;
            let f0 = ((fab.eta - 1.0) / (fab.eta + 1.0)).powi(2);
            let fr = f0 + (1.0 - f0) * (1.0 - x).powi(5);
            let ft = 1.0 - fr;
            let g = |gm: f64| (-th * th / (2.0 * gm * gm)).exp() / ((2.0 * PI).sqrt() * gm);
            let c2 = td.cos().powi(2);
            let surf = fr * c * g(fab.gamma_s) / c2;
            for k in 0..3 {
                let vg = ft * ft * (1.0 - fab.kd) * g(fab.gamma_v) * fab.albedo[k]
                    / (ti.cos() + to.cos())
                    / c2;
                let vi = ft * ft * fab.kd * fab.albedo[k] / (ti.cos() + to.cos()) / c2;
                let pairs = [
                    ("surface", t[Term::Surface][k], surf),
                    ("volume_gaussian", t[Term::VolumeGaussian][k], vg),
                    ("volume_isotropic", t[Term::VolumeIsotropic][k], vi),
                    ("total", f_s(&fab, ti, to, pd)[k], surf + vg + vi),
                    ("f_rv", f_rv(&fab, ti, to, pd)[k], (vg + vi) * c2),
                ];
                for (part, got, want) in pairs {
                    assert!(
                        close(got, want, 1e-12),
                        "{name} {part}[{k}]: got {got}, want {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn f_s_is_reciprocal_non_negative_and_finite() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for (name, fab) in fabrics() {
            let frame = FibreFrame::new(random_unit(&mut rng), random_unit(&mut rng)).unwrap();
            for _ in 0..20_000 {
                let wi = random_unit(&mut rng);
                let wo = random_unit(&mut rng);
                let a = f_s_dirs(&fab, &frame, wi, wo);
                let b = f_s_dirs(&fab, &frame, wo, wi);
                for k in 0..3 {
                    assert!(
                        a[k].is_finite() && a[k] >= 0.0,
                        "{name}: f_s({wi:?}, {wo:?})[{k}] = {}",
                        a[k]
                    );
                    assert!(
                        close(a[k], b[k], 1e-12),
                        "{name}: f_s(wi,wo)[{k}] = {} but f_s(wo,wi)[{k}] = {}",
                        a[k],
                        b[k]
                    );
                }
            }
        }
    }

    #[test]
    fn f_s_is_finite_near_the_thread_axis() {
        for (name, fab) in fabrics() {
            for eps in [1e-3, 1e-6, 1e-9] {
                let th = PI / 2.0 - eps;
                for (ti, to) in [(th, th), (th, -th), (-th, 0.2), (0.0, th)] {
                    for pd in [0.0, 1.0, PI] {
                        let t = f_s_terms(&fab, ti, to, pd);
                        for (part, v) in t.parts() {
                            assert!(
                                v.iter().all(|x| x.is_finite() && *x >= 0.0),
                                "{name} {part} at ti={ti} to={to} pd={pd}: {v:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn fresnel_limits() {
        let f0 = Scattering::linen_plain().f0();
        assert!((f0 - (0.46f64 / 2.46).powi(2)).abs() < 1e-15);
        assert!((fresnel_r(f0, 1.0) - f0).abs() < 1e-15);
        assert!((fresnel_r(f0, 0.0) - 1.0).abs() < 1e-15 && fresnel_t(f0, 0.0) == 0.0);
        for x in [1e-12, 0.1, 0.5, 0.9] {
            let s = fresnel_r(f0, x) + fresnel_t(f0, x);
            assert!((s - 1.0).abs() < 1e-15, "F_r + F_t = {s} at x = {x}");
        }
        // No cancellation at grazing incidence: F_t ~ 5 (1 - F0) x.
        let x = 1e-12;
        let want = 5.0 * (1.0 - f0) * x;
        assert!(
            close(fresnel_t(f0, x), want, 1e-9),
            "F_t({x}) = {}, want {want}",
            fresnel_t(f0, x)
        );
    }

    #[test]
    fn gaussian_has_unit_area() {
        let gamma = 2.5f64.to_radians();
        let rule = crate::model::quadrature::GaussLegendre::new(40);
        let area: f64 = (-10..10)
            .map(|k| {
                let a = k as f64 * gamma;
                rule.integrate(a, a + gamma, |x| gaussian(gamma, x))
            })
            .sum();
        assert!((area - 1.0).abs() < 1e-12, "area {area}");
    }
}
