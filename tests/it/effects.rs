#![allow(clippy::needless_range_loop)]

//! Effect selection: a disabled effect renders the image the full pipeline renders on a
//! fabric where that effect contributes nothing (to fp32 rounding), effects the fabric
//! zeroes are switched off automatically, and Fresnel off matches the f64 twin without it.

use crate::common;

use sgcloth::config::{Camera, Effects, FitConfig, ShadeConfig, Shape};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::model::terms::PerTerm;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::render::{fit, render, LobeSource, SceneSettings};
use sgcloth::sg::Lobe;

/// The sphere at 32 x 32 under `lobes` (fitted once per test: the fit is deterministic, and
/// what these tests compare is the shading).
fn settings(
    fabric: Scattering,
    effects: Effects,
    auto_effects: bool,
    lobes: &[Lobe],
) -> SceneSettings {
    SceneSettings::single(
        32,
        32,
        GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric,
        LobeSource::Given(lobes.to_vec()),
        ShadeConfig {
            effects,
            auto_effects,
            ..ShadeConfig::default()
        },
    )
}

fn max_rel_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs() / q[c].abs().max(1e-6)))
        .fold(0.0, f32::max)
}

#[test]
fn disabled_effects_match_fabrics_without_them() {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error).expect("map");
    let linen = Scattering::linen_plain();
    let all = Effects::ALL;
    let only = |surface, volume, isotropic| Effects {
        terms: PerTerm([surface, volume, isotropic]),
        fresnel: true,
    };
    let cases = [
        (
            "albedo 0: surface only",
            Scattering {
                albedo: [0.0; 3],
                ..linen
            },
            only(true, false, false),
        ),
        (
            "k_d 0: no isotropic part",
            Scattering { kd: 0.0, ..linen },
            only(true, true, false),
        ),
        (
            "k_d 1: no Gaussian volume part",
            Scattering { kd: 1.0, ..linen },
            only(true, false, true),
        ),
    ];
    common::with_gpu(|ctx| {
        let lobes = fit(ctx, &env, FitConfig::default()).expect("fit").0.lobes;
        for (name, fabric, effects) in cases {
            // The full pipeline, every effect evaluated (automatic switch-off disabled), against
            // the pipeline specialised without the effect.
            let full = render(ctx, &env, &settings(fabric, all, false, &lobes)).expect("full");
            let reduced =
                render(ctx, &env, &settings(fabric, effects, false, &lobes)).expect("reduced");
            let d = max_rel_diff(&reduced.rgba, &full.rgba);
            println!("{name}: max relative difference {d:.2e}");
            assert!(d < 1e-5, "{name}: {d}");
            assert_eq!(
                effects,
                all.effective(&fabric),
                "{name}: automatic switch-off"
            );
        }
    });
}

#[test]
fn effect_lists_parse_and_reject_unknown_names() {
    let e = Effects::parse("surface,volume").expect("parse");
    assert_eq!(
        e,
        Effects {
            terms: PerTerm([true, true, false]),
            fresnel: false
        }
    );
    assert_eq!(Effects::parse("all").expect("all"), Effects::ALL);
    let err = Effects::parse("surface,sheen")
        .expect_err("unknown")
        .to_string();
    assert!(err.contains("sheen") && err.contains("effects"), "{err}");
    assert!(Effects::parse("fresnel").is_err(), "no term enabled");
    assert_eq!(Effects::ALL.table_powers(), 10);
    assert_eq!(
        Effects::parse("surface,fresnel").expect("p").table_powers(),
        6
    );
    assert_eq!(Effects::parse("surface").expect("p").table_powers(), 1);
}

#[test]
fn fresnel_off_matches_the_twin_without_fresnel() {
    use sgcloth::envmap::EnvMap;
    use sgcloth::layouts::GpuGBufferTexel;
    use sgcloth::reference::model::FibreFrame;
    use sgcloth::reference::sg_closed::{shade_closed_form, ClosedForm, TableAzimuthal};
    use sgcloth::sg::Lobe;
    let lobes = vec![
        Lobe {
            axis: [0.0, 0.6, 0.8],
            sharpness: 20.0,
            amplitude: [1.0, 0.9, 0.8],
            source: false,
        },
        Lobe {
            axis: [0.6, 0.8, 0.0],
            sharpness: 2e4,
            amplitude: [50.0, 50.0, 40.0],
            source: false,
        },
    ];
    let pts: Vec<([f32; 3], [f32; 3], [f32; 3])> = vec![
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.2, 0.93]),
        ([0.7, 0.7, 0.1], [0.0, 0.1, 1.0], [0.6, 0.7, 0.38]),
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.5, 0.5, 0.707]),
    ];
    let texels: Vec<GpuGBufferTexel> = pts
        .iter()
        .map(|(t, n, v)| GpuGBufferTexel {
            normal_coverage: [n[0], n[1], n[2], 1.0],
            tangent: [t[0], t[1], t[2], 0.0],
            view: [v[0], v[1], v[2], 0.0],
            albedo: [0.0; 4],
        })
        .collect();
    let fabric = Scattering::satin_charmeuse();
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &EnvMap::constant(2, 1, [0.0; 3]),
            &SceneSettings::single(
                pts.len() as u32,
                1,
                GBufferInput::Texels(texels),
                fabric,
                LobeSource::Given(lobes.clone()),
                ShadeConfig {
                    effects: Effects {
                        fresnel: false,
                        ..Effects::ALL
                    },
                    ..ShadeConfig::default()
                },
            ),
        )
        .expect("render")
    });
    let table = TableAzimuthal::exact(1e-4, 1e4, 128, 64);
    for (i, (t, n, v)) in pts.iter().enumerate() {
        let f = |a: [f32; 3]| a.map(|x| x as f64);
        let frame = FibreFrame::new(f(*t), f(*n)).expect("frame");
        let method = ClosedForm {
            quadrature: ShadeConfig::default().quadrature(),
            mode: ShadeConfig::default().lambda_phi.into(),
            az: &table,
            fresnel: false,
        };
        let want = shade_closed_form(&lobes, &fabric, &frame, f(*v), &method).total();
        for c in 0..3 {
            let e = (out.rgba[i][c] as f64 - want[c]).abs() / want[c].abs().max(1e-12);
            assert!(
                e < 1e-3,
                "point {i} channel {c}: GPU {} vs twin {}",
                out.rgba[i][c],
                want[c]
            );
        }
    }
}

/// Specialisation really compiles a disabled effect out. Lavapipe cannot show the compiled
/// code, so this is checked by what the code reads: table texels only the disabled effect
/// reads are poisoned. The pipeline without the effect must not notice, and the pipeline
/// with it must.
///
/// The poison is a large value of the sign that makes the term it feeds large and positive,
/// not NaN: the shader clamps each node's integrand and each term with `max(x, 0)`, which
/// on lavapipe (LLVM's maxnum) turns NaN into 0, the very value of a disabled term, so NaN
/// could not tell a term evaluated on poison from a term compiled out.
///
/// Table layout (`AzimuthalTable`): N_p in layer (p - 1) / 4, channel (p - 1) % 4, the
/// volume basis's moments in layer `VOLUME_BASIS_LAYER` and the surface basis's in
/// `SURFACE_BASIS_LAYER`. With (Schlick) Fresnel each part reads its basis layer alone:
/// M = (P, 0, 0, 0) gives it P times the weight of the leading basis function, which is
/// positive (as the kernel is), in its Fresnel factor: (1 - F0)^2 P q_0(a) for the volume,
/// P (F0 rho_0 + (1 - F0) r_0(a)) for the surface, both > 0 (docs/method.md §3.4).
/// Without Fresnel the surface reads N_1 alone (layer 0, channel 0, coefficient 1) and the
/// volume terms read no table at all.
#[test]
fn disabled_effects_read_nothing_of_the_table() {
    use ash::vk;
    use sgcloth::passes::azimuthal_table::{
        AzimuthalTable, SURFACE_BASIS_LAYER, VOLUME_BASIS_LAYER,
    };
    use sgcloth::render::{FrameMode, Renderer};

    /// The poison: table values are at most 1.
    const P: f32 = 1e6;

    /// Sets every texel of table layer `layer` to `value`.
    fn poison(table: &AzimuthalTable, layer: usize, value: [f32; 4]) {
        let mut texels = table
            .image
            .download(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
            .expect("download");
        let n = (table.config.lambda_samples * table.config.u_samples) as usize;
        for t in &mut texels[layer * n..(layer + 1) * n] {
            *t = value;
        }
        table.image.upload(&texels).expect("upload");
    }

    /// A frame on the clean table, then a shade-only frame on the table with `layer`
    /// poisoned; both images and the effects of the pipelines used.
    fn clean_and_poisoned(
        ctx: &std::sync::Arc<sgcloth::gpu::Context>,
        env: &sgcloth::envmap::EnvMap,
        settings: &SceneSettings,
        layer: usize,
        value: [f32; 4],
    ) -> (Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<Effects>) {
        let mut r = Renderer::new(ctx, env, settings).expect("renderer");
        let fabric = settings.objects[0].fabric.clone();
        r.frame(&fabric, FrameMode::Full).expect("clean");
        let clean = r.image().expect("image");
        poison(r.table().expect("table"), layer, value);
        r.frame(&fabric, FrameMode::ShadeOnly).expect("poisoned");
        let effects = r.pipeline_effects();
        (clean, r.image().expect("image"), effects)
    }

    // Covered pixels whose radiance the poison made at least 10 times larger.
    let blown_up = |poisoned: &[[f32; 4]], clean: &[[f32; 4]]| {
        poisoned
            .iter()
            .zip(clean)
            .filter(|(p, q)| q[3] > 0.0 && p[1] > 10.0 * q[1])
            .count()
    };
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&path, NonFinitePolicy::Error).expect("map");
    let linen = Scattering::linen_plain();
    let dark = Scattering {
        albedo: [0.0; 3],
        ..linen
    };
    let no_fresnel = |surface| Effects {
        terms: PerTerm([surface, true, true]),
        fresnel: false,
    };
    let volume_poison = [P, 0.0, 0.0, 0.0];
    let volume_layer = VOLUME_BASIS_LAYER as usize;
    let surface_layer = SURFACE_BASIS_LAYER as usize;
    let surface_poison = [P; 4];
    common::with_gpu(|ctx| {
        let lobes = fit(ctx, &env, FitConfig::default()).expect("fit").0.lobes;
        let settings = |fabric, effects| settings(fabric, effects, false, &lobes);
        // Volume compiled out. The surface-only pipeline shades linen (whose volume is not
        // zero: had the volume been evaluated, the image would show it) on the poisoned
        // table, and must give what the full pipeline gives on the clean table for the same
        // fabric without volume (albedo 0).
        let surface = Effects::parse("surface,fresnel").expect("effects");
        let (_, reduced, used) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, surface),
            volume_layer,
            volume_poison,
        );
        assert_eq!(used, vec![surface]);
        let (reference, _, _) = clean_and_poisoned(
            ctx,
            &env,
            &settings(dark, Effects::ALL),
            volume_layer,
            volume_poison,
        );
        let d = max_rel_diff(&reduced, &reference);
        println!("surface-only on the poisoned table vs full, albedo 0, clean: {d:.2e}");
        assert!(
            d < 1e-5,
            "the surface-only pipeline read the volume's table layer: {d}"
        );
        // The poison is read where the volume is compiled in.
        let (full_clean, full_poisoned, used) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, Effects::ALL),
            volume_layer,
            volume_poison,
        );
        assert_eq!(used, vec![Effects::ALL]);
        let covered = full_clean.iter().filter(|p| p[3] > 0.0).count();
        assert!(covered > 300, "{covered}");
        let n = blown_up(&full_poisoned, &full_clean);
        println!("full pipeline on the poisoned table: {n} of {covered} covered pixels x10");
        assert_eq!(
            n, covered,
            "the full pipeline reads the basis layer at every covered pixel"
        );

        // With Fresnel the surface reads its basis layer at every covered pixel, and the
        // volume alone reads nothing of it.
        let (clean, poisoned, _) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, surface),
            surface_layer,
            volume_poison,
        );
        assert_eq!(
            blown_up(&poisoned, &clean),
            covered,
            "the surface reads its basis layer"
        );
        let volume = Effects::parse("volume,kd,fresnel").expect("effects");
        let (clean, poisoned, used) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, volume),
            surface_layer,
            volume_poison,
        );
        assert_eq!(used, vec![volume]);
        assert_eq!(
            clean, poisoned,
            "the pipeline without the surface read its basis layer"
        );

        // Surface compiled out, Fresnel off: the volume reads no table, so a table poisoned
        // where the surface reads changes nothing without the surface, and every covered
        // pixel with it.
        let (clean, poisoned, used) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, no_fresnel(false)),
            0,
            surface_poison,
        );
        assert_eq!(used, vec![no_fresnel(false)]);
        assert_eq!(
            clean, poisoned,
            "the pipeline without the surface read layer 0"
        );
        let (clean, poisoned, _) = clean_and_poisoned(
            ctx,
            &env,
            &settings(linen, no_fresnel(true)),
            0,
            surface_poison,
        );
        assert_eq!(
            blown_up(&poisoned, &clean),
            covered,
            "the surface reads layer 0"
        );
    });
}
