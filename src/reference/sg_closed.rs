//! f64 twin of the shade pass (`glsl/include/cloth.glsl`): the SG-integrated cloth model of
//! docs/method.md §3, computed exactly the way the GPU computes it, with the azimuthal integrals
//! taken from a pluggable source (exact `N_p`, or a table interpolated like the texture).
//! Comparing it with [`super::integrate::sg_lit`] measures the method's own error; comparing
//! it with the GPU measures fp32 and texture-filtering error.

use std::f64::consts::PI;

use super::azimuthal::bessel_i0_scaled;
use super::model::FibreFrame;
use crate::fabric::{FresnelMode, Scattering, FRESNEL_DEGREE};
use crate::model::fresnel_basis::{surface_basis, volume_basis};
use crate::model::quadrature::{shared_extra_intervals, Pieces, Quadrature};
use crate::model::terms::{PerTerm, Term, Terms};
use crate::sg::Lobe;

/// Source of `N_p(lambda_phi, u)` for p = 1..=10.
pub trait Azimuthal {
    /// `N_p` for p = 1..=10 at `(lambda_phi, u)`, `u` in [0, pi].
    fn n(&self, lambda_phi: f64, u: f64) -> [f64; 10];

    /// Whether `lambda_phi` lies beyond the source's range (the shade pass then uses
    /// Gauss–Hermite quadrature of the Fresnel factor instead).
    fn beyond(&self, _lambda_phi: f64) -> bool {
        false
    }
}

/// Exact `N_p` by quadrature (slow; for method-error measurements).
pub struct ExactAzimuthal;

impl Azimuthal for ExactAzimuthal {
    fn n(&self, lambda_phi: f64, u: f64) -> [f64; 10] {
        std::array::from_fn(|p| super::azimuthal::n_p(p as u32 + 1, lambda_phi, u))
    }
}

/// A table sampled with bilinear filtering and clamping, as the shade pass samples it.
pub struct TableAzimuthal {
    /// ln of the smallest lambda.
    pub ln_min: f64,
    /// ln of the largest lambda.
    pub ln_max: f64,
    /// Lambda samples.
    pub width: usize,
    /// u samples.
    pub height: usize,
    /// `N_p` at `[p - 1][u_index][lambda_index]`.
    pub values: Vec<Vec<Vec<f32>>>,
}

impl TableAzimuthal {
    /// Builds a table of exact values on the sample grid of the GPU table.
    pub fn exact(lambda_min: f64, lambda_max: f64, width: usize, height: usize) -> Self {
        let (ln_min, ln_max) = (lambda_min.ln(), lambda_max.ln());
        let values = (1..=10)
            .map(|p| {
                (0..height)
                    .map(|i| {
                        let u = PI * i as f64 / (height - 1) as f64;
                        (0..width)
                            .map(|k| {
                                let l = (ln_min
                                    + k as f64 * (ln_max - ln_min) / (width - 1) as f64)
                                    .exp();
                                super::azimuthal::n_p(p, l, u) as f32
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        TableAzimuthal {
            ln_min,
            ln_max,
            width,
            height,
            values,
        }
    }
}

impl Azimuthal for TableAzimuthal {
    fn beyond(&self, lambda_phi: f64) -> bool {
        lambda_phi.max(1e-300).ln() > self.ln_max
    }

    fn n(&self, lambda_phi: f64, u: f64) -> [f64; 10] {
        let x = ((lambda_phi.max(1e-300).ln() - self.ln_min) / (self.ln_max - self.ln_min))
            .clamp(0.0, 1.0)
            * (self.width - 1) as f64;
        let y = (u / PI).clamp(0.0, 1.0) * (self.height - 1) as f64;
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        std::array::from_fn(|p| {
            let v = &self.values[p];
            let a = v[y0][x0] as f64 * (1.0 - fx) + v[y0][x1] as f64 * fx;
            let b = v[y1][x0] as f64 * (1.0 - fx) + v[y1][x1] as f64 * fx;
            a * (1.0 - fy) + b * fy
        })
    }
}

/// How lambda_phi is evaluated and the table read (see `config::LambdaPhiMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LambdaPhi {
    /// At each quadrature node, the azimuthal source read at three points per part and
    /// interpolated ([`PartReads`]).
    Interpolated,
    /// At each quadrature node, each node reading the azimuthal source.
    PerNode,
    /// Once per lobe, `lambda cos^2(theta_xi)`.
    Frozen,
}

impl From<crate::config::LambdaPhiMode> for LambdaPhi {
    fn from(mode: crate::config::LambdaPhiMode) -> Self {
        use crate::config::LambdaPhiMode as Mode;
        match mode {
            Mode::Interpolated => LambdaPhi::Interpolated,
            Mode::PerNode => LambdaPhi::PerNode,
            Mode::Frozen => LambdaPhi::Frozen,
        }
    }
}

/// The azimuthal values of one part's nodes read at three points spanning the part's range
/// of lambda_phi and interpolated quadratically (twin of `TableReads` in cloth.glsl;
/// docs/method.md §3.4): equally spaced in `ln(1 + lambda_phi)` for the surface, in
/// `lambda_phi` for the volume and isotropic parts.
pub struct PartReads<'a> {
    source: &'a dyn Azimuthal,
    log_axis: bool,
    v0: f64,
    inv_span: f64,
    n: [[f64; 10]; 3],
}

impl<'a> PartReads<'a> {
    /// The reads of a part whose nodes lie in `[lo, hi]` (within `[-pi/2, pi/2]`, `lo <= hi`),
    /// where `lambda_phi = lambda cos(theta_xi) cos(theta_i)`; `log_axis` for the surface.
    pub fn new(
        source: &'a dyn Azimuthal,
        log_axis: bool,
        lo: f64,
        hi: f64,
        lambda: f64,
        cos_theta_xi: f64,
        u: f64,
    ) -> Self {
        let scale = lambda * cos_theta_xi;
        let c_hi = 0f64.clamp(lo, hi).cos();
        let c_lo = lo.cos().min(hi.cos()).max(0.0);
        let (v0, v1) = (
            part_axis(log_axis, scale * c_lo),
            part_axis(log_axis, scale * c_hi),
        );
        let vm = 0.5 * (v0 + v1);
        let mid = if log_axis { vm.exp_m1() } else { vm };
        PartReads {
            source,
            log_axis,
            v0,
            inv_span: if v1 > v0 { 1.0 / (v1 - v0) } else { 0.0 },
            n: [
                source.n(scale * c_lo, u),
                source.n(mid, u),
                source.n(scale * c_hi, u),
            ],
        }
    }

    /// The reads as the volume part takes them from the table's volume basis layer (twin of
    /// `VOLUME_BASIS` in shade_lobe.glsl; docs/method.md §3.4): each point's powers replaced
    /// by those recovered from its basis moments.
    pub fn through_volume_basis(mut self) -> Self {
        self.n.iter_mut().for_each(|n| volume_basis().recover(n));
        self
    }

    /// The reads as the surface part takes them from the surface basis layer (twin of
    /// `SURFACE_BASIS`): `N_1..N_6` of each point recovered from its basis moments.
    pub fn through_surface_basis(mut self) -> Self {
        self.n.iter_mut().for_each(|n| surface_basis().recover(n));
        self
    }
}

/// A part's interpolation variable at `lambda_phi` (twin of `table_axis`).
fn part_axis(log_axis: bool, lambda_phi: f64) -> f64 {
    if log_axis {
        lambda_phi.ln_1p()
    } else {
        lambda_phi
    }
}

impl Azimuthal for PartReads<'_> {
    fn n(&self, lambda_phi: f64, _u: f64) -> [f64; 10] {
        let v = part_axis(self.log_axis, lambda_phi);
        let t = ((v - self.v0) * self.inv_span).clamp(0.0, 1.0);
        let w = [
            2.0 * (t - 0.5) * (t - 1.0),
            4.0 * t * (1.0 - t),
            t * (2.0 * t - 1.0),
        ];
        std::array::from_fn(|p| (0..3).map(|k| w[k] * self.n[k][p]).sum())
    }

    fn beyond(&self, lambda_phi: f64) -> bool {
        self.source.beyond(lambda_phi)
    }
}

/// The smooth part `h` of a term's integrand (docs/method.md §3.5): its Fresnel factor and
/// geometric factor. The two volume parts of [`Term`] share one.
#[derive(Clone, Copy)]
enum SmoothPart {
    /// `F_r cos(phi_d / 2)`: the surface part.
    Surface,
    /// `F_t^2 / (cos theta_i + cos theta_o)`: the volume and isotropic parts.
    Volume,
}

struct LobeInFrame {
    lambda: f64,
    theta_xi: f64,
    cos_theta_xi: f64,
    u: f64,
    fresnel: bool,
}

/// `(theta, phi, psi)` with `psi = pi/2 - |theta|` computed without cancellation.
fn fibre_angles(f: &FibreFrame, w: [f64; 3]) -> (f64, f64, f64) {
    let a = f.angles(w);
    let dot = |u: [f64; 3]| w[0] * u[0] + w[1] * u[1] + w[2] * u[2];
    let r = dot(f.n).hypot(dot(f.b));
    (a.theta, a.phi, r.atan2(dot(f.t).abs()))
}

/// Smallest pole distance a node is evaluated at (twin of `MIN_POLE_DISTANCE`).
pub const MIN_POLE_DISTANCE: f64 = 1e-4;

/// The coefficients `[b_0 = 1, b_1, .., b_5]` of `F_r(x) = sum_k b_k x^k`
/// ([`Scattering::fresnel_polynomial`]).
type FresnelPolynomial = [f64; FRESNEL_DEGREE + 1];

/// `F_r = 1`, `F_t = 0`: the surface factor `F_r c = c` of the Fresnel-off path.
const UNIT_REFLECTANCE: FresnelPolynomial = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// `F_r c` (surface) or `F_t^2` (volume) at `c = cos(phi_d / 2)`, `a = cos(theta_d)`, with
/// `F_r(x) = sum_k b_k x^k` and `F_t = 1 - F_r = -sum_{k>=1} b_k x^k` (no cancellation).
fn fresnel_factor(part: SmoothPart, a: f64, b: &FresnelPolynomial, c: f64) -> f64 {
    let x = a * c;
    let tail = b[1..].iter().rev().fold(0.0, |acc, bk| acc * x + bk) * x;
    match part {
        SmoothPart::Surface => (1.0 + tail) * c,
        SmoothPart::Volume => tail * tail,
    }
}

/// `sum_p c_p(a) N_p`: the Fresnel factor expanded in powers of `c` (docs/method.md §3).
/// With `x = a c`: `F_r c = sum_k b_k a^k c^(k+1)` (powers 1..6, `c^1` has coefficient
/// `b_0 = 1`) and `F_t^2 = sum_p a^p (sum_{j+k=p} b_j b_k) c^p`, `j, k >= 1` (powers 2..10:
/// `b_0` does not enter `F_t`, so the `c^0` and `c^1` terms vanish).
fn azimuthal_from_table(part: SmoothPart, a: f64, b: &FresnelPolynomial, n: &[f64; 10]) -> f64 {
    let pw: [f64; 11] = std::array::from_fn(|k| a.powi(k as i32));
    match part {
        SmoothPart::Surface => (0..=FRESNEL_DEGREE).map(|k| b[k] * pw[k] * n[k]).sum(),
        SmoothPart::Volume => (2..=2 * FRESNEL_DEGREE)
            .map(|p| {
                let e: f64 = (p.saturating_sub(FRESNEL_DEGREE).max(1)
                    ..=(p - 1).min(FRESNEL_DEGREE))
                    .map(|j| b[j] * b[p - j])
                    .sum();
                e * pw[p] * n[p - 1]
            })
            .sum(),
    }
}

/// Probabilists' Gauss–Hermite nodes (positive half) and weights, 8 points.
const GH_NODES: [f64; 4] = [
    0.539079811351375,
    1.63651904243511,
    2.80248586128754,
    4.14454718612589,
];
const GH_WEIGHTS: [f64; 4] = [
    0.373012257679077,
    0.117239907661759,
    0.00963522012078826,
    0.000112614538375367,
];

/// Beyond the table: `E[P(|cos((u + y) / 2)|)]`, `y ~ N(0, 1 / lambda_phi)`, by 8-point
/// Gauss–Hermite quadrature (twin of `azimuthal_sharp` in cloth.glsl).
fn azimuthal_sharp(
    part: SmoothPart,
    a: f64,
    b: &FresnelPolynomial,
    lambda_phi: f64,
    u: f64,
) -> f64 {
    let width = lambda_phi.powf(-0.5);
    (0..4)
        .map(|k| {
            let y = GH_NODES[k] * width;
            GH_WEIGHTS[k]
                * (fresnel_factor(part, a, b, (0.5 * (u + y)).cos().abs())
                    + fresnel_factor(part, a, b, (0.5 * (u - y)).cos().abs()))
        })
        .sum()
}

#[allow(clippy::too_many_arguments)]
fn smooth_part(
    part: SmoothPart,
    theta_i: f64,
    theta_o: f64,
    psi_o: f64,
    l: &LobeInFrame,
    b: &FresnelPolynomial,
    mode: LambdaPhi,
    az: &dyn Azimuthal,
) -> f64 {
    let psi_i = (PI / 2.0 - theta_i.abs()).max(MIN_POLE_DISTANCE);
    let cos_i = psi_i.sin();
    let cos_theta_o = psi_o.sin();
    // Opposite hemispheres: |theta_d| = pi/2 - (psi_i + psi_o) / 2.
    let cos_d = if theta_i * theta_o < 0.0 {
        (0.5 * (psi_i + psi_o)).sin()
    } else {
        (0.5 * (theta_i - theta_o)).cos()
    }
    .max(1e-7);
    let d = theta_i - l.theta_xi;
    let ratio = (l.lambda * (d.cos() - 1.0 + 0.5 * d * d)).exp();
    let lambda_phi = match mode {
        LambdaPhi::Frozen => l.lambda * l.cos_theta_xi * l.cos_theta_xi,
        LambdaPhi::PerNode | LambdaPhi::Interpolated => l.lambda * cos_i * l.cos_theta_xi,
    };
    let z = 2.0 * PI * bessel_i0_scaled(lambda_phi);
    let mut geometric = cos_i * cos_i / (cos_d * cos_d);
    if !matches!(part, SmoothPart::Surface) {
        geometric /= (cos_i + cos_theta_o).max(1e-7);
    }
    let azimuthal = match (l.fresnel, part) {
        // Without Fresnel (F_r = F_t = 1) the volume's factor is N_0 = 1 and the surface's N_1;
        // beyond the table the surface's is the factor of F_r = 1, which is c.
        (false, SmoothPart::Volume) => 1.0,
        (false, SmoothPart::Surface) if az.beyond(lambda_phi) => {
            azimuthal_sharp(part, cos_d, &UNIT_REFLECTANCE, lambda_phi, l.u)
        }
        (false, SmoothPart::Surface) => az.n(lambda_phi, l.u)[0],
        (true, _) if az.beyond(lambda_phi) => azimuthal_sharp(part, cos_d, b, lambda_phi, l.u),
        (true, _) => azimuthal_from_table(part, cos_d, b, &az.n(lambda_phi, l.u)),
    };
    (geometric * ratio * z * azimuthal).max(0.0)
}

fn erf_diff(a: f64, b: f64) -> f64 {
    if a >= 0.0 {
        libm::erfc(a) - libm::erfc(b)
    } else if b <= 0.0 {
        libm::erfc(-b) - libm::erfc(-a)
    } else {
        libm::erf(b) - libm::erf(a)
    }
}

/// The Gaussian in `theta_i` a term integrates `h` against: mean, standard deviation,
/// constant factor, and its `[m - 4 s, m + 4 s]` range clipped to `[-pi/2, pi/2]`.
struct TermGaussian {
    m: f64,
    s: f64,
    scale: f64,
    lo: f64,
    hi: f64,
}

fn term_gaussian(iso: bool, gamma: f64, theta_o: f64, l: &LobeInFrame) -> TermGaussian {
    let beta = if iso {
        0.0
    } else {
        1.0 / (4.0 * gamma * gamma)
    };
    let precision = l.lambda + beta;
    let m = (l.lambda * l.theta_xi - beta * theta_o) / precision;
    let s = precision.powf(-0.5);
    let kappa = if iso {
        0.0
    } else {
        l.lambda * beta / precision
    };
    let dt = l.theta_xi + theta_o;
    let mut scale = (-0.5 * kappa * dt * dt).exp();
    if !iso {
        scale /= (2.0 * PI).sqrt() * gamma;
    }
    TermGaussian {
        m,
        s,
        scale,
        lo: (m - 4.0 * s).max(-PI / 2.0),
        hi: (m + 4.0 * s).min(PI / 2.0),
    }
}

/// `E = Integral G` and `M = Integral (x - m) G` on `[x0, x1]` (docs/method.md §3.5).
fn gaussian_moments(g: &TermGaussian, x0: f64, x1: f64) -> (f64, f64) {
    let (m, s) = (g.m, g.s);
    let inv = 1.0 / (2f64.sqrt() * s);
    let (a0, a1) = ((x0 - m) * inv, (x1 - m) * inv);
    let e = s * (PI / 2.0).sqrt() * erf_diff(a0, a1);
    // exp(-a0^2) - exp(-a1^2) with the larger exponential factored out: no cancellation
    // when a0 ~ a1, no 0 * inf far out in the tail (twin of gaussian_sum_add).
    let d = (a0 - a1) * (a0 + a1);
    let mm = s * s * -d.signum() * (-a0 * a0).max(-a1 * a1).exp() * -(-d.abs()).exp_m1();
    (e, mm)
}

/// `scale * Integral h G` with `h` linear between `nodes` (values `h`).
fn piecewise_linear(g: &TermGaussian, nodes: &[f64], h: &[f64]) -> f64 {
    let mut sum = 0.0;
    for k in 1..nodes.len() {
        let (x0, x1) = (nodes[k - 1], nodes[k]);
        let (e, mm) = gaussian_moments(g, x0, x1);
        let slope = (h[k] - h[k - 1]) / (x1 - x0).max(1e-30);
        sum += h[k - 1] * e + slope * (mm - (x0 - g.m) * e);
    }
    g.scale * sum.max(0.0)
}

/// Where the Gaussian is this many times wider than a quadratic piece's half width, the
/// piece's bubble moment is taken by a three-point rule (twin of `WIDE_GAUSSIAN` in
/// cloth.glsl): in fp32 the moment formula loses about `1e-7 (s / w)^3` of itself.
pub const WIDE_GAUSSIAN: f64 = 8.0;

/// The bubble moment `B = Integral (1 - v^2) G` on `[c - w, c + w]`, `v = (x - c) / w`, from
/// `E` and the Gaussian's values `g0`, `g2` at the ends (twin of
/// `gaussian_sum_add_quadratic`): from the moments about `c` where the Gaussian is at most
/// [`WIDE_GAUSSIAN`] times wider than `w`, else by `4 E / 5 - 2 w (g0 + g2) / 15`, exact for
/// a Gaussian cubic on the piece.
pub fn bubble_moment(s: f64, uc: f64, w: f64, e: f64, g0: f64, g2: f64) -> f64 {
    if s > WIDE_GAUSSIAN * w {
        0.8 * e - (2.0 / 15.0) * w * (g0 + g2)
    } else {
        let s2 = s * s;
        e - ((s2 + uc * uc) * e + s2 * uc * (g2 - g0) - s2 * w * (g0 + g2)) / (w * w)
    }
}

/// `scale * Integral h G` with `h` the parabola through each pair of intervals of `nodes`
/// (an odd count of nodes; twin of `gaussian_sum_add_quadratic`, docs/method.md §3.5): the
/// chord from `h0` to `h2` plus `delta w^2 (1 - v^2) / ((xm - x0)(x2 - xm))`, `delta` the
/// middle value less the chord's.
fn piecewise_quadratic(g: &TermGaussian, nodes: &[f64], h: &[f64]) -> f64 {
    let (m, s) = (g.m, g.s);
    let gauss = |x: f64| (-0.5 * ((x - m) / s).powi(2)).exp();
    let mut sum = 0.0;
    for k in (2..nodes.len()).step_by(2) {
        let (x0, xm, x2) = (nodes[k - 2], nodes[k - 1], nodes[k]);
        let (h0, hm, h2) = (h[k - 2], h[k - 1], h[k]);
        let w = 0.5 * (x2 - x0);
        let chord = (h2 - h0) / (2.0 * w).max(1e-30);
        let delta = hm - h0 - chord * (xm - x0);
        let bubble_scale = delta * w * w / ((xm - x0) * (x2 - xm)).max(1e-30);
        let (e, mm) = gaussian_moments(g, x0, x2);
        let b = bubble_moment(s, x0 + w - m, w, e, gauss(x0), gauss(x2));
        sum += h0 * e + chord * (mm - (x0 - m) * e) + bubble_scale * b;
    }
    g.scale * sum.max(0.0)
}

/// `scale * Integral h G` by the pieces of `pieces` on `nodes` (values `h`).
fn pieces_integral(pieces: Pieces, g: &TermGaussian, nodes: &[f64], h: &[f64]) -> f64 {
    match pieces {
        Pieces::Linear => piecewise_linear(g, nodes, h),
        Pieces::Quadratic => piecewise_quadratic(g, nodes, h),
    }
}

/// The interval count of a part's partition on `[lo, hi]` (twin of the count in
/// `longitudinal_integrals`): `intervals` with linear pieces; with quadratic ones,
/// `intervals` rounded up to even on equal pieces and `graded_intervals` on graded ones
/// ([`is_graded`]).
pub fn part_intervals(
    pieces: Pieces,
    lo: f64,
    hi: f64,
    theta_o: f64,
    intervals: u32,
    graded_intervals: u32,
) -> u32 {
    match pieces {
        Pieces::Linear => intervals,
        Pieces::Quadratic if is_graded(lo, hi, theta_o) => graded_intervals,
        Pieces::Quadratic => intervals.div_ceil(2) * 2,
    }
}

/// The three parts of one lobe (without amplitude, `k_d` and albedo): the surface on its own
/// partition, the volume and isotropic parts, whose smooth parts are identical, on one
/// partition of the hull of their ranges with [`shared_extra_intervals`] more intervals
/// (docs/method.md §3.5).
#[allow(clippy::too_many_arguments)]
fn lobe_parts(
    fabric: &Scattering,
    theta_o: f64,
    psi_o: f64,
    l: &LobeInFrame,
    b: &FresnelPolynomial,
    quadrature: Quadrature,
    mode: LambdaPhi,
    az: &dyn Azimuthal,
) -> PerTerm<f64> {
    let Quadrature { intervals, pieces } = quadrature;
    let k = effective_intervals(intervals, theta_o);
    let k_graded = graded_intervals(intervals, theta_o);
    let gs = term_gaussian(false, fabric.gamma_s, theta_o, l);
    let gv = term_gaussian(false, fabric.gamma_v, theta_o, l);
    let gi = term_gaussian(true, 1.0, theta_o, l);
    let h = |part, x: f64, az: &dyn Azimuthal| smooth_part(part, x, theta_o, psi_o, l, b, mode, az);
    // The source a part's nodes read: the part's reads when interpolated.
    let reads = |log_axis: bool, lo: f64, hi: f64| {
        PartReads::new(az, log_axis, lo, hi, l.lambda, l.cos_theta_xi, l.u)
    };
    let interpolated = mode == LambdaPhi::Interpolated;
    // The parts read their bases' layers (docs/method.md §3.4) with Schlick's Fresnel.
    let schlick_bases = l.fresnel && fabric.fresnel == FresnelMode::Schlick;
    // A part's partition of [lo, hi] with `extra` more intervals and its smooth values at
    // the nodes, Schlick's Fresnel read through the part's basis as the shade pass reads it
    // (F_r c through the surface basis, F_t^2 through the volume basis).
    let sample = |part: SmoothPart, lo: f64, hi: f64, extra: u32| -> (Vec<f64>, Vec<f64>) {
        let count = part_intervals(pieces, lo, hi, theta_o, k + extra, k_graded + extra);
        let nodes = partition(lo, hi, count, theta_o);
        let surface = matches!(part, SmoothPart::Surface);
        let r = reads(surface, lo, hi);
        let r = match (schlick_bases, surface) {
            (false, _) => r,
            (true, true) => r.through_surface_basis(),
            (true, false) => r.through_volume_basis(),
        };
        let src: &dyn Azimuthal = if interpolated { &r } else { az };
        let values = nodes.iter().map(|&x| h(part, x, src)).collect();
        (nodes, values)
    };
    let mut surface = 0.0;
    if gs.scale != 0.0 && gs.hi > gs.lo {
        let (nodes, hs) = sample(SmoothPart::Surface, gs.lo, gs.hi, 0);
        surface = pieces_integral(pieces, &gs, &nodes, &hs);
    }
    let mut volume = 0.0;
    let mut isotropic = 0.0;
    let (lo, hi) = (gv.lo.min(gi.lo), gv.hi.max(gi.hi));
    if hi > lo {
        let extra = shared_extra_intervals(l.lambda, fabric.gamma_v, pieces);
        let (nodes, hv) = sample(SmoothPart::Volume, lo, hi, extra);
        volume = pieces_integral(pieces, &gv, &nodes, &hv);
        isotropic = pieces_integral(pieces, &gi, &nodes, &hv);
    }
    PerTerm::from_fn(|term| match term {
        Term::Surface => surface,
        Term::VolumeGaussian => volume,
        Term::VolumeIsotropic => isotropic,
    })
}

/// Smallest grading scale of [`partition`], radians.
pub const MIN_GRADE_SCALE: f64 = 1e-3;

/// Breakpoints of the piecewise-linear quadrature on `[lo, hi]`.
///
/// Equal pieces, except where the range reaches the pole of the thread opposite the view
/// (theta_i -> -sign(theta_o) pi/2). There `cos^2(theta_i) / cos^2(theta_d)` rises from 0 to
/// 4 within `e = pi/2 - |theta_o|` of the pole, far below the piece width when the view is
/// near the thread axis, and equal pieces miss it (-59% on linen's surface term at 0.4 deg
/// from the axis, 4 pieces). The breakpoints are then graded geometrically from that pole,
/// `d(t) = e ((1 + L / e)^t - 1)` for `t = k / K`, which is near-uniform when `e >> L` and
/// resolves the scale `e` when `e << L`; the node count stays `K + 1`.
pub fn partition(lo: f64, hi: f64, intervals: u32, theta_o: f64) -> Vec<f64> {
    let k = intervals as usize;
    let len = hi - lo;
    let e = (PI / 2.0 - theta_o.abs()).max(MIN_GRADE_SCALE);
    let graded = |t: f64| e * ((1.0 + len / e).powf(t) - 1.0);
    let (grade_lo, grade_hi) = grading(lo, hi, theta_o);
    (0..=k)
        .map(|i| {
            let t = i as f64 / k as f64;
            if i == 0 {
                lo
            } else if i == k {
                hi
            } else if grade_lo {
                lo + graded(t)
            } else if grade_hi {
                hi - graded(1.0 - t)
            } else {
                lo + t * len
            }
        })
        .collect()
}

/// Whether [`partition`] grades `[lo, hi]` from `lo` and from `hi`: the range reaches the
/// pole opposite the view.
fn grading(lo: f64, hi: f64, theta_o: f64) -> (bool, bool) {
    (
        lo <= -PI / 2.0 + 1e-6 && theta_o > 0.0,
        hi >= PI / 2.0 - 1e-6 && theta_o < 0.0,
    )
}

/// Whether [`partition`] grades `[lo, hi]` for a view at `theta_o`.
pub fn is_graded(lo: f64, hi: f64, theta_o: f64) -> bool {
    let (from_lo, from_hi) = grading(lo, hi, theta_o);
    from_lo || from_hi
}

/// The interval count of a graded partition with quadratic pieces at `intervals` (twin of
/// `graded_intervals` in cloth.glsl): `2 K`, and `8 K` for views within [`NEAR_AXIS`] of the
/// thread axis, where the grading spans decades and its widest pair half the range.
pub fn graded_intervals(intervals: u32, theta_o: f64) -> u32 {
    2 * effective_intervals(intervals, theta_o) * if near_axis(theta_o) { 2 } else { 1 }
}

/// Whether a view at `theta_o` lies within [`NEAR_AXIS`] of the thread axis.
pub fn near_axis(theta_o: f64) -> bool {
    theta_o.abs() > PI / 2.0 - NEAR_AXIS
}

/// Views within this angle of the thread axis get twice the intervals (radians): there the
/// integrand is large and varies fast (`1/cos^2(theta_d)` and the pole of `cos^2(theta_i)`).
pub const NEAR_AXIS: f64 = PI / 6.0;

/// The interval count used for a view at `theta_o`: `2 K` within [`NEAR_AXIS`] of the thread
/// axis, else `K`. Measured on linen, 0.4 deg from the axis, a broad lobe: surface +9% at 4
/// graded intervals, +3% at 8; a white furnace there: -11% / +2%.
pub fn effective_intervals(intervals: u32, theta_o: f64) -> u32 {
    if near_axis(theta_o) {
        2 * intervals
    } else {
        intervals
    }
}

/// SG-integrated radiance toward `wo` of `lobes` on `fabric` at a point with fibre frame
/// `frame`: the f64 twin of the shade pass, the fabric's Fresnel on (as the polynomial of
/// [`Scattering::fresnel_polynomial`]).
pub fn shade(
    lobes: &[Lobe],
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    quadrature: Quadrature,
    mode: LambdaPhi,
    az: &dyn Azimuthal,
) -> Terms {
    let method = ClosedForm {
        quadrature,
        mode,
        az,
        fresnel: true,
    };
    shade_closed_form(lobes, fabric, frame, wo, &method)
}

/// How [`shade_closed_form`] integrates: the quadrature, the lambda_phi mode, the azimuthal
/// source and whether Fresnel is on (off: `F_r = F_t = 1`).
#[derive(Clone, Copy)]
pub struct ClosedForm<'a> {
    /// The quadrature in theta_i.
    pub quadrature: Quadrature,
    /// How lambda_phi is formed and the table read.
    pub mode: LambdaPhi,
    /// The azimuthal integrals (the table's twin or exact).
    pub az: &'a dyn Azimuthal,
    /// Fresnel on.
    pub fresnel: bool,
}

/// [`shade`] by `method`, Fresnel on or off.
pub fn shade_closed_form(
    lobes: &[Lobe],
    fabric: &Scattering,
    frame: &FibreFrame,
    wo: [f64; 3],
    method: &ClosedForm<'_>,
) -> Terms {
    let ClosedForm {
        quadrature,
        mode,
        az,
        fresnel,
    } = *method;
    let (theta_o, phi_o, psi_o) = fibre_angles(frame, wo);
    let b = fabric.fresnel_polynomial();
    let mut out = Terms::default();
    for lobe in lobes {
        if lobe.source {
            // A source: its spot light, as the shade pass lights it.
            out.add(&super::spot::spot_paper(lobe, fabric, frame, wo, fresnel));
            continue;
        }
        let (theta_xi, phi_xi, psi_xi) = fibre_angles(frame, lobe.axis);
        let l = LobeInFrame {
            lambda: lobe.sharpness,
            theta_xi,
            cos_theta_xi: psi_xi.sin(),
            u: super::model::wrap_angle(phi_xi - phi_o).abs(),
            fresnel,
        };
        let parts = lobe_parts(fabric, theta_o, psi_o, &l, &b, quadrature, mode, az);
        for term in Term::ALL {
            let part = fabric.kd_weight(term) * parts[term];
            let tint = fabric.tint(term);
            for c in 0..3 {
                out[term][c] += lobe.amplitude[c] * tint[c] * part;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::quadrature::GaussLegendre;

    fn gaussian(m: f64, s: f64, lo: f64, hi: f64) -> TermGaussian {
        TermGaussian {
            m,
            s,
            scale: 1.0,
            lo,
            hi,
        }
    }

    /// The bubble moment against Gauss–Legendre quadrature of `(1 - v^2) G`: to rounding
    /// from the moments up to `s = WIDE_GAUSSIAN w`, and by the three-point rule beyond it
    /// within `1e-4` (exact for a Gaussian cubic on the piece; measured worst 7.1e-5, at
    /// `s` just above the switch and the piece 4 s from the mean).
    #[test]
    fn bubble_moment_matches_quadrature() {
        let rule = GaussLegendre::new(64);
        let w = 0.3;
        let mut worst = [0.0f64; 2];
        for &ratio in &[0.25, 0.5, 1.0, 2.0, 4.0, 7.9, 8.1, 16.0, 100.0, 1e4] {
            let s = ratio * w;
            for &offset in &[0.0, 0.5, 1.0, 2.0, 3.0, 4.0] {
                let (m, c) = (0.0, offset * s);
                let g = gaussian(m, s, c - w, c + w);
                let gauss = |x: f64| (-0.5 * ((x - m) / s).powi(2)).exp();
                let (e, _) = gaussian_moments(&g, c - w, c + w);
                let b = bubble_moment(s, c - m, w, e, gauss(c - w), gauss(c + w));
                let want =
                    rule.integrate(c - w, c + w, |x| (1.0 - ((x - c) / w).powi(2)) * gauss(x));
                let err = (b - want).abs() / want;
                let wide = (s > WIDE_GAUSSIAN * w) as usize;
                worst[wide] = worst[wide].max(err);
            }
        }
        assert!(worst[0] < 1e-10, "moment formula: {:.2e}", worst[0]);
        assert!(worst[1] < 1e-4, "three-point rule: {:.2e}", worst[1]);
    }

    /// Quadratic pieces integrate a parabola exactly against any Gaussian, on equal and on
    /// graded pieces (the middle node off the midpoint), to the bubble moment's accuracy
    /// (the three-point rule's where the Gaussian is wide beside the narrowest piece).
    #[test]
    fn quadratic_pieces_are_exact_for_parabolas() {
        let rule = GaussLegendre::new(64);
        let h = |x: f64| 0.7 - 1.3 * x + 2.1 * x * x;
        for &s in &[0.02, 0.3, 1.0, 30.0] {
            for nodes in [
                vec![-1.0, -0.5, 0.0, 0.5, 1.0],
                vec![-1.0, -0.99, -0.9, -0.5, 1.0],
            ] {
                let g = gaussian(0.2, s, -1.0, 1.0);
                let values: Vec<f64> = nodes.iter().map(|&x| h(x)).collect();
                let got = piecewise_quadratic(&g, &nodes, &values);
                let gauss = |x: f64| (-0.5 * ((x - g.m) / s).powi(2)).exp();
                let want = rule.integrate_panels(&nodes, 64, |x| h(x) * gauss(x));
                let tol = if s > WIDE_GAUSSIAN * 0.05 {
                    1e-4
                } else {
                    1e-10
                };
                assert!(
                    (got - want).abs() <= tol * want.abs(),
                    "s {s}, nodes {nodes:?}: {got} vs {want}"
                );
            }
        }
    }

    /// The counts of a part's partition: linear pieces take the count as it is; quadratic
    /// ones round it up to even, and a graded range takes the graded count.
    #[test]
    fn quadratic_partitions_have_pairs_of_intervals() {
        let half = PI / 2.0;
        assert_eq!(part_intervals(Pieces::Linear, -0.5, 0.5, 0.3, 3, 12), 3);
        assert_eq!(part_intervals(Pieces::Quadratic, -0.5, 0.5, 0.3, 3, 12), 4);
        assert_eq!(part_intervals(Pieces::Quadratic, -0.5, 0.5, 0.3, 2, 12), 2);
        // The range reaches the pole opposite a view at theta_o > 0.
        assert!(is_graded(-half, 0.5, 0.3));
        assert_eq!(
            part_intervals(Pieces::Quadratic, -half, 0.5, 0.3, 2, 12),
            12
        );
        assert!(!is_graded(-half, 0.5, -0.3));
        assert_eq!(graded_intervals(2, 0.3), 4);
        assert_eq!(graded_intervals(2, 1.3), 16);
    }

    /// A source whose every power is `a + b v + c v^2` in the axis variable `v` of a part.
    struct Quadratic {
        log_axis: bool,
    }

    impl Azimuthal for Quadratic {
        fn n(&self, lambda_phi: f64, _u: f64) -> [f64; 10] {
            let v = if self.log_axis {
                lambda_phi.ln_1p()
            } else {
                lambda_phi
            };
            std::array::from_fn(|p| 0.3 + 0.1 * p as f64 * v - 0.02 * v * v)
        }
    }

    #[test]
    fn part_reads_are_exact_for_quadratics_in_their_axis_and_clamp_outside() {
        for log_axis in [true, false] {
            let src = Quadratic { log_axis };
            // Ranges on one side of the axis's normal plane, across it, and at a pole.
            for (lo, hi) in [(-1.2, -0.3), (-0.4, 0.9), (0.5, PI / 2.0)] {
                let (lambda, cos_xi) = (40.0, 0.8);
                let reads = PartReads::new(&src, log_axis, lo, hi, lambda, cos_xi, 1.0);
                for k in 0..=20 {
                    let theta = lo + (hi - lo) * k as f64 / 20.0;
                    let lambda_phi = lambda * cos_xi * f64::cos(theta);
                    let (got, want) = (reads.n(lambda_phi, 1.0), src.n(lambda_phi, 1.0));
                    for p in 0..10 {
                        assert!(
                            (got[p] - want[p]).abs() < 1e-12,
                            "log_axis {log_axis}, [{lo}, {hi}], theta {theta}, power {p}: \
                             {} vs {}",
                            got[p],
                            want[p]
                        );
                    }
                }
                // Beyond the span the value is the nearest end's.
                let c_hi = 0f64.clamp(lo, hi).cos();
                let top = src.n(lambda * cos_xi * c_hi, 1.0);
                let beyond = reads.n(10.0 * lambda * cos_xi * c_hi, 1.0);
                assert!((0..10).all(|p| (beyond[p] - top[p]).abs() < 1e-12));
            }
        }
    }

    #[test]
    fn part_reads_of_a_point_return_its_value() {
        let src = Quadratic { log_axis: true };
        // An empty range: one point, whatever lambda_phi is asked for.
        let reads = PartReads::new(&src, true, 0.7, 0.7, 5.0, 0.5, 0.3);
        let lambda_phi = 2.5 * 0.7f64.cos();
        assert_eq!(reads.n(lambda_phi, 0.3), src.n(lambda_phi, 0.3));
        assert_eq!(reads.n(0.0, 0.3), src.n(lambda_phi, 0.3));
    }
}
