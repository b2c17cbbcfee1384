//! Fabric parameters of the Sadeghi microcylinder model (docs/method.md §2).

use crate::error::{Error, Result};
use crate::reference::model::{fresnel_r_exact, fresnel_t_exact};
use crate::reference::quadrature::GaussLegendre;

/// Which Fresnel reflectance `F_r(eta, x)` the model uses (docs/method.md §2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FresnelMode {
    /// Schlick's `F0 + (1 - F0)(1 - x)^5` (the sgcloth paper; the default).
    #[default]
    Schlick,
    /// The unpolarised dielectric Fresnel of a smooth interface from air into `eta` (Sadeghi
    /// et al. 2013); the SG path uses a degree-5 polynomial fitted to it
    /// ([`Fabric::fresnel_polynomial`]).
    Exact,
}

/// Names of the Fresnel modes, for help texts and errors.
pub const FRESNEL_NAMES: [&str; 2] = ["schlick", "exact"];

impl FresnelMode {
    /// The mode by name (`schlick` or `exact`); the error names the value.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "schlick" => Ok(FresnelMode::Schlick),
            "exact" => Ok(FresnelMode::Exact),
            _ => Err(Error::param(
                "fresnel",
                name,
                format!("unknown Fresnel mode; known: {}", FRESNEL_NAMES.join(", ")),
            )),
        }
    }

    /// The mode's name.
    pub const fn name(self) -> &'static str {
        match self {
            FresnelMode::Schlick => "schlick",
            FresnelMode::Exact => "exact",
        }
    }
}

/// Degree of the polynomial in `x` the SG path uses for `F_r` ([`Fabric::fresnel_polynomial`]):
/// `F_t^2` is then of degree 10, the table's highest power.
pub const FRESNEL_DEGREE: usize = 5;

/// Parameters of one thread's scattering function.
///
/// Sadeghi, Bisker, De Deken, Jensen: "A Practical Microcylinder Appearance Model for Cloth
/// Rendering", ACM TOG 32(2), 2013, with the values of the sgcloth paper's Table 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fabric {
    /// Refractive index `eta` (> 1).
    pub eta: f64,
    /// RGB volume albedo `A`, each in [0, 1].
    pub albedo: [f64; 3],
    /// Isotropic scattering fraction `k_d` in [0, 1].
    pub kd: f64,
    /// Surface reflection width `gamma_s` (standard deviation), radians.
    pub gamma_s: f64,
    /// Volume scattering width `gamma_v` (standard deviation), radians.
    pub gamma_v: f64,
    /// The Fresnel term.
    pub fresnel: FresnelMode,
}

/// Smallest Gaussian width accepted, degrees (1 / (4 gamma^2) stays far inside fp32).
pub const MIN_WIDTH_DEG: f64 = 0.01;

/// Names of the built-in presets, for help texts.
pub const PRESET_NAMES: [&str; 2] = ["linen-plain", "satin-charmeuse"];

impl Fabric {
    /// Linen Plain (Table 1).
    pub fn linen_plain() -> Self {
        Fabric {
            eta: 1.46,
            albedo: [0.2, 0.8, 1.0],
            kd: 0.3,
            gamma_s: 12f64.to_radians(),
            gamma_v: 24f64.to_radians(),
            fresnel: FresnelMode::Schlick,
        }
    }

    /// Polyester Satin Charmeuse (Table 1).
    pub fn satin_charmeuse() -> Self {
        Fabric {
            eta: 1.539,
            albedo: [1.0, 0.37, 0.3],
            kd: 0.1,
            gamma_s: 2.5f64.to_radians(),
            gamma_v: 5f64.to_radians(),
            fresnel: FresnelMode::Schlick,
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "linen-plain" => Ok(Self::linen_plain()),
            "satin-charmeuse" => Ok(Self::satin_charmeuse()),
            _ => Err(Error::param(
                "fabric",
                name,
                format!("unknown preset; known: {}", PRESET_NAMES.join(", ")),
            )),
        }
    }

    /// A custom fabric, widths in degrees, validated.
    pub fn from_degrees(
        eta: f64,
        albedo: [f64; 3],
        kd: f64,
        gamma_s_deg: f64,
        gamma_v_deg: f64,
    ) -> Result<Self> {
        let f = Fabric {
            eta,
            albedo,
            kd,
            gamma_s: gamma_s_deg.to_radians(),
            gamma_v: gamma_v_deg.to_radians(),
            fresnel: FresnelMode::Schlick,
        };
        f.validate()?;
        Ok(f)
    }

    /// Checks every parameter's range; the error names the parameter and value.
    pub fn validate(&self) -> Result<()> {
        if !(self.eta.is_finite() && self.eta > 1.0) {
            return Err(Error::param(
                "eta",
                self.eta,
                "refractive index must be finite and > 1",
            ));
        }
        for (c, a) in ["R", "G", "B"].iter().zip(self.albedo) {
            if !(0.0..=1.0).contains(&a) {
                return Err(Error::param(
                    &format!("albedo.{c}"),
                    a,
                    "albedo must lie in [0, 1]",
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.kd) {
            return Err(Error::param("kd", self.kd, "k_d must lie in [0, 1]"));
        }
        for (name, g) in [("gamma-s", self.gamma_s), ("gamma-v", self.gamma_v)] {
            let deg = g.to_degrees();
            if !(MIN_WIDTH_DEG..=90.0).contains(&deg) {
                return Err(Error::param(
                    name,
                    format!("{deg} deg"),
                    format!("Gaussian width must lie in [{MIN_WIDTH_DEG}, 90] degrees"),
                ));
            }
        }
        Ok(())
    }

    /// The shaders' packing: `albedo_kd = (A, k_d)` and `fabric = (F0, gamma_s, gamma_v,
    /// eta_exact)`, `eta_exact` being `eta` with [`FresnelMode::Exact`] and 0 with Schlick (the
    /// reference and Monte Carlo passes evaluate the exact Fresnel where it is positive).
    pub fn gpu_params(&self) -> ([f32; 4], [f32; 4]) {
        let a = self.albedo.map(|x| x as f32);
        (
            [a[0], a[1], a[2], self.kd as f32],
            [
                self.f0() as f32,
                self.gamma_s as f32,
                self.gamma_v as f32,
                match self.fresnel {
                    FresnelMode::Schlick => 0.0,
                    FresnelMode::Exact => self.eta as f32,
                },
            ],
        )
    }

    /// Schlick's normal-incidence reflectance `F0 = ((eta - 1) / (eta + 1))^2`.
    pub fn f0(&self) -> f64 {
        let r = (self.eta - 1.0) / (self.eta + 1.0);
        r * r
    }

    /// The coefficients `b_0 .. b_5` of `F_r(x) = sum_k b_k x^k` that the SG path integrates
    /// in closed form (docs/method.md §3), `b_0 = 1` exactly (so `F_t = 1 - F_r` has no
    /// constant term). Schlick: the expansion of `F0 + (1 - F0)(1 - x)^5`,
    /// `b_k = (1 - F0) C(5, k) (-1)^k` for `k >= 1`. Exact: the least-squares fit on `[0, 1]`
    /// to the exact Fresnel with `b_0 = 1` held ([`fit_fresnel_polynomial`]).
    pub fn fresnel_polynomial(&self) -> [f64; FRESNEL_DEGREE + 1] {
        match self.fresnel {
            FresnelMode::Schlick => {
                let g = 1.0 - self.f0();
                [1.0, -5.0 * g, 10.0 * g, -10.0 * g, 5.0 * g, -g]
            }
            FresnelMode::Exact => fit_fresnel_polynomial(self.eta),
        }
    }
}

/// Panels and points per panel of the fit's Gauss–Legendre rule on `[0, 1]`: the exact
/// `F_r` turns on the scale `sqrt(2 (eta - 1))` near grazing (0.045 at `eta = 1.001`), which
/// 256 panels of width 0.004 resolve.
const FIT_PANELS: usize = 256;
const FIT_POINTS: usize = 8;

/// The degree-5 polynomial `P(x) = 1 + sum_{k=1..5} b_k x^k` closest to the exact dielectric
/// `F_r(eta, x)` ([`fresnel_r_exact`]) on `[0, 1]` in relative terms, as `[1, b_1, .., b_5]`.
///
/// Weighted least squares: minimises `Integral (P - F_r)^2 (1 / F_r^2 + 1 / F_t^2) dx`, the
/// squared relative errors of `F_r` (what the surface term sees; `F_r` falls to `F0 ~ 0.04`
/// at normal incidence, where a plain L2 fit errs by 17%) and of `F_t = 1 - F_r` (the volume
/// terms; `F_t -> 0` at grazing, where both `P - F_r` and `F_t` vanish like `x`, so the weight
/// stays integrable). Normal equations `sum_k G_jk b_k = r_j` with
/// `G_jk = Integral w x^(j+k)`, `r_j = Integral w x^j (F_r - 1)` by Gauss–Legendre, solved by
/// Gaussian elimination with partial pivoting in f64. Measured errors: tests/it/fresnel.rs.
pub fn fit_fresnel_polynomial(eta: f64) -> [f64; FRESNEL_DEGREE + 1] {
    const N: usize = FRESNEL_DEGREE;
    let mut m = [[0.0f64; N + 1]; N];
    let rule = GaussLegendre::new(FIT_POINTS);
    for p in 0..FIT_PANELS {
        let (a, b) = (
            p as f64 / FIT_PANELS as f64,
            (p + 1) as f64 / FIT_PANELS as f64,
        );
        rule.for_each_node(a, b, |x, w| {
            let fr = fresnel_r_exact(eta, x);
            let ft = fresnel_t_exact(eta, x);
            let w = w * (1.0 / (fr * fr) + 1.0 / (ft * ft));
            let powers: [f64; N] = std::array::from_fn(|j| x.powi(j as i32 + 1));
            for (j, row) in m.iter_mut().enumerate() {
                for k in 0..N {
                    row[k] += w * powers[j] * powers[k];
                }
                row[N] += w * powers[j] * (fr - 1.0);
            }
        });
    }
    // Elimination with partial pivoting, then back substitution.
    for col in 0..N {
        let pivot = (col..N)
            .max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))
            .unwrap_or(col);
        m.swap(col, pivot);
        let (upper, lower) = m.split_at_mut(col + 1);
        let pivot_row = &upper[col];
        for row in lower.iter_mut() {
            let f = row[col] / pivot_row[col];
            for (x, p) in row.iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
        }
    }
    let mut out = [0.0; N + 1];
    out[0] = 1.0;
    for r in (0..N).rev() {
        let tail: f64 = (r + 1..N).map(|c| m[r][c] * out[c + 1]).sum();
        out[r + 1] = (m[r][N] - tail) / m[r][r];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid() {
        for name in PRESET_NAMES {
            Fabric::preset(name).unwrap().validate().unwrap();
        }
    }

    #[test]
    fn invalid_values_are_rejected_by_name() {
        let cases = [
            (1.0, [0.5; 3], 0.3, 10.0, 20.0, "eta"),
            (1.5, [0.5, 1.2, 0.5], 0.3, 10.0, 20.0, "albedo.G"),
            (1.5, [0.5, -0.1, 0.5], 0.3, 10.0, 20.0, "albedo.G"),
            (1.5, [0.5; 3], 1.5, 10.0, 20.0, "kd"),
            (1.5, [0.5; 3], 0.3, 0.0, 20.0, "gamma-s"),
            (1.5, [0.5; 3], 0.3, 10.0, -1.0, "gamma-v"),
            (f64::NAN, [0.5; 3], 0.3, 10.0, 20.0, "eta"),
        ];
        for (eta, a, kd, gs, gv, name) in cases {
            let e = Fabric::from_degrees(eta, a, kd, gs, gv).unwrap_err();
            assert!(e.to_string().contains(name), "{e} should name {name}");
        }
    }
}
