//! The volume's Schlick Fresnel factor in a basis of four functions of `c` (docs/method.md
//! §3.4, "Volume basis").
//!
//! The volume part needs the azimuthal integral of `F_t^2 = (1 - F0)^2 T(a c)`,
//! `T(x) = (1 - (1 - x)^5)^2`, `a = cos(theta_d)`, `c = |cos(phi_d / 2)|`, which the table
//! gives through the nine powers `N_2 .. N_10` (three texture layers). As a function of
//! `(a, c)` on `[0, 1]^2`, `T(a c)` is of low separable rank: its best approximation
//! `sum_k f_k(a) v_k(c)` by four terms is within 1.1e-4 of it everywhere. So the table holds
//! `M_k = E[v_k(c)]` (the von Mises mean, like `N_p = E[c^p]`) in one more layer, and the
//! shade pass recovers the powers it contracts with `T`'s coefficients as the projections
//! `N_p ~ sum_k <c^p, v_k> M_k`: one layer read per point instead of three. The projection
//! is linear, so contracting the recovered powers with `T`'s coefficients gives the
//! projection of `T(a .)` onto the `v_k`, whatever `a` is.
//!
//! Contracted with `T`'s coefficients, the projections give `T(a c) ~ sum_k q_k(a) v_k(c)`
//! with `q_k(a) = sum_p t_p <c^p, v_k> a^p` ([`VolumeBasis::weight`]), so the shade pass
//! interpolates a part's four moments along its nodes and takes `sum_k q_k(a) M_k` at each:
//! the powers themselves are never formed.
//!
//! The `v_k` are the leading right singular functions of `T(a c)` sampled on Chebyshev nodes
//! in both variables, found once in f64 (Jacobi on the 64 x 64 Gram matrix). They reach the
//! table pass as Chebyshev coefficients in `s = 2 c - 1` (evaluated by Clenshaw's recurrence:
//! their monomial coefficients reach 1e4 and would cancel in fp32) and the shade passes as
//! the projection coefficients, which are at most 1 in magnitude.

use std::sync::OnceLock;

/// Functions in the basis: one RGBA layer.
pub const RANK: usize = 4;
/// Their degree in `c` (that of `T(a c)`).
pub const DEGREE: usize = 10;
/// Chebyshev nodes per variable of the sampled kernel (more than `DEGREE + 1`, so the
/// coefficient transforms below are exact for polynomials of that degree).
const NODES: usize = 64;

/// The basis, as the passes and the f64 twin use it.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeBasis {
    /// `v_k(c) = sum_j chebyshev[k][j] T_j(2 c - 1)`, normalised to a mean square of 1 over
    /// the Chebyshev nodes; the sign makes the largest value positive.
    pub chebyshev: [[f64; DEGREE + 1]; RANK],
    /// The same functions in monomials: `v_k(c) = sum_p monomial[k][p] c^p`.
    pub monomial: [[f64; DEGREE + 1]; RANK],
    /// `N_p ~ sum_k projection[p - 1][k] M_k` for p = 1..10 (the discrete projection of `c^p`
    /// onto the `v_k`).
    pub projection: [[f64; RANK]; DEGREE],
    /// `q_k(a) = sum_p weight[p][k] a^p`, `weight[p][k] = t_p projection[p - 1][k]` with
    /// `t_p` the coefficients of `T` ([`schlick_transmission_coefficients`]); row 0 and row
    /// 1 are zero (`T` has no constant or linear term).
    pub weight: [[f64; RANK]; DEGREE + 1],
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
pub fn schlick_transmission_coefficients() -> [f64; DEGREE + 1] {
    let binomial = |n: u64, k: u64| -> f64 {
        if k > n {
            return 0.0;
        }
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    };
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

impl VolumeBasis {
    /// `v_k(c)` by its Chebyshev coefficients.
    pub fn eval(&self, k: usize, c: f64) -> f64 {
        chebyshev_sum(&self.chebyshev[k], 2.0 * c - 1.0)
    }

    /// `M_k = sum_p monomial[k][p] N_p` from the powers `n[p - 1] = N_p` (`N_0 = 1`).
    pub fn moments(&self, n: &[f64; DEGREE]) -> [f64; RANK] {
        std::array::from_fn(|k| {
            let m = &self.monomial[k];
            m[0] + (1..=DEGREE).map(|p| m[p] * n[p - 1]).sum::<f64>()
        })
    }

    /// `T(a c) ~ sum_k q_k(a) v_k(c)`: the weights `q_k(a)` of the moments.
    pub fn weights(&self, a: f64) -> [f64; RANK] {
        std::array::from_fn(|k| {
            (0..=DEGREE)
                .rev()
                .fold(0.0, |acc, p| acc * a + self.weight[p][k])
        })
    }

    /// The powers recovered from the moments: `N_p ~ sum_k projection[p - 1][k] M_k`.
    pub fn powers(&self, m: &[f64; RANK]) -> [f64; DEGREE] {
        std::array::from_fn(|p| (0..RANK).map(|k| self.projection[p][k] * m[k]).sum())
    }
}

/// The basis, computed on first use.
pub fn volume_basis() -> &'static VolumeBasis {
    static BASIS: OnceLock<VolumeBasis> = OnceLock::new();
    BASIS.get_or_init(compute)
}

/// Chebyshev nodes of the first kind on `[-1, 1]`.
fn chebyshev_nodes() -> [f64; NODES] {
    std::array::from_fn(|i| (std::f64::consts::PI * (i as f64 + 0.5) / NODES as f64).cos())
}

fn compute() -> VolumeBasis {
    let s = chebyshev_nodes();
    let c: [f64; NODES] = std::array::from_fn(|i| 0.5 * (1.0 + s[i]));
    // Gram matrix over c of the kernel sampled at a = c-nodes: G = K^T K.
    let kernel: Vec<[f64; NODES]> = c
        .iter()
        .map(|&a| std::array::from_fn(|j| schlick_transmission(a * c[j])))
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
    // below NODES); the kernel's functions are of degree DEGREE, so higher ones vanish.
    let chebyshev: [[f64; DEGREE + 1]; RANK] = std::array::from_fn(|k| {
        std::array::from_fn(|m| {
            let sum: f64 = (0..NODES)
                .map(|i| samples[k][i] * (m as f64 * (s[i].acos())).cos())
                .sum();
            sum * if m == 0 { 1.0 } else { 2.0 } / NODES as f64
        })
    });
    let monomial = std::array::from_fn(|k| chebyshev_to_monomial(&chebyshev[k]));
    let projection = std::array::from_fn(|p| {
        std::array::from_fn(|k| {
            let dot: f64 = (0..NODES)
                .map(|i| c[i].powi(p as i32 + 1) * samples[k][i])
                .sum();
            dot / NODES as f64
        })
    });
    let t = schlick_transmission_coefficients();
    let weight = std::array::from_fn(|p| {
        std::array::from_fn(|k| {
            if p == 0 {
                0.0
            } else {
                t[p] * projection[p - 1][k]
            }
        })
    });
    VolumeBasis {
        chebyshev,
        monomial,
        projection,
        weight,
    }
}

/// Monomial coefficients in `c` of `sum_j a[j] T_j(2 c - 1)`.
fn chebyshev_to_monomial(a: &[f64; DEGREE + 1]) -> [f64; DEGREE + 1] {
    // T_j(s) in powers of s by T_{j+1} = 2 s T_j - T_{j-1}.
    let mut t: Vec<[f64; DEGREE + 1]> = vec![[0.0; DEGREE + 1]; DEGREE + 1];
    t[0][0] = 1.0;
    t[1][1] = 1.0;
    for j in 1..DEGREE {
        for p in 0..=DEGREE {
            let up = if p > 0 { 2.0 * t[j][p - 1] } else { 0.0 };
            t[j + 1][p] = up - t[j - 1][p];
        }
    }
    let mut in_s = [0.0; DEGREE + 1];
    for j in 0..=DEGREE {
        for p in 0..=DEGREE {
            in_s[p] += a[j] * t[j][p];
        }
    }
    // s = 2 c - 1: s^p = sum_q C(p, q) 2^q c^q (-1)^(p - q).
    let mut out = [0.0; DEGREE + 1];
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

    /// `T(a c)` against the basis, contracted as the shade pass contracts it: `T`'s
    /// coefficients times `a^p` times the recovered powers of `c`.
    fn projected(b: &VolumeBasis, a: f64, c: f64) -> f64 {
        let e = schlick_transmission_coefficients();
        let n: [f64; DEGREE] = std::array::from_fn(|p| c.powi(p as i32 + 1));
        let recovered = b.powers(&b.moments(&n));
        (1..=DEGREE)
            .map(|p| e[p] * a.powi(p as i32) * recovered[p - 1])
            .sum()
    }

    #[test]
    fn transmission_forms_agree() {
        let e = schlick_transmission_coefficients();
        assert_eq!(e[0], 0.0);
        assert_eq!(e[1], 0.0);
        assert_eq!(e[2], 25.0);
        assert_eq!(e[10], 1.0);
        for i in 0..=100 {
            let x = i as f64 / 100.0;
            let direct = (1.0 - (1.0 - x).powi(5)).powi(2);
            let series: f64 = (0..=DEGREE).map(|p| e[p] * x.powi(p as i32)).sum();
            assert!((schlick_transmission(x) - direct).abs() < 1e-14, "{x}");
            assert!((series - direct).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn four_functions_carry_the_kernel_to_two_in_ten_thousand() {
        let b = volume_basis();
        let mut worst = 0.0f64;
        for i in 0..=200 {
            for j in 0..=200 {
                let (a, c) = (i as f64 / 200.0, j as f64 / 200.0);
                let err = (projected(b, a, c) - schlick_transmission(a * c)).abs();
                worst = worst.max(err);
            }
        }
        eprintln!("rank-{RANK} basis: worst error {worst:e}");
        // Measured 1.1e-4 (the fifth singular value is 7.9e-5 of the first); a basis of
        // three would be 1.8e-3.
        assert!(worst < 2e-4, "worst {worst:e}");
        assert!(worst > 1e-6, "suspiciously exact: {worst:e}");
    }

    #[test]
    fn weights_contract_the_recovered_powers() {
        // sum_k q_k(a) M_k is the contraction of the recovered powers with T's coefficients
        // (the shade pass's form and the twin's), for moments of any distribution of c.
        let b = volume_basis();
        assert!(b.weight[0].iter().chain(&b.weight[1]).all(|&w| w == 0.0));
        let e = schlick_transmission_coefficients();
        for (c, w) in [(0.3, 0.6), (0.8, 0.25), (1.0, 0.15)] {
            let n: [f64; DEGREE] = std::array::from_fn(|p| w * f64::powi(c, p as i32 + 1));
            let m = b.moments(&n);
            let recovered = b.powers(&m);
            for i in 0..=20 {
                let a = i as f64 / 20.0;
                let powers: f64 = (1..=DEGREE)
                    .map(|p| e[p] * a.powi(p as i32) * recovered[p - 1])
                    .sum();
                let q = b.weights(a);
                let weighted: f64 = (0..RANK).map(|k| q[k] * m[k]).sum();
                assert!(
                    (weighted - powers).abs() < 1e-12,
                    "a {a}: {weighted} vs {powers}"
                );
            }
        }
    }

    #[test]
    fn forms_of_the_basis_agree_and_are_orthonormal() {
        let b = volume_basis();
        for k in 0..RANK {
            for i in 0..=50 {
                let c = i as f64 / 50.0;
                let mono: f64 = (0..=DEGREE)
                    .map(|p| b.monomial[k][p] * c.powi(p as i32))
                    .sum();
                assert!((mono - b.eval(k, c)).abs() < 1e-8, "v_{k}({c})");
            }
            // No constant or linear part: the kernel has none.
            assert!(b.monomial[k][0].abs() < 1e-8 && b.monomial[k][1].abs() < 1e-7);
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
        // The projection coefficients stay small, so fp32 recovers the powers well.
        let largest = b
            .projection
            .iter()
            .flatten()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(largest <= 1.0, "{largest}");
    }

    #[test]
    fn moments_of_a_mean_are_the_mean_of_the_functions() {
        // N_p = E[c^p] of a few-point distribution: M_k is then E[v_k(c)].
        let b = volume_basis();
        let points: [(f64, f64); 3] = [(0.1, 0.2), (0.55, 0.5), (0.97, 0.3)];
        let n: [f64; DEGREE] =
            std::array::from_fn(|p| points.iter().map(|(c, w)| w * c.powi(p as i32 + 1)).sum());
        let m = b.moments(&n);
        for (k, got) in m.iter().enumerate() {
            let want: f64 = points.iter().map(|(c, w)| w * b.eval(k, *c)).sum();
            assert!((got - want).abs() < 1e-9, "M_{k}: {got} vs {want}");
        }
    }
}
