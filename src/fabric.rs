//! Fabric parameters of the Sadeghi microcylinder model (docs/method.md §2).

use crate::error::{Error, Result};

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

    /// The shaders' packing: `albedo_kd = (A, k_d)` and `fabric = (F0, gamma_s, gamma_v, 0)`.
    pub fn gpu_params(&self) -> ([f32; 4], [f32; 4]) {
        let a = self.albedo.map(|x| x as f32);
        (
            [a[0], a[1], a[2], self.kd as f32],
            [
                self.f0() as f32,
                self.gamma_s as f32,
                self.gamma_v as f32,
                0.0,
            ],
        )
    }

    /// Schlick's normal-incidence reflectance `F0 = ((eta - 1) / (eta + 1))^2`.
    pub fn f0(&self) -> f64 {
        let r = (self.eta - 1.0) / (self.eta + 1.0);
        r * r
    }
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
