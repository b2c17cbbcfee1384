//! The settings of a render, each type checking its own ranges: the fit ([`FitConfig`]),
//! the azimuthal table ([`TableConfig`]), the shade pass ([`ShadeConfig`], [`Effects`],
//! [`LambdaPhiMode`]), the camera ([`Camera`], [`Shape`]) and the image size.
//!
//! These are plain data with public fields, read by the scene parser ([`crate::scene`]), the
//! command line and the GPU passes alike; nothing here touches Vulkan. Each type's
//! `validate()` is the one place its ranges are written, and returns
//! [`Error::BadParameter`] naming the field and its value. The passes call `validate()` in
//! their constructors (`SgFit::new`, `AzimuthalTable::new`, `ShadePass::new`,
//! `GBufferPass::new`), so a configuration built by hand is checked before any GPU work;
//! the scene parser and the command line call it too, to report a bad value against the
//! file key or flag that gave it.

use glam::Vec3;

use crate::error::{Error, Result};
use crate::fabric::{Fabric, Scattering, TangentRule};
pub use crate::model::quadrature::{Pieces, Quadrature};
use crate::model::terms::{PerTerm, Term};
use crate::model::visibility::{MAX_VISIBILITY_POINTS, VISIBILITY_POINTS};
use crate::sg::Lobe;

/// Largest camera coordinate accepted: squares of differences stay finite in fp32.
pub const MAX_CAMERA_COORDINATE: f32 = 1e18;

/// Largest image side accepted (the device's storage-buffer range may allow less).
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// Checks an image size: each side in 1..=[`MAX_IMAGE_SIDE`].
pub fn validate_image_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(Error::param(
            "size",
            format!("{width}x{height}"),
            format!("each side must lie in 1..={MAX_IMAGE_SIDE}"),
        ));
    }
    Ok(())
}

/// `value` within `range` (NaN lies outside), else an error naming the setting `name`.
fn validate_in(name: &str, value: f32, range: &std::ops::RangeInclusive<f32>) -> Result<()> {
    if range.contains(&value) {
        return Ok(());
    }
    Err(Error::param(
        name,
        value,
        format!("must lie in {}..={}", range.start(), range.end()),
    ))
}

/// Checks a sharpness range `[lambda_min, lambda_max]`: `0 < lambda_min < lambda_max < inf`.
fn validate_lambda_range(name: &str, lambda_min: f32, lambda_max: f32) -> Result<()> {
    if !(lambda_min > 0.0 && lambda_max > lambda_min && lambda_max.is_finite()) {
        return Err(Error::param(
            name,
            format!("[{lambda_min}, {lambda_max}]"),
            "need 0 < lambda_min < lambda_max < inf",
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The camera.

/// A built-in shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Unit sphere at the origin, tangent along the meridians.
    Sphere,
    /// A hanging cloth with vertical folds, tangent along the warp (across the folds).
    Drape,
}

impl Shape {
    /// The box the shape lies in: the unit sphere's, the drape's (x in [-1.2, 1.2], y in
    /// [-1, 1], z in [-0.4, 0.3], `glsl/gbuffer.comp`).
    pub fn bounds(self) -> (Vec3, Vec3) {
        match self {
            Shape::Sphere => (Vec3::splat(-1.0), Vec3::splat(1.0)),
            Shape::Drape => (Vec3::new(-1.2, -1.0, -0.4), Vec3::new(1.2, 1.0, 0.3)),
        }
    }
}

/// From the target toward the eye of [`Camera::framing`]: the built-in drape's default
/// view ([`Camera::default_for`]), from the front (+Z), about 10 degrees to the right and 6
/// above.
pub const FRAMING_DIRECTION: [f32; 3] = [0.6, 0.35, 3.4];

/// A pinhole camera: where it is, what it looks at, its field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub target: Vec3,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
}

impl Camera {
    /// The camera orbited about its target around +Y by `orbit_deg`, as the environment
    /// turns ([`crate::sg::Lobe::rotated_about_y`]: an eye at azimuth `phi` about the target
    /// moves to `phi - orbit`), so that a camera orbited and a map rotated by the same angle
    /// see a shape symmetric about +Y as before.
    pub fn orbited(&self, orbit_deg: f64) -> Camera {
        let (s, c) = orbit_deg.to_radians().sin_cos();
        let (s, c) = (s as f32, c as f32);
        let d = self.eye - self.target;
        Camera {
            eye: self.target + Vec3::new(d.x * c + d.z * s, d.y, d.z * c - d.x * s),
            ..*self
        }
    }

    /// The camera that frames the box `[min, max]` in an image of `aspect` = width / height
    /// with a vertical field of view of `fov_y_deg`: it looks at the box's centre along
    /// [`FRAMING_DIRECTION`] (from the front, +Z, a little to the right and above, as the
    /// built-in drape's default view), from the distance at which the box's bounding sphere
    /// just fits the narrower of the two fields of view. An empty or degenerate box is
    /// framed as a sphere of radius 1 (about its centre).
    pub fn framing(min: Vec3, max: Vec3, fov_y_deg: f32, aspect: f32) -> Camera {
        let centre = 0.5 * (min + max);
        let radius = 0.5 * (max - min).length();
        let radius = if radius.is_finite() && radius > 0.0 {
            radius
        } else {
            1.0
        };
        let half_y = 0.5 * fov_y_deg.to_radians();
        let half_x = (half_y.tan() * aspect.max(1e-3)).atan();
        let half = half_y.min(half_x);
        let distance = radius / half.sin().max(1e-3);
        Camera {
            eye: centre + distance * Vec3::from(FRAMING_DIRECTION).normalize(),
            target: centre,
            fov_y_deg,
        }
    }

    /// The default view of a shape.
    pub fn default_for(shape: Shape) -> Self {
        match shape {
            Shape::Sphere => Camera {
                eye: Vec3::new(0.0, 0.0, 3.2),
                target: Vec3::ZERO,
                fov_y_deg: 40.0,
            },
            Shape::Drape => Camera {
                eye: Vec3::new(0.6, 0.3, 3.4),
                target: Vec3::new(0.0, -0.05, 0.0),
                fov_y_deg: 40.0,
            },
        }
    }

    /// Checks that the eye and the target are finite, within [`MAX_CAMERA_COORDINATE`] and
    /// apart, and that the field of view lies in (0, 180) degrees.
    pub fn validate(&self) -> Result<()> {
        let shown = || {
            format!(
                "position {:?}, target {:?}",
                self.eye.to_array(),
                self.target.to_array()
            )
        };
        if !(self.eye.is_finite() && self.target.is_finite()) {
            return Err(Error::param(
                "camera",
                shown(),
                "position and target must be finite",
            ));
        }
        if self.eye.abs().max_element() > MAX_CAMERA_COORDINATE
            || self.target.abs().max_element() > MAX_CAMERA_COORDINATE
        {
            return Err(Error::param(
                "camera",
                shown(),
                format!(
                    "position and target coordinates must lie within +-{MAX_CAMERA_COORDINATE:e} \
                     (the view is computed in fp32)"
                ),
            ));
        }
        if (self.target - self.eye).normalize_or_zero() == Vec3::ZERO {
            return Err(Error::param(
                "camera",
                shown(),
                "position and target must differ",
            ));
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return Err(Error::param(
                "fov",
                self.fov_y_deg,
                "vertical field of view must lie in (0, 180) degrees",
            ));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// The fit.

/// Widest fit grid: the Gram kernel loops over every grid texel in one invocation, which
/// must stay within [`crate::gpu::MAX_LOOP_ITERATIONS`] (256 x 128 = 32768 texels).
pub const MAX_GRID_WIDTH: u32 = 256;

/// Accepted prefilter sharpness.
pub const PREFILTER_RANGE: std::ops::RangeInclusive<f32> = 1.0..=1000.0;

/// Accepted weight of the fit's hemispheres' term (NaN lies outside).
pub const HEMISPHERE_RANGE: std::ops::RangeInclusive<f32> = 0.0..=1000.0;

/// Settings of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Lobe count J (1..=64).
    pub lobes: usize,
    /// Largest fit-grid width (the height is half); smaller maps are fitted at their size.
    pub grid_width: u32,
    /// Adam steps.
    pub steps: u32,
    /// Learning rate of ln lambda and ln mu.
    pub learning_rate: f32,
    /// Learning rate of the axis.
    pub axis_learning_rate: f32,
    /// Sharpness bounds.
    pub lambda_min: f32,
    /// Sharpness bounds.
    pub lambda_max: f32,
    /// Sharpness kappa of the vMF prefilter the map and the lobes are compared through
    /// (lowered to what the fit grid resolves: at most `(grid height / pi)^2`).
    pub prefilter: f32,
    /// Take the map's compact bright sources out as spot lights ([`crate::sg::Lobe::source`])
    /// and fit the `lobes` to the rest (docs/method.md §5.1); `None`: every lobe fitted to the
    /// whole map. The command line's default is [`crate::sources::auto_rule`].
    pub sources: Option<crate::sources::SourceRule>,
    /// Weight of the loss's hemispheres' term (docs/method.md §5; 0: the L2 loss alone): the
    /// mean squared relative error of the cosine-weighted irradiance over normals spread on
    /// the sphere. The command line's default is [`crate::sources::auto_hemisphere`].
    pub hemisphere: f32,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            lobes: 10,
            grid_width: 64,
            steps: 150,
            learning_rate: 0.1,
            axis_learning_rate: 0.02,
            lambda_min: 1e-3,
            lambda_max: 1e4,
            prefilter: 50.0,
            sources: None,
            hemisphere: 0.0,
        }
    }
}

impl FitConfig {
    /// Most lobes the fit gives: the fitted `lobes` and, with sources, at most `max` more.
    pub fn lobe_capacity(&self) -> usize {
        self.lobes + self.sources.map_or(0, |s| s.max)
    }

    /// Checks every setting's range, naming the first one outside it.
    pub fn validate(&self) -> Result<()> {
        crate::sg::validate_lobe_count(self.lobes)?;
        if let Some(rule) = self.sources {
            rule.validate()?;
            crate::sg::validate_lobe_count(self.lobe_capacity()).map_err(|_| {
                Error::param(
                    "lobes",
                    format!("{} + {} sources", self.lobes, rule.max),
                    format!(
                        "fitted lobes and sources must together lie in 1..={}",
                        crate::sg::MAX_LOBES
                    ),
                )
            })?;
        }
        if !(2..=MAX_GRID_WIDTH).contains(&self.grid_width) {
            return Err(Error::param(
                "fit grid",
                self.grid_width,
                format!("must lie in 2..={MAX_GRID_WIDTH}"),
            ));
        }
        if self.steps > MAX_STEPS {
            return Err(Error::param(
                "fit steps",
                self.steps,
                format!("must lie in 0..={MAX_STEPS}"),
            ));
        }
        for (name, v) in [
            ("fit learning rate", self.learning_rate),
            ("fit axis learning rate", self.axis_learning_rate),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(Error::param(name, v, "must lie in (0, 1]"));
            }
        }
        validate_lambda_range("fit sharpness range", self.lambda_min, self.lambda_max)?;
        validate_in("fit hemisphere weight", self.hemisphere, &HEMISPHERE_RANGE)?;
        validate_in("fit prefilter", self.prefilter, &PREFILTER_RANGE)?;
        Ok(())
    }
}

/// Most optimiser steps accepted.
pub const MAX_STEPS: u32 = 10_000;

// ---------------------------------------------------------------------------------------
// The azimuthal table.

/// Size and range of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableConfig {
    /// Samples of lambda_phi (texture width).
    pub lambda_samples: u32,
    /// Samples of u in [0, pi] (texture height).
    pub u_samples: u32,
    /// Smallest tabulated lambda_phi (below it N_p is within ~lambda of its lambda = 0 limit).
    pub lambda_min: f32,
    /// Largest tabulated lambda_phi (above it N_p is within ~1/lambda of |cos(u/2)|^p).
    pub lambda_max: f32,
}

impl Default for TableConfig {
    /// The paper's 128 x 64 table over lambda in [1e-4, 1e4].
    fn default() -> Self {
        TableConfig {
            lambda_samples: 128,
            u_samples: 64,
            lambda_min: 1e-4,
            lambda_max: 1e4,
        }
    }
}

impl TableConfig {
    /// Checks the sizes and range.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("table lambda samples", self.lambda_samples),
            ("table u samples", self.u_samples),
        ] {
            if !(2..=4096).contains(&v) {
                return Err(Error::param(name, v, "must lie in 2..=4096"));
            }
        }
        validate_lambda_range("table lambda range", self.lambda_min, self.lambda_max)?;
        Ok(())
    }

    /// `[ln lambda_min, ln lambda_max, width, height]` as the shaders take it.
    pub fn shader_range(&self) -> [f32; 4] {
        [
            self.lambda_min.ln(),
            self.lambda_max.ln(),
            self.lambda_samples as f32,
            self.u_samples as f32,
        ]
    }

    /// lambda of sample `k`.
    pub fn lambda_at(&self, k: u32) -> f64 {
        let (a, b) = ((self.lambda_min as f64).ln(), (self.lambda_max as f64).ln());
        (a + k as f64 * (b - a) / (self.lambda_samples - 1) as f64).exp()
    }

    /// u of sample `i`.
    pub fn u_at(&self, i: u32) -> f64 {
        std::f64::consts::PI * i as f64 / (self.u_samples - 1) as f64
    }
}

// ---------------------------------------------------------------------------------------
// The shade pass.

/// Largest number of quadrature intervals accepted.
pub const MAX_INTERVALS: u32 = 64;

/// How `lambda_phi`, the azimuthal sharpness of a lobe, is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LambdaPhiMode {
    /// `lambda cos(theta_node) cos(theta_xi)` at every quadrature node (exact
    /// factorisation), the azimuthal table read at three points per part and interpolated
    /// quadratically between them (docs/method.md §3.4).
    #[default]
    Interpolated,
    /// `lambda cos(theta_node) cos(theta_xi)` at every quadrature node, each node reading
    /// the table (the paper's).
    #[serde(rename = "node")]
    PerNode,
    /// `lambda cos^2(theta_xi)` once per lobe (Xu et al.).
    Frozen,
}

impl LambdaPhiMode {
    /// Every mode, the default first.
    pub const ALL: [LambdaPhiMode; 3] = [
        LambdaPhiMode::Interpolated,
        LambdaPhiMode::PerNode,
        LambdaPhiMode::Frozen,
    ];

    /// The mode's name on the command line and in scene files.
    pub const fn name(self) -> &'static str {
        match self {
            LambdaPhiMode::Interpolated => "interpolated",
            LambdaPhiMode::PerNode => "node",
            LambdaPhiMode::Frozen => "frozen",
        }
    }

    /// The mode named `name` ([`LambdaPhiMode::name`]).
    pub fn parse(name: &str) -> Option<LambdaPhiMode> {
        LambdaPhiMode::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Which effects of the model are evaluated; each reaches the shader as a specialization
/// constant, so a disabled effect is compiled out (no ALU, no table fetches).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Effects {
    /// Per part of the model: whether it is evaluated (on the command line `surface`,
    /// `volume` for its `(1 - k_d) g(gamma_v)` part, `kd` for its isotropic part;
    /// [`Effects::term_name`]).
    pub terms: PerTerm<bool>,
    /// Schlick Fresnel (off: `F_r = F_t = 1`).
    pub fresnel: bool,
}

/// Names of the effects on the command line, in order: the parts' ([`Effects::term_name`]),
/// then `fresnel`.
pub const EFFECT_NAMES: [&str; Term::COUNT + 1] = [
    Effects::term_name(Term::Surface),
    Effects::term_name(Term::VolumeGaussian),
    Effects::term_name(Term::VolumeIsotropic),
    "fresnel",
];

impl Effects {
    /// Every effect.
    pub const ALL: Effects = Effects {
        terms: PerTerm([true; Term::COUNT]),
        fresnel: true,
    };

    /// The command-line name of the switch of `term`.
    pub const fn term_name(term: Term) -> &'static str {
        match term {
            Term::Surface => "surface",
            Term::VolumeGaussian => "volume",
            Term::VolumeIsotropic => "kd",
        }
    }

    /// Whether `term` is evaluated.
    pub fn term(self, term: Term) -> bool {
        self.terms[term]
    }

    /// Parses a comma-separated list of [`EFFECT_NAMES`] (or `all`); unlisted effects are off.
    pub fn parse(list: &str) -> Result<Effects> {
        let mut e = Effects {
            terms: PerTerm([false; Term::COUNT]),
            fresnel: false,
        };
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name {
                "all" => e = Effects::ALL,
                "fresnel" => e.fresnel = true,
                other => match Term::ALL
                    .into_iter()
                    .find(|t| Effects::term_name(*t) == other)
                {
                    Some(term) => e.terms[term] = true,
                    None => {
                        return Err(Error::param(
                            "effects",
                            other,
                            format!("unknown effect; known: all, {}", EFFECT_NAMES.join(", ")),
                        ))
                    }
                },
            }
        }
        if !e.terms.0.contains(&true) {
            return Err(Error::param(
                "effects",
                list,
                format!(
                    "enable at least one of {}",
                    EFFECT_NAMES[..Term::COUNT].join(", ")
                ),
            ));
        }
        Ok(e)
    }

    /// These effects less the parts the fabric's parameters make zero ([`Scattering::has_term`](crate::fabric::Scattering::has_term)):
    /// the volume's Gaussian part when the albedo is 0 or k_d = 1, its isotropic part when the
    /// albedo is 0 or k_d = 0.
    pub fn effective(self, fabric: &Scattering) -> Effects {
        Effects {
            terms: PerTerm::from_fn(|term| self.term(term) && fabric.has_term(term)),
            ..self
        }
    }

    /// Highest power p of `cos(phi_d / 2)` the table must hold for these effects.
    pub fn table_powers(self) -> u32 {
        let volume = self.terms.iter().any(|(term, on)| term.is_volume() && *on);
        match (self.fresnel, volume, self.term(Term::Surface)) {
            (true, true, _) => 10,
            (true, false, true) => 6,
            (false, _, true) => 1,
            _ => 0,
        }
    }
}

impl Default for Effects {
    fn default() -> Self {
        Effects::ALL
    }
}

/// Settings of the shade pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeConfig {
    /// Quadrature intervals in theta_i per part (views within 30 degrees of the thread axis
    /// get twice as many; the paper uses 4 linear pieces).
    pub intervals: u32,
    /// Quadratic (the default, on 2 intervals) or linear pieces (docs/method.md §3.5).
    pub pieces: Pieces,
    /// Azimuthal sharpness mode.
    pub lambda_phi: LambdaPhiMode,
    /// Effects evaluated (before [`Effects::effective`]).
    pub effects: Effects,
    /// Switch off effects the fabric's parameters make zero ([`Effects::effective`]).
    pub auto_effects: bool,
    /// Points per lobe of the full model's visibility rule (docs/method.md §6.3), in
    /// `1..=MAX_VISIBILITY_POINTS` ([`crate::reference::sg_full`]); unused by fabrics without
    /// masking or reweighting.
    pub visibility_points: u32,
    /// How the full model's SG path sums a curved thread's tangent samples (docs/method.md
    /// §6.3); the reference and Monte Carlo always take every sample.
    pub tangent_rule: TangentRule,
}

/// The SG path's spacing of tangent nodes along a sloped segment of a curve, in the thread's
/// surface widths `gamma_s`, by default ([`ShadeConfig::tangent_rule`], docs/method.md §6.3).
pub const DEFAULT_TANGENT_SPACING: f64 = 1.0;

impl Default for ShadeConfig {
    fn default() -> Self {
        ShadeConfig {
            intervals: 2,
            pieces: Pieces::Quadratic,
            lambda_phi: LambdaPhiMode::Interpolated,
            effects: Effects::ALL,
            auto_effects: true,
            visibility_points: VISIBILITY_POINTS as u32,
            tangent_rule: TangentRule::Spaced(DEFAULT_TANGENT_SPACING),
        }
    }
}

impl ShadeConfig {
    /// The quadrature of every part.
    pub const fn quadrature(&self) -> Quadrature {
        Quadrature {
            intervals: self.intervals,
            pieces: self.pieces,
        }
    }

    /// The effects a frame with `fabric` evaluates.
    pub fn effects_for(&self, fabric: &Scattering) -> Effects {
        if self.auto_effects {
            self.effects.effective(fabric)
        } else {
            self.effects
        }
    }

    /// [`ShadeConfig::effects_for`] a fabric of one or more threads: a part is evaluated
    /// when some thread needs it.
    pub fn effects_for_fabric(&self, fabric: &Fabric) -> Effects {
        let per_thread: Vec<Effects> = (0..fabric.threads.len())
            .map(|k| self.effects_for(&fabric.scattering(k)))
            .collect();
        Effects {
            terms: PerTerm::from_fn(|term| per_thread.iter().any(|e| e.term(term))),
            ..self.effects
        }
    }

    /// Checks the interval and visibility point counts and the tangent spacing.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_INTERVALS).contains(&self.intervals) {
            return Err(Error::param(
                "intervals",
                self.intervals,
                format!("must lie in 1..={MAX_INTERVALS}"),
            ));
        }
        let most = MAX_VISIBILITY_POINTS as u32;
        if !(1..=most).contains(&self.visibility_points) {
            return Err(Error::param(
                "visibility points",
                self.visibility_points,
                format!("must lie in 1..={most}"),
            ));
        }
        if let TangentRule::Spaced(c) = self.tangent_rule {
            if !(c.is_finite() && c > 0.0) {
                return Err(Error::param(
                    "tangent spacing",
                    c,
                    "must be a positive number of surface widths",
                ));
            }
        }
        Ok(())
    }
}

/// Where the lobes come from.
#[derive(Clone, Debug)]
pub enum LobeSource {
    /// Fitted on the GPU.
    Fit(FitConfig),
    /// Fitted on the GPU unless the on-disk cache ([`crate::cache`]) in `dir` holds this fit
    /// of the map; a fit is stored there after the first frame.
    Cached {
        /// The fit.
        fit: FitConfig,
        /// The cache's directory (created when the first fit is stored).
        dir: std::path::PathBuf,
    },
    /// Given (e.g. loaded from a lobe file).
    Given(Vec<Lobe>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_shows_every_corner_of_the_box() {
        let boxes = [
            (Vec3::splat(-1.0), Vec3::splat(1.0)),
            (Vec3::new(1.0, 1.0, 1.0), Vec3::new(590.0, 40.0, 300.0)),
            (Vec3::new(-0.01, 5.0, 2.0), Vec3::new(0.01, 5.02, 2.0)),
            (Vec3::ZERO, Vec3::ZERO),
        ];
        for (lo, hi) in boxes {
            for (fov, aspect) in [(40.0f32, 1.0f32), (40.0, 0.5), (90.0, 2.0), (10.0, 1.7)] {
                let c = Camera::framing(lo, hi, fov, aspect);
                assert!(c.validate().is_ok(), "{c:?}");
                assert_eq!(c.target, 0.5 * (lo + hi));
                let forward = (c.target - c.eye).normalize();
                let right = forward.cross(Vec3::Y).normalize();
                let up = right.cross(forward);
                let tan_y = (0.5 * fov.to_radians()).tan();
                for k in 0..8 {
                    let corner = Vec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    );
                    let d = corner - c.eye;
                    let depth = d.dot(forward);
                    assert!(depth > 0.0, "corner behind the eye: {c:?}");
                    let x = d.dot(right) / (depth * tan_y * aspect);
                    let y = d.dot(up) / (depth * tan_y);
                    assert!(
                        x.abs() <= 1.0 && y.abs() <= 1.0,
                        "{corner} at ({x}, {y}) out of {c:?}"
                    );
                }
            }
        }
        // The direction is the drape's default view's.
        let d = Camera::default_for(Shape::Drape);
        let f = Camera::framing(Vec3::splat(-1.0), Vec3::splat(1.0), 40.0, 1.0);
        let a = (d.eye - d.target).normalize().dot(f.eye.normalize());
        assert!(a > 0.999, "{a}");
    }

    /// The name and value a refused setting's error carries.
    fn refused(r: Result<()>) -> (String, String) {
        match r {
            Err(Error::BadParameter { name, value, .. }) => (name, value),
            other => panic!("want Error::BadParameter, got {other:?}"),
        }
    }

    #[test]
    fn lambda_phi_modes_round_trip_by_name() {
        assert_eq!(LambdaPhiMode::ALL[0], LambdaPhiMode::default());
        for mode in LambdaPhiMode::ALL {
            assert_eq!(LambdaPhiMode::parse(mode.name()), Some(mode));
            let json = serde_json::to_string(&mode).unwrap();
            assert_eq!(json, format!("\"{}\"", mode.name()));
        }
        assert_eq!(LambdaPhiMode::parse("per-node"), None);
    }

    #[test]
    fn defaults_are_valid() {
        FitConfig::default().validate().unwrap();
        TableConfig::default().validate().unwrap();
        ShadeConfig::default().validate().unwrap();
        for shape in [Shape::Sphere, Shape::Drape] {
            Camera::default_for(shape).validate().unwrap();
        }
        validate_image_size(1, MAX_IMAGE_SIDE).unwrap();
    }

    #[test]
    fn each_error_names_the_setting_and_its_value() {
        let fit = FitConfig::default();
        let cases = [
            (FitConfig { lobes: 0, ..fit }.validate(), "lobes", "0"),
            (
                FitConfig {
                    grid_width: 1,
                    ..fit
                }
                .validate(),
                "fit grid",
                "1",
            ),
            (
                FitConfig {
                    steps: MAX_STEPS + 1,
                    ..fit
                }
                .validate(),
                "fit steps",
                "10001",
            ),
            (
                FitConfig {
                    learning_rate: 0.0,
                    ..fit
                }
                .validate(),
                "fit learning rate",
                "0",
            ),
            (
                FitConfig {
                    lambda_max: 1e-4,
                    ..fit
                }
                .validate(),
                "fit sharpness range",
                "[0.001, 0.0001]",
            ),
            (
                FitConfig {
                    hemisphere: -0.5,
                    ..fit
                }
                .validate(),
                "fit hemisphere weight",
                "-0.5",
            ),
            (
                FitConfig {
                    hemisphere: f32::NAN,
                    ..fit
                }
                .validate(),
                "fit hemisphere weight",
                "NaN",
            ),
            (
                FitConfig {
                    prefilter: 0.5,
                    ..fit
                }
                .validate(),
                "fit prefilter",
                "0.5",
            ),
            (
                TableConfig {
                    u_samples: 1,
                    ..TableConfig::default()
                }
                .validate(),
                "table u samples",
                "1",
            ),
            (
                TableConfig {
                    lambda_min: 0.0,
                    ..TableConfig::default()
                }
                .validate(),
                "table lambda range",
                "[0, 10000]",
            ),
            (
                ShadeConfig {
                    intervals: MAX_INTERVALS + 1,
                    ..ShadeConfig::default()
                }
                .validate(),
                "intervals",
                "65",
            ),
            (
                ShadeConfig {
                    visibility_points: 0,
                    ..ShadeConfig::default()
                }
                .validate(),
                "visibility points",
                "0",
            ),
            (validate_image_size(0, 8), "size", "0x8"),
            (
                Camera {
                    fov_y_deg: 180.0,
                    ..Camera::default_for(Shape::Sphere)
                }
                .validate(),
                "fov",
                "180",
            ),
        ];
        for (result, name, value) in cases {
            assert_eq!(refused(result), (name.to_string(), value.to_string()));
        }
        let c = Camera::default_for(Shape::Sphere);
        let same = Camera { target: c.eye, ..c };
        assert_eq!(refused(same.validate()).0, "camera");
        let infinite = Camera {
            eye: Vec3::new(f32::INFINITY, 0.0, 0.0),
            ..c
        };
        assert_eq!(refused(infinite.validate()).0, "camera");
        // Each cause in its own words: equal, not finite, too far for fp32.
        let far = Camera {
            eye: Vec3::new(0.0, 0.0, 1e38),
            ..c
        };
        for (camera, cause) in [
            (same, "must differ"),
            (infinite, "must be finite"),
            (far, "within +-1e18"),
        ] {
            let e = camera.validate().unwrap_err().to_string();
            assert!(e.contains(cause), "{e}");
        }
    }
}
