//! The shade pass's full-model path (docs/method.md §6.3) on the GPU against its f64 twin
//! (`reference::sg_full`), for Sadeghi's six fabrics over random tangent/normal/view triples,
//! and the twin's error against the exact masked integral of the same lobes.

use crate::common;
use crate::shade::{cases, Case};

use sgcloth::config::{ShadeConfig, TableConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::{Fabric, TangentRule};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::model::terms::{Term, Terms};
use sgcloth::model::visibility::VISIBILITY_POINTS;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::reference::full::{brute_force_env_full, FullFrames};
use sgcloth::reference::integrate::EnvDirections;
use sgcloth::reference::sg_closed::{Azimuthal, TableAzimuthal};
use sgcloth::reference::sg_full::shade_full;
use sgcloth::render::{FrameMode, LobeSource, Renderer, SceneSettings};
use sgcloth::sg::Lobe;

pub const SADEGHI: [&str; 6] = [
    "sadeghi-linen-plain",
    "sadeghi-silk-crepe",
    "sadeghi-satin-charmeuse",
    "sadeghi-satin-back",
    "sadeghi-silk-shot",
    "sadeghi-velvet",
];

/// The cases as a row of G-buffer texels.
pub fn texels(cases: &[Case]) -> Vec<GpuGBufferTexel> {
    cases
        .iter()
        .map(|c| {
            let f = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32, 1.0];
            GpuGBufferTexel {
                normal_coverage: f(c.normal),
                tangent: f(c.tangent),
                view: f(c.view),
                albedo: [0.0; 4],
            }
        })
        .collect()
}

pub fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Broad lobes and a sharp one, none sharper than a 256 x 128 map resolves (so that the
/// brute force over such a map is the exact integral to well under the method's error).
pub fn lobes() -> Vec<Lobe> {
    let mut l = crate::shade::lobes(11);
    l.retain(|l| l.sharpness < 300.0);
    l.push(Lobe {
        axis: common::unit([0.3, 0.8, 0.5]),
        sharpness: 200.0,
        amplitude: [40.0, 38.0, 35.0],
        source: false,
    });
    l
}

/// The lobes as a lat-long map.
pub fn lobe_map(lobes: &[Lobe], width: u32) -> EnvMap {
    let height = width / 2;
    let mut texels = Vec::with_capacity((width * height) as usize);
    for j in 0..height {
        for i in 0..width {
            let d = EnvMap::direction(width, height, i, j);
            let l = lobes.iter().fold([0.0f64; 3], |acc, lobe| {
                let v = lobe.eval(d);
                [acc[0] + v[0], acc[1] + v[1], acc[2] + v[2]]
            });
            texels.push(l.map(|x| x as f32));
        }
    }
    let mut map = EnvMap::constant(width, height, [0.0; 3]);
    map.texels = texels;
    map
}

/// The f64 twin at the GPU tests' setting: the default quadrature and lambda_phi mode.
fn twin(
    lobes: &[Lobe],
    frames: &FullFrames,
    view: [f64; 3],
    az: &dyn Azimuthal,
    points: usize,
) -> Terms {
    let mode = ShadeConfig::default().lambda_phi.into();
    shade_full(
        lobes,
        frames,
        view,
        ShadeConfig::default().quadrature(),
        mode,
        az,
        points,
    )
}

/// The tangent frames the SG path shades a point with at `config`'s tangent rule (the
/// twin's), beside [`FullFrames::new`]'s every sample (the exact integral's).
fn sg_frames(fabric: &Fabric, c: &Case, config: &ShadeConfig) -> FullFrames {
    FullFrames::with_rule(fabric, c.tangent, c.normal, config.tangent_rule).expect("frame")
}

/// The presets of `names` at 4 tangent samples per curved thread (what the twin tests
/// afford).
fn presets(names: &[&str]) -> Vec<Fabric> {
    names
        .iter()
        .map(|name| {
            let mut f = Fabric::preset(name).expect("preset");
            f.tangent_samples = 4;
            f
        })
        .collect()
}

/// The relative RMSE of luminances against exact ones, over the points lit above 1e-3.
#[derive(Default)]
struct LitRmse {
    sq: f64,
    n: usize,
}

impl LitRmse {
    fn add(&mut self, value: f64, exact: f64) {
        if exact > 1e-3 {
            self.sq += ((value - exact) / exact).powi(2);
            self.n += 1;
        }
    }

    fn value(&self) -> f64 {
        (self.sq / self.n.max(1) as f64).sqrt()
    }
}

/// The CPU twin of the default azimuthal table.
pub fn cpu_table() -> TableAzimuthal {
    let table = TableConfig::default();
    TableAzimuthal::exact(
        table.lambda_min as f64,
        table.lambda_max as f64,
        table.lambda_samples as usize,
        table.u_samples as usize,
    )
}

/// The SG frame of `texels` (a row) lit by `lobes` with `config`, once per fabric of
/// `fabrics`, in order: one renderer, so fabrics of one specialisation share its pipeline.
pub fn sg_images(
    texels: Vec<GpuGBufferTexel>,
    lobes: &[Lobe],
    fabrics: &[Fabric],
    config: ShadeConfig,
) -> Vec<Vec<[f32; 4]>> {
    let env = EnvMap::constant(2, 1, [0.0; 3]);
    common::with_gpu(|ctx| {
        let settings = SceneSettings {
            table: TableConfig::default(),
            ..SceneSettings::single(
                texels.len() as u32,
                1,
                GBufferInput::Texels(texels),
                fabrics[0].clone(),
                LobeSource::Given(lobes.to_vec()),
                config,
            )
        };
        let mut r = Renderer::new(ctx, &env, &settings).expect("renderer");
        fabrics
            .iter()
            .map(|fabric| {
                r.frame(fabric, FrameMode::Full).expect("frame");
                r.image().expect("image")
            })
            .collect()
    })
}

/// Per part of the model, the twin's error against the exact integral over a set of cases as
/// a normalised RMSE, `sqrt(sum (twin - exact)^2 / sum exact^2)` of luminances (a part's
/// own scale: a relative error per case would divide by parts that are 0 at many points).
#[derive(Default)]
pub struct PartError {
    diff: [f64; Term::COUNT],
    norm: [f64; Term::COUNT],
}

impl PartError {
    pub fn add(&mut self, twin: &Terms, exact: &Terms) {
        for term in Term::ALL {
            let (t, e) = (lum(twin[term]), lum(exact[term]));
            self.diff[term.index()] += (t - e) * (t - e);
            self.norm[term.index()] += e * e;
        }
    }

    /// The normalised RMSE of `term`.
    pub fn of(&self, term: Term) -> f64 {
        let k = term.index();
        (self.diff[k] / self.norm[k].max(1e-300)).sqrt()
    }

    /// "surface x%, volume y%, isotropic z%".
    pub fn describe(&self) -> String {
        Term::ALL
            .iter()
            .map(|&t| format!("{} {:.2}%", part_name(t), 100.0 * self.of(t)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn part_name(term: Term) -> &'static str {
    match term {
        Term::Surface => "surface",
        Term::VolumeGaussian => "volume",
        Term::VolumeIsotropic => "isotropic",
    }
}

#[test]
fn full_model_shading_matches_twin() {
    let cases = cases(21, 60);
    let lobes = lobes();
    let cpu_table = cpu_table();
    let exact_map = lobe_map(&lobes, 256);
    let dirs = EnvDirections::new(exact_map.width, exact_map.height);
    let fabrics = presets(&SADEGHI);
    let config = ShadeConfig::default();
    let images = sg_images(texels(&cases), &lobes, &fabrics, config);
    for ((name, fabric), gpu) in SADEGHI.iter().zip(&fabrics).zip(&images) {
        let mut worst_twin = (0.0f64, 0usize);
        let mut lit = LitRmse::default();
        let mut parts = PartError::default();
        for (i, c) in cases.iter().enumerate() {
            let frames = FullFrames::new(fabric, c.tangent, c.normal).expect("frame");
            let sg = sg_frames(fabric, c, &config);
            let twin = twin(&lobes, &sg, c.view, &cpu_table, VISIBILITY_POINTS);
            let g = gpu[i];
            let g = [g[0] as f64, g[1] as f64, g[2] as f64];
            assert!(
                g.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{name} case {i}: {g:?}"
            );
            let t = lum(twin.total());
            let e = common::rel(lum(g), t, 1e-6 + 1e-4 * t);
            if e > worst_twin.0 {
                worst_twin = (e, i);
            }
            let exact_terms = brute_force_env_full(&dirs, &exact_map, &frames, c.view);
            parts.add(&twin, &exact_terms);
            lit.add(t, lum(exact_terms.total()));
        }
        let (rmse, n) = (lit.value(), lit.n);
        println!(
            "{name}: GPU vs twin worst {:.2e} (case {}); twin vs exact masked integral \
             (same lobes, 4 tangent samples): RMSE {:.1}% over {n} lit cases; per part \
             (normalised RMSE): {}",
            worst_twin.0,
            worst_twin.1,
            100.0 * rmse,
            parts.describe()
        );
        assert!(
            worst_twin.0 < 1e-3,
            "{name}: GPU vs twin {:.3e} at case {}",
            worst_twin.0,
            worst_twin.1
        );
        assert!(n > cases.len() / 4, "{name}: only {n} lit cases");
        // The visibility rule's error (measured on this machine, 60 cases, 4 tangent
        // samples, exact integral over a 256 x 128 map): 1.5-6.6% RMSE, velvet 6.5%, with
        // each part's integrand shape in the weights (docs/method.md §6.3); weighted by the
        // longitudinal Gaussian alone 5.4-7.5% and 11.9% (velvet, whose pile threads stand
        // along the normal), a five-point lobe average 12-20% and 161%. Without
        // masking and reweighting the same comparison gives 0.3-1.3%: the closed form in
        // the tilted frames is exact to the paper's error.
        let bound = if *name == "sadeghi-velvet" {
            0.09
        } else {
            0.085
        };
        assert!(
            rmse < bound,
            "{name}: SG vs exact masked integral RMSE {rmse:.3}"
        );
        // Per part, normalised RMSE over the same cases (measured: surface 3.1-4.5%, the
        // narrow surface band resolved by the rule's points least; volume 0.7-2.2%,
        // isotropic 0.6-1.5%).
        for (term, bound) in [
            (Term::Surface, 0.06),
            (Term::VolumeGaussian, 0.03),
            (Term::VolumeIsotropic, 0.02),
        ] {
            assert!(
                parts.of(term) < bound,
                "{name}: {} part {:.4}",
                part_name(term),
                parts.of(term)
            );
        }
    }
}

/// Lobes broader than the hemisphere about their axis (sharpness below about 3.6, as a fit
/// of a sky gives) light the far side of their axis too: the visibility rule's cap takes them
/// whole. A cap held to 90 degrees about the axis averages a lobe that points below a point's
/// horizon over mostly unlit directions.
#[test]
fn broad_lobes_are_seen_whole_by_the_visibility_rule() {
    let cases = cases(23, 40);
    let lobes = vec![
        Lobe {
            axis: common::unit([0.2, -0.9, 0.3]),
            sharpness: 0.3,
            amplitude: [1.0, 0.9, 0.8],
            source: false,
        },
        Lobe {
            axis: common::unit([-0.6, -0.3, 0.7]),
            sharpness: 2.0,
            amplitude: [2.0, 2.2, 2.5],
            source: false,
        },
    ];
    let cpu_table = cpu_table();
    let exact_map = lobe_map(&lobes, 256);
    let dirs = EnvDirections::new(exact_map.width, exact_map.height);
    let names = [
        "sadeghi-linen-plain",
        "sadeghi-satin-charmeuse",
        "sadeghi-velvet",
    ];
    let fabrics = presets(&names);
    let config = ShadeConfig::default();
    let images = sg_images(texels(&cases), &lobes, &fabrics, config);
    for ((name, fabric), gpu) in names.iter().zip(&fabrics).zip(&images) {
        let (mut lit, mut worst_twin) = (LitRmse::default(), 0.0f64);
        for (i, c) in cases.iter().enumerate() {
            let frames = FullFrames::new(fabric, c.tangent, c.normal).expect("frame");
            let sg = sg_frames(fabric, c, &config);
            let t = lum(twin(&lobes, &sg, c.view, &cpu_table, VISIBILITY_POINTS).total());
            let g = lum([gpu[i][0] as f64, gpu[i][1] as f64, gpu[i][2] as f64]);
            worst_twin = worst_twin.max(common::rel(g, t, 1e-6 + 1e-4 * t));
            lit.add(
                t,
                lum(brute_force_env_full(&dirs, &exact_map, &frames, c.view).total()),
            );
        }
        let (rmse, n) = (lit.value(), lit.n);
        println!(
            "{name}, broad lobes: GPU vs twin worst {worst_twin:.2e}; twin vs exact masked \
             integral RMSE {:.1}% over {n} lit cases",
            100.0 * rmse
        );
        assert!(worst_twin < 1e-3, "{name}: GPU vs twin {worst_twin:.3e}");
        assert!(n > cases.len() / 4, "{name}: only {n} lit cases");
        // Measured: linen 2.8%, satin charmeuse 13.2%, velvet 8.8% (weighted by the
        // longitudinal Gaussian alone 5.4%, 11.7%, 25.7%; with a 90-degree cap 33.0%, 57.6%,
        // 46.2%).
        let bound = if *name == "sadeghi-velvet" {
            0.12
        } else {
            0.15
        };
        assert!(rmse < bound, "{name}: broad lobes, RMSE {rmse:.3}");
    }
}

/// Without masking and reweighting the full model is a weighted sum of the paper's model
/// over tangent samples, so the SG path's only error is the paper method's: the twin against
/// the exact integral of the same lobes (measured 0.31-1.29% RMSE on these cases), in total
/// and per part.
#[test]
fn without_visibility_the_full_model_is_exact_to_the_method() {
    use sgcloth::reference::sg_closed::ExactAzimuthal;
    let cases = cases(23, 24);
    let lobes = lobes();
    let map = lobe_map(&lobes, 256);
    let dirs = EnvDirections::new(map.width, map.height);
    for name in SADEGHI {
        let mut f = Fabric::preset(name).expect("preset");
        f.tangent_samples = 4;
        f.masking = false;
        f.reweighting = false;
        let mut lit = LitRmse::default();
        let mut parts = PartError::default();
        for c in &cases {
            // Every sample on both sides: the tangent rule's own error is
            // tangent_nodes_match_every_sample's.
            let frames = FullFrames::new(&f, c.tangent, c.normal).expect("frame");
            let sg = twin(&lobes, &frames, c.view, &ExactAzimuthal, VISIBILITY_POINTS);
            let t = lum(sg.total());
            let exact = brute_force_env_full(&dirs, &map, &frames, c.view);
            parts.add(&sg, &exact);
            lit.add(t, lum(exact.total()));
        }
        let (rmse, n) = (lit.value(), lit.n);
        println!(
            "{name} without visibility: SG vs exact RMSE {:.2}% ({n} cases); per part \
             (normalised RMSE): {}",
            100.0 * rmse,
            parts.describe()
        );
        assert!(n >= cases.len() / 2, "{name}: {n} lit cases");
        // Measured 0.31-1.29% (satin back the largest).
        assert!(rmse < 0.02, "{name}: RMSE {rmse:.4}");
        // Per part (measured: surface 0.59-1.06%, volume 0.35-0.60%, isotropic 0.26-0.66%).
        for term in Term::ALL {
            assert!(
                parts.of(term) < 0.015,
                "{name}: {} part {:.4}",
                part_name(term),
                parts.of(term)
            );
        }
    }
}

/// The SG path at the edges of the model's domain (the reference pass's stability cases,
/// `full_model::edge_points` and `edge_fabrics`: grazing views with masking, coverage 0 and 1
/// per thread, ±90 degree offsets, a segment of length 0, Q at and near 0, each switch
/// alone): the GPU finite, non-negative and within 1e-3 of the twin per pixel and channel
/// (values under 1e-5 of the case's brightest compared in absolute terms), the fabric
/// without threads black; degenerate frames finite and non-negative.
#[test]
fn full_model_shading_is_stable_at_the_edges_of_its_domain() {
    use crate::full_model::{degenerate_points, edge_fabrics, edge_points, GAPS_ONLY};
    let pts = edge_points();
    let degenerate = degenerate_points();
    let all: Vec<_> = pts.iter().chain(&degenerate).copied().collect();
    let lobes = lobes();
    let cpu_table = cpu_table();
    let cases = edge_fabrics(4);
    let fabrics: Vec<Fabric> = cases.iter().map(|c| c.1.clone()).collect();
    let images = sg_images(
        crate::full_model::texels(&all),
        &lobes,
        &fabrics,
        ShadeConfig::default(),
    );
    for ((name, fabric), gpu) in cases.iter().zip(&images) {
        for (i, g) in gpu.iter().enumerate() {
            assert!(
                g[..3].iter().all(|v| v.is_finite() && *v >= 0.0),
                "{name}: pixel {i} = {g:?} at {:?}",
                all[i]
            );
        }
        let twins: Vec<Option<[f64; 3]>> = pts
            .iter()
            .map(|(t, n, v)| {
                FullFrames::with_rule(fabric, *t, *n, ShadeConfig::default().tangent_rule)
                    .map(|frames| twin(&lobes, &frames, *v, &cpu_table, VISIBILITY_POINTS).total())
            })
            .collect();
        let brightest = twins
            .iter()
            .flatten()
            .flatten()
            .fold(0.0f64, |m, x| m.max(*x));
        let floor = (1e-5 * brightest).max(1e-30);
        let mut worst = (0.0f64, 0usize);
        for (i, twin) in twins.iter().enumerate() {
            let Some(twin) = twin else { continue };
            for c in 0..3 {
                let e = (gpu[i][c] as f64 - twin[c]).abs() / twin[c].max(floor);
                if e > worst.0 {
                    worst = (e, i);
                }
            }
        }
        println!(
            "{name}: SG path, GPU vs twin worst {:.2e} (point {}), brightest {brightest:.3e}",
            worst.0, worst.1
        );
        assert!(
            worst.0 <= 1e-3,
            "{name}: GPU vs twin {:.3e} at {:?}: GPU {:?}, twin {:?}",
            worst.0,
            pts[worst.1],
            gpu[worst.1],
            twins[worst.1]
        );
        if name == GAPS_ONLY {
            assert!(gpu.iter().all(|g| g[..3] == [0.0; 3]), "{name}: not black");
            assert_eq!(brightest, 0.0, "{name}: the twin is not black");
        }
    }
}

/// The visibility rule's point count ([`ShadeConfig::visibility_points`]) reaches the shader:
/// at 8 and 128 points the GPU matches the twin with as many (1e-3 of luminance), and the two
/// differ from each other by more than that.
#[test]
fn visibility_point_count_reaches_the_shader() {
    let cases = cases(29, 24);
    let lobes = lobes();
    let cpu_table = cpu_table();
    let mut fabric = Fabric::preset("sadeghi-satin-charmeuse").expect("preset");
    fabric.tangent_samples = 2;
    let counts = [8u32, 128];
    let images: Vec<Vec<[f32; 4]>> = counts
        .iter()
        .map(|&points| {
            let config = ShadeConfig {
                visibility_points: points,
                ..ShadeConfig::default()
            };
            sg_images(
                texels(&cases),
                &lobes,
                std::slice::from_ref(&fabric),
                config,
            )
            .remove(0)
        })
        .collect();
    let mut apart = 0.0f64;
    for (i, c) in cases.iter().enumerate() {
        let frames = sg_frames(&fabric, c, &ShadeConfig::default());
        let lums: Vec<f64> = counts
            .iter()
            .zip(&images)
            .map(|(&points, image)| {
                let twin = lum(twin(&lobes, &frames, c.view, &cpu_table, points as usize).total());
                let g = image[i];
                let gpu = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
                let e = common::rel(gpu, twin, 1e-6 + 1e-4 * twin);
                assert!(
                    e < 1e-3,
                    "{points} points, case {i}: GPU {gpu} vs twin {twin} ({e:.2e})"
                );
                twin
            })
            .collect();
        apart = apart.max(common::rel(lums[0], lums[1], 1e-6 + 1e-4 * lums[1]));
    }
    println!("8 against 128 visibility points: largest relative difference {apart:.3}");
    assert!(apart > 1e-2, "8 and 128 points agree to {apart:.2e}");
}

/// Velvet with 32 tangent samples per curve and 12 lobes loops about 120 000 times per pixel,
/// past lavapipe's limit of 65535 per invocation: the shade pass splits the lobes over
/// dispatches (`shade_full::lobes_per_dispatch`), and every lobe still counts (GPU against
/// the twin, 1e-3 of luminance).
#[test]
fn full_model_dispatches_respect_the_loop_limit() {
    use sgcloth::passes::shade::ShadeModel;
    use sgcloth::passes::shade_full::{lobes_per_dispatch, loop_iterations_per_lobe};
    let cases = cases(31, 8);
    let mut lobes: Vec<Lobe> = [11, 13, 17, 19]
        .iter()
        .flat_map(|&seed| crate::shade::lobes(seed))
        .filter(|l| l.sharpness < 300.0)
        .collect();
    lobes.truncate(12);
    assert_eq!(lobes.len(), 12);
    let mut fabric = Fabric::preset("sadeghi-velvet").expect("preset");
    fabric.tangent_samples = 32;
    let config = ShadeConfig {
        tangent_rule: TangentRule::Samples,
        ..ShadeConfig::default()
    };
    let model = ShadeModel::of(&fabric);
    let per_lobe = loop_iterations_per_lobe(&fabric, &config, model);
    assert!(per_lobe * lobes.len() as u64 > 65535, "{per_lobe} per lobe");
    let per_dispatch = lobes_per_dispatch(&fabric, &config, model).expect("fits");
    assert!((per_dispatch as usize) < lobes.len());
    let cpu_table = cpu_table();
    let image = sg_images(
        texels(&cases),
        &lobes,
        std::slice::from_ref(&fabric),
        config,
    )
    .remove(0);
    let mut lit = 0;
    for (i, c) in cases.iter().enumerate() {
        let frames = sg_frames(&fabric, c, &config);
        let twin = lum(twin(&lobes, &frames, c.view, &cpu_table, VISIBILITY_POINTS).total());
        lit += usize::from(twin > 0.0);
        let g = image[i];
        let gpu = lum([g[0] as f64, g[1] as f64, g[2] as f64]);
        let e = common::rel(gpu, twin, 1e-6 + 1e-4 * twin);
        println!(
            "case {i}: GPU {gpu:.6e}, twin {twin:.6e} ({e:.2e}); {per_lobe} iterations per \
             lobe, {per_dispatch} lobes per dispatch"
        );
        assert!(e < 1e-3, "case {i}: GPU {gpu} vs twin {twin} ({e:.2e})");
    }
    assert!(lit >= 3, "only {lit} lit cases");
}

/// The SG path's tangent rule ([`ShadeConfig::tangent_rule`], docs/method.md §6.3) against
/// the model's every sample ([`FullFrames::new`]: a flat segment's samples merged into one
/// node, the same sum), in the twin: equally spaced nodes over each sloped segment's samples
/// (32 per curve, the presets' default), for the six fabrics with the switches off (the
/// closed form alone) and on (the visibility rule too), under broad lobes and a sun of
/// sharpness 3000. The default spacing needs fewer nodes than samples on every curved fabric
/// and stays within 1.5% relative RMSE of the luminance over the lit cases without
/// visibility and 2.5% with it (measured: at most 0.95% and 1.7%), and half the spacing
/// within the same bounds.
#[test]
fn tangent_nodes_match_every_sample() {
    let cases = cases(37, 32);
    let lobes = crate::shade::lobes(11);
    let cpu_table = cpu_table();
    let points = 32;
    let default = ShadeConfig::default().tangent_rule;
    assert_eq!(default, TangentRule::Spaced(1.0));
    for name in SADEGHI {
        let preset = Fabric::preset(name).expect("preset");
        let samples: usize = (0..preset.threads.len())
            .map(|k| preset.tangent_offsets(k).len())
            .sum();
        let curved = preset.threads.iter().any(|t| !t.curve.is_constant());
        for visible in [false, true] {
            let mut fabric = preset.clone();
            fabric.masking &= visible;
            fabric.reweighting &= visible;
            let reference: Vec<f64> = cases
                .iter()
                .map(|c| {
                    let frames = FullFrames::new(&fabric, c.tangent, c.normal).expect("frame");
                    lum(twin(&lobes, &frames, c.view, &cpu_table, points).total())
                })
                .collect();
            let scale = reference.iter().fold(0.0f64, |m, x| m.max(*x));
            assert!(scale > 0.0, "{name}: nothing lit");
            let bound = if visible { 0.025 } else { 0.015 };
            let mut line = Vec::new();
            for rule in [default, TangentRule::Spaced(0.5)] {
                let (mut sq, mut count, mut nodes) = (0.0, 0usize, 0usize);
                for (c, r) in cases.iter().zip(&reference) {
                    let frames =
                        FullFrames::with_rule(&fabric, c.tangent, c.normal, rule).expect("frame");
                    nodes = frames.samples.len();
                    let t = lum(twin(&lobes, &frames, c.view, &cpu_table, points).total());
                    if *r > 1e-3 * scale {
                        sq += ((t - r) / r).powi(2);
                        count += 1;
                    }
                }
                assert!(count >= 8, "{name}: only {count} lit cases");
                let rmse = (sq / count as f64).sqrt();
                line.push(format!("{rule:?}: {:.3}% ({nodes} nodes)", 100.0 * rmse));
                assert!(rmse <= bound, "{name} (visibility {visible}): {line:?}");
                if rule == default && curved {
                    assert!(nodes < samples, "{name}: {nodes} nodes of {samples}");
                }
            }
            println!(
                "{name} (visibility {visible}, {samples} samples) vs every sample: {}",
                line.join(", ")
            );
        }
    }
}
