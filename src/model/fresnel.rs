//! Fresnel factors of a smooth dielectric interface: Schlick's approximation (the paper's)
//! and the exact unpolarised term (Sadeghi's), in f64.

/// Schlick's reflectance `F_r = F0 + (1 - F0)(1 - x)^5` at incidence cosine `x` on the
/// cylinder (Sadeghi et al. 2013 use the full dielectric Fresnel term; the sgcloth paper uses
/// Schlick's approximation).
pub fn fresnel_r(f0: f64, x: f64) -> f64 {
    f0 + (1.0 - f0) * (1.0 - x).powi(5)
}

/// Transmittance `F_t = 1 - F_r = (1 - F0)(1 - (1 - x)^5)`, with
/// `1 - (1 - x)^5 = x (5 - 10 x + 10 x^2 - 5 x^3 + x^4)` expanded so that it keeps full
/// relative precision near grazing incidence (`x -> 0`, where `F_t -> 0`).
pub fn fresnel_t(f0: f64, x: f64) -> f64 {
    (1.0 - f0) * x * (5.0 + x * (-10.0 + x * (10.0 + x * (-5.0 + x))))
}

/// `s = eta cos(theta_t) = sqrt(eta^2 - 1 + x^2)` by Snell's law from air into `eta` at
/// incidence cosine `x` (no total internal reflection from the optically thinner side), and
/// `eta^2 - 1` formed as `(eta - 1)(eta + 1)`.
fn refracted(eta: f64, x: f64) -> (f64, f64) {
    let e2m1 = (eta - 1.0) * (eta + 1.0);
    (e2m1, (e2m1 + x * x).sqrt())
}

/// The quantities of [`fresnel_r_exact`] and [`fresnel_t_exact`] at incidence cosine `x`
/// (clamped to `[0, 1]`): `eta^2 - 1`, `s = eta cos(theta_t)`, `eta^2`, and the
/// denominators' roots `x + s` and `eta^2 x + s`.
struct Interface {
    x: f64,
    e2m1: f64,
    s: f64,
    e2: f64,
    ds: f64,
    dp: f64,
}

impl Interface {
    fn new(eta: f64, x: f64) -> Self {
        let x = x.clamp(0.0, 1.0);
        let (e2m1, s) = refracted(eta, x);
        let e2 = eta * eta;
        Interface {
            x,
            e2m1,
            s,
            e2,
            ds: x + s,
            dp: e2 * x + s,
        }
    }
}

/// The exact unpolarised dielectric reflectance `F_r = (R_s + R_p) / 2` of a smooth interface
/// from air into index `eta > 1` at incidence cosine `x` in `[0, 1]` (Sadeghi et al. 2013
/// and every public implementation). With `s = eta cos(theta_t)`:
/// `R_s = ((x - s) / (x + s))^2`, `R_p = ((eta^2 x - s) / (eta^2 x + s))^2`, the numerators
/// rewritten as `-(eta^2 - 1) / (x + s)` and `(eta^2 - 1)((eta^2 + 1) x^2 - 1) / (eta^2 x + s)`
/// so that `F_r` keeps full relative precision as `eta -> 1`. `F_r(0) = 1`, `F_r(1) = F0`.
pub fn fresnel_r_exact(eta: f64, x: f64) -> f64 {
    let Interface {
        x,
        e2m1,
        e2,
        ds,
        dp,
        ..
    } = Interface::new(eta, x);
    let rs = e2m1 / (ds * ds);
    let rp = e2m1 * ((e2 + 1.0) * x * x - 1.0) / (dp * dp);
    0.5 * (rs * rs + rp * rp)
}

/// The exact transmittance `F_t = 1 - F_r = (T_s + T_p) / 2` of [`fresnel_r_exact`], with
/// `T_s = 4 x s / (x + s)^2` and `T_p = 4 eta^2 x s / (eta^2 x + s)^2` written out, so that it
/// keeps full relative precision near grazing incidence (`x -> 0`, where `F_t -> 0`).
pub fn fresnel_t_exact(eta: f64, x: f64) -> f64 {
    let Interface {
        x, s, e2, ds, dp, ..
    } = Interface::new(eta, x);
    2.0 * x * s * (1.0 / (ds * ds) + e2 / (dp * dp))
}
