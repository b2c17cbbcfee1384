//! Schlick's Fresnel factors in bases of four functions of `c` (docs/method.md §3.4,
//! "Fresnel bases").
//!
//! With Schlick's Fresnel, a part's azimuthal integrand is a kernel `K(a, c)`, a polynomial
//! in `a = cos(theta_d)` and `c = |cos(phi_d / 2)|`: the volume's `F_t^2 = (1 - F0)^2 T(a c)`,
//! `T(x) = (1 - (1 - x)^5)^2` (degree 10 in `c`), and the surface's
//! `F_r c = F0 c + (1 - F0) c (1 - a c)^5` (degree 6). The paper's table gives their
//! azimuthal integrals through the powers `N_p = E[c^p]` (the von Mises mean): nine powers
//! in three texture layers for the volume, six in two for the surface. Both kernels are of
//! low separable rank on `[0, 1]^2`: the best four terms `sum_k f_k(a) v_k(c)` are within
//! 1.1e-4 (`T(a c)`) and 3.1e-4 (`c (1 - a c)^5`) of them everywhere. So the table holds
//! each basis's moments `M_k = E[v_k(c)]` in one layer, and a part reads one layer per point.
//!
//! Contracting the projections `N_p ~ sum_k <c^p, v_k> M_k` with the kernel's coefficients
//! gives `K(a, c) ~ sum_k q_k(a) v_k(c)` with `q_k(a) = sum_(j, p) kappa_(j p) <c^p, v_k> a^j`
//! ([`FresnelBasis::weight`]): the projection of `K(a, .)` onto the `v_k`, for every `a`. The
//! shade pass interpolates a part's four moments along its nodes and takes `sum_k q_k(a) M_k`
//! at each: the powers themselves are never formed. The f64 twin recovers the powers from the
//! moments ([`FresnelBasis::powers`]) and contracts them: the same sum, as the projection is
//! linear.
//!
//! The `v_k` are the leading right singular functions of the kernel sampled on Chebyshev
//! nodes in both variables, found once in f64 (Jacobi on the 64 x 64 Gram matrix). They reach
//! the table pass as Chebyshev coefficients in `s = 2 c - 1` (evaluated by Clenshaw's
//! recurrence: their monomial coefficients reach 1e4 and would cancel in fp32) and the shade
//! passes as the weights' coefficients.

use std::sync::OnceLock;

/// Functions in a basis: one RGBA layer.
pub const RANK: usize = 4;
/// The volume kernel's degree in `c` and in `a`.
pub const VOLUME_DEGREE: usize = 10;
/// The surface kernel's degree in `c` (in `a`: one less).
pub const SURFACE_DEGREE: usize = 6;
/// Chebyshev nodes per variable of the sampled kernel (more than the degree + 1, so the
/// coefficient transforms below are exact for polynomials of that degree).
const NODES: usize = 64;

/// A kernel's basis, as the passes and the f64 twin use it; `N` is the kernel's degree in
/// `c` plus one (its degree in `a` is at most that too).
#[derive(Clone, Debug, PartialEq)]
pub struct FresnelBasis<const N: usize> {
    /// `v_k(c) = sum_j chebyshev[k][j] T_j(2 c - 1)`, normalised to a mean square of 1 over
    /// the Chebyshev nodes; the sign makes the largest value positive.
    pub chebyshev: [[f64; N]; RANK],
    /// The same functions in monomials: `v_k(c) = sum_p monomial[k][p] c^p`.
    pub monomial: [[f64; N]; RANK],
    /// `N_p ~ sum_k projection[p][k] M_k` (the discrete projection of `c^p` onto the `v_k`).
    pub projection: [[f64; RANK]; N],
    /// `q_k(a) = sum_j weight[j][k] a^j`, `weight[j][k] = sum_p kappa[j][p] projection[p][k]`
    /// for the kernel `K(a, c) = sum_(j, p) kappa[j][p] a^j c^p`.
    pub weight: [[f64; RANK]; N],
}

/// The volume's basis: `T(a c)` (`(1 - F0)^2` apart).
pub type VolumeBasis = FresnelBasis<{ VOLUME_DEGREE + 1 }>;
/// The surface's basis: `c (1 - a c)^5`, whose value at `a = 0` is `c` (`F_r c` is
/// `F0 c + (1 - F0) c (1 - a c)^5`).
pub type SurfaceBasis = FresnelBasis<{ SURFACE_DEGREE + 1 }>;

fn binomial(n: u64, k: u64) -> f64 {
    if k > n {
        return 0.0;
    }
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// `T(x) = (1 - (1 - x)^5)^2` as `x^2 (1 + q + q^2 + q^3 + q^4)^2`, `q = 1 - x`: positive
/// terms only (twin of the table pass's form).
pub fn schlick_transmission(x: f64) -> f64 {
    let q = 1.0 - x;
    let s = 1.0 + q * (1.0 + q * (1.0 + q * (1.0 + q)));
    x * x * s * s
}

/// `T(x) = sum_p coefficient[p] x^p`: `[C(10, p) - 2 C(5, p)] (-1)^p` for p >= 1 (0 for
/// p = 0 and 1).
pub fn schlick_transmission_coefficients() -> [f64; VOLUME_DEGREE + 1] {
    // T = 1 - 2 q^5 + q^10 with q^n = sum_p C(n, p) (-x)^p: the constant terms cancel.
    std::array::from_fn(|p| {
        let sign = if p % 2 == 0 { 1.0 } else { -1.0 };
        let c = sign * (binomial(10, p as u64) - 2.0 * binomial(5, p as u64));
        if p == 0 {
            c + 1.0
        } else {
            c
        }
    })
}

/// The volume kernel's coefficients: `kappa[p][p] = t_p` of [`schlick_transmission_coefficients`].
pub fn volume_kernel() -> [[f64; VOLUME_DEGREE + 1]; VOLUME_DEGREE + 1] {
    let t = schlick_transmission_coefficients();
    std::array::from_fn(|j| std::array::from_fn(|p| if j == p { t[p] } else { 0.0 }))
}

/// The surface kernel's coefficients: `c (1 - a c)^5 = sum_j C(5, j) (-1)^j a^j c^(j + 1)`.
pub fn surface_kernel() -> [[f64; SURFACE_DEGREE + 1]; SURFACE_DEGREE + 1] {
    std::array::from_fn(|j| {
        std::array::from_fn(|p| {
            let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
            if p == j + 1 {
                sign * binomial(5, j as u64)
            } else {
                0.0
            }
        })
    })
}

/// `sum_(j, p) kappa[j][p] a^j c^p`.
pub fn kernel_value<const N: usize>(kappa: &[[f64; N]; N], a: f64, c: f64) -> f64 {
    let horner = |row: &[f64; N]| row.iter().rev().fold(0.0, |acc, &k| acc * c + k);
    kappa
        .iter()
        .rev()
        .fold(0.0, |acc, row| acc * a + horner(row))
}

/// Clenshaw's recurrence for `sum_j coefficients[j] T_j(s)`.
pub fn chebyshev_sum(coefficients: &[f64], s: f64) -> f64 {
    let (mut b1, mut b2) = (0.0, 0.0);
    for &a in coefficients.iter().skip(1).rev() {
        let b0 = a + 2.0 * s * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    coefficients.first().copied().unwrap_or(0.0) + s * b1 - b2
}

impl<const N: usize> FresnelBasis<N> {
    /// `v_k(c)` by its Chebyshev coefficients.
    pub fn eval(&self, k: usize, c: f64) -> f64 {
        chebyshev_sum(&self.chebyshev[k], 2.0 * c - 1.0)
    }

    /// `M_k = sum_p monomial[k][p] N_p` from the powers `n[p - 1] = N_p`, p = 1..N-1
    /// (`N_0 = 1`; further powers are not used).
    pub fn moments(&self, n: &[f64]) -> [f64; RANK] {
        std::array::from_fn(|k| {
            let m = &self.monomial[k];
            m[0] + (1..N).map(|p| m[p] * n[p - 1]).sum::<f64>()
        })
    }

    /// `K(a, c) ~ sum_k q_k(a) v_k(c)`: the weights `q_k(a)` of the moments.
    pub fn weights(&self, a: f64) -> [f64; RANK] {
        std::array::from_fn(|k| self.weight.iter().rev().fold(0.0, |acc, w| acc * a + w[k]))
    }

    /// The powers recovered from the moments: `N_p ~ sum_k projection[p][k] M_k` at index p
    /// (index 0: the projection of 1).
    pub fn powers(&self, m: &[f64; RANK]) -> [f64; N] {
        std::array::from_fn(|p| (0..RANK).map(|k| self.projection[p][k] * m[k]).sum())
    }

    /// The powers `N_1..N_(N-1)` in `n[0..N-1]` replaced by those recovered from their
    /// moments (as a part reads them from the basis layer).
    pub fn recover(&self, n: &mut [f64]) {
        let recovered = self.powers(&self.moments(n));
        n[..N - 1].copy_from_slice(&recovered[1..]);
    }
}

/// The volume's basis, computed on first use.
pub fn volume_basis() -> &'static VolumeBasis {
    static BASIS: OnceLock<VolumeBasis> = OnceLock::new();
    BASIS.get_or_init(|| compute(&volume_kernel()))
}

/// The surface's basis, computed on first use.
pub fn surface_basis() -> &'static SurfaceBasis {
    static BASIS: OnceLock<SurfaceBasis> = OnceLock::new();
    BASIS.get_or_init(|| compute(&surface_kernel()))
}

/// Chebyshev nodes of the first kind on `[-1, 1]`.
fn chebyshev_nodes() -> [f64; NODES] {
    std::array::from_fn(|i| (std::f64::consts::PI * (i as f64 + 0.5) / NODES as f64).cos())
}

fn compute<const N: usize>(kappa: &[[f64; N]; N]) -> FresnelBasis<N> {
    let s = chebyshev_nodes();
    let c: [f64; NODES] = std::array::from_fn(|i| 0.5 * (1.0 + s[i]));
    // Gram matrix over c of the kernel sampled at a = c-nodes: G = K^T K.
    let kernel: Vec<[f64; NODES]> = c
        .iter()
        .map(|&a| std::array::from_fn(|j| kernel_value(kappa, a, c[j])))
        .collect();
    let mut gram = vec![[0.0f64; NODES]; NODES];
    for row in &kernel {
        for p in 0..NODES {
            for q in 0..NODES {
                gram[p][q] += row[p] * row[q];
            }
        }
    }
    let (values, vectors) = jacobi_eigen(gram);
    let mut order: Vec<usize> = (0..NODES).collect();
    order.sort_by(|&x, &y| values[y].total_cmp(&values[x]));
    let scale = (NODES as f64).sqrt();
    let samples: [[f64; NODES]; RANK] = std::array::from_fn(|k| {
        let column = order[k];
        let mut v: [f64; NODES] = std::array::from_fn(|j| vectors[j][column] * scale);
        let largest = v
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if largest < 0.0 {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        v
    });
    // Chebyshev coefficients by the discrete cosine transform on the nodes (exact for degree
    // below NODES); the kernel's functions are of degree N - 1, so higher ones vanish.
    let chebyshev: [[f64; N]; RANK] = std::array::from_fn(|k| {
        std::array::from_fn(|m| {
            let sum: f64 = (0..NODES)
                .map(|i| samples[k][i] * (m as f64 * (s[i].acos())).cos())
                .sum();
            sum * if m == 0 { 1.0 } else { 2.0 } / NODES as f64
        })
    });
    let monomial = std::array::from_fn(|k| chebyshev_to_monomial(&chebyshev[k]));
    let projection: [[f64; RANK]; N] = std::array::from_fn(|p| {
        std::array::from_fn(|k| {
            let dot: f64 = (0..NODES)
                .map(|i| c[i].powi(p as i32) * samples[k][i])
                .sum();
            dot / NODES as f64
        })
    });
    let weight = std::array::from_fn(|j| {
        std::array::from_fn(|k| (0..N).map(|p| kappa[j][p] * projection[p][k]).sum())
    });
    FresnelBasis {
        chebyshev,
        monomial,
        projection,
        weight,
    }
}

/// Monomial coefficients in `c` of `sum_j a[j] T_j(2 c - 1)`.
fn chebyshev_to_monomial<const N: usize>(a: &[f64; N]) -> [f64; N] {
    // T_j(s) in powers of s by T_{j+1} = 2 s T_j - T_{j-1}.
    let mut t: Vec<[f64; N]> = vec![[0.0; N]; N];
    t[0][0] = 1.0;
    if N > 1 {
        t[1][1] = 1.0;
    }
    for j in 1..N.saturating_sub(1) {
        for p in 0..N {
            let up = if p > 0 { 2.0 * t[j][p - 1] } else { 0.0 };
            t[j + 1][p] = up - t[j - 1][p];
        }
    }
    let mut in_s = [0.0; N];
    for j in 0..N {
        for p in 0..N {
            in_s[p] += a[j] * t[j][p];
        }
    }
    // s = 2 c - 1: s^p = sum_q C(p, q) 2^q c^q (-1)^(p - q).
    let mut out = [0.0; N];
    for (p, &coefficient) in in_s.iter().enumerate() {
        let mut binomial = 1.0;
        for (q, o) in out.iter_mut().enumerate().take(p + 1) {
            let sign = if (p - q) % 2 == 0 { 1.0 } else { -1.0 };
            *o += coefficient * binomial * 2f64.powi(q as i32) * sign;
            binomial = binomial * (p - q) as f64 / (q + 1) as f64;
        }
    }
    out
}

/// Eigenvalues and eigenvectors (columns) of a symmetric matrix by cyclic Jacobi rotations.
fn jacobi_eigen(mut a: Vec<[f64; NODES]>) -> ([f64; NODES], Vec<[f64; NODES]>) {
    let n = NODES;
    let mut v = vec![[0.0f64; NODES]; NODES];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let norm: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..64 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off <= 1e-30 * norm {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let cs = 1.0 / (t * t + 1.0).sqrt();
                let sn = t * cs;
                for row in a.iter_mut() {
                    let (x, y) = (row[p], row[q]);
                    row[p] = cs * x - sn * y;
                    row[q] = sn * x + cs * y;
                }
                let (rp, rq) = (a[p], a[q]);
                a[p] = std::array::from_fn(|k| cs * rp[k] - sn * rq[k]);
                a[q] = std::array::from_fn(|k| sn * rp[k] + cs * rq[k]);
                for row in v.iter_mut() {
                    let (x, y) = (row[p], row[q]);
                    row[p] = cs * x - sn * y;
                    row[q] = sn * x + cs * y;
                }
            }
        }
    }
    (std::array::from_fn(|i| a[i][i]), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `K(a, c)` against a basis, contracted as the twin contracts it: the kernel's
    /// coefficients times `a^j` times the recovered powers of `c`.
    fn projected<const N: usize>(
        b: &FresnelBasis<N>,
        kappa: &[[f64; N]; N],
        a: f64,
        c: f64,
    ) -> f64 {
        let n: Vec<f64> = (1..N).map(|p| c.powi(p as i32)).collect();
        let recovered = b.powers(&b.moments(&n));
        let mut sum = 0.0;
        for (j, row) in kappa.iter().enumerate() {
            for (p, &k) in row.iter().enumerate() {
                let power = if p == 0 { 1.0 } else { recovered[p] };
                sum += k * a.powi(j as i32) * power;
            }
        }
        sum
    }

    fn worst_kernel_error<const N: usize>(b: &FresnelBasis<N>, kappa: &[[f64; N]; N]) -> f64 {
        let mut worst = 0.0f64;
        for i in 0..=200 {
            for j in 0..=200 {
                let (a, c) = (i as f64 / 200.0, j as f64 / 200.0);
                let err = (projected(b, kappa, a, c) - kernel_value(kappa, a, c)).abs();
                worst = worst.max(err);
            }
        }
        worst
    }

    #[test]
    fn kernel_forms_agree() {
        let e = schlick_transmission_coefficients();
        assert_eq!(e[0], 0.0);
        assert_eq!(e[1], 0.0);
        assert_eq!(e[2], 25.0);
        assert_eq!(e[10], 1.0);
        let (volume, surface) = (volume_kernel(), surface_kernel());
        for i in 0..=100 {
            let x = i as f64 / 100.0;
            let direct = (1.0 - (1.0 - x).powi(5)).powi(2);
            let series: f64 = (0..=VOLUME_DEGREE).map(|p| e[p] * x.powi(p as i32)).sum();
            assert!((schlick_transmission(x) - direct).abs() < 1e-14, "{x}");
            assert!((series - direct).abs() < 1e-12, "{x}");
            for a in [0.0, 0.35, 1.0] {
                let t = kernel_value(&volume, a, x);
                assert!(
                    (t - schlick_transmission(a * x)).abs() < 1e-12,
                    "T({a} {x})"
                );
                let s = kernel_value(&surface, a, x);
                assert!((s - x * (1.0 - a * x).powi(5)).abs() < 1e-14, "S({a}, {x})");
            }
        }
    }

    #[test]
    fn four_functions_carry_the_kernels() {
        let volume = worst_kernel_error(volume_basis(), &volume_kernel());
        let surface = worst_kernel_error(surface_basis(), &surface_kernel());
        eprintln!("rank-{RANK} bases: worst error volume {volume:e}, surface {surface:e}");
        // Measured 1.1e-4 and 3.1e-4 (the fifth singular values are 7.9e-5 and 4.3e-4 of the
        // first); bases of three would be 1.8e-3 and 3.5e-3.
        assert!(volume < 2e-4, "volume {volume:e}");
        assert!(surface < 5e-4, "surface {surface:e}");
        assert!(volume > 1e-6 && surface > 1e-6, "suspiciously exact");
    }

    #[test]
    fn weights_contract_the_recovered_powers() {
        // sum_k q_k(a) M_k is the contraction of the recovered powers with the kernel's
        // coefficients (the shade pass's form and the twin's), for moments of any
        // distribution of c.
        fn check<const N: usize>(b: &FresnelBasis<N>, kappa: &[[f64; N]; N]) {
            for (c, w) in [(0.3, 0.6), (0.8, 0.25), (1.0, 0.15)] {
                let n: Vec<f64> = (1..N).map(|p| w * f64::powi(c, p as i32)).collect();
                let m = b.moments(&n);
                let recovered = b.powers(&m);
                for i in 0..=20 {
                    let a = i as f64 / 20.0;
                    let mut powers = 0.0;
                    for (j, row) in kappa.iter().enumerate() {
                        for (p, &k) in row.iter().enumerate() {
                            // The kernels have no constant term in c.
                            assert!(p > 0 || k == 0.0);
                            powers += k * a.powi(j as i32) * recovered[p];
                        }
                    }
                    let q = b.weights(a);
                    let weighted: f64 = (0..RANK).map(|k| q[k] * m[k]).sum();
                    assert!(
                        (weighted - powers).abs() < 1e-12,
                        "a {a}: {weighted} vs {powers}"
                    );
                }
            }
        }
        check(volume_basis(), &volume_kernel());
        check(surface_basis(), &surface_kernel());
        // T has no constant or linear term in a either; the surface's kernel is of degree 5
        // in a.
        let v = volume_basis();
        assert!(v.weight[0].iter().chain(&v.weight[1]).all(|&w| w == 0.0));
        assert!(surface_basis().weight[SURFACE_DEGREE]
            .iter()
            .all(|&w| w == 0.0));
    }

    #[test]
    fn forms_of_the_bases_agree_and_are_orthonormal() {
        fn check<const N: usize>(b: &FresnelBasis<N>) {
            for k in 0..RANK {
                for i in 0..=50 {
                    let c = i as f64 / 50.0;
                    let mono: f64 = (0..N).map(|p| b.monomial[k][p] * c.powi(p as i32)).sum();
                    assert!((mono - b.eval(k, c)).abs() < 1e-8, "v_{k}({c})");
                }
                // No constant part: the kernels have none.
                assert!(b.monomial[k][0].abs() < 1e-8);
            }
            let s = chebyshev_nodes();
            for k in 0..RANK {
                for l in 0..RANK {
                    let dot: f64 = s
                        .iter()
                        .map(|&x| b.eval(k, 0.5 * (1.0 + x)) * b.eval(l, 0.5 * (1.0 + x)))
                        .sum::<f64>()
                        / NODES as f64;
                    let want = if k == l { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-9, "<v_{k}, v_{l}> = {dot}");
                }
            }
            // The projection coefficients stay small.
            let largest = b
                .projection
                .iter()
                .flatten()
                .fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(largest <= 1.0, "{largest}");
        }
        check(volume_basis());
        check(surface_basis());
        // The volume's functions have no linear part either (T has none).
        assert!((0..RANK).all(|k| volume_basis().monomial[k][1].abs() < 1e-7));
    }

    #[test]
    fn moments_of_a_mean_are_the_mean_of_the_functions() {
        // N_p = E[c^p] of a few-point distribution: M_k is then E[v_k(c)].
        fn check<const N: usize>(b: &FresnelBasis<N>) {
            let points: [(f64, f64); 3] = [(0.1, 0.2), (0.55, 0.5), (0.97, 0.3)];
            let n: Vec<f64> = (1..N)
                .map(|p| points.iter().map(|(c, w)| w * c.powi(p as i32)).sum())
                .collect();
            let m = b.moments(&n);
            for (k, got) in m.iter().enumerate() {
                let want: f64 = points.iter().map(|(c, w)| w * b.eval(k, *c)).sum();
                assert!((got - want).abs() < 1e-9, "M_{k}: {got} vs {want}");
            }
        }
        check(volume_basis());
        check(surface_basis());
    }
}
