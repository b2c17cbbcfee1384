//! The azimuthal integrals of docs/method.md §3 and the scaled Bessel function that normalises
//! them: the f64 twin of the 128 x 64 azimuthal table.
//!
//! Xu, Ma, Ren, Wang, Hu: "Interactive Hair Rendering and Appearance Editing under Environment
//! Lighting", ACM TOG 30(6), 2011 (§4: the azimuthal integral of a circular Gaussian against the
//! scattering function, tabulated over its sharpness and offset).

use std::f64::consts::PI;

use super::model::wrap_angle;
#[cfg(test)]
use crate::model::bessel::{
    bessel_i0_scaled_fast, BESSEL_FAST_COEFFICIENTS, BESSEL_FAST_MAX_ERROR, BESSEL_FAST_SHIFT,
};
use crate::model::quadrature::{Breaks, GaussLegendre};

/// Gauss–Legendre order per panel of [`t_p`]; with the graded panels below, `T_p` agrees
/// with the doubled rule to ~1e-13 relative (see the tests).
const T_P_ORDER: usize = 20;

/// Exponent below which the circular Gaussian is dropped (`e^-100 ~ 4e-44`); the tail is
/// also multiplied by `|cos(x/2)|^p <= 1`, so this is far below the 1e-9 target even when the
/// peak sits on the zero of `|cos(x/2)|^p` (where `T_p ~ lambda^-(p+1)/2`).
const T_P_CUTOFF: f64 = 100.0;

/// `T_p(lambda, u) = Integral_{-pi..pi} |cos(x/2)|^p exp(lambda (cos(x - u) - 1)) dx`.
///
/// `lambda >= 0` (NaN for a negative or NaN `lambda`); any `u` (the integral is `2 pi`
/// periodic and even in `u`). Relative accuracy about 1e-13 for `lambda` in `[0, 1e6]` and
/// beyond.
///
/// Derivation of the quadrature. The integrand is `2 pi` periodic in `x`, so shift to
/// `y = x - u` over `[-pi, pi]`:
///
/// ```text
/// T_p = Integral_{-pi..pi} |sin((y - y_k) / 2)|^p exp(-2 lambda sin^2(y / 2)) dy,   y_k = wrap(pi - u)
/// ```
///
/// using `cos(x - u) - 1 = -2 sin^2((x - u) / 2)` (no cancellation for nearby angles) and
/// `|cos(x/2)| = |sin((y - y_k) / 2)|`, which is exact to full relative precision near the
/// kink `y_k` (the image of `x = ±pi`, where `|cos(x/2)|^p` has a kink for odd `p`). The
/// circular Gaussian peaks at `y = 0` with width `s = 1/sqrt(lambda)`; breakpoints go at
/// `y = 0`, at `±s/2 * 2^k` (graded panels), at the kink `y_k`, and every panel is at most
/// 0.5 wide. Past `|y| = 2 asin(sqrt(50 / lambda))` the Gaussian is below `e^-100` and the
/// range is cut. Each panel gets a 20-point Gauss–Legendre rule: on each side of the kink the
/// integrand is analytic, so the rule converges exponentially.
pub fn t_p(p: u32, lambda: f64, u: f64) -> f64 {
    t_p_refined(p, lambda, u, &GaussLegendre::new(T_P_ORDER), 1)
}

/// [`t_p`] with a given rule and every panel split into `split` parts (convergence tests).
fn t_p_refined(p: u32, lambda: f64, u: f64, rule: &GaussLegendre, split: usize) -> f64 {
    if lambda.is_nan() || lambda < 0.0 || !u.is_finite() {
        return f64::NAN;
    }
    let y_kink = wrap_angle(PI - wrap_angle(u));
    let s = if lambda > 1.0 {
        lambda.sqrt().recip()
    } else {
        1.0
    };
    let reach = if lambda > 0.5 * T_P_CUTOFF {
        2.0 * (0.5 * T_P_CUTOFF / lambda).sqrt().asin()
    } else {
        PI
    };
    let mut breaks = Breaks::new(-reach, reach);
    breaks.graded(0.0, 0.5 * s, reach).point(y_kink);
    let breaks = breaks.finish(0.5);
    let pi = p as i32;
    rule.integrate_panels(&breaks, split, |y| {
        let half = (0.5 * y).sin();
        (0.5 * (y - y_kink)).sin().abs().powi(pi) * (-2.0 * lambda * half * half).exp()
    })
}

/// The normalised azimuthal integral `N_p = T_p / (2 pi e^{-lambda} I0(lambda))`, the mean of
/// `|cos(x/2)|^p` under the von Mises distribution of concentration `lambda` around `u`; in
/// `[0, 1]` up to rounding, 1 for `p = 0`. `N_p -> |cos(u/2)|^p` as `lambda -> infinity`.
pub fn n_p(p: u32, lambda: f64, u: f64) -> f64 {
    t_p(p, lambda, u) / (2.0 * PI * bessel_i0_scaled(lambda))
}

/// Switch from the power series to the asymptotic expansion of [`bessel_i0_scaled`]. At 20
/// the asymptotic series' smallest term is about `e^-40`, and the power series (all terms
/// positive, `I0(20) ~ 4e7`) loses nothing.
const BESSEL_SERIES_MAX: f64 = 20.0;

/// The exponentially scaled modified Bessel function `e^{-|x|} I0(x)`, finite and accurate to
/// a few ulp for every finite `x` (NaN for NaN). `I0` itself is never formed for large `x`.
///
/// Derivation. For `|x| <= 20`: `I0(x) = sum_k (x^2/4)^k / (k!)^2`, positive terms with ratio
/// `(x^2/4) / k^2`, summed until the next term is below `1e-17` of the sum, then multiplied by
/// `e^{-|x|}` (`I0(20) ~ 4.4e7`, far from overflow). For `|x| > 20`: Hankel's asymptotic
/// expansion `e^{-x} I0(x) ~ (2 pi x)^{-1/2} sum_k a_k`, `a_0 = 1`,
/// `a_k = a_{k-1} (2k - 1)^2 / (8 k x)`, summed while the terms decrease (the truncation error
/// is below the smallest term, `< e^{-2x}`).
pub fn bessel_i0_scaled(x: f64) -> f64 {
    let x = x.abs();
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= BESSEL_SERIES_MAX {
        let q = 0.25 * x * x;
        let mut term = 1.0;
        let mut sum = 1.0;
        let mut k = 1.0;
        while term > 1e-17 * sum {
            term *= q / (k * k);
            sum += term;
            k += 1.0;
        }
        sum * (-x).exp()
    } else {
        let mut term = 1.0f64;
        let mut sum = 1.0;
        let mut k = 1.0f64;
        loop {
            let next = term * (2.0 * k - 1.0).powi(2) / (8.0 * k * x);
            if next >= term || next < 1e-17 * sum {
                break;
            }
            sum += next;
            term = next;
            k += 1.0;
        }
        sum / (2.0 * PI * x).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs())
        }
    }

    /// `e^{-x} I0(x)` by its power series summed outward from the largest term, whose size is
    /// computed from Stirling's series with the large parts cancelled analytically: an
    /// independent, high-precision evaluation for any `x`.
    fn i0e_series(x: f64) -> f64 {
        if x < 40.0 {
            let q = x * x / 4.0;
            let (mut term, mut sum) = (1.0f64, 1.0f64);
            for k in 1..400 {
                term *= q / (k * k) as f64;
                sum += term;
            }
            return sum * (-x).exp();
        }
        let h = x / 2.0;
        let k0 = h.floor();
        // ln t_k0 = 2 k0 ln(x/2) - 2 ln(k0!) - x, with Stirling for ln(k0!).
        let stirling_tail = 1.0 / (12.0 * k0) - 1.0 / (360.0 * k0.powi(3))
            + 1.0 / (1260.0 * k0.powi(5))
            - 1.0 / (1680.0 * k0.powi(7))
            + 1.0 / (1188.0 * k0.powi(9));
        let ln_t0 = 2.0 * k0 * ((h - k0) / k0).ln_1p() + (2.0 * k0 - x)
            - (2.0 * PI * k0).ln()
            - 2.0 * stirling_tail;
        let mut sum = 1.0;
        let mut r = 1.0;
        let mut k = k0;
        while r > 1e-20 {
            k += 1.0;
            r *= h * h / (k * k);
            sum += r;
        }
        let mut r = 1.0;
        let mut k = k0;
        while r > 1e-20 && k > 0.0 {
            r *= k * k / (h * h);
            sum += r;
            k -= 1.0;
        }
        ln_t0.exp() * sum
    }

    #[test]
    fn bessel_scaled_matches_high_precision_series() {
        for x in [
            0.0, 1e-3, 1.0, 3.75, 10.0, 19.999, 20.0, 20.001, 25.0, 40.0, 90.0, 1e3, 1e5,
        ] {
            let got = bessel_i0_scaled(x);
            let want = i0e_series(x);
            assert!(
                rel(got, want) < 1e-13,
                "i0e({x}): got {got:e}, want {want:e}"
            );
        }
        // Published values (Abramowitz & Stegun table 9.8; scipy.special.i0e).
        for (x, want) in [
            (1.0, 0.465_759_607_593_640_4),
            (10.0, 0.127_833_337_163_428_6),
        ] {
            let got = bessel_i0_scaled(x);
            assert!(rel(got, want) < 1e-14, "i0e({x}): got {got}, want {want}");
        }
        assert_eq!(bessel_i0_scaled(-3.0), bessel_i0_scaled(3.0));
        assert!(bessel_i0_scaled(f64::NAN).is_nan());
        let huge = bessel_i0_scaled(1e300);
        assert!(huge > 0.0 && huge.is_finite(), "i0e(1e300) = {huge}");
    }

    /// The shade pass's formula stays within its bound of the exact function from 0 to 1e8,
    /// in f64 and evaluated in f32 as the shader does, and tends to the asymptote.
    #[test]
    fn fast_bessel_scaled_is_within_its_bound() {
        let xs = std::iter::once(0.0).chain((-400..=800).map(|k| 10f64.powf(k as f64 / 100.0)));
        let mut worst = (0.0f64, 0.0f64);
        for x in xs {
            let want = bessel_i0_scaled(x);
            let e = rel(bessel_i0_scaled_fast(x), want);
            if e > worst.0 {
                worst = (e, x);
            }
            // fp32 Horner, as in cloth.glsl.
            let shift = BESSEL_FAST_SHIFT as f32;
            let r = 1.0 / (shift + x as f32).sqrt();
            let t = shift * r * r;
            let p = BESSEL_FAST_COEFFICIENTS
                .iter()
                .rev()
                .fold(0.0f32, |p, &c| p * t + c as f32);
            let e32 = rel((p * r) as f64, want);
            assert!(e32 < BESSEL_FAST_MAX_ERROR + 2e-6, "fp32 at {x}: {e32:.3e}");
        }
        assert!(
            worst.0 < BESSEL_FAST_MAX_ERROR,
            "worst {:.3e} at {}",
            worst.0,
            worst.1
        );
        // The bound is tight (a looser fit would show here).
        assert!(
            worst.0 > 0.8 * BESSEL_FAST_MAX_ERROR,
            "worst {:.3e}",
            worst.0
        );
        assert_eq!(bessel_i0_scaled_fast(-3.0), bessel_i0_scaled_fast(3.0));
    }

    #[test]
    fn t_p_at_zero_sharpness_is_the_beta_integral() {
        let listed = [
            4.0,
            PI,
            8.0 / 3.0,
            3.0 * PI / 4.0,
            32.0 / 15.0,
            5.0 * PI / 8.0,
        ];
        for (p, want) in (1..=6).zip(listed) {
            for u in [0.0, 1.0, PI] {
                let got = t_p(p, 0.0, u);
                assert!(
                    rel(got, want) < 1e-13,
                    "T_{p}(0, {u}): got {got}, want {want}"
                );
            }
        }
        for p in 0..=10u32 {
            let pf = p as f64;
            let want =
                2.0 * PI.sqrt() * libm::tgamma((pf + 1.0) / 2.0) / libm::tgamma(pf / 2.0 + 1.0);
            let got = t_p(p, 0.0, 0.3);
            assert!(rel(got, want) < 1e-13, "T_{p}(0): got {got}, want {want}");
        }
    }

    #[test]
    fn t_0_is_the_scaled_bessel_function() {
        for lambda in [1e-6, 1e-3, 0.1, 1.0, 7.0, 20.0, 90.0, 1e3, 1e4, 1e5, 1e6] {
            for u in [0.0, 0.5, 2.0, 3.0, PI, -2.5] {
                let got = t_p(0, lambda, u);
                let want = 2.0 * PI * bessel_i0_scaled(lambda);
                assert!(
                    rel(got, want) < 1e-12,
                    "T_0({lambda}, {u}): got {got}, want {want}"
                );
            }
        }
    }

    #[test]
    fn t_p_is_converged() {
        let fine = GaussLegendre::new(30);
        for p in [1u32, 2, 5, 10] {
            for lambda in [0.0, 0.3, 5.0, 200.0, 1e4, 1e6] {
                for u in [0.0, 1.0, 2.9, PI - 1e-3, PI] {
                    let got = t_p(p, lambda, u);
                    let want = t_p_refined(p, lambda, u, &fine, 3);
                    assert!(
                        rel(got, want) < 1e-12,
                        "T_{p}({lambda}, {u}): got {got:e}, finer rule {want:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn even_powers_match_the_periodic_trapezoid_rule() {
        // For even p the integrand is smooth and periodic, where the trapezoid rule converges
        // spectrally: an independent check.
        let n = 20_000;
        for p in [2u32, 4, 10] {
            for lambda in [0.5, 30.0, 2e3] {
                for u in [0.2, 2.0, PI] {
                    let h = 2.0 * PI / n as f64;
                    let want: f64 = (0..n)
                        .map(|k| {
                            let x = -PI + h * k as f64;
                            (0.5 * x).cos().powi(p as i32)
                                * (-2.0 * lambda * (0.5 * (x - u)).sin().powi(2)).exp()
                        })
                        .sum::<f64>()
                        * h;
                    let got = t_p(p, lambda, u);
                    assert!(
                        rel(got, want) < 1e-11,
                        "T_{p}({lambda}, {u}): got {got:e}, trapezoid {want:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn n_p_tends_to_cos_power_for_sharp_lobes() {
        for p in 0..=10u32 {
            let pf = p as f64;
            for u in [0.0, 0.4, 1.2, 2.0, 2.8, PI - 0.1] {
                let (c, s) = ((0.5 * u).cos(), (0.5 * u).sin());
                let f = c.powi(p as i32);
                // Second-order expansion E[f(u + y)] = f + f'' / (2 lambda) + O(lambda^-2).
                let f2 = pf * (pf - 1.0) / 4.0 * c.powi(p as i32 - 2) * s * s - pf / 4.0 * f;
                for lambda in [1e4, 1e5, 1e6] {
                    let got = n_p(p, lambda, u);
                    let want = f + f2 / (2.0 * lambda);
                    let tol = 2.0 * (pf + 1.0).powi(4) / (lambda * lambda) + 1e-12;
                    assert!(
                        (got - want).abs() < tol,
                        "N_{p}({lambda}, {u}): got {got}, expansion {want} (limit {f}), tol {tol:e}"
                    );
                }
            }
            // At the kink N_p -> 0 like lambda^(-p/2).
            let at_kink = n_p(p, 1e6, PI);
            assert!(
                p == 0 || at_kink < 1e-3f64.powi(p as i32) * 1e3,
                "N_{p}(1e6, pi) = {at_kink}"
            );
        }
    }

    #[test]
    fn n_p_is_even_bounded_and_decreasing_in_p() {
        for lambda in [0.0, 1e-2, 1.0, 10.0, 100.0, 1e3, 1e5] {
            for u in [0.0, 0.3, 1.5, 2.5, 3.0, PI] {
                let mut prev = f64::INFINITY;
                for p in 0..=10u32 {
                    let a = n_p(p, lambda, u);
                    let b = n_p(p, lambda, -u);
                    assert!(rel(a, b) < 1e-13, "N_{p}({lambda}, ±{u}): {a} vs {b}");
                    assert!(
                        (0.0..=1.0 + 1e-13).contains(&a),
                        "N_{p}({lambda}, {u}) = {a}"
                    );
                    assert!(
                        a < prev || (p == 0),
                        "N_{p}({lambda}, {u}) = {a} not below N_(p-1) = {prev}"
                    );
                    prev = a;
                }
                let n0 = n_p(0, lambda, u);
                assert!(rel(n0, 1.0) < 1e-12, "N_0({lambda}, {u}) = {n0}");
            }
        }
        assert!(t_p(1, -1.0, 0.0).is_nan() && t_p(1, f64::NAN, 0.0).is_nan());
        assert!(t_p(3, 1.0, 1e3) > 0.0);
    }
}
