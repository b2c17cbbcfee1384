//! f64 twin of the Monte Carlo pass's sampling (`glsl/monte_carlo.comp`, docs/method.md
//! §2.1): the mixture that importance-samples the cloth model, its density per solid angle,
//! and the multiple-importance-sampling weights that combine it with sampling of the map.
//!
//! Directions are fibre-frame [`Angles`] (docs/method.md §1), with `dw = cos(theta) dtheta
//! dphi`. The mixture has one component per part of the model (§2):
//!
//! - **surface**: `theta_i = -theta_o + 2 gamma_s z` (`z` standard normal, Box–Muller), and
//!   `phi_d = 2 asin(2 xi - 1)`, whose density `cos(phi_d / 2) / 4` on `[-pi, pi]` is the
//!   lobe's own azimuthal factor `c`;
//! - **volume**: `theta_i = -theta_o + 2 gamma_v z`, `phi_i` uniform;
//! - **isotropic**: uniform on the sphere (`sin theta_i` uniform in `[-1, 1]`, `phi_i`
//!   uniform), density `1 / 4 pi` per solid angle.
//!
//! `g(gamma, theta_h)` with `theta_h = (theta_i + theta_o) / 2` is a Gaussian of standard
//! deviation `2 gamma` in `theta_i` centred on `-theta_o`, which is what the two Gaussian
//! components draw. A draw with `|theta_i| >= pi / 2` is a failed sample (zero contribution):
//! the density is the untruncated Gaussian's, so no rejection loop is needed and the
//! estimator stays exactly unbiased; the densities here integrate over the sphere to the
//! probability that a draw is valid, not to 1.
//!
//! The full model's BSDF strategy ([`FullMixture`], docs/method.md §6.2) picks a tangent
//! sample in proportion to its weight and draws from its thread's mixture in its tilted frame.

use std::f64::consts::{FRAC_PI_2, PI};

use super::full::FullFrames;
use super::integrate::{directional_albedo_terms, Accuracy};
use super::model::{cos_half_phi_d, gaussian, wrap_angle, Angles, FibreFrame};
use crate::fabric::{Fabric, Scattering};
use crate::model::terms::Term;

/// Least share of each component in the mixture, as a fraction of the three directional
/// integrals' sum: keeps the density positive wherever the model is (the Gaussians underflow
/// in fp32 far from their peak) and bounds the estimator of a part the others dwarf. Reaches
/// the shader as a specialization constant.
pub const MIXTURE_FLOOR: f64 = 0.05;

/// Smallest `cos(theta)` a density per solid angle divides by (the thread axis itself, where
/// a density in `(theta, phi)` becomes infinite per solid angle). Far below any `cos(theta)`
/// an fp32 direction off the axis has, so it changes no density but the axis's. Reaches the
/// shader as a specialization constant.
pub const MIN_COS_THETA: f64 = 1e-20;

/// Entries of [`MixtureTable`]: `|theta_o|` from 0 to `pi / 2` in steps of 2.8 degrees.
/// Reaches the shader as a specialization constant.
pub const MIXTURE_ENTRIES: usize = 33;

/// The directional integrals `integral f_s cos(theta_i) dw_i` of the three parts of the model
/// (surface; volume Gaussian and isotropic, albedo included, mean over RGB) at
/// `|theta_o| = (pi / 2) k / (MIXTURE_ENTRIES - 1)`, from which the BSDF strategy takes its
/// mixture's shares per pixel (docs/method.md §2.1). The integrals depend on the view only
/// through `|theta_o|` (the model is even in `theta_i, theta_o` together and depends on the
/// azimuths only through `phi_d`). Built by [`directional_albedo_terms`] at
/// [`Accuracy::FAST`] (about 20 ms per fabric); the GPU gets the same numbers in fp32.
#[derive(Clone, Debug, PartialEq)]
pub struct MixtureTable {
    /// The parts' integrals per entry, indexed by [`Term`].
    pub entries: Vec<[f64; Term::COUNT]>,
}

impl MixtureTable {
    /// The table of `fabric`.
    pub fn new(fabric: &Scattering) -> Self {
        let frame = FibreFrame::new([0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
            .expect("the z axis and the x axis are orthogonal");
        let entries = (0..MIXTURE_ENTRIES)
            .map(|k| {
                let theta_o = FRAC_PI_2 * k as f64 / (MIXTURE_ENTRIES - 1) as f64;
                let wo = frame.direction(theta_o, 0.0);
                let t = directional_albedo_terms(fabric, &frame, wo, Accuracy::FAST);
                let mean = |v: [f64; 3]| (v[0] + v[1] + v[2]) / 3.0;
                // The surface part is grey: any channel is its mean.
                Term::ALL.map(|term| {
                    if term.is_volume() {
                        mean(t[term])
                    } else {
                        t[term][0]
                    }
                })
            })
            .collect();
        MixtureTable { entries }
    }

    /// Shares of the mixture's components (indexed by [`Term`]) for a view at `theta_o`: the
    /// integrals interpolated linearly in `|theta_o|`, each raised to at least
    /// [`MIXTURE_FLOOR`] of their sum, normalised to sum 1. Any positive shares keep the
    /// estimator unbiased; these only decide its variance.
    pub fn shares(&self, theta_o: f64) -> [f64; Term::COUNT] {
        let x = (theta_o.abs() / FRAC_PI_2).min(1.0) * (MIXTURE_ENTRIES - 1) as f64;
        let k = (x as usize).min(MIXTURE_ENTRIES - 2);
        let f = x - k as f64;
        let (a, b) = (self.entries[k], self.entries[k + 1]);
        let raw: [f64; Term::COUNT] = std::array::from_fn(|t| a[t] + f * (b[t] - a[t]));
        let floor = MIXTURE_FLOOR * (raw[0] + raw[1] + raw[2]);
        let w = raw.map(|r| r.max(floor));
        let total = w[0] + w[1] + w[2];
        w.map(|x| x / total)
    }
}

/// Draws a direction from the mixture `mix` (shares from [`MixtureTable::shares`]) for the view `o`, with
/// four uniform numbers in `[0, 1)`: `u[0]` picks the component, `u[1]`, `u[2]` give the
/// Gaussian (Box–Muller) or `sin(theta)`, `u[3]` the azimuth. `None` for a failed sample
/// (`|theta_i| >= pi / 2`).
pub fn sample(
    fabric: &Scattering,
    mix: &[f64; Term::COUNT],
    o: Angles,
    u: [f64; 4],
) -> Option<Angles> {
    let [surface, volume, _] = *mix;
    let z = || (-2.0 * (1.0 - u[1]).ln()).sqrt() * (2.0 * PI * u[2]).cos();
    let (theta, phi) = if u[0] < surface {
        let phi_d = 2.0 * (2.0 * u[3] - 1.0).asin();
        (-o.theta + 2.0 * fabric.gamma_s * z(), o.phi + phi_d)
    } else if u[0] < surface + volume {
        (-o.theta + 2.0 * fabric.gamma_v * z(), 2.0 * PI * u[3])
    } else {
        ((2.0 * u[1] - 1.0).asin(), 2.0 * PI * u[3])
    };
    (theta.abs() < FRAC_PI_2).then(|| Angles {
        theta,
        phi: wrap_angle(phi),
    })
}

/// Densities in `(theta, phi)` (per `dtheta dphi`, not per solid angle) of the components
/// (indexed by [`Term`]) at `i` for the view `o`, untruncated: `N(theta_i; -theta_o, 2 gamma_s)
/// cos(phi_d / 2) / 4`, `N(theta_i; -theta_o, 2 gamma_v) / 2 pi`, `cos(theta_i) / 4 pi`.
pub fn component_densities(fabric: &Scattering, o: Angles, i: Angles) -> [f64; Term::COUNT] {
    let c = cos_half_phi_d(i.phi - o.phi);
    let d = i.theta + o.theta;
    [
        gaussian(2.0 * fabric.gamma_s, d) * c / 4.0,
        gaussian(2.0 * fabric.gamma_v, d) / (2.0 * PI),
        i.theta.cos().max(0.0) / (4.0 * PI),
    ]
}

/// The mixture's density per solid angle at `i` for the view `o`:
/// `(mix_s p_s + mix_v p_v) / cos(theta_i) + mix_i / 4 pi`, finite everywhere (the cosine is
/// floored at [`MIN_COS_THETA`]) and at least `mix_i / 4 pi`.
pub fn density(fabric: &Scattering, mix: &[f64; Term::COUNT], o: Angles, i: Angles) -> f64 {
    let [mix_s, mix_v, mix_i] = *mix;
    let [p_s, p_v, _] = component_densities(fabric, o, i);
    let cos_theta = i.theta.cos().max(MIN_COS_THETA);
    (mix_s * p_s + mix_v * p_v) / cos_theta + mix_i / (4.0 * PI)
}

/// The full model's BSDF strategy at one shaded point (docs/method.md §6.2; twin of
/// `estimate_full_model` in `glsl/monte_carlo.comp`): tangent sample `s` with probability
/// `w_s / W`, `W = sum_s w_s`, then [`sample`] with its thread's scattering function and
/// [`MixtureTable`] shares in its tilted frame; the density per solid angle is the mixture
/// `sum_s (w_s / W) density_s`.
#[derive(Clone, Debug)]
pub struct FullMixture {
    /// `(tilted frame, w_s / W, thread)` of each tangent sample of positive weight.
    samples: Vec<(FibreFrame, f64, usize)>,
    /// Each thread's scattering function and mixture table.
    threads: Vec<(Scattering, MixtureTable)>,
}

impl FullMixture {
    /// The strategy of `fabric` at the point of `frames`; `None` when every tangent sample
    /// weighs 0 (`W = 0`: the integrand is 0, and the BSDF strategy contributes 0).
    pub fn new(fabric: &Fabric, frames: &FullFrames) -> Option<Self> {
        let total: f64 = frames.samples.iter().map(|s| s.weight).sum();
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        let samples = frames
            .samples
            .iter()
            .filter(|s| s.weight > 0.0)
            .map(|s| (s.frame, s.weight / total, s.thread))
            .collect();
        let threads = (0..fabric.threads.len())
            .map(|k| {
                let s = fabric.scattering(k);
                (s, MixtureTable::new(&s))
            })
            .collect();
        Some(FullMixture { samples, threads })
    }

    /// The density per solid angle at the unit direction `w` for the unit view `wo`.
    pub fn density(&self, w: [f64; 3], wo: [f64; 3]) -> f64 {
        self.samples
            .iter()
            .map(|(frame, p, k)| {
                let (s, table) = &self.threads[*k];
                let o = frame.angles(wo);
                p * density(s, &table.shares(o.theta), o, frame.angles(w))
            })
            .sum()
    }

    /// Draws a unit direction for the unit view `wo` with five uniform numbers in `[0, 1)`:
    /// `u[0]` picks the tangent sample (the first whose running probability exceeds it),
    /// `u[1..]` are [`sample`]'s. `None` for a failed sample.
    pub fn sample(&self, wo: [f64; 3], u: [f64; 5]) -> Option<[f64; 3]> {
        let mut running = 0.0;
        let mut chosen = self.samples.len() - 1;
        for (j, (_, p, _)) in self.samples.iter().enumerate() {
            running += p;
            if running > u[0] {
                chosen = j;
                break;
            }
        }
        let (frame, _, k) = &self.samples[chosen];
        let (s, table) = &self.threads[*k];
        let o = frame.angles(wo);
        let i = sample(s, &table.shares(o.theta), o, [u[1], u[2], u[3], u[4]])?;
        Some(frame.direction(i.theta, i.phi))
    }
}

/// The sample counts `(n_map, n_bsdf)` of `samples` directions when the two strategies
/// alternate, the map first: `(ceil(N / 2), floor(N / 2))`.
pub fn alternating_counts(samples: u32) -> (u32, u32) {
    (samples.div_ceil(2), samples / 2)
}

/// The power-heuristic weights `(w_map, w_bsdf)` of one texel, from `n_map` samples of the map
/// strategy with density `p_map` per solid angle and `n_bsdf` samples of the BSDF strategy
/// with density `p_bsdf` (both evaluated at the texel, so the pair depends on the texel only):
/// `w_map = (n_map p_map)^2 / ((n_map p_map)^2 + (n_bsdf p_bsdf)^2)`, `w_bsdf = 1 - w_map`
/// up to rounding. A strategy with no samples has weight 0; where neither density is positive
/// the BSDF strategy takes the texel. Both products (finite, negative densities taken as 0)
/// are scaled by their maximum first, so no square overflows.
pub fn mis_weights(n_map: u32, p_map: f64, n_bsdf: u32, p_bsdf: f64) -> (f64, f64) {
    if n_bsdf == 0 {
        return (1.0, 0.0);
    }
    if n_map == 0 {
        return (0.0, 1.0);
    }
    let a = n_map as f64 * p_map.max(0.0);
    let b = n_bsdf as f64 * p_bsdf.max(0.0);
    let m = a.max(b);
    if m == 0.0 {
        return (0.0, 1.0);
    }
    let (a, b) = ((a / m).powi(2), (b / m).powi(2));
    (a / (a + b), b / (a + b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::EnvMap;
    use crate::model::quadrature::GaussLegendre;
    use crate::reference::integrate::brute_force_env;
    use crate::reference::model::{f_s_dirs, FibreFrame};
    use rand::{Rng, SeedableRng};

    fn presets() -> [(&'static str, Scattering); 2] {
        [
            ("linen-plain", Scattering::linen_plain()),
            ("satin-charmeuse", Scattering::satin_charmeuse()),
        ]
    }

    /// Views `theta_o` (radians): normal incidence, oblique, grazing, 0.01 degrees and 1e-6
    /// radians from the thread axis, and the axis's other end.
    fn views() -> [f64; 6] {
        [
            0.0,
            0.6,
            -1.2,
            FRAC_PI_2 - 0.01f64.to_radians(),
            FRAC_PI_2 - 1e-6,
            -FRAC_PI_2,
        ]
    }

    /// Probability that `-theta_o + sigma z` lies in `(-pi / 2, pi / 2)`.
    fn gaussian_valid(sigma: f64, theta_o: f64) -> f64 {
        let s = sigma * std::f64::consts::SQRT_2;
        0.5 * (libm::erf((FRAC_PI_2 + theta_o) / s) - libm::erf((-FRAC_PI_2 + theta_o) / s))
    }

    /// `integral f(theta, phi) dtheta dphi` over `[lo, hi] x [phi_o - pi, phi_o + pi]`: composite
    /// Gauss–Legendre, 8 nodes on panels of 0.25 degrees in `theta`, 16 nodes in `phi` (the
    /// densities are smooth in `phi_d` on `(-pi, pi)`).
    fn quadrature(lo: f64, hi: f64, phi_o: f64, mut f: impl FnMut(Angles) -> f64) -> f64 {
        let panels = (((hi - lo) / 0.25f64.to_radians()).ceil() as usize).max(1);
        let (rule_t, rule_p) = (GaussLegendre::new(8), GaussLegendre::new(16));
        let mut total = 0.0;
        for k in 0..panels {
            let a = lo + (hi - lo) * k as f64 / panels as f64;
            let b = lo + (hi - lo) * (k + 1) as f64 / panels as f64;
            rule_t.for_each_node(a, b, |theta, wt| {
                rule_p.for_each_node(phi_o - PI, phi_o + PI, |phi, wp| {
                    total += wt * wp * f(Angles { theta, phi });
                });
            });
        }
        total
    }

    #[test]
    fn mixture_density_integrates_to_the_probability_of_a_valid_sample() {
        for (name, fabric) in presets() {
            let table = MixtureTable::new(&fabric);
            for theta_o in views() {
                let o = Angles {
                    theta: theta_o,
                    phi: 0.7,
                };
                let valid = [
                    gaussian_valid(2.0 * fabric.gamma_s, theta_o),
                    gaussian_valid(2.0 * fabric.gamma_v, theta_o),
                    1.0,
                ];
                for (c, want) in valid.iter().enumerate() {
                    let got = quadrature(-FRAC_PI_2, FRAC_PI_2, o.phi, |i| {
                        component_densities(&fabric, o, i)[c]
                    });
                    assert!(
                        (got - want).abs() < 1e-10,
                        "{name}, theta_o {theta_o}, component {c}: {got} vs {want}"
                    );
                }
                let mix = table.shares(theta_o);
                assert!((mix.iter().sum::<f64>() - 1.0).abs() < 1e-15);
                assert!(mix
                    .iter()
                    .all(|&m| m >= MIXTURE_FLOOR / (1.0 + 3.0 * MIXTURE_FLOOR)));
                // Per solid angle: dw = cos(theta) dtheta dphi.
                let got = quadrature(-FRAC_PI_2, FRAC_PI_2, o.phi, |i| {
                    density(&fabric, &mix, o, i) * i.theta.cos()
                });
                let want: f64 = (0..3).map(|c| mix[c] * valid[c]).sum();
                assert!(
                    (got - want).abs() < 1e-10,
                    "{name}, theta_o {theta_o}, mixture {mix:?}: {got} vs {want}"
                );
                // Finite and at least the isotropic share's everywhere, the axis included.
                for theta in [-FRAC_PI_2, -theta_o, 0.0, FRAC_PI_2] {
                    let p = density(&fabric, &mix, o, Angles { theta, phi: 0.7 });
                    assert!(p.is_finite() && p >= mix[2] / (4.0 * PI), "{p}");
                }
            }
        }
    }

    #[test]
    fn histogram_of_samples_matches_the_density() {
        // Bins of 5 x 10 degrees in (theta_i, phi_d); bins expecting fewer than 20 samples are
        // pooled into one. Pearson's statistic against the quadrature of the density must lie
        // within 5 standard deviations of its mean (dof + 5 sqrt(2 dof)), and the failed
        // fraction within 5 binomial standard deviations of 1 - P(valid).
        let (nt, np) = (36usize, 36usize);
        let samples = 200_000usize;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for (name, fabric) in presets() {
            let table = MixtureTable::new(&fabric);
            for theta_o in [0.3, FRAC_PI_2 - 0.01f64.to_radians()] {
                let o = Angles {
                    theta: theta_o,
                    phi: -2.0,
                };
                let mixed = table.shares(theta_o);
                let cases = [
                    ("surface", [1.0, 0.0, 0.0]),
                    ("volume", [0.0, 1.0, 0.0]),
                    ("isotropic", [0.0, 0.0, 1.0]),
                    ("mixture", mixed),
                ];
                for (case, mix) in cases {
                    let mut counts = vec![0usize; nt * np];
                    let mut failed = 0usize;
                    for _ in 0..samples {
                        let u = [rng.gen(), rng.gen(), rng.gen(), rng.gen()];
                        match sample(&fabric, &mix, o, u) {
                            Some(i) => {
                                assert!(i.theta.abs() < FRAC_PI_2 && i.phi.abs() <= PI);
                                let d = wrap_angle(i.phi - o.phi);
                                let bt = ((i.theta + FRAC_PI_2) / PI * nt as f64) as usize;
                                let bp = ((d + PI) / (2.0 * PI) * np as f64) as usize;
                                counts[bt.min(nt - 1) * np + bp.min(np - 1)] += 1;
                            }
                            None => failed += 1,
                        }
                    }
                    let (rule_t, rule_p) = (GaussLegendre::new(12), GaussLegendre::new(6));
                    let mut chi2 = 0.0;
                    let mut dof = 0usize;
                    let (mut pooled_count, mut pooled_expected) = (0.0, 0.0);
                    let mut valid = 0.0;
                    for bt in 0..nt {
                        let t0 = -FRAC_PI_2 + PI * bt as f64 / nt as f64;
                        let t1 = t0 + PI / nt as f64;
                        for bp in 0..np {
                            let p0 = o.phi - PI + 2.0 * PI * bp as f64 / np as f64;
                            let p1 = p0 + 2.0 * PI / np as f64;
                            let mut prob = 0.0;
                            rule_t.for_each_node(t0, t1, |theta, wt| {
                                rule_p.for_each_node(p0, p1, |phi, wp| {
                                    let i = Angles { theta, phi };
                                    prob += wt * wp * density(&fabric, &mix, o, i) * theta.cos();
                                });
                            });
                            valid += prob;
                            let expected = prob * samples as f64;
                            let n = counts[bt * np + bp] as f64;
                            if expected < 20.0 {
                                pooled_count += n;
                                pooled_expected += expected;
                            } else {
                                chi2 += (n - expected).powi(2) / expected;
                                dof += 1;
                            }
                        }
                    }
                    if pooled_expected > 0.0 {
                        chi2 += (pooled_count - pooled_expected).powi(2) / pooled_expected;
                        dof += 1;
                    }
                    let dof = dof.saturating_sub(1).max(1) as f64;
                    let limit = dof + 5.0 * (2.0 * dof).sqrt();
                    println!(
                        "{name}, theta_o {theta_o:.4}, {case}: chi2 {chi2:.1} for {dof} dof \
                         (limit {limit:.1}), failed {failed}"
                    );
                    assert!(
                        chi2 <= limit,
                        "{name}, theta_o {theta_o}, {case}: chi2 {chi2} > {limit} ({dof} dof)"
                    );
                    let p_fail = (1.0 - valid).max(0.0);
                    let sd = (samples as f64 * p_fail * (1.0 - p_fail)).sqrt();
                    let want = samples as f64 * p_fail;
                    assert!(
                        (failed as f64 - want).abs() <= 5.0 * sd + 1.0,
                        "{name}, theta_o {theta_o}, {case}: {failed} failed, {want} expected"
                    );
                }
            }
        }
    }

    #[test]
    fn mis_weights_sum_to_one_for_every_texel() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let (w, h) = (64u32, 32u32);
        let frame = FibreFrame::new([0.3, 0.9, -0.2], [0.0, 0.2, 1.0]).unwrap();
        for (_, fabric) in presets() {
            let table = MixtureTable::new(&fabric);
            for _ in 0..2000 {
                let theta_o = match rng.gen_range(0..4) {
                    0 => FRAC_PI_2 - rng.gen_range(0.0..1e-4),
                    _ => rng.gen_range(-FRAC_PI_2..FRAC_PI_2),
                };
                let o = Angles {
                    theta: theta_o,
                    phi: rng.gen_range(-PI..PI),
                };
                let (i, j) = (rng.gen_range(0..w), rng.gen_range(0..h));
                let d = EnvMap::direction(w, h, i, j);
                let p_bsdf = density(&fabric, &table.shares(theta_o), o, frame.angles(d));
                // A texel's map probability: 0 (black) or anything up to 1.
                let p_k: f64 = match rng.gen_range(0..4) {
                    0 => 0.0,
                    1 => 1.0,
                    _ => 10f64.powf(rng.gen_range(-30.0..0.0)),
                };
                let p_map = p_k / EnvMap::exact_solid_angle(w, h, j);
                let n: u32 = match rng.gen_range(0..4) {
                    0 => 1,
                    1 => rng.gen_range(1..8),
                    _ => rng.gen_range(1..=1 << 20),
                };
                let (n_map, n_bsdf) = alternating_counts(n);
                for (na, nb) in [(n_map, n_bsdf), (n, 0), (0, n)] {
                    let (wa, wb) = mis_weights(na, p_map, nb, p_bsdf);
                    assert!(
                        (wa + wb - 1.0).abs() <= 1e-12 && wa >= 0.0 && wb >= 0.0,
                        "n {na}/{nb}, p {p_map}/{p_bsdf}: {wa} + {wb}"
                    );
                    if nb == 0 {
                        assert_eq!((wa, wb), (1.0, 0.0));
                    } else if p_map == 0.0 || na == 0 {
                        assert_eq!((wa, wb), (0.0, 1.0));
                    }
                }
            }
        }
        assert_eq!(alternating_counts(1), (1, 0));
        assert_eq!(alternating_counts(7), (4, 3));
        assert_eq!(alternating_counts(8), (4, 4));
    }

    /// An 8 x 4 map (coarse, so that the midpoint and exact solid angles differ by 2.6%) with
    /// a sky gradient, a hot texel and a black one.
    fn small_map() -> EnvMap {
        let (w, h) = (8u32, 4u32);
        let mut env = EnvMap::constant(w, h, [0.0; 3]);
        for j in 0..h {
            for i in 0..w {
                let d = EnvMap::direction(w, h, i, j);
                let sky = (0.3 + 0.7 * d[1].max(0.0)) as f32;
                env.texels[(j * w + i) as usize] = [sky, 0.8 * sky, 1.2 * sky + 0.1 * i as f32];
            }
        }
        env.texels[(w + 5) as usize] = [40.0, 30.0, 20.0];
        env.texels[(3 * w + 2) as usize] = [0.0; 3];
        env
    }

    /// Importance sampling of `env`'s texels by their largest channel times solid angle, as
    /// the Monte Carlo pass draws them, and the check both estimator tests make with it.
    struct MapSampler<'a> {
        env: &'a EnvMap,
        weights: Vec<f64>,
        total: f64,
        cdf: Vec<f64>,
    }

    impl<'a> MapSampler<'a> {
        fn new(env: &'a EnvMap) -> Self {
            let n = (env.width * env.height) as usize;
            let mut sampler = MapSampler {
                env,
                weights: Vec::new(),
                total: 0.0,
                cdf: Vec::new(),
            };
            sampler.weights = (0..n)
                .map(|k| {
                    env.texels[k].iter().fold(0.0f32, |m, &x| m.max(x)) as f64 * sampler.omega(k)
                })
                .collect();
            sampler.total = sampler.weights.iter().sum();
            let total = sampler.total;
            sampler.cdf = sampler
                .weights
                .iter()
                .scan(0.0, |acc, x| {
                    *acc += x / total;
                    Some(*acc)
                })
                .collect();
            sampler
        }

        fn omega(&self, k: usize) -> f64 {
            EnvMap::solid_angle(self.env.width, self.env.height, k as u32 / self.env.width)
        }

        fn omega_exact(&self, k: usize) -> f64 {
            EnvMap::exact_solid_angle(self.env.width, self.env.height, k as u32 / self.env.width)
        }

        /// The map strategy's density at texel `k`, per steradian.
        fn p_map(&self, k: usize) -> f64 {
            self.weights[k] / self.total / self.omega_exact(k)
        }

        /// For each strategy (map, BSDF, both by MIS) of `samples` samples: map samples
        /// drawn from the texels, BSDF samples from `bsdf` (the texel hit and the density,
        /// `None` when no direction is drawn), each value `f l omega` weighted by
        /// `mis_weights` with `texel(k) = (f cos theta_i, p_map, p_bsdf)`; the estimate lies
        /// within 5 standard errors of `reference`.
        fn check(
            &self,
            rng: &mut rand::rngs::StdRng,
            texel: &dyn Fn(usize) -> ([f64; 3], f64, f64),
            bsdf: &mut dyn FnMut(&mut rand::rngs::StdRng) -> Option<(usize, f64)>,
            samples: u32,
            reference: [f64; 3],
            what: &str,
        ) {
            let n_texels = self.weights.len();
            for strategy in ["map", "bsdf", "mis"] {
                let (n_map, n_bsdf) = match strategy {
                    "map" => (samples, 0),
                    "bsdf" => (0, samples),
                    _ => alternating_counts(samples),
                };
                // Per strategy: the sum and sum of squares of its sample values.
                let mut moments = [[[0.0f64; 3]; 2]; 2];
                let mut add = |g: usize, v: [f64; 3]| {
                    for c in 0..3 {
                        moments[g][0][c] += v[c];
                        moments[g][1][c] += v[c] * v[c];
                    }
                };
                for _ in 0..n_map {
                    let u: f64 = rng.gen();
                    let k = self.cdf.partition_point(|&c| c <= u).min(n_texels - 1);
                    let (f, p_map, p_bsdf) = texel(k);
                    let (wa, _) = mis_weights(n_map, p_map, n_bsdf, p_bsdf);
                    let l = self.env.texels[k].map(|x| x as f64);
                    let p_k = self.weights[k] / self.total;
                    add(
                        0,
                        std::array::from_fn(|c| f[c] * l[c] * self.omega(k) / p_k * wa),
                    );
                }
                for _ in 0..n_bsdf {
                    let Some((k, p)) = bsdf(rng) else {
                        add(1, [0.0; 3]);
                        continue;
                    };
                    let (f, p_map, p_bsdf) = texel(k);
                    let (_, wb) = mis_weights(n_map, p_map, n_bsdf, p_bsdf);
                    let l = self.env.texels[k].map(|x| x as f64);
                    let area = self.omega(k) / self.omega_exact(k);
                    add(1, std::array::from_fn(|c| f[c] * l[c] * area * wb / p));
                }
                for c in 0..3 {
                    // The estimate is the sum of each strategy's mean; its variance the sum
                    // of each strategy's sample variance over its count.
                    let (mut mean, mut var) = (0.0, 0.0);
                    for (g, n) in [(0, n_map), (1, n_bsdf)] {
                        if n > 1 {
                            let n = n as f64;
                            let m = moments[g][0][c] / n;
                            mean += m;
                            var += (moments[g][1][c] / n - m * m) * n / (n - 1.0) / n;
                        }
                    }
                    let se = var.max(0.0).sqrt();
                    let err = (mean - reference[c]).abs();
                    assert!(
                        err <= 5.0 * se + 1e-12 * reference[c],
                        "{what}, {strategy}, channel {c}: {mean} vs {} (standard error {se})",
                        reference[c]
                    );
                }
            }
        }
    }

    #[test]
    fn estimators_are_unbiased_for_the_texel_sum() {
        // The whole estimator of docs/method.md §2.1 in f64: map samples at texel centres,
        // BSDF samples through the piecewise-constant integrand, and their MIS combination.
        // Each mean over 150000 samples lies within 5 standard errors of brute_force_env.
        let env = small_map();
        let (w, h) = (env.width, env.height);
        let map = MapSampler::new(&env);
        let frame = FibreFrame::new([0.4, 0.8, 0.3], [0.1, -0.3, 1.0]).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        for (name, fabric) in presets() {
            let table = MixtureTable::new(&fabric);
            for (theta_o, phi_o) in [(0.2, 0.4), (-1.3, 2.5), (FRAC_PI_2 - 1e-3, -1.0)] {
                let wo = frame.direction(theta_o, phi_o);
                let o = frame.angles(wo);
                let mix = table.shares(o.theta);
                let reference = brute_force_env(&env, &fabric, &frame, wo);
                // f_s cos(theta_i) at texel k's centre, and its MIS inputs.
                let texel = |k: usize| {
                    let d = EnvMap::direction(w, h, k as u32 % w, k as u32 / w);
                    let i = frame.angles(d);
                    let f = f_s_dirs(&fabric, &frame, d, wo).map(|x| x * i.theta.cos());
                    (f, map.p_map(k), density(&fabric, &mix, o, i))
                };
                let mut bsdf = |rng: &mut rand::rngs::StdRng| {
                    let u = [rng.gen(), rng.gen(), rng.gen(), rng.gen()];
                    let i = sample(&fabric, &mix, o, u)?;
                    let (ti, tj) = EnvMap::texel_of(w, h, frame.direction(i.theta, i.phi));
                    Some(((tj * w + ti) as usize, density(&fabric, &mix, o, i)))
                };
                let what = format!("{name}, view ({theta_o}, {phi_o})");
                map.check(&mut rng, &texel, &mut bsdf, 150_000, reference, &what);
            }
        }
    }

    #[test]
    fn full_model_estimators_are_unbiased_for_the_texel_sum() {
        // The full model's estimators of docs/method.md §6.2 in f64: map samples of texels
        // (each as the reference takes it, §6.4), BSDF samples from FullMixture through the
        // piecewise-constant integrand, and their MIS combination. Each mean over 60000
        // samples lies within 5 standard errors of brute_force_env_full.
        use crate::reference::full::brute_force_env_full;
        use crate::reference::integrate::EnvDirections;
        let env = small_map();
        let (w, h) = (env.width, env.height);
        let dirs = EnvDirections::new(w, h);
        let map = MapSampler::new(&env);
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        for name in [
            "sadeghi-velvet",
            "sadeghi-satin-charmeuse",
            "sadeghi-silk-shot",
        ] {
            let mut fabric = Fabric::preset(name).unwrap();
            fabric.tangent_samples = 4;
            let (t, n) = ([0.4, 0.8, 0.3], [0.1, -0.3, 1.0]);
            let frames = FullFrames::new(&fabric, t, n).unwrap();
            let mixture = FullMixture::new(&fabric, &frames).unwrap();
            for wo in [[0.3, 0.2, 0.93], [-0.8, 0.5, 0.2]] {
                let wo = crate::reference::model::normalize(wo).unwrap();
                let reference = brute_force_env_full(&dirs, &env, &frames, wo).total();
                // Per texel: its integrand as the reference takes it (with masking, its part
                // above the horizon) and the two densities at its centre.
                let (half_theta, half_phi) = (0.5 * PI / h as f64, PI / w as f64);
                let texels: Vec<([f64; 3], f64, f64)> = (0..w * h)
                    .map(|k| {
                        let d = EnvMap::direction(w, h, k % w, k / w);
                        (
                            frames.texel_integrand(d, half_theta, half_phi, wo).total(),
                            map.p_map(k as usize),
                            mixture.density(d, wo),
                        )
                    })
                    .collect();
                let texel = |k: usize| texels[k];
                let mut bsdf = |rng: &mut rand::rngs::StdRng| {
                    let u = [rng.gen(), rng.gen(), rng.gen(), rng.gen(), rng.gen()];
                    let d = mixture.sample(wo, u)?;
                    let (ti, tj) = EnvMap::texel_of(w, h, d);
                    Some(((tj * w + ti) as usize, mixture.density(d, wo)))
                };
                let what = format!("{name}, view {wo:?}");
                map.check(&mut rng, &texel, &mut bsdf, 60_000, reference, &what);
            }
        }
    }
}
