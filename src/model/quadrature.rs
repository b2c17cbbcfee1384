//! Quadrature: the shade pass's rule in theta_i ([`Quadrature`], [`Pieces`] and the shared
//! partition's extra intervals, docs/method.md §3.5), and the composite Gauss–Legendre rules on
//! graded panels that the reference integrators share.
//!
//! Every reference integral here is a smooth function times one or more peaks whose centres
//! and widths are known in advance (a circular Gaussian, the specular cone, a pole of the
//! fibre frame) and possibly a kink at a known point. The scheme is the same everywhere:
//! collect breakpoints at the kinks and geometrically graded breakpoints around each peak
//! (`centre ± scale * 2^k`), cap the panel width, and apply an `n`-point Gauss–Legendre rule
//! on every panel. Gauss–Legendre is exact for polynomials of degree `2n - 1` and converges
//! exponentially on analytic integrands, so a Gaussian spread over a few panels of width
//! comparable to its standard deviation is integrated to near machine precision.

/// How a part's smooth part is interpolated between its quadrature nodes (docs/method.md
/// §3.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pieces {
    /// The parabola through each pair of intervals: a partition of equal pieces has the
    /// interval count rounded up to even, a graded one (a range reaching the pole opposite
    /// the view) twice the intervals, four times within 30 degrees of the thread axis.
    #[default]
    Quadratic,
    /// Linear between consecutive nodes (the paper's).
    Linear,
}

impl Pieces {
    /// Every kind, the default first.
    pub const ALL: [Pieces; 2] = [Pieces::Quadratic, Pieces::Linear];

    /// The kind's name on the command line, in scene files and in the sweep's CSV.
    pub const fn name(self) -> &'static str {
        match self {
            Pieces::Quadratic => "quadratic",
            Pieces::Linear => "linear",
        }
    }

    /// The kind named `name` ([`Pieces::name`]).
    pub fn parse(name: &str) -> Option<Pieces> {
        Pieces::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The quadrature in theta_i of every part: intervals per part (before the doubling near
/// the thread axis and the volume's extra intervals) and how the pieces interpolate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quadrature {
    /// Intervals, 1..=[`MAX_INTERVALS`](crate::config::MAX_INTERVALS).
    pub intervals: u32,
    /// Linear or quadratic pieces.
    pub pieces: Pieces,
}

impl Quadrature {
    /// `intervals` quadratic pieces' intervals (the default kind).
    pub const fn quadratic(intervals: u32) -> Self {
        Quadrature {
            intervals,
            pieces: Pieces::Quadratic,
        }
    }

    /// `intervals` linear pieces (the paper's rule).
    pub const fn linear(intervals: u32) -> Self {
        Quadrature {
            intervals,
            pieces: Pieces::Linear,
        }
    }
}

/// Intervals the volume and isotropic parts' shared partition gets beyond a part's own
/// count (twin of `SHARED_EXTRA_INTERVALS` in cloth.glsl): it spans the hull of two ranges,
/// the volume's narrow one (satin's `gamma_v` is 5 deg) inside the lobe's broad one.
pub const SHARED_EXTRA_INTERVALS: u32 = 2;

/// Lobes at least this many times sharper than the volume's `beta_v = 1 / (4 gamma_v^2)`
/// need no extra intervals (twin of `SHARP_VOLUME_RATIO`): their volume Gaussian is nearly
/// the lobe's own, so the hull is barely wider than either range. Measured on six maps and
/// both presets (10 fitted lobes, 200 random frames): within 0.05 percentage point of
/// [`SHARED_EXTRA_INTERVALS`] everywhere at 30, up to 0.2 at 10.
pub const SHARP_VOLUME_RATIO: f64 = 30.0;

/// The shared partition's extra intervals with quadratic pieces, for lobes broader and
/// sharper than [`SHARP_VOLUME_RATIO`] (twin of `QUADRATIC_EXTRA_INTERVALS` and
/// `QUADRATIC_SHARP_EXTRA_INTERVALS`): two parabolas for the volume and isotropic parts of a
/// broad lobe miss by 1.5-2.1% on silk fabrics, one for a sharp lobe by 1.8-2.0% on satins
/// (`tests/it/sg_full.rs`, normalised RMSE of the isotropic part); with these, 0.26-0.66%.
pub const QUADRATIC_EXTRA_INTERVALS: [u32; 2] = [4, 2];

/// The extra intervals of the shared partition for a lobe of sharpness `lambda` with
/// `pieces`.
pub fn shared_extra_intervals(lambda: f64, gamma_v: f64, pieces: Pieces) -> u32 {
    let sharp = lambda >= SHARP_VOLUME_RATIO / (4.0 * gamma_v * gamma_v);
    match pieces {
        Pieces::Linear if sharp => 0,
        Pieces::Linear => SHARED_EXTRA_INTERVALS,
        Pieces::Quadratic => QUADRATIC_EXTRA_INTERVALS[sharp as usize],
    }
}

/// Gauss–Legendre nodes and weights on `[-1, 1]`.
#[derive(Clone, Debug)]
pub struct GaussLegendre {
    /// Nodes in `(-1, 1)`, ascending.
    pub nodes: Vec<f64>,
    /// Weights, summing to 2.
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// The `n`-point rule (`n` is clamped to `1..=256`), by Newton's method on `P_n` from
    /// Tricomi's initial guesses; nodes are accurate to a few ulp.
    pub fn new(n: usize) -> Self {
        let n = n.clamp(1, 256);
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        for i in 0..n.div_ceil(2) {
            // Initial guess for the i-th largest root.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre_and_derivative(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let (_, d) = legendre_and_derivative(n, x);
            if d.is_finite() {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[n - 1 - i] = x;
            nodes[i] = -x;
            weights[n - 1 - i] = w;
            weights[i] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        GaussLegendre { nodes, weights }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the rule has no nodes (never, for a rule from [`GaussLegendre::new`]).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Calls `visit(x, w)` for every node `x` and weight `w` of the rule mapped to `[a, b]`.
    pub fn for_each_node(&self, a: f64, b: f64, mut visit: impl FnMut(f64, f64)) {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            visit(mid + half * x, half * w);
        }
    }

    /// `Integral_a^b f(x) dx` by this rule on the single panel `[a, b]`.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let mut sum = 0.0;
        self.for_each_node(a, b, |x, w| sum += w * f(x));
        sum
    }

    /// `Integral f dx` over consecutive panels given by sorted `breaks`, each panel split into
    /// `split` equal parts.
    pub fn integrate_panels(
        &self,
        breaks: &[f64],
        split: usize,
        mut f: impl FnMut(f64) -> f64,
    ) -> f64 {
        let mut sum = 0.0;
        for_each_panel(breaks, split, |a, b| sum += self.integrate(a, b, &mut f));
        sum
    }
}

/// `(P_n(x), P_n'(x))` by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    if n == 0 {
        return (1.0, 0.0);
    }
    let d = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

/// Calls `visit(a, b)` for every panel of the sorted `breaks`, each split into `split` parts.
pub fn for_each_panel(breaks: &[f64], split: usize, mut visit: impl FnMut(f64, f64)) {
    let split = split.max(1);
    for pair in breaks.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let h = (b - a) / split as f64;
        for k in 0..split {
            let lo = a + h * k as f64;
            let hi = if k + 1 == split { b } else { lo + h };
            visit(lo, hi);
        }
    }
}

/// Breakpoints of a composite rule on `[lo, hi]`, built up from peaks and kinks.
#[derive(Clone, Debug)]
pub struct Breaks {
    lo: f64,
    hi: f64,
    points: Vec<f64>,
}

impl Breaks {
    /// An interval `[lo, hi]` with only its end points.
    pub fn new(lo: f64, hi: f64) -> Self {
        Breaks {
            lo,
            hi,
            points: vec![lo, hi],
        }
    }

    /// Adds one breakpoint (ignored outside the interval or when not finite).
    pub fn point(&mut self, x: f64) -> &mut Self {
        if x.is_finite() && x > self.lo && x < self.hi {
            self.points.push(x);
        }
        self
    }

    /// Adds `centre` and `centre ± scale * 2^k` for `k = 0, 1, ...` while inside the interval
    /// and within `reach` of the centre: panels grow geometrically away from a peak of width
    /// about `scale`. Ignored for a non-finite centre or a non-positive scale.
    pub fn graded(&mut self, centre: f64, scale: f64, reach: f64) -> &mut Self {
        if !(centre.is_finite() && scale.is_finite() && scale > 0.0) {
            return self;
        }
        self.point(centre);
        let reach = reach.min(self.hi - self.lo);
        let mut d = scale;
        while d < reach {
            self.point(centre - d);
            self.point(centre + d);
            d *= 2.0;
        }
        self
    }

    /// The sorted breakpoints with near-duplicates removed and no panel wider than
    /// `max_width`.
    pub fn finish(&self, max_width: f64) -> Vec<f64> {
        let mut p = self.points.clone();
        p.sort_by(f64::total_cmp);
        let tiny = 1e-14 * (self.hi - self.lo).abs().max(1.0);
        let mut out: Vec<f64> = Vec::with_capacity(p.len() * 2);
        for x in p {
            match out.last() {
                Some(&last) if x - last <= tiny => {}
                Some(&last) => {
                    let parts = ((x - last) / max_width).ceil().max(1.0) as usize;
                    let h = (x - last) / parts as f64;
                    for k in 1..parts {
                        out.push(last + h * k as f64);
                    }
                    out.push(x);
                }
                None => out.push(x),
            }
        }
        // Keep the exact end point even if a near-duplicate interior point came before it.
        if let Some(last) = out.last_mut() {
            *last = self.hi;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_is_exact_for_polynomials() {
        for n in [1usize, 2, 5, 12, 20, 40] {
            let rule = GaussLegendre::new(n);
            let wsum: f64 = rule.weights.iter().sum();
            assert!(
                (wsum - 2.0).abs() < 1e-13,
                "n={n}: weights sum {wsum}, want 2"
            );
            for deg in 0..2 * n {
                let got = rule.integrate(0.0, 1.0, |x| x.powi(deg as i32));
                let want = 1.0 / (deg as f64 + 1.0);
                assert!(
                    (got - want).abs() < 1e-13,
                    "n={n} deg={deg}: got {got}, want {want}"
                );
            }
        }
    }

    #[test]
    fn graded_panels_integrate_a_narrow_gaussian() {
        let s = 1e-4;
        let mut b = Breaks::new(-1.0, 2.0);
        b.graded(0.3, s, 100.0);
        let breaks = b.finish(0.25);
        let rule = GaussLegendre::new(12);
        let got = rule.integrate_panels(&breaks, 1, |x| {
            (-(x - 0.3f64).powi(2) / (2.0 * s * s)).exp()
        });
        let want = s * (2.0 * std::f64::consts::PI).sqrt();
        assert!((got / want - 1.0).abs() < 1e-12, "got {got}, want {want}");
        assert!(
            breaks
                .windows(2)
                .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.25 + 1e-15),
            "breaks not increasing or wider than 0.25: {breaks:?}"
        );
    }
}
