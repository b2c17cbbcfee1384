#![allow(clippy::needless_range_loop)]

//! Effect selection: a disabled effect renders the image the full pipeline renders on a
//! fabric where that effect contributes nothing (to fp32 rounding), effects the fabric
//! zeroes are switched off automatically, and Fresnel off matches the f64 twin without it.

mod common;

use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::passes::azimuthal_table::TableConfig;
use sgcloth::passes::gbuffer::{Camera, Shape};
use sgcloth::passes::sg_fit::FitConfig;
use sgcloth::passes::shade::{Effects, ShadeConfig};
use sgcloth::render::{render, GBufferInput, LobeSource, RenderSettings};

fn settings(fabric: Fabric, effects: Effects, auto_effects: bool) -> RenderSettings {
    RenderSettings {
        width: 32,
        height: 32,
        gbuffer: GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere)),
        fabric,
        lobes: LobeSource::Fit(FitConfig::default()),
        shade: ShadeConfig {
            effects,
            auto_effects,
            ..ShadeConfig::default()
        },
        table: TableConfig::default(),
    }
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
    let linen = Fabric::linen_plain();
    let all = Effects::ALL;
    let only = |surface, volume, isotropic| Effects {
        surface,
        volume,
        isotropic,
        fresnel: true,
    };
    let cases = [
        (
            "albedo 0: surface only",
            Fabric {
                albedo: [0.0; 3],
                ..linen
            },
            only(true, false, false),
        ),
        (
            "k_d 0: no isotropic part",
            Fabric { kd: 0.0, ..linen },
            only(true, true, false),
        ),
        (
            "k_d 1: no Gaussian volume part",
            Fabric { kd: 1.0, ..linen },
            only(true, false, true),
        ),
    ];
    common::with_gpu(|ctx| {
        for (name, fabric, effects) in cases {
            // The full pipeline, every effect evaluated (automatic switch-off disabled), against
            // the pipeline specialised without the effect.
            let full = render(ctx, &env, &settings(fabric, all, false)).expect("full");
            let reduced = render(ctx, &env, &settings(fabric, effects, false)).expect("reduced");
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
            surface: true,
            volume: true,
            isotropic: false,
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
    use sgcloth::reference::sg_closed::{shade_with_fresnel, LambdaPhi, TableAzimuthal};
    use sgcloth::sg::Lobe;
    let lobes = vec![
        Lobe {
            axis: [0.0, 0.6, 0.8],
            sharpness: 20.0,
            amplitude: [1.0, 0.9, 0.8],
        },
        Lobe {
            axis: [0.6, 0.8, 0.0],
            sharpness: 2e4,
            amplitude: [50.0, 50.0, 40.0],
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
        })
        .collect();
    let fabric = Fabric::satin_charmeuse();
    let out = common::with_gpu(|ctx| {
        render(
            ctx,
            &EnvMap::constant(2, 1, [0.0; 3]),
            &RenderSettings {
                width: pts.len() as u32,
                height: 1,
                gbuffer: GBufferInput::Texels(texels),
                fabric,
                lobes: LobeSource::Given(lobes.clone()),
                shade: ShadeConfig {
                    effects: Effects {
                        fresnel: false,
                        ..Effects::ALL
                    },
                    ..ShadeConfig::default()
                },
                table: TableConfig::default(),
            },
        )
        .expect("render")
    });
    let table = TableAzimuthal::exact(1e-4, 1e4, 128, 64);
    for (i, (t, n, v)) in pts.iter().enumerate() {
        let f = |a: [f32; 3]| a.map(|x| x as f64);
        let frame = FibreFrame::new(f(*t), f(*n)).expect("frame");
        let want = shade_with_fresnel(
            &lobes,
            &fabric,
            &frame,
            f(*v),
            4,
            LambdaPhi::PerNode,
            &table,
            false,
        )
        .total();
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
