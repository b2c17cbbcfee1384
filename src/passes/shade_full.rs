//! Shade pass of the full Sadeghi model (`glsl/shade_full.comp`, docs/method.md §6.3): each
//! material's threads and tangent samples from the fabric buffers, the SG closed form in each
//! sample's tilted frame, weighted by the visibility rule of masking and reweighting. It
//! shares [`super::shade`]'s bindings, push constants and constants ([`ShadeSpec`](super::shade::ShadeSpec)); its own
//! constants are [`ShadeFullSpec`]. Its pipelines come from [`super::shade::ShadeProgram`],
//! which picks this program for a [`ShadeModel`] with `full` set.

use super::MAX_LOOP_ITERATIONS;
use crate::config::{Pieces, ShadeConfig};
use crate::error::{Error, Result};
use crate::fabric::Fabric;
use crate::gpu::pipeline::Specialization;
use crate::model::quadrature::{QUADRATIC_EXTRA_INTERVALS, SHARED_EXTRA_INTERVALS};
use crate::model::visibility::{CAP_WIDTHS, MASKING_BLEND_DEG, Q_TABLE_SIZE};

crate::spec_constants! {
    /// Specialization constants of `glsl/shade_full.comp` beside [`ShadeSpec`](super::shade::ShadeSpec).
    pub enum ShadeFullSpec {
        /// `VISIBILITY` ([`ShadeModel::visibility`]).
        Visibility = 13,
        /// `MASKING_BLEND`: [`MASKING_BLEND_DEG`] in radians.
        MaskingBlend = 14,
        /// `VISIBILITY_POINTS`: [`ShadeConfig::visibility_points`].
        VisibilityPoints = 15,
        /// `CAP_WIDTHS`: [`CAP_WIDTHS`].
        CapWidths = 16,
        /// `Q_TABLE_SIZE`: [`Q_TABLE_SIZE`].
        QTableSize = 19,
    }
}

/// Which model a shade pipeline evaluates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ShadeModel {
    /// The full Sadeghi model from the fabric buffers (docs/method.md §6.3,
    /// `glsl/shade_full.comp`); off: the paper's one-thread model from the push constants
    /// (`glsl/shade.comp`).
    pub full: bool,
    /// The visibility rule of masking and reweighting (some material has either).
    pub visibility: bool,
}

impl ShadeModel {
    /// What `fabric` needs: the paper's model when it is one ([`Fabric::as_single`]).
    pub fn of(fabric: &Fabric) -> Self {
        let full = fabric.as_single().is_none();
        ShadeModel {
            full,
            visibility: full && (fabric.masking || fabric.reweighting),
        }
    }
}

/// `shared` (the [`ShadeSpec`](super::shade::ShadeSpec) values) with the full model's constants for `model` and
/// `config`.
pub fn specialise(
    shared: Specialization,
    model: ShadeModel,
    config: &ShadeConfig,
) -> Specialization {
    shared
        .set(ShadeFullSpec::Visibility, model.visibility)
        .set(
            ShadeFullSpec::MaskingBlend,
            MASKING_BLEND_DEG.to_radians() as f32,
        )
        .set(ShadeFullSpec::VisibilityPoints, config.visibility_points)
        .set(ShadeFullSpec::CapWidths, CAP_WIDTHS as f32)
        .set(ShadeFullSpec::QTableSize, Q_TABLE_SIZE as u32)
}

/// Loop iterations of the closed form of one lobe in one tangent sample's frame (a bound;
/// glsl/include/cloth.glsl): with linear pieces the surface part's `2 K` intervals near the
/// thread axis and the shared volume partition's `2 K + 2`; with quadratic ones, one
/// iteration per pair of a graded partition near the axis, `8 K` and `8 K + 4` intervals;
/// and the per-part loops over the three terms.
fn closed_form_iterations(config: &ShadeConfig) -> u64 {
    let k = config.intervals as u64;
    let parts = match config.pieces {
        Pieces::Linear => 2 * k + (2 * k + SHARED_EXTRA_INTERVALS as u64),
        Pieces::Quadratic => 4 * k + (8 * k + QUADRATIC_EXTRA_INTERVALS[0] as u64) / 2,
    };
    parts + 16
}

/// Loop iterations one invocation of `glsl/shade_full.comp` runs per lobe for `fabric`
/// (lavapipe counts every loop's back-edges in one counter, [`MAX_LOOP_ITERATIONS`]): with
/// `S` tangent samples, `P` visibility points and `C` the closed form's iterations, `1 + S
/// (1 + C)` without visibility, plus `P` for the rule's points (each `Q` from its table with
/// reweighting) and `S P` for the rule's mean in each sample. `S` counts the tangent nodes of
/// [`ShadeConfig::tangent_rule`]. The table itself is [`loop_iterations_per_invocation`].
pub fn loop_iterations_per_lobe(fabric: &Fabric, config: &ShadeConfig, model: ShadeModel) -> u64 {
    let samples = tangent_nodes(fabric, config);
    let points = config.visibility_points as u64;
    let visible = model.visibility && (fabric.masking || fabric.reweighting);
    let per_sample = 1 + closed_form_iterations(config) + if visible { points } else { 0 };
    let rule = if visible { points } else { 0 };
    (1 + rule + samples * per_sample).max(loop_iterations_per_spot(fabric, config))
}

/// Loop iterations one invocation runs once, whatever its lobes: `Q`'s table with
/// reweighting, [`Q_TABLE_SIZE`] entries over the `S` tangent nodes and its value along the
/// threads' binormals (`S` more).
pub fn loop_iterations_per_invocation(
    fabric: &Fabric,
    config: &ShadeConfig,
    model: ShadeModel,
) -> u64 {
    if model.visibility && fabric.reweighting {
        let samples = tangent_nodes(fabric, config);
        Q_TABLE_SIZE as u64 * (samples + 1) + samples + 1
    } else {
        0
    }
}

/// The tangent nodes of every thread of `fabric` under `config`'s rule.
fn tangent_nodes(fabric: &Fabric, config: &ShadeConfig) -> u64 {
    (0..fabric.threads.len())
        .map(|k| fabric.tangent_nodes(k, config.tangent_rule).len() as u64)
        .sum()
}

/// The loop iterations one spot light (a source of the map, docs/method.md §5.1) takes in
/// the full model's shade pass: the rule's points, each over the tangent nodes.
pub fn loop_iterations_per_spot(fabric: &Fabric, config: &ShadeConfig) -> u64 {
    1 + SPOT_POINTS * (1 + tangent_nodes(fabric, config))
}

/// The points of the shade pass's spot rule (`SPOT_POINTS` of `glsl/include/shade_lobe.glsl`).
pub const SPOT_POINTS: u64 = 7;

/// How many lobes of `fabric` one dispatch of the full model shades within
/// [`MAX_LOOP_ITERATIONS`] ([`loop_iterations_per_lobe`] each, after
/// [`loop_iterations_per_invocation`]); an error naming the tangent
/// samples and visibility points when one lobe alone needs more.
pub fn lobes_per_dispatch(fabric: &Fabric, config: &ShadeConfig, model: ShadeModel) -> Result<u32> {
    let per_lobe = loop_iterations_per_lobe(fabric, config, model);
    let once = loop_iterations_per_invocation(fabric, config, model);
    let lobes = (MAX_LOOP_ITERATIONS as u64).saturating_sub(once) / per_lobe.max(1);
    if lobes == 0 {
        let samples: Vec<String> = (0..fabric.threads.len())
            .map(|k| {
                fabric
                    .tangent_nodes(k, config.tangent_rule)
                    .len()
                    .to_string()
            })
            .collect();
        return Err(Error::param(
            "tangent samples x visibility points",
            format!("{} x {}", samples.join(" + "), config.visibility_points),
            format!(
                "one lobe of the full model would loop {per_lobe} times per pixel, more than \
                 the {MAX_LOOP_ITERATIONS} one dispatch may on lavapipe: use fewer \
                 --tangent-samples or --visibility-points"
            ),
        ));
    }
    Ok(lobes.min(u32::MAX as u64) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dispatches_fit_the_loop_budget_and_refuse_what_cannot() {
        let config = ShadeConfig::default();
        let mut velvet = Fabric::preset("sadeghi-velvet").expect("preset");
        let model = ShadeModel::of(&velvet);
        assert!(model.full && model.visibility);
        for samples in [1, 8, 32, 64] {
            velvet.tangent_samples = samples;
            let per_lobe = loop_iterations_per_lobe(&velvet, &config, model);
            let once = loop_iterations_per_invocation(&velvet, &config, model);
            assert!(once > 0);
            let lobes = lobes_per_dispatch(&velvet, &config, model).expect("fits");
            assert!(once + lobes as u64 * per_lobe <= MAX_LOOP_ITERATIONS as u64);
            assert!(once + (lobes as u64 + 1) * per_lobe > MAX_LOOP_ITERATIONS as u64);
        }
        velvet.tangent_samples = 128;
        // Every sample (the default spacing keeps velvet's nodes to 19 whatever the samples).
        let many = ShadeConfig {
            visibility_points: 256,
            tangent_rule: crate::fabric::TangentRule::Samples,
            ..config
        };
        let e = lobes_per_dispatch(&velvet, &many, model)
            .expect_err("too long")
            .to_string();
        assert!(
            e.contains("x 256") && e.contains("--visibility-points"),
            "{e}"
        );
        // Without visibility the rule costs nothing.
        let plain = ShadeModel {
            visibility: false,
            ..model
        };
        let (s, p) = (256, 256);
        assert_eq!(
            loop_iterations_per_lobe(&velvet, &many, plain),
            1 + s * (1 + closed_form_iterations(&many))
        );
        assert_eq!(loop_iterations_per_invocation(&velvet, &many, plain), 0);
        // With it: the points, and the points at each node; Q's table once.
        assert_eq!(
            loop_iterations_per_lobe(&velvet, &many, model)
                - loop_iterations_per_lobe(&velvet, &many, plain),
            p + s * p
        );
        assert_eq!(
            loop_iterations_per_invocation(&velvet, &many, model),
            Q_TABLE_SIZE as u64 * (s + 1) + s + 1
        );
    }
}
