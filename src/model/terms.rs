//! The parts of the scattering function, kept apart by every pass and integrator, and
//! per-part values.

/// The parts of the scattering function `f_s` (docs/method.md §2), kept apart by every
/// integrator and shader. The discriminant is the part's index in all per-part data: in
/// [`PerTerm`], in the GLSL `TERM_*` defines of `glsl/include/terms.glsl` (a test checks that
/// they agree) and in the order of the shade pass's `ENABLE_*` constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Term {
    /// Surface reflection `f_rs / cos^2(theta_d)` (grey; Sadeghi et al. 2013, eq. 6).
    Surface = 0,
    /// Volume scattering, Gaussian part: `F_t^2 (1 - k_d) g(gamma_v, theta_h) A /
    /// (cos theta_i + cos theta_o) / cos^2(theta_d)` (Sadeghi et al. 2013, eq. 11).
    VolumeGaussian = 1,
    /// Volume scattering, isotropic part: `F_t^2 k_d A / (cos theta_i + cos theta_o) /
    /// cos^2(theta_d)` (Sadeghi et al. 2013, eq. 11).
    VolumeIsotropic = 2,
}

impl Term {
    /// How many parts there are.
    pub const COUNT: usize = 3;

    /// Every part, in index order.
    pub const ALL: [Term; Term::COUNT] =
        [Term::Surface, Term::VolumeGaussian, Term::VolumeIsotropic];

    /// The part's index in per-part data.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The part's name in reports and test messages.
    pub const fn name(self) -> &'static str {
        match self {
            Term::Surface => "surface",
            Term::VolumeGaussian => "volume_gaussian",
            Term::VolumeIsotropic => "volume_isotropic",
        }
    }

    /// Whether the part is light refracted through the thread (`F_t^2`, scaled by the albedo
    /// `A`), rather than reflected off its surface (`F_r cos(phi_d / 2)`, grey).
    pub const fn is_volume(self) -> bool {
        !matches!(self, Term::Surface)
    }
}

/// One value per part of the model, indexed by [`Term`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct PerTerm<T>(pub [T; Term::COUNT]);

impl<T> PerTerm<T> {
    /// The value `f(term)` for every part.
    pub fn from_fn(f: impl FnMut(Term) -> T) -> Self {
        PerTerm(Term::ALL.map(f))
    }

    /// The parts with their values, in index order.
    pub fn iter(&self) -> impl Iterator<Item = (Term, &T)> {
        Term::ALL.into_iter().zip(&self.0)
    }
}

impl<T> std::ops::Index<Term> for PerTerm<T> {
    type Output = T;
    fn index(&self, term: Term) -> &T {
        &self.0[term.index()]
    }
}

impl<T> std::ops::IndexMut<Term> for PerTerm<T> {
    fn index_mut(&mut self, term: Term) -> &mut T {
        &mut self.0[term.index()]
    }
}

/// The parts of the scattering function (or of an integral of it), RGB, each already divided
/// by `cos^2(theta_d)` as in `f_s` ([`Term`] says what each is); their sum is `f_s`.
pub type Terms = PerTerm<[f64; 3]>;

impl Terms {
    /// The sum of the parts, added in index order.
    pub fn total(&self) -> [f64; 3] {
        std::array::from_fn(|k| {
            self.0[1..]
                .iter()
                .fold(self.0[0][k], |sum, part| sum + part[k])
        })
    }

    /// The parts with their names, in index order, for loops in tests and reports.
    pub fn parts(&self) -> [(&'static str, [f64; 3]); Term::COUNT] {
        Term::ALL.map(|term| (term.name(), self[term]))
    }

    /// Adds `other` part by part.
    pub fn add(&mut self, other: &Terms) {
        for (part, other) in self.0.iter_mut().zip(&other.0) {
            for k in 0..3 {
                part[k] += other[k];
            }
        }
    }

    /// Every part multiplied channel-wise by `rgb`.
    pub fn scaled(&self, rgb: [f64; 3]) -> Terms {
        PerTerm(self.0.map(|part| std::array::from_fn(|k| part[k] * rgb[k])))
    }
}
