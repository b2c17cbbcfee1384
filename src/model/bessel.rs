//! The shade pass's `e^{-|x|} I0(x)`: a rational fit with one inverse square root
//! (docs/method.md §3.4), its coefficients shared with the shaders as specialization constants.

/// The shift `c` of [`bessel_i0_scaled_fast`].
pub const BESSEL_FAST_SHIFT: f64 = 3.0;

/// The coefficients of `P`, lowest degree first, in [`bessel_i0_scaled_fast`]: fitted for
/// relative error by Lawson's iteration (least squares reweighted by the error) on 500 points
/// of `t` in `(0, 1]`, Chebyshev-spaced.
pub const BESSEL_FAST_COEFFICIENTS: [f64; 9] = [
    0.398_922_963_400_063_45,
    0.215_749_493_855_288_16,
    0.225_099_789_599_823,
    -0.622_885_580_191_319_6,
    5.458_837_380_560_369,
    -17.311_924_305_224_885,
    29.268_592_008_286_6,
    -21.859_338_352_301_364,
    5.959_082_567_375_396,
];

/// Bound on the relative error of [`bessel_i0_scaled_fast`] against [`bessel_i0_scaled`](crate::reference::azimuthal::bessel_i0_scaled) for
/// every `x` (tested; the largest, 5.0e-5, is near `x = 760`).
pub const BESSEL_FAST_MAX_ERROR: f64 = 5.1e-5;

/// `e^{-|x|} I0(x)` as the shade pass forms it at every quadrature node (docs/method.md §3.4):
/// `(c + |x|)^{-1/2} P(t)`, `t = c / (c + |x|)`, `P` of degree 8 ([`BESSEL_FAST_SHIFT`],
/// [`BESSEL_FAST_COEFFICIENTS`]); relative error below [`BESSEL_FAST_MAX_ERROR`]. One inverse
/// square root, no exponential and no branch: `t` maps `[0, inf)` onto `(0, 1]`, the
/// function is smooth in `t` at both ends (`P(0)` is `(2 pi)^{-1/2}` to the fit's error: Hankel's
/// expansion is a series in `1/x`, which is proportional to `t` for large `x`).
pub fn bessel_i0_scaled_fast(x: f64) -> f64 {
    let r = (BESSEL_FAST_SHIFT + x.abs()).sqrt().recip();
    let t = BESSEL_FAST_SHIFT * r * r;
    let p = BESSEL_FAST_COEFFICIENTS
        .iter()
        .rev()
        .fold(0.0, |p, &c| p * t + c);
    p * r
}
