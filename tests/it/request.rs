//! The render request: the command line over the scene file over the defaults, checked
//! before any GPU work (no Vulkan here: the request only loads and merges).

use clap::Parser;
use sgcloth::cache::{self, CacheUse};
use sgcloth::cli::{Cli, Command, RenderArgs};
use sgcloth::config::{Camera, FitConfig, LambdaPhiMode, Pieces, ShadeConfig, Shape, TableConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::{Scattering, TangentRule};
use sgcloth::output::Exposure;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::render::LobeSource;
use sgcloth::render::Method;
use sgcloth::request::RenderRequest;

const SCENES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes");

/// `sgcloth render ARGS --out <tmp>/out.exr` as parsed options.
fn render_args(args: &[&str]) -> RenderArgs {
    let out = std::env::temp_dir().join("sgcloth-request-out.exr");
    let out = out.to_str().expect("utf8").to_string();
    let argv = ["sgcloth", "render"]
        .into_iter()
        .chain(args.iter().copied())
        .chain(["--out", out.as_str()]);
    match Cli::try_parse_from(argv).expect("parse").command {
        Command::Render(a) => *a,
        _ => unreachable!("a render command"),
    }
}

fn request(args: &[&str]) -> sgcloth::Result<RenderRequest> {
    RenderRequest::from_args(&render_args(args))
}

fn scene(name: &str) -> String {
    format!("{SCENES}/{name}")
}

#[test]
fn defaults_without_a_scene() {
    let r = request(&["--size", "8x8"]).expect("request");
    let s = &r.settings;
    assert_eq!((s.width, s.height), (8, 8));
    assert_eq!(s.objects.len(), 1);
    let o = &s.objects[0];
    assert!(matches!(
        o.gbuffer,
        GBufferInput::Shape(Shape::Sphere, c) if c == Camera::default_for(Shape::Sphere)
    ));
    assert_eq!(o.fabric.as_single(), Some(Scattering::linen_plain()));
    assert_eq!(o.shade, ShadeConfig::default());
    assert_eq!(s.table, TableConfig::default());
    assert!(matches!(s.lobes, LobeSource::Cached { fit: c, .. } if c == FitConfig::default()));
    assert_eq!(r.settings.method, Method::Sg);
    assert_eq!((r.animation.frames, r.exposure), (1, Exposure::Auto));
    // Without --size: 512 x 512.
    let r = request(&[]).expect("request");
    assert_eq!((r.settings.width, r.settings.height), (512, 512));
}

#[test]
fn the_command_line_overrides_the_scene() {
    let path = scene("drape-satin.toml");
    let r = request(&["--scene", &path]).expect("request");
    let s = &r.settings;
    assert_eq!((s.width, s.height), (640, 480), "the scene's camera size");
    assert_eq!(
        s.objects[0].fabric.as_single(),
        Some(Scattering::satin_charmeuse())
    );
    assert!(matches!(s.lobes, LobeSource::Cached { fit: c, .. } if c.lobes == 16));
    assert!(matches!(
        s.objects[0].gbuffer,
        GBufferInput::Shape(Shape::Drape, _)
    ));
    assert_eq!(s.objects[0].shade.pieces, Pieces::Quadratic);

    let r = request(&[
        "--scene",
        &path,
        "--size",
        "12x10",
        "--lobes",
        "3",
        "--kd",
        "0.5",
        "--lambda-phi",
        "frozen",
        "--pieces",
        "linear",
        "--shape",
        "sphere",
        "--no-cache",
        "--exposure",
        "2",
        "--tangent-spacing",
        "2.5",
    ])
    .expect("request");
    let s = &r.settings;
    assert_eq!((s.width, s.height), (12, 10));
    let o = &s.objects[0];
    assert_eq!(
        o.fabric.as_single().expect("one thread"),
        Scattering {
            kd: 0.5,
            ..Scattering::satin_charmeuse()
        },
        "single parameters override the scene's fabric"
    );
    assert_eq!(o.shade.lambda_phi, LambdaPhiMode::Frozen);
    assert_eq!(o.shade.pieces, Pieces::Linear);
    assert_eq!(o.shade.tangent_rule, TangentRule::Spaced(2.5));
    assert!(matches!(o.gbuffer, GBufferInput::Shape(Shape::Sphere, _)));
    assert!(
        matches!(s.lobes, LobeSource::Fit(c) if c.lobes == 3),
        "--no-cache fits"
    );
    assert_eq!(r.exposure, Exposure::Fixed(2.0));

    // --sources: off by default, `on` the default rule, a ratio; 1 and below refused.
    let fit_rule = |r: &RenderRequest| match r.settings.lobes {
        LobeSource::Cached { fit: c, .. } | LobeSource::Fit(c) => c.sources,
        LobeSource::Given(_) => panic!("fitted lobes expected"),
    };
    assert_eq!(fit_rule(&request(&[]).expect("request")), None);
    let on = request(&["--sources", "on"]).expect("request");
    assert_eq!(fit_rule(&on), Some(sgcloth::sources::SourceRule::default()));
    let ratio = request(&["--sources", "30"]).expect("request");
    assert_eq!(fit_rule(&ratio).map(|s| s.ratio), Some(30.0));
    assert_eq!(
        fit_rule(&request(&["--sources", "off"]).expect("request")),
        None
    );
    for bad in ["1", "-5", "nan", "sun"] {
        let argv = ["sgcloth", "render", "--sources", bad, "--out", "x.exr"];
        let e = Cli::try_parse_from(argv).err().expect("refused");
        assert!(e.to_string().contains("--sources"), "{bad}: {e}");
    }

    let r = request(&["--tangent-spacing", "all"]).expect("request");
    assert_eq!(
        r.settings.objects[0].shade.tangent_rule,
        TangentRule::Samples
    );
    for bad in ["0", "-1", "nan", "inf", "some"] {
        let argv = [
            "sgcloth",
            "render",
            "--tangent-spacing",
            bad,
            "--out",
            "x.exr",
        ];
        let e = Cli::try_parse_from(argv)
            .err()
            .expect("a bad spacing is refused");
        assert!(e.to_string().contains("--tangent-spacing"), "{bad}: {e}");
    }

    let r = request(&["--method", "sg-reference", "--size", "4x4"]).expect("request");
    assert_eq!(r.settings.method, Method::Reference(ReferenceSource::Lobes));
}

#[test]
fn scenes_of_several_objects_take_the_fabric_options_for_every_object() {
    let path = scene("two-objects.toml");
    let r = request(&["--scene", &path, "--kd", "0.25"]).expect("request");
    assert_eq!(r.settings.objects.len(), 2);
    assert!(r
        .settings
        .objects
        .iter()
        .all(|o| o.fabric.threads[0].kd == 0.25));
    for refused in [
        &["--scene", &path, "--shape", "drape"][..],
        &["--scene", &path, "--method", "reference"][..],
    ] {
        let e = request(refused).expect_err("refused");
        assert!(e.to_string().contains("2 objects"), "{e}");
    }
}

#[test]
fn bad_values_fail_before_any_gpu_work() {
    for (args, needle) in [
        (&["--lobes", "0"][..], "lobes"),
        (&["--intervals", "65"][..], "intervals"),
        (&["--visibility-points", "0"][..], "visibility points"),
        (&["--visibility-points", "257"][..], "visibility points"),
        (&["--table-size", "1x64"][..], "table lambda samples"),
        (&["--fit-steps", "0"][..], "--fit-steps"),
        (&["--fit-grid", "512"][..], "fit grid"),
        (&["--frames", "0"][..], "--frames"),
        (
            &["--frames", "2", "--method", "reference"][..],
            "--method sg",
        ),
        (&["--exposure", "-1"][..], "--exposure"),
        (&["--animate", "kd:0:2", "--frames", "3"][..], "kd"),
    ] {
        let e = request(args).expect_err(needle);
        assert!(e.to_string().contains(needle), "{args:?}: {e}");
    }
}

#[test]
fn the_lobe_cache_resolves_only_a_cached_source_in_its_own_directory() {
    // The cache reads and writes the directory it is given and nowhere else: a miss in an
    // empty one, a hit once a fit is stored there, a miss in another directory.
    let dir = crate::common::TempDir::new("cache-resolve");
    let other = crate::common::TempDir::new("cache-resolve-other");
    let env = EnvMap::constant(16, 8, [1.0, 0.5, 0.25]);
    let config = FitConfig {
        lobes: 1,
        ..FitConfig::default()
    };
    let cached = |d: &std::path::Path| LobeSource::Cached {
        fit: config,
        dir: d.to_path_buf(),
    };
    let key = cache::key(&env, &config);
    let (source, used) = cache::resolve(&env, &cached(&dir.0));
    assert!(matches!(source, LobeSource::Fit(c) if c == config));
    assert_eq!(used, CacheUse::Miss { key });
    let lobe = sgcloth::sg::Lobe {
        axis: [0.0, 1.0, 0.0],
        sharpness: 2.0,
        amplitude: [0.5, 0.25, 0.125],
        source: false,
    };
    cache::store(&dir.0, &env, &config, &[lobe], 0.03);
    let (source, used) = cache::resolve(&env, &cached(&dir.0));
    assert!(
        matches!(&source, LobeSource::Given(l) if l == &vec![lobe]),
        "{source:?}"
    );
    assert_eq!(
        used,
        CacheUse::Hit {
            key,
            relative_error: 0.03
        }
    );
    let (_, used) = cache::resolve(&env, &cached(&other.0));
    assert_eq!(used, CacheUse::Miss { key });
    assert_eq!(std::fs::read_dir(&other.0).expect("dir").count(), 0);
    // A failed fit is never stored.
    cache::store(&other.0, &env, &config, &[lobe], f64::NAN);
    assert_eq!(std::fs::read_dir(&other.0).expect("dir").count(), 0);
    // Other sources do not touch the cache.
    let (source, used) = cache::resolve(&env, &LobeSource::Fit(config));
    assert!(matches!(source, LobeSource::Fit(c) if c == config));
    assert_eq!(used, CacheUse::Off);
}

#[test]
fn fresnel_mode_from_the_command_line_and_the_scene() {
    use sgcloth::fabric::FresnelMode;
    let r = request(&["--size", "4x4", "--fresnel", "exact"]).expect("request");
    assert_eq!(r.settings.objects[0].fabric.fresnel, FresnelMode::Exact);
    let r = request(&["--size", "4x4"]).expect("request");
    assert_eq!(r.settings.objects[0].fabric.fresnel, FresnelMode::Schlick);
    let e = request(&["--size", "4x4", "--fresnel", "bogus"]).expect_err("bogus mode");
    let s = e.to_string();
    assert!(s.contains("--fresnel") && s.contains("bogus"), "{s}");
    // A scene with an exact-Fresnel fabric loads; --fresnel overrides it.
    let dir = std::env::temp_dir().join(format!("sgcloth-request-fresnel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let path = dir.join("exact.toml");
    std::fs::write(
        &path,
        "[[object]]\nshape = \"sphere\"\nfabric = { preset = \"satin-charmeuse\", fresnel = \"exact\" }\n",
    )
    .expect("write scene");
    let p = path.to_str().expect("utf8");
    let r = request(&["--scene", p, "--size", "4x4"]).expect("scene");
    assert_eq!(
        r.settings.objects[0]
            .fabric
            .as_single()
            .expect("one thread"),
        Scattering {
            fresnel: FresnelMode::Exact,
            ..Scattering::satin_charmeuse()
        }
    );
    let r = request(&["--scene", p, "--size", "4x4", "--fresnel", "schlick"]).expect("scene");
    assert_eq!(
        r.settings.objects[0].fabric.as_single(),
        Some(Scattering::satin_charmeuse())
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fabric_files_and_presets_from_the_command_line_and_the_scene() {
    let dir = std::env::temp_dir().join(format!("sgcloth-request-fabric-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    // A one-thread fabric file: --fabric PATH.toml, and the single-thread options over it.
    let file = dir.join("wool.toml");
    std::fs::write(
        &file,
        "eta = 1.5\n[[thread]]\nalbedo = [0.5, 0.4, 0.3]\nkd = 0.2\ngamma_s = 8\ngamma_v = 16\n",
    )
    .expect("write fabric");
    let f = file.to_str().expect("utf8");
    let wool = Scattering::from_degrees(1.5, [0.5, 0.4, 0.3], 0.2, 8.0, 16.0).expect("valid");
    let r = request(&["--size", "4x4", "--fabric", f]).expect("fabric file");
    assert_eq!(r.settings.objects[0].fabric.as_single(), Some(wool));
    let r = request(&["--size", "4x4", "--fabric", f, "--kd", "0.6"]).expect("override");
    assert_eq!(
        r.settings.objects[0].fabric.as_single(),
        Some(Scattering { kd: 0.6, ..wool })
    );
    // A scene naming the file relative to itself, and inline thread tables.
    let scene_path = dir.join("scene.toml");
    std::fs::write(
        &scene_path,
        "[[object]]\nshape = \"sphere\"\nfabric = \"wool.toml\"\n\
         [[object]]\nshape = \"drape\"\n[object.fabric]\neta = 1.5\n\
         [[object.fabric.thread]]\nalbedo = [0.5, 0.4, 0.3]\nkd = 0.2\ngamma_s = 8\ngamma_v = 16\n",
    )
    .expect("write scene");
    let s = sgcloth::scene::load(&scene_path).expect("scene");
    assert_eq!(s.objects[0].fabric, s.objects[1].fabric);
    assert_eq!(s.objects[0].fabric.as_single(), Some(wool));
    // A bad fabric file: its own file, line and key.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "eta = 1.5\n[[thread]]\nalbedo = [0.5, 0.4, 0.3]\nkd = 7\n",
    )
    .expect("write fabric");
    let e = request(&["--size", "4x4", "--fabric", bad.to_str().expect("utf8")])
        .expect_err("bad file")
        .to_string();
    assert!(
        e.contains("bad.toml:2: thread[0]: missing gamma_s, gamma_v"),
        "{e}"
    );
    let e = request(&["--size", "4x4", "--fabric", "/nonexistent/f.toml"])
        .expect_err("missing file")
        .to_string();
    assert!(e.contains("/nonexistent/f.toml"), "{e}");
    // Sadeghi's two-thread presets load; the single-thread options do not apply to them.
    let r = request(&["--size", "4x4", "--fabric", "sadeghi-velvet"]).expect("preset");
    assert_eq!(r.settings.objects[0].fabric.threads.len(), 2);
    assert_eq!(r.settings.objects[0].fabric.tangent_samples, 32);
    let r8 = request(&[
        "--size",
        "4x4",
        "--fabric",
        "sadeghi-velvet",
        "--tangent-samples",
        "8",
    ])
    .expect("knob");
    assert_eq!(r8.settings.objects[0].fabric.tangent_samples, 8);
    let e = request(&["--size", "4x4", "--tangent-samples", "0"])
        .expect_err("range")
        .to_string();
    assert!(e.contains("--tangent-samples 0"), "{e}");
    let e = request(&["--size", "4x4", "--fabric", "sadeghi-velvet", "--kd", "0.2"])
        .expect_err("two threads")
        .to_string();
    assert!(e.contains("--kd") && e.contains("2 threads"), "{e}");
    // The reference and Monte Carlo passes do not render the full model yet: a clear
    // refusal, not a wrong image.
    let e = r.settings.objects[0]
        .fabric
        .require_single()
        .expect_err("full model")
        .to_string();
    assert!(e.contains("tangent curves") && e.contains("masking"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An OBJ as users write it: groups with `usemtl` names from its `mtllib`, a polygon of five
/// corners, negative (relative) indices. A scene maps one material to a fabric: the mesh is
/// split into an object per fabric, the unmapped triangles in the object's fabric; a name
/// the mesh does not have is refused, listing the ones it has.
#[test]
fn mesh_materials_map_to_fabrics_by_name() {
    let dir = std::env::temp_dir().join(format!("sgcloth-request-mtl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(
        dir.join("cloth.mtl"),
        "newmtl Silk\nKd 1 1 1\nnewmtl Trim\nKd 1 0 0\n",
    )
    .expect("mtl");
    let obj = "mtllib cloth.mtl\n\
               o panel\nusemtl Silk\n\
               v -1 -1 0\nv 0 -1 0\nv 0 0 0\nv -1 0 0\n\
               vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
               f -4/-4 -3/-3 -2/-2 -1/-1\n\
               g hem\nusemtl Trim\n\
               v 0 -1 0\nv 1 -1 0\nv 1.2 -0.5 0\nv 1 0 0\nv 0 0 0\n\
               vt 0 0\nvt 1 0\nvt 1 0.5\nvt 1 1\nvt 0 1\n\
               f 5/5 6/6 7/7 8/8 9/9\n";
    std::fs::write(dir.join("cloth.obj"), obj).expect("obj");
    let loaded = sgcloth::mesh::load(dir.join("cloth.obj")).expect("obj");
    // A quad and a pentagon: 2 + 3 triangles, in two named runs.
    assert_eq!(loaded.mesh.triangle_count(), 5);
    let names: Vec<(Option<String>, usize, usize)> = loaded.parts.clone();
    assert_eq!(
        names,
        [(Some("Silk".into()), 0, 2), (Some("Trim".into()), 2, 3)]
    );
    let scene = |materials: &str| {
        let p = dir.join("scene.toml");
        std::fs::write(
            &p,
            format!(
                "[camera]\nsize = [8, 8]\n[[object]]\nmesh = \"cloth.obj\"\n\
                 fabric = \"linen-plain\"\nmaterials = {materials}\n"
            ),
        )
        .expect("scene");
        p.to_str().expect("utf8").to_string()
    };
    let r = request(&["--scene", &scene("{ Silk = \"satin-charmeuse\" }")]).expect("request");
    let o = &r.settings.objects;
    assert_eq!(o.len(), 2);
    assert_eq!(o[0].fabric.as_single(), Some(Scattering::satin_charmeuse()));
    assert_eq!(o[1].fabric.as_single(), Some(Scattering::linen_plain()));
    let triangles = |g: &GBufferInput| match g {
        GBufferInput::Mesh(m, _) => m.triangle_count(),
        _ => 0,
    };
    assert_eq!((triangles(&o[0].gbuffer), triangles(&o[1].gbuffer)), (2, 3));
    assert!(
        r.object_names[0].contains("material 'Silk'"),
        "{:?}",
        r.object_names
    );
    let e = request(&["--scene", &scene("{ Velvet = \"satin-charmeuse\" }")])
        .map(|_| ())
        .expect_err("unknown material");
    let e = e.to_string();
    assert!(e.contains("'Velvet'") && e.contains("Silk, Trim"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
