//! Fabrics of the Sadeghi microcylinder model (docs/method.md §2 and §6): one thread's
//! scattering function ([`Scattering`]), a thread with its coverage and tangent-offset curve
//! ([`Thread`], [`OffsetCurve`]) and a fabric of one or two threads ([`Fabric`]). Fabric files
//! (TOML) and the presets in `assets/fabrics/` are read by [`file`](mod@file).

use crate::error::{Error, Result};
use crate::model::fresnel::{fresnel_r_exact, fresnel_t_exact};
use crate::model::quadrature::GaussLegendre;
use crate::model::terms::Term;

pub mod file;
pub use file::PRESET_NAMES;

/// The sgcloth paper's fabrics (its Table 1: one straight thread, Schlick, no masking).
pub const PAPER_PRESETS: [&str; 2] = ["linen-plain", "satin-charmeuse"];

/// Which Fresnel reflectance `F_r(eta, x)` the model uses (docs/method.md §2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FresnelMode {
    /// Schlick's `F0 + (1 - F0)(1 - x)^5` (the sgcloth paper; the default).
    #[default]
    Schlick,
    /// The unpolarised dielectric Fresnel of a smooth interface from air into `eta` (Sadeghi
    /// et al. 2013); the SG path uses a degree-5 polynomial fitted to it
    /// ([`Scattering::fresnel_polynomial`]).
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

/// Degree of the polynomial in `x` the SG path uses for `F_r` ([`Scattering::fresnel_polynomial`]):
/// `F_t^2` is then of degree 10, the table's highest power.
pub const FRESNEL_DEGREE: usize = 5;

/// Parameters of one thread's scattering function.
///
/// Sadeghi, Bisker, De Deken, Jensen: "A Practical Microcylinder Appearance Model for Cloth
/// Rendering", ACM TOG 32(2), 2013, with the values of the sgcloth paper's Table 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scattering {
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

/// Checks a refractive index: finite and > 1 (named `eta`).
fn validate_eta(eta: f64) -> Result<()> {
    if !(eta.is_finite() && eta > 1.0) {
        return Err(Error::param(
            "eta",
            eta,
            "refractive index must be finite and > 1",
        ));
    }
    Ok(())
}

/// Checks one thread's scattering parameters; errors name `albedo.R` (`.G`, `.B`), `kd`,
/// `gamma-s` or `gamma-v`.
fn validate_widths(albedo: [f64; 3], kd: f64, gamma_s: f64, gamma_v: f64) -> Result<()> {
    for (c, a) in ["R", "G", "B"].iter().zip(albedo) {
        if !(0.0..=1.0).contains(&a) {
            return Err(Error::param(
                &format!("albedo.{c}"),
                a,
                "albedo must lie in [0, 1]",
            ));
        }
    }
    if !(0.0..=1.0).contains(&kd) {
        return Err(Error::param("kd", kd, "k_d must lie in [0, 1]"));
    }
    for (name, g) in [("gamma-s", gamma_s), ("gamma-v", gamma_v)] {
        let deg = g.to_degrees();
        if !(MIN_WIDTH_DEG..=90.0).contains(&deg) {
            return Err(Error::param(
                name,
                format!("{} deg", crate::error::show_number(deg)),
                format!("Gaussian width must lie in [{MIN_WIDTH_DEG}, 90] degrees"),
            ));
        }
    }
    Ok(())
}

impl Scattering {
    /// What multiplies `term` per channel: the albedo `A` for the volume parts, 1 for the
    /// grey surface part (a product with 1 is exact, so loops over parts may apply it to
    /// every part).
    pub fn tint(&self, term: Term) -> [f64; 3] {
        if term.is_volume() {
            self.albedo
        } else {
            [1.0; 3]
        }
    }

    /// `term`'s share of the volume scattering: 1 for the surface, `1 - k_d` for the
    /// Gaussian part, `k_d` for the isotropic part.
    pub fn kd_weight(&self, term: Term) -> f64 {
        match term {
            Term::Surface => 1.0,
            Term::VolumeGaussian => 1.0 - self.kd,
            Term::VolumeIsotropic => self.kd,
        }
    }

    /// Whether `term` can be non-zero with these parameters: the volume parts not with
    /// albedo 0, the Gaussian part not with `k_d = 1`, the isotropic part not with `k_d = 0`.
    pub fn has_term(&self, term: Term) -> bool {
        let dark = self.albedo.iter().all(|a| *a == 0.0);
        match term {
            Term::Surface => true,
            Term::VolumeGaussian => !dark && self.kd < 1.0,
            Term::VolumeIsotropic => !dark && self.kd > 0.0,
        }
    }

    /// Linen Plain (Table 1).
    pub fn linen_plain() -> Self {
        Scattering {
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
        Scattering {
            eta: 1.539,
            albedo: [1.0, 0.37, 0.3],
            kd: 0.1,
            gamma_s: 2.5f64.to_radians(),
            gamma_v: 5f64.to_radians(),
            fresnel: FresnelMode::Schlick,
        }
    }

    /// A one-thread preset's scattering function ([`PAPER_PRESETS`]); the error names a
    /// preset that needs the full model.
    pub fn preset(name: &str) -> Result<Self> {
        Fabric::preset(name)?.as_single().ok_or_else(|| {
            Error::param(
                "fabric",
                name,
                "has more than one straight thread, masking or reweighting (the full model)",
            )
        })
    }

    /// A custom fabric, widths in degrees, validated.
    pub fn from_degrees(
        eta: f64,
        albedo: [f64; 3],
        kd: f64,
        gamma_s_deg: f64,
        gamma_v_deg: f64,
    ) -> Result<Self> {
        let f = Scattering {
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
        validate_eta(self.eta)?;
        validate_widths(self.albedo, self.kd, self.gamma_s, self.gamma_v)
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

/// Most threads a fabric has: Sadeghi's weaves have a warp and a weft.
pub const MAX_THREADS: usize = 2;

/// Most tangent samples per thread ([`Fabric::tangent_samples`]); 32 leave 0.2% error on
/// satin charmeuse's curve (docs/method.md §6), 128 leave room to measure convergence.
pub const MAX_TANGENT_SAMPLES: u32 = 128;

/// Tangent samples per curved thread when a fabric file does not say: the count that takes
/// satin charmeuse's curve to 0.2% (docs/method.md §6).
pub const DEFAULT_TANGENT_SAMPLES: u32 = 32;

/// A thread's tangent-offset curve (docs/method.md §6): offsets `alpha_0 .. alpha_m` (tilt of
/// the tangent toward the normal, radians, in `[-pi/2, pi/2]`) at the ends of `m` segments
/// of the given lengths along the thread (>= 0, not all 0; a segment of length 0 is a jump).
#[derive(Clone, Debug, PartialEq)]
pub struct OffsetCurve {
    offsets: Vec<f64>,
    lengths: Vec<f64>,
}

impl OffsetCurve {
    /// A straight thread: one tangent, offset 0.
    pub fn straight() -> Self {
        OffsetCurve {
            offsets: vec![0.0, 0.0],
            lengths: vec![1.0],
        }
    }

    /// The curve through `offsets_deg` (degrees) with segment `lengths`, validated: one more
    /// offset than lengths, offsets finite in `[-90, 90]`, lengths finite and >= 0 with a
    /// positive sum. Errors name `offsets` or `lengths` and the value.
    pub fn from_degrees(offsets_deg: &[f64], lengths: &[f64]) -> Result<Self> {
        let curve = OffsetCurve {
            offsets: offsets_deg.iter().map(|a| a.to_radians()).collect(),
            lengths: lengths.to_vec(),
        };
        curve.validate()?;
        Ok(curve)
    }

    /// Offsets at the segment ends, radians.
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }

    /// Segment lengths.
    pub fn lengths(&self) -> &[f64] {
        &self.lengths
    }

    /// Checks the curve's shape and ranges (as [`OffsetCurve::from_degrees`]).
    pub fn validate(&self) -> Result<()> {
        if self.offsets.len() < 2 || self.offsets.len() != self.lengths.len() + 1 {
            return Err(Error::param(
                "offsets",
                format!(
                    "{} offsets, {} lengths",
                    self.offsets.len(),
                    self.lengths.len()
                ),
                "a curve of m segments needs m + 1 offsets and m lengths, m >= 1",
            ));
        }
        for a in &self.offsets {
            let deg = a.to_degrees();
            if !(deg.is_finite() && (-90.0..=90.0).contains(&deg)) {
                return Err(Error::param(
                    "offsets",
                    format!("{} deg", crate::error::show_number(deg)),
                    "tangent offsets must lie in [-90, 90] degrees",
                ));
            }
        }
        for l in &self.lengths {
            if !(l.is_finite() && *l >= 0.0) {
                return Err(Error::param(
                    "lengths",
                    l,
                    "segment lengths must be finite and >= 0",
                ));
            }
        }
        let total: f64 = self.lengths.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(Error::param(
                "lengths",
                total,
                "segment lengths must have a positive finite sum",
            ));
        }
        Ok(())
    }

    /// Whether every offset is the same, so that one sample represents the curve exactly.
    pub fn is_constant(&self) -> bool {
        self.offsets.iter().all(|a| *a == self.offsets[0])
    }

    /// The curve sampled at `count` points equally spaced by arc length, the midpoints of
    /// `count` equal pieces (docs/method.md §6), offsets in radians; one sample when the
    /// curve is constant. `count` >= 1.
    pub fn samples(&self, count: u32) -> Vec<f64> {
        if self.is_constant() {
            return vec![self.offsets[0]];
        }
        let count = count.max(1);
        let total: f64 = self.lengths.iter().sum();
        (0..count)
            .map(|k| self.at((k as f64 + 0.5) / count as f64 * total))
            .collect()
    }

    /// The offset at arc length `s` in `[0, total]`: linear within a segment; a segment of
    /// length 0 is never inside, so a jump takes the value after it.
    fn at(&self, s: f64) -> f64 {
        self.segment_at(s).1
    }

    /// The segment holding arc length `s` and the offset there ([`OffsetCurve::at`]).
    fn segment_at(&self, s: f64) -> (usize, f64) {
        let mut start = 0.0;
        for (k, &len) in self.lengths.iter().enumerate() {
            let end = start + len;
            if len > 0.0 && s <= end {
                let t = ((s - start) / len).clamp(0.0, 1.0);
                return (
                    k,
                    self.offsets[k] + t * (self.offsets[k + 1] - self.offsets[k]),
                );
            }
            start = end;
        }
        let last = self.lengths.len() - 1;
        (last, self.offsets[last + 1])
    }

    /// The curve's `count` samples ([`OffsetCurve::samples`]) reduced by `rule` to weighted
    /// nodes whose weights sum to 1 (docs/method.md §6.3). The `m` samples of one segment
    /// are the midpoints of `m` equal pieces of an interval of offsets, `[first - h/2, last
    /// + h/2]` with `h` their spacing: a flat segment's are one node of their total weight
    /// (exactly); with [`TangentRule::Spaced`]`(c)` a sloped segment's become the midpoints
    /// of `n = ceil(width / (c gamma_s))` equal pieces of that interval, each of `1 / n` of
    /// their weight, and stay as they are when `n >= m`.
    pub fn nodes(&self, count: u32, rule: TangentRule, gamma_s: f64) -> Vec<TangentNode> {
        if self.is_constant() {
            return vec![TangentNode {
                alpha: self.offsets[0],
                weight: 1.0,
            }];
        }
        let count = count.max(1);
        let total: f64 = self.lengths.iter().sum();
        let unit = 1.0 / count as f64;
        // Runs of consecutive samples in one segment: (segment, offsets).
        let mut runs: Vec<(usize, Vec<f64>)> = Vec::new();
        for k in 0..count {
            let (seg, alpha) = self.segment_at((k as f64 + 0.5) * unit * total);
            match runs.last_mut() {
                Some(run) if run.0 == seg => run.1.push(alpha),
                _ => runs.push((seg, vec![alpha])),
            }
        }
        let mut out = Vec::new();
        for (seg, alphas) in runs {
            let m = alphas.len();
            let weight = m as f64 * unit;
            let (first, last) = (alphas[0], alphas[m - 1]);
            let flat = self.offsets[seg] == self.offsets[seg + 1];
            if flat || m == 1 {
                out.push(TangentNode {
                    alpha: first,
                    weight,
                });
                continue;
            }
            let h = (last - first) / (m - 1) as f64;
            let (a, b) = (first - 0.5 * h, last + 0.5 * h);
            let n = match rule {
                TangentRule::Samples => m,
                TangentRule::Spaced(c) => {
                    ((b - a).abs() / (c * gamma_s)).ceil().clamp(1.0, m as f64) as usize
                }
            };
            if n == m {
                out.extend(alphas.iter().map(|&alpha| TangentNode {
                    alpha,
                    weight: unit,
                }));
            } else {
                out.extend((0..n).map(|i| TangentNode {
                    alpha: a + (i as f64 + 0.5) / n as f64 * (b - a),
                    weight: weight / n as f64,
                }));
            }
        }
        out
    }
}

/// How the SG path sums a curved thread's tangent samples (docs/method.md §6.3): the
/// reference and Monte Carlo passes always take every sample, which defines the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TangentRule {
    /// Every sample (a flat segment's merged into one node: the same sum).
    Samples,
    /// Over each sloped segment, equally spaced nodes at most this many of the thread's
    /// surface widths `gamma_s` apart (> 0), where that is fewer than its samples.
    Spaced(f64),
}

/// One weighted tilt of a thread's tangent ([`OffsetCurve::nodes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentNode {
    /// The tilt `alpha`, radians.
    pub alpha: f64,
    /// The node's share of the thread, in (0, 1]; a thread's shares sum to 1.
    pub weight: f64,
}

/// One thread of a fabric (docs/method.md §6): its scattering parameters (the fabric's
/// `eta` and Fresnel mode apply to all threads), the fraction of the surface it covers, and
/// its tangent-offset curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Thread {
    /// RGB volume albedo `A`, each in [0, 1].
    pub albedo: [f64; 3],
    /// Isotropic scattering fraction `k_d` in [0, 1].
    pub kd: f64,
    /// Surface reflection width `gamma_s`, radians.
    pub gamma_s: f64,
    /// Volume scattering width `gamma_v`, radians.
    pub gamma_v: f64,
    /// Coverage `a` in [0, 1]: the fraction of the surface this thread covers.
    pub coverage: f64,
    /// The tangent-offset curve.
    pub curve: OffsetCurve,
}

impl Thread {
    /// Checks the thread's ranges; errors name `albedo.R` (`.G`, `.B`), `kd`, `gamma-s`,
    /// `gamma-v`, `coverage`, `offsets` or `lengths`, and the value.
    pub fn validate(&self) -> Result<()> {
        validate_widths(self.albedo, self.kd, self.gamma_s, self.gamma_v)?;
        if !(0.0..=1.0).contains(&self.coverage) {
            return Err(Error::param(
                "coverage",
                self.coverage,
                "coverage must lie in [0, 1]",
            ));
        }
        self.curve.validate()
    }
}

/// A fabric: one or two threads, the refractive index and Fresnel mode they share, and the
/// switches of Sadeghi's full model (docs/method.md §6).
///
/// Thread 1 runs along the G-buffer's tangent `T`, thread 2 (the weft) along `n x T`.
/// A fabric of one straight thread of coverage 1 without masking or reweighting is the
/// paper's model ([`Fabric::as_single`]), rendered exactly as [`Scattering`] is.
#[derive(Clone, Debug, PartialEq)]
pub struct Fabric {
    /// Refractive index `eta` (> 1).
    pub eta: f64,
    /// The Fresnel term.
    pub fresnel: FresnelMode,
    /// The threads, 1..=[`MAX_THREADS`]; coverages sum to at most 1.
    pub threads: Vec<Thread>,
    /// Shadowing-masking `M` (and light from the upper hemisphere only).
    pub masking: bool,
    /// Reweighting by `P` and the normalisation `1 / Q`.
    pub reweighting: bool,
    /// Tangent samples per curved thread, 1..=[`MAX_TANGENT_SAMPLES`] (a constant curve
    /// takes one).
    pub tangent_samples: u32,
}

impl From<Scattering> for Fabric {
    /// The paper's model: one straight thread of coverage 1, no masking, no reweighting.
    fn from(s: Scattering) -> Self {
        Fabric {
            eta: s.eta,
            fresnel: s.fresnel,
            threads: vec![Thread {
                albedo: s.albedo,
                kd: s.kd,
                gamma_s: s.gamma_s,
                gamma_v: s.gamma_v,
                coverage: 1.0,
                curve: OffsetCurve::straight(),
            }],
            masking: false,
            reweighting: false,
            tangent_samples: DEFAULT_TANGENT_SAMPLES,
        }
    }
}

impl Fabric {
    /// Thread `k`'s scattering function (with the fabric's `eta` and Fresnel mode).
    pub fn scattering(&self, k: usize) -> Scattering {
        let t = &self.threads[k];
        Scattering {
            eta: self.eta,
            albedo: t.albedo,
            kd: t.kd,
            gamma_s: t.gamma_s,
            gamma_v: t.gamma_v,
            fresnel: self.fresnel,
        }
    }

    /// The single scattering function when the fabric is the paper's model (one thread,
    /// coverage 1, a constant zero offset, no masking, no reweighting), which every pass
    /// renders; `None` when it needs the full model.
    pub fn as_single(&self) -> Option<Scattering> {
        let [t] = self.threads.as_slice() else {
            return None;
        };
        let straight = t.curve.is_constant() && t.curve.offsets()[0] == 0.0;
        (t.coverage == 1.0 && straight && !self.masking && !self.reweighting)
            .then(|| self.scattering(0))
    }

    /// [`Fabric::as_single`], or an error saying what of the full model the fabric uses
    /// (for code that handles the paper's one-thread model only).
    pub fn require_single(&self) -> Result<Scattering> {
        self.as_single().ok_or_else(|| {
            let mut uses = vec![format!("{} thread(s)", self.threads.len())];
            if self.threads.iter().any(|t| !t.curve.is_constant()) {
                uses.push("tangent curves".into());
            } else if self.threads.iter().any(|t| t.curve.offsets()[0] != 0.0) {
                uses.push("tilted tangents".into());
            }
            if self.threads.iter().any(|t| t.coverage != 1.0) {
                uses.push("coverage below 1".into());
            }
            if self.masking {
                uses.push("masking".into());
            }
            if self.reweighting {
                uses.push("reweighting".into());
            }
            Error::usage(format!(
                "the fabric uses the full Sadeghi model ({}): this needs one straight \
                 thread of coverage 1 without masking or reweighting",
                uses.join(", ")
            ))
        })
    }

    /// Thread `k`'s tangent offsets (radians), each of weight `1 / len`.
    pub fn tangent_offsets(&self, k: usize) -> Vec<f64> {
        self.threads[k].curve.samples(self.tangent_samples)
    }

    /// Thread `k`'s tangent samples reduced by `rule` ([`OffsetCurve::nodes`]).
    pub fn tangent_nodes(&self, k: usize, rule: TangentRule) -> Vec<TangentNode> {
        let t = &self.threads[k];
        t.curve.nodes(self.tangent_samples, rule, t.gamma_s)
    }

    /// A preset by name, or a fabric file when `name` ends in `.toml`.
    pub fn named(name: &str) -> Result<Self> {
        if name.ends_with(".toml") {
            file::load(std::path::Path::new(name))
        } else {
            Fabric::preset(name)
        }
    }

    /// A preset by name ([`PRESET_NAMES`]): a fabric file of `assets/fabrics/`, built in.
    pub fn preset(name: &str) -> Result<Self> {
        file::preset(name)
    }

    /// Checks every parameter's range; the error names the thread, the parameter and the
    /// value (`thread[1].kd`, threads counted from 0).
    pub fn validate(&self) -> Result<()> {
        if self.threads.is_empty() || self.threads.len() > MAX_THREADS {
            return Err(Error::param(
                "thread",
                format!("{} threads", self.threads.len()),
                format!("a fabric has 1..={MAX_THREADS} threads"),
            ));
        }
        if !(1..=MAX_TANGENT_SAMPLES).contains(&self.tangent_samples) {
            return Err(Error::param(
                "tangent_samples",
                self.tangent_samples,
                format!("must lie in 1..={MAX_TANGENT_SAMPLES}"),
            ));
        }
        let in_thread = |k: usize, e: Error| match e {
            Error::BadParameter {
                name,
                value,
                message,
            } => Error::BadParameter {
                name: format!("thread[{k}].{name}"),
                value,
                message,
            },
            other => other,
        };
        validate_eta(self.eta)?;
        for (k, t) in self.threads.iter().enumerate() {
            t.validate().map_err(|e| in_thread(k, e))?;
        }
        let total: f64 = self.threads.iter().map(|t| t.coverage).sum();
        if total > 1.0 + COVERAGE_SLACK {
            return Err(Error::param(
                "coverage",
                total,
                "the threads' coverages must sum to at most 1",
            ));
        }
        Ok(())
    }
}

/// How far the coverages may sum past 1 (Sadeghi's table gives 0.33 + 0.33 and 0.86 + 0.14,
/// decimals that a user may round up).
const COVERAGE_SLACK: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_sampled_by_arc_length() {
        let straight = OffsetCurve::straight();
        assert_eq!(straight.samples(32), vec![0.0]);
        let constant = OffsetCurve::from_degrees(&[10.0, 10.0, 10.0], &[1.0, 2.0]).unwrap();
        assert_eq!(constant.samples(8).len(), 1);
        // -25 .. 25 over one segment, 4 samples at 1/8, 3/8, 5/8, 7/8 of the way.
        let ramp = OffsetCurve::from_degrees(&[-25.0, 25.0], &[1.0]).unwrap();
        let got: Vec<f64> = ramp.samples(4).iter().map(|a| a.to_degrees()).collect();
        for (g, want) in got.iter().zip([-18.75, -6.25, 6.25, 18.75]) {
            assert!((g - want).abs() < 1e-12, "{got:?}");
        }
        // A jump (segment of length 0) between two flat halves: half the samples each side.
        let jump =
            OffsetCurve::from_degrees(&[-90.0, -55.0, 55.0, 90.0], &[0.5, 0.0, 0.5]).unwrap();
        let got: Vec<f64> = jump.samples(4).iter().map(|a| a.to_degrees()).collect();
        for (g, want) in got.iter().zip([-81.25, -63.75, 63.75, 81.25]) {
            assert!((g - want).abs() < 1e-12, "{got:?}");
        }
    }

    #[test]
    fn tangent_nodes_keep_the_samples_mean() {
        // A flat half, a jump, a ramp of 50 degrees: 16 samples, 8 on each side.
        let curve =
            OffsetCurve::from_degrees(&[-60.0, -60.0, -25.0, 25.0], &[0.5, 0.0, 0.5]).unwrap();
        let samples = curve.samples(16);
        let gamma_s = 11f64.to_radians();
        let mean = |nodes: &[TangentNode], f: &dyn Fn(f64) -> f64| -> f64 {
            nodes.iter().map(|n| n.weight * f(n.alpha)).sum()
        };
        let exact = |f: &dyn Fn(f64) -> f64| -> f64 {
            samples.iter().map(|a| f(*a)).sum::<f64>() / samples.len() as f64
        };
        // Every sample: the flat half is one node of weight 1/2, the ramp's 8 stay.
        let all = curve.nodes(16, TangentRule::Samples, gamma_s);
        assert_eq!(all.len(), 9, "{all:?}");
        assert_eq!(all[0].alpha, (-60f64).to_radians());
        assert!((all[0].weight - 0.5).abs() < 1e-15);
        for (n, a) in all[1..].iter().zip(&samples[8..]) {
            assert_eq!(n.alpha, *a);
        }
        // Spaced by one width: the ramp's 50 degrees in ceil(50 / 11) = 5 nodes, and a
        // wide spacing leaves one node at the ramp's middle.
        for (c, count) in [(1.0, 6), (2.0, 4), (100.0, 2), (0.01, 9)] {
            let nodes = curve.nodes(16, TangentRule::Spaced(c), gamma_s);
            assert_eq!(nodes.len(), count, "spacing {c}: {nodes:?}");
            let total: f64 = nodes.iter().map(|n| n.weight).sum();
            assert!((total - 1.0).abs() < 1e-12, "spacing {c}: weights {total}");
            // Midpoint rules over the same interval: exact for a linear function.
            let linear = |a: f64| 3.0 * a - 1.0;
            assert!((mean(&nodes, &linear) - exact(&linear)).abs() < 1e-12);
            let cos = |a: f64| a.cos();
            let err = (mean(&nodes, &cos) - exact(&cos)).abs();
            assert!(err < 0.02, "spacing {c}: mean cos off by {err}");
        }
        assert_eq!(
            OffsetCurve::straight().nodes(32, TangentRule::Spaced(1.0), gamma_s),
            vec![TangentNode {
                alpha: 0.0,
                weight: 1.0
            }]
        );
    }

    #[test]
    fn bad_curves_and_coverages_are_rejected_by_name() {
        for (offsets, lengths, name) in [
            (&[0.0][..], &[][..], "offsets"),
            (&[0.0, 1.0], &[1.0, 1.0], "offsets"),
            (&[0.0, 91.0], &[1.0], "offsets"),
            (&[0.0, f64::NAN], &[1.0], "offsets"),
            (&[0.0, 1.0], &[-1.0], "lengths"),
            (&[0.0, 1.0], &[0.0], "lengths"),
            (&[0.0, 1.0], &[f64::INFINITY], "lengths"),
        ] {
            let e = OffsetCurve::from_degrees(offsets, lengths).unwrap_err();
            assert!(e.to_string().contains(name), "{e} should name {name}");
        }
        let mut f = Fabric::from(Scattering::linen_plain());
        f.threads[0].coverage = 1.5;
        assert!(f
            .validate()
            .unwrap_err()
            .to_string()
            .contains("thread[0].coverage"));
        let mut two = Fabric::from(Scattering::linen_plain());
        two.threads[0].coverage = 0.6;
        two.threads.push(two.threads[0].clone());
        assert!(two.validate().unwrap_err().to_string().contains("coverage"));
        two.threads[1].kd = 2.0;
        assert!(two
            .validate()
            .unwrap_err()
            .to_string()
            .contains("thread[1].kd"));
        two.threads.push(two.threads[0].clone());
        assert!(two.validate().unwrap_err().to_string().contains("thread"));
    }

    #[test]
    fn a_paper_fabric_is_single() {
        let f = Fabric::from(Scattering::satin_charmeuse());
        f.validate().unwrap();
        assert_eq!(f.as_single(), Some(Scattering::satin_charmeuse()));
        let mut masked = f.clone();
        masked.masking = true;
        assert_eq!(masked.as_single(), None);
        let mut tilted = f.clone();
        tilted.threads[0].curve = OffsetCurve::from_degrees(&[5.0, 5.0], &[1.0]).unwrap();
        assert_eq!(tilted.as_single(), None);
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
            (1.5, [0.5; 3], 0.3, 10.0, 1e30, "gamma-v = 1e30 deg"),
            (1.5, [0.5; 3], 0.3, 0.001, 20.0, "gamma-s = 0.001 deg"),
        ];
        for (eta, a, kd, gs, gv, name) in cases {
            let e = Scattering::from_degrees(eta, a, kd, gs, gv).unwrap_err();
            assert!(e.to_string().contains(name), "{e} should name {name}");
        }
    }
}
