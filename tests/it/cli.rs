//! The command line: bad input gives a clear error naming the file or value, a non-zero
//! exit, and no output file; good input renders and fits.

use crate::common;
use common::write_map;

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sgcloth"));
    c.env("SGCLOTH_VALIDATION", "1");
    // A cache of this test process only (the lobe cache must not leak between runs).
    c.env(
        "SGCLOTH_CACHE_DIR",
        std::env::temp_dir().join(format!("sgcloth-cli-cache-{}", std::process::id())),
    );
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sgcloth-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Runs `c`, which must succeed (else its stderr is shown); returns its stdout.
fn succeeds(c: &mut Command) -> String {
    let out = c.output().expect("run sgcloth");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs and expects failure whose stderr contains every `needle`; no file may appear in `dir`.
fn fails(args: &[&str], needles: &[&str], dir: &Path) {
    let out = bin().args(args).output().expect("run sgcloth");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "{args:?} should fail; stderr: {stderr}"
    );
    for n in needles {
        assert!(
            stderr.contains(n),
            "{args:?}: stderr should name {n:?}:\n{stderr}"
        );
    }
    let left: Vec<_> = std::fs::read_dir(dir)
        .expect("read dir")
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| !n.to_string_lossy().starts_with("input"))
        .collect();
    assert!(left.is_empty(), "{args:?} left files behind: {left:?}");
}

#[test]
fn bad_inputs_fail_cleanly() {
    let dir = temp_dir("bad");
    let out = dir.join("out.exr");
    let out_s = out.to_str().expect("utf8");
    let good = dir.join("input-good.exr");
    write_map(&good, 16, 8, |_, _| [1.0, 1.0, 1.0]);
    let good_s = good.to_str().expect("utf8");

    // Missing file.
    let missing = dir.join("input-missing.exr");
    fails(
        &[
            "render",
            "--env",
            missing.to_str().expect("utf8"),
            "--out",
            out_s,
        ],
        &["input-missing.exr"],
        &dir,
    );
    // The OS error is named once (the error's message holds it; it is not a source too).
    for input in [missing.as_path(), dir.as_path()] {
        let input = input.to_str().expect("utf8");
        let run = bin()
            .args(["render", "--env", input, "--out", out_s])
            .output()
            .expect("run sgcloth");
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{input}: {stderr}");
        assert_eq!(stderr.matches("os error").count(), 1, "{input}: {stderr}");
    }
    // A scene whose intensity would overflow the fit: refused naming the limit, and the
    // reference, which has no fit, overflows: an error naming its passes; no file either way.
    let bright = dir.join("input-bright.toml");
    let studio = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/envmaps/studio.exr");
    std::fs::write(
        &bright,
        format!(
            "[environment]\npath = {studio:?}\nintensity = 1e38\n[[object]]\nshape = \"sphere\"\n"
        ),
    )
    .expect("write scene");
    fails(
        &[
            "render",
            "--scene",
            bright.to_str().expect("utf8"),
            "--size",
            "8x8",
            "--no-cache",
            "--out",
            out_s,
        ],
        &["environment radiance", "studio.exr", "up to 1e15"],
        &dir,
    );
    fails(
        &[
            "render",
            "--scene",
            bright.to_str().expect("utf8"),
            "--size",
            "8x8",
            "--method",
            "reference",
            "--reference-width",
            "64",
            "--out",
            out_s,
        ],
        &[
            "reference and background passes",
            "not finite",
            "nothing is written",
        ],
        &dir,
    );
    // Truncated EXR.
    let bytes = std::fs::read(&good).expect("read");
    let truncated = dir.join("input-truncated.exr");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).expect("write");
    fails(
        &[
            "render",
            "--env",
            truncated.to_str().expect("utf8"),
            "--out",
            out_s,
        ],
        &["input-truncated.exr"],
        &dir,
    );
    // A 3x2 map.
    let odd = dir.join("input-3x2.exr");
    write_map(&odd, 3, 2, |_, _| [1.0; 3]);
    fails(
        &[
            "render",
            "--env",
            odd.to_str().expect("utf8"),
            "--out",
            out_s,
        ],
        &["input-3x2.exr", "3x2"],
        &dir,
    );
    // NaN and Inf texels.
    for (name, v) in [("nan", f32::NAN), ("inf", f32::INFINITY)] {
        let p = dir.join(format!("input-{name}.exr"));
        write_map(&p, 16, 8, |x, y| {
            if x == 5 && y == 3 {
                [v, 1.0, 1.0]
            } else {
                [1.0; 3]
            }
        });
        fails(
            &["render", "--env", p.to_str().expect("utf8"), "--out", out_s],
            &[&format!("input-{name}.exr"), "column 5, row 3"],
            &dir,
        );
    }
    // Invalid fabric values.
    for (flag, value, name) in [
        ("--eta", "1.0", "eta"),
        ("--eta", "0.5", "eta"),
        ("--gamma-s", "0", "gamma-s"),
        ("--gamma-v", "-3", "gamma-v"),
        ("--kd", "1.5", "kd"),
        ("--albedo", "0.5,1.2,0.5", "albedo"),
        ("--albedo", "0.5,0.5", "albedo"),
        ("--fabric", "velvet", "velvet"),
        ("--fresnel", "bogus", "--fresnel \"bogus\""),
    ] {
        fails(
            &[
                "render", "--env", good_s, "--size", "8x8", flag, value, "--out", out_s,
            ],
            &[name],
            &dir,
        );
    }
    // Lobe counts 0 and 65.
    for n in ["0", "65"] {
        fails(
            &[
                "render", "--env", good_s, "--size", "8x8", "--lobes", n, "--out", out_s,
            ],
            &["lobes", n],
            &dir,
        );
        let json = dir.join("lobes.json");
        fails(
            &[
                "fit",
                "--env",
                good_s,
                "--lobes",
                n,
                "--out",
                json.to_str().expect("utf8"),
            ],
            &["lobes", n],
            &dir,
        );
    }
    // A corrupt lobe file.
    let bad_lobes = dir.join("input-lobes.json");
    std::fs::write(&bad_lobes, "{\"lobes\": [}").expect("write");
    fails(
        &[
            "render",
            "--env",
            good_s,
            "--size",
            "8x8",
            "--lobes-file",
            bad_lobes.to_str().expect("utf8"),
            "--out",
            out_s,
        ],
        &["input-lobes.json"],
        &dir,
    );
    // A bad size and a missing output directory.
    fails(
        &["render", "--env", good_s, "--size", "0x8", "--out", out_s],
        &["size"],
        &dir,
    );
    // A negative size reaches the size's parser (not "unexpected argument"), and the fit's
    // check size names its option.
    fails(
        &[
            "render", "--env", good_s, "--size", "-16x16", "--out", out_s,
        ],
        &["size", "-16x16", "positive integers"],
        &dir,
    );
    let lobes_out = dir.join("lobes.json");
    fails(
        &[
            "fit",
            "--env",
            good_s,
            "--lobes",
            "2",
            "--check-size",
            "100000",
            "--out",
            lobes_out.to_str().expect("utf8"),
        ],
        &["--check-size", "100000", "0..=8192"],
        &dir,
    );
    fails(
        &[
            "render",
            "--env",
            good_s,
            "--size",
            "8x8",
            "--out",
            "/nonexistent-dir/x.exr",
        ],
        &["nonexistent-dir"],
        &dir,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn render_and_fit_write_their_outputs() {
    let dir = temp_dir("good");
    let env = dir.join("input-sky.exr");
    write_map(&env, 64, 32, |x, y| {
        let sky = 0.5 + y as f32 / 32.0;
        if (x, y) == (20, 8) {
            [5e3, 5e3, 4e3]
        } else {
            [sky, sky, 1.2 * sky]
        }
    });
    let env_s = env.to_str().expect("utf8");
    let json = dir.join("lobes.json");
    let stdout = succeeds(bin().args([
        "fit",
        "--env",
        env_s,
        "--lobes",
        "4",
        "--out",
        json.to_str().expect("utf8"),
    ]));
    assert!(stdout.contains("relative error"), "{stdout}");
    for preset in sgcloth::fabric::PAPER_PRESETS {
        assert!(
            stdout.contains(&format!("{preset}: SG render vs reference"))
                && stdout.contains("relative RMSE"),
            "fit checks the rendered sphere in {preset}: {stdout}"
        );
    }
    let lobes = sgcloth::sg::load_lobes(&json).expect("lobes written");
    assert_eq!(lobes.len(), 4);

    let exr = dir.join("render.exr");
    let stdout = succeeds(bin().args([
        "render",
        "--env",
        env_s,
        "--shape",
        "drape",
        "--size",
        "24x16",
        "--fabric",
        "satin-charmeuse",
        "--lobes-file",
        json.to_str().expect("utf8"),
        "--out",
        exr.to_str().expect("utf8"),
    ]));
    assert!(
        stdout.contains("gpu shade"),
        "render prints pass times: {stdout}"
    );
    assert!(exr.exists() && dir.join("render.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn monte_carlo_sampling_flag_parses_and_a_bad_value_fails() {
    let dir = temp_dir("sampling");
    let env = dir.join("input-sky.exr");
    write_map(&env, 16, 8, |_, y| [0.5 + y as f32 / 8.0; 3]);
    let env_s = env.to_str().expect("utf8");
    let out_s = dir.join("out.exr");
    let out_s = out_s.to_str().expect("utf8");
    let base = [
        "render",
        "--env",
        env_s,
        "--size",
        "8x8",
        "--method",
        "monte-carlo",
        "--samples",
        "4",
        "--out",
        out_s,
        "--sampling",
    ];
    // Clap refuses the value before any GPU work, naming the option and the value.
    fails(
        &[&base[..], &["light"]].concat(),
        &["--sampling", "light"],
        &dir,
    );
    let out = bin().args(base).arg("bsdf").output().expect("run sgcloth");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("gpu monte carlo"), "{stdout}");
    assert!(dir.join("out.exr").exists() && dir.join("out.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_explains_every_option() {
    for sub in [&["--help"][..], &["render", "--help"], &["fit", "--help"]] {
        let out = bin().args(sub).output().expect("run");
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage"), "{text}");
    }
    let out = bin().args(["render", "--help"]).output().expect("run");
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--env",
        "--gbuffer",
        "--shape",
        "--size",
        "--fabric",
        "--eta",
        "--albedo",
        "--kd",
        "--gamma-s",
        "--gamma-v",
        "--lobes",
        "--lobes-file",
        "--intervals",
        "--method",
        "--samples",
        "--sampling",
        "--out",
        "--device",
    ] {
        assert!(text.contains(opt), "render --help lacks {opt}");
    }
}

#[test]
fn gbuffer_exr_renders_with_coverage() {
    use sgcloth::gbuffer::{GBuffer, GBufferTexel};
    let dir = temp_dir("gbuffer");
    let env = dir.join("input-env.exr");
    write_map(&env, 32, 16, |_, y| [1.0 + y as f32 * 0.1; 3]);
    // 4x2: covered texels, one background, one with a NaN tangent, one zero tangent.
    let covered = GBufferTexel {
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.2, 0.0],
        view: [0.0, 0.3, 1.0],
        coverage: 1.0,
        depth: None,
        albedo: None,
    };
    let mut texels = vec![covered; 8];
    texels[1].coverage = 0.0;
    texels[2].tangent = [f32::NAN, 0.0, 0.0];
    texels[3].tangent = [0.0; 3];
    texels[5].normal = texels[5].tangent; // tangent parallel to the normal
    let gb = GBuffer {
        width: 4,
        height: 2,
        texels,
        invalid: 0,
    };
    let gpath = dir.join("input-gbuffer.exr");
    gb.save(&gpath).expect("save G-buffer");
    let exr = dir.join("shaded.exr");
    succeeds(bin().args([
        "render",
        "--env",
        env.to_str().expect("utf8"),
        "--gbuffer",
        gpath.to_str().expect("utf8"),
        "--lobes",
        "2",
        "--out",
        exr.to_str().expect("utf8"),
    ]));
    let (w, h, px) = sgcloth::output::read_exr_rgba(&exr).expect("output");
    assert_eq!((w, h), (4, 2));
    for (i, p) in px.iter().enumerate() {
        assert!(
            p.iter().all(|v| v.is_finite() && *v >= 0.0),
            "pixel {i}: {p:?}"
        );
        let background = matches!(i, 1..=3);
        if background {
            assert_eq!(*p, [0.0; 4], "pixel {i} is background: {p:?}");
        } else {
            assert_eq!(p[3], 1.0, "pixel {i} coverage");
            assert!(p[0] + p[1] + p[2] > 0.0, "pixel {i} lit: {p:?}");
        }
    }
    // Same tangent and view: the normal does not change the result (no shadowing).
    let d: f32 = (0..3).map(|c| (px[0][c] - px[5][c]).abs()).sum();
    assert!(
        d < 1e-4 * (px[0][0] + px[0][1] + px[0][2]),
        "{:?} vs {:?}",
        px[0],
        px[5]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_frame_reports_pass_statistics() {
    // A small map: the output's shape is checked, not the bundled map's fit.
    let dir = temp_dir("bench-frame");
    let map = dir.join("sky.exr");
    common::write_small_sky(&map, 64);
    let stdout = succeeds(
        bin()
            .args([
                "bench", "frame", "--size", "16x16", "--frames", "3", "--warmup", "1", "--env",
            ])
            .arg(&map),
    );
    for needle in [
        "device:",
        "gpu shade",
        "gpu sg fit",
        "gpu frame (sum)",
        "host wall",
        "ratio",
    ] {
        assert!(
            stdout.contains(needle),
            "bench frame output lacks {needle:?}:\n{stdout}"
        );
    }
    // A user's scene, as a turntable (the shade pass alone a frame) and an orbit (the
    // G-buffer and the shade pass).
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        "[camera]\nsize = [12, 10]\n[[object]]\nshape = \"drape\"\nfabric = \"satin-charmeuse\"\n",
    )
    .expect("scene");
    for (mode, passes) in [
        ("turntable", &["shade"][..]),
        ("orbit", &["gbuffer", "shade"][..]),
    ] {
        let stdout = succeeds(
            bin()
                .args([
                    "bench", "frame", "--frames", "2", "--warmup", "0", "--lobes", "3",
                ])
                .args(["--mode", mode, "--env"])
                .arg(&map)
                .arg("--scene")
                .arg(&scene),
        );
        assert!(
            stdout.contains("12x10") && stdout.contains(&format!("mode {mode}")),
            "{stdout}"
        );
        let timed: Vec<&str> = stdout
            .lines()
            .filter(|l| {
                l.starts_with("gpu ") && !l.starts_with("gpu frame") && !l.starts_with("gpu/")
            })
            .filter_map(|l| l.split_whitespace().nth(1))
            .collect();
        assert_eq!(timed, passes, "{mode}: {stdout}");
        assert!(stdout.contains("x 3 lobes"), "{stdout}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lobe_cache_hits_and_misses() {
    let dir = temp_dir("cache");
    let cache = dir.join("cache");
    let env = dir.join("input-sky.exr");
    write_map(&env, 32, 16, |x, y| {
        [0.5 + y as f32 * 0.05, 0.4 + x as f32 * 0.01, 1.0]
    });
    let run_with = |map: &Path, extra: &[&str]| {
        let out = bin()
            .env("SGCLOTH_CACHE_DIR", &cache)
            .args([
                "render",
                "--env",
                map.to_str().expect("utf8"),
                "--size",
                "8x8",
                "--lobes",
                "3",
            ])
            .args(extra)
            .args(["--out", dir.join("r.exr").to_str().expect("utf8")])
            .output()
            .expect("run");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let run = |map: &Path| run_with(map, &[]);
    let first = run(&env);
    assert!(
        first.contains("gpu sg fit") && !first.contains("cached"),
        "miss: {first}"
    );
    let second = run(&env);
    assert!(
        second.contains("fit: cached") && !second.contains("gpu sg fit"),
        "hit: {second}"
    );
    // One texel changed: a different key, so the map is fitted again.
    write_map(&env, 32, 16, |x, y| {
        if (x, y) == (3, 3) {
            [9.0; 3]
        } else {
            [0.5 + y as f32 * 0.05, 0.4 + x as f32 * 0.01, 1.0]
        }
    });
    let third = run(&env);
    assert!(
        third.contains("gpu sg fit") && !third.contains("cached"),
        "changed map: {third}"
    );
    // With sources (the texel of 9 is one at a ratio of 5): fitted before the frame, then
    // cached with the source's lobe.
    let sources = ["--sources", "5"];
    let fourth = run_with(&env, &sources);
    assert!(
        fourth.contains("fit: 4 lobes") && !fourth.contains("cached"),
        "sources, miss: {fourth}"
    );
    let fifth = run_with(&env, &sources);
    assert!(
        fifth.contains("fit: cached (4 lobes"),
        "sources, hit: {fifth}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn animated_frames_rerun_only_the_shade_pass() {
    let dir = temp_dir("frames");
    let env = dir.join("input-sky.exr");
    write_map(&env, 32, 16, |_, y| [0.5 + y as f32 * 0.05; 3]);
    let stdout = succeeds(
        bin()
            .args([
                "render",
                "--env",
                env.to_str().expect("utf8"),
                "--size",
                "8x8",
                "--lobes",
                "2",
            ])
            .args(["--frames", "3", "--animate", "kd:0:1", "--out"])
            .arg(dir.join("anim.exr")),
    );
    let frames: Vec<&str> = stdout.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(frames.len(), 3, "{stdout}");
    assert!(frames[0].contains("azimuthal table"), "{}", frames[0]);
    for f in &frames[1..] {
        assert!(
            f.contains("shade") && !f.contains("table") && !f.contains("fit"),
            "{f}"
        );
    }
    for k in 0..3 {
        assert!(dir.join(format!("anim_{k:04}.exr")).exists());
    }
    // One exposure, printed once, for every frame's PNG: each PNG is its EXR tone mapped at
    // it (the frames differ in brightness: kd goes from 0 to 1).
    let exposures: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("exposure "))
        .collect();
    assert_eq!(exposures.len(), 1, "{stdout}");
    let exposure: f32 = exposures[0]
        .split_whitespace()
        .nth(1)
        .and_then(|e| e.parse().ok())
        .expect("exposure value");
    for k in 0..3 {
        let exr = dir.join(format!("anim_{k:04}.exr"));
        let (w, h, rgba) = sgcloth::output::read_exr_rgba(&exr).expect("exr");
        let png = image::open(exr.with_extension("png"))
            .expect("png")
            .to_rgba8();
        assert_eq!((png.width(), png.height()), (w, h));
        for (p, q) in rgba.iter().zip(png.pixels()) {
            assert_eq!(
                sgcloth::output::tonemap_pixel(*p, exposure),
                q.0,
                "frame {k}: PNG not at the sequence's exposure {exposure}"
            );
        }
        let own = sgcloth::output::auto_exposure(&rgba);
        if k > 0 {
            assert_ne!(own, exposure, "frame {k} would pick its own exposure");
        }
    }
    let bad = bin()
        .args([
            "render",
            "--env",
            env.to_str().expect("utf8"),
            "--frames",
            "2",
            "--animate",
            "kd:0:2",
        ])
        .arg("--out")
        .arg(dir.join("bad.exr"))
        .output()
        .expect("run");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("kd"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_effects_lists_every_combination() {
    // A small map: the output's shape is checked, not the bundled map's fit.
    let dir = temp_dir("bench-effects");
    let map = dir.join("sky.exr");
    common::write_small_sky(&map, 64);
    let stdout = succeeds(
        bin()
            .args([
                "bench",
                "effects",
                "--size",
                "8x8",
                "--frames",
                "1",
                "--full-model-size",
                "8x8",
                "--tangent-samples",
                "2",
                "--env",
            ])
            .arg(&map),
    );
    for needle in [
        "surface,volume,kd,fresnel",
        "kd,fresnel",
        "lobe cache hit",
        "table reused",
        "fabric edit",
        "the paper's satin (comparison)",
        "(powers: the highest power",
        "no masking, no reweighting",
        "warp only",
    ] {
        assert!(
            stdout.contains(needle),
            "bench effects lacks {needle:?}:\n{stdout}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scenes_and_meshes_render_and_broken_scenes_name_file_key_and_line() {
    let dir = temp_dir("scene");
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let exr = dir.join("scene.exr");
    succeeds(
        bin()
            .arg("render")
            .arg("--scene")
            .arg(root.join("assets/scenes/example.toml"))
            .args(["--size", "12x12", "--lobes", "2", "--out"])
            .arg(&exr),
    );
    let (w, h, _) = sgcloth::output::read_exr_rgba(&exr).expect("output");
    assert_eq!((w, h), (12, 12), "--size overrides the scene's camera size");
    let mesh_out = dir.join("mesh.exr");
    let out = bin()
        .arg("render")
        .arg("--mesh")
        .arg(root.join("assets/meshes/drape.obj"))
        .args(["--size", "12x12", "--lobes", "2", "--out"])
        .arg(&mesh_out)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("gpu raster"));
    let dir = dir.join("broken");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let broken = dir.join("input-broken.toml");
    std::fs::write(&broken, "[camera]\nfov = 40.0\n\n[[object]]\nshape = \"sphere\"\nfabric = { preset = \"linen-plain\", eta = 0.9 }\n").expect("write");
    fails(
        &[
            "render",
            "--scene",
            broken.to_str().expect("utf8"),
            "--out",
            dir.join("x.exr").to_str().expect("utf8"),
        ],
        &["input-broken.toml:6", "eta"],
        &dir,
    );
    let _ = std::fs::remove_dir_all(dir.parent().expect("parent"));
}

#[test]
fn scenes_of_several_objects_render_and_refuse_what_does_not_apply() {
    use sgcloth::gbuffer::{GBuffer, GBufferTexel};
    let dir = temp_dir("two-objects");
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("assets/scenes/two-objects.toml");
    let scene_s = scene.to_str().expect("utf8");
    // The bundled example: two shapes, two fabrics, two effect sets.
    let exr = dir.join("two.exr");
    let stdout = succeeds(
        bin()
            .args(["render", "--scene", scene_s])
            .args(["--size", "16x12", "--lobes", "2", "--out"])
            .arg(&exr),
    );
    for pass in ["gpu composite", "gpu shade[0]", "gpu shade[1]"] {
        assert!(stdout.contains(pass), "lacks {pass:?}:\n{stdout}");
    }
    let (w, h, px) = sgcloth::output::read_exr_rgba(&exr).expect("output");
    assert_eq!((w, h), (16, 12));
    assert!(px.iter().all(|p| p.iter().all(|v| v.is_finite())));
    assert!(px.iter().filter(|p| p[3] > 0.0).count() > 50);
    // Frames with an animated parameter: every object's fabric is animated; after the
    // first frame only the shade dispatches run.
    let frames = dir.join("anim.exr");
    let stdout = succeeds(
        bin()
            .args(["render", "--scene", scene_s])
            .args(["--size", "8x6", "--lobes", "2", "--frames", "2"])
            .args(["--animate", "kd:0.2:0.7", "--out"])
            .arg(&frames),
    );
    assert!(
        stdout.contains("frame 1: shade[0]") && !stdout.contains("frame 1: azimuthal"),
        "{stdout}"
    );
    assert!(dir.join("anim_0001.exr").exists());

    // A G-buffer object must have the image's size.
    let texel = GBufferTexel {
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.2, 0.0],
        view: [0.0, 0.3, 1.0],
        coverage: 1.0,
        depth: None,
        albedo: None,
    };
    let gb = GBuffer {
        width: 4,
        height: 2,
        texels: vec![texel; 8],
        invalid: 0,
    };
    let bad = dir.join("bad");
    std::fs::create_dir_all(&bad).expect("mkdir");
    gb.save(&bad.join("input-patch.exr")).expect("save");
    let with_size = |size: &str| {
        format!(
            "[camera]\nsize = {size}\n[[object]]\nshape = \"sphere\"\n\
             [[object]]\ngbuffer = \"input-patch.exr\"\nfabric = \"satin-charmeuse\"\n"
        )
    };
    let sized = bad.join("input-sized.toml");
    std::fs::write(&sized, with_size("[4, 2]")).expect("write");
    let ok = dir.join("patch.exr");
    succeeds(
        bin()
            .args(["render", "--scene", sized.to_str().expect("utf8")])
            .args(["--lobes", "2", "--out"])
            .arg(&ok),
    );
    let (w, h, px) = sgcloth::output::read_exr_rgba(&ok).expect("output");
    assert_eq!((w, h), (4, 2));
    // The sphere is nearer wherever it covers; elsewhere the patch (no depth) shows.
    assert!(px.iter().all(|p| p[3] == 1.0), "{px:?}");
    let mismatched = bad.join("input-mismatched.toml");
    std::fs::write(&mismatched, with_size("[16, 12]")).expect("write");
    let x = bad.join("x.exr");
    let x_s = x.to_str().expect("utf8");
    fails(
        &[
            "render",
            "--scene",
            mismatched.to_str().expect("utf8"),
            "--out",
            x_s,
        ],
        &["input-patch.exr", "4x2", "16x12"],
        &bad,
    );
    // Geometry options replace the object of one-object scenes only; the reference
    // methods render one object.
    fails(
        &[
            "render", "--scene", scene_s, "--shape", "sphere", "--out", x_s,
        ],
        &["two-objects.toml", "2 objects", "--shape"],
        &bad,
    );
    fails(
        &[
            "render",
            "--scene",
            scene_s,
            "--method",
            "reference",
            "--out",
            x_s,
        ],
        &["two-objects.toml", "2 objects", "reference"],
        &bad,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sgcloth compare` on hand-made images: 0 within the limits, 1 over one (named, with by how
/// much), 2 on bad input (sizes named, missing file named, no output left behind); the diff
/// PNGs only when asked; PNG inputs; JSON.
#[test]
fn compare_judges_images_with_exit_codes_0_1_2() {
    use sgcloth::output::{write_exr_rgba, write_png_tonemapped};
    let dir = temp_dir("compare");
    let path = |name: &str| dir.join(name);
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    let gradient: Vec<[f32; 4]> = (0..16 * 8)
        .map(|i| {
            let v = 0.1 + (i % 16) as f32 / 15.0;
            [v, 0.5 * v, 0.25, if i % 16 == 0 { 0.0 } else { 1.0 }]
        })
        .collect();
    // 1% brighter everywhere: rel-rmse and p99 are 0.01.
    let brighter: Vec<[f32; 4]> = gradient
        .iter()
        .map(|p| [1.01 * p[0], 1.01 * p[1], 1.01 * p[2], p[3]])
        .collect();
    write_exr_rgba(&path("a.exr"), 16, 8, &gradient).expect("a");
    write_exr_rgba(&path("b.exr"), 16, 8, &brighter).expect("b");
    write_exr_rgba(&path("small.exr"), 8, 8, &gradient[..64]).expect("small");
    let run = |args: &[String]| {
        let o = bin().arg("compare").args(args).output().expect("run");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (a, b) = (s(&path("a.exr")), s(&path("b.exr")));

    // Identical: every metric 0, exit 0.
    let (code, out, err) = run(&[a.clone(), a.clone()]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    for m in ["rel-rmse", "mean-rel", "p99", "max-rel", "max-abs", "flip"] {
        assert!(out.contains(m), "{m} missing:\n{out}");
    }
    assert!(out.contains("coverage mismatches: 0"), "{out}");
    // Without a limit the exit status judges nothing, and stderr says so.
    assert!(err.contains("no --max given"), "{err}");
    // Within the limit.
    let within = [b.clone(), a.clone(), "--metric".into(), "rel-rmse".into()];
    let (code, out, err) = run(&[&within[..], &["--max".into(), "0.02".into()]].concat());
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(!err.contains("no --max given"), "{err}");
    // Over it: exit 1, the metric named with its value and the ratio.
    let (code, out, err) = run(&[&within[..], &["--max".into(), "0.005".into()]].concat());
    assert_eq!(code, Some(1), "{out}\n{err}");
    assert!(err.contains("rel-rmse") && err.contains("2.00x"), "{err}");
    assert!(out.contains("FAIL"), "{out}");
    // JSON: parses, carries the verdict and the failure.
    let (code, out, _) = run(&[
        &within[..],
        &["--max".into(), "0.005".into(), "--json".into()],
    ]
    .concat());
    assert_eq!(code, Some(1));
    let json: serde_json::Value = serde_json::from_str(&out).expect("compare --json parses");
    assert_eq!(json["pass"], false);
    assert_eq!(json["failures"][0]["what"], "rel-rmse");
    assert!((json["metrics"]["rel-rmse"].as_f64().expect("value") - 0.01).abs() < 1e-4);

    // Bad input: exit 2 with a clear message, nothing written.
    let (code, _, err) = run(&[a.clone(), s(&path("small.exr"))]);
    assert_eq!(code, Some(2));
    assert!(err.contains("16x8") && err.contains("8x8"), "{err}");
    let missing = s(&path("missing.exr"));
    let (code, _, err) = run(&[a.clone(), missing.clone()]);
    assert_eq!(code, Some(2));
    assert!(err.contains(&missing), "{err}");
    let (code, _, err) = run(&[a.clone(), b.clone(), "--metric".into(), "psnr".into()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("psnr"), "{err}");
    let (code, _, err) = run(&[a.clone(), b.clone(), "--max".into(), "0.1".into()]);
    assert_eq!(code, Some(2), "a --max without its --metric");
    assert!(err.contains("--max"), "{err}");
    let (code, _, _) = run(&[
        a.clone(),
        b.clone(),
        "--diff".into(),
        s(&path("no-such-dir/d.png")),
    ]);
    assert_eq!(code, Some(2));
    assert!(!path("no-such-dir").exists());

    let (code, _, err) = run(&[
        a.clone(),
        b.clone(),
        "--metric".into(),
        "p99".into(),
        "--metric".into(),
        "p99".into(),
    ]);
    assert_eq!(code, Some(2), "a metric given twice");
    assert!(err.contains("p99"), "{err}");
    let (code, _, err) = run(&[
        a.clone(),
        b.clone(),
        "--diff".into(),
        a.replace(".exr", ".png"),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = run(&[
        s(&path("a.png")),
        s(&path("a.png")),
        "--diff".into(),
        s(&path("a.png")),
    ]);
    assert_eq!(code, Some(2), "--diff onto an input");
    assert!(err.contains("overwrite"), "{err}");
    for name in ["a.png", "a-actual.png", "a-expected.png"] {
        let _ = std::fs::remove_file(path(name));
    }
    // An EXR without R, G, B.
    {
        use exr::prelude::*;
        let list: SmallVec<[AnyChannel<FlatSamples>; 4]> =
            std::iter::once(AnyChannel::new("Y", FlatSamples::F32(vec![0.5; 16 * 8]))).collect();
        let layer = Layer::new(
            (16, 8),
            LayerAttributes::default(),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(list),
        );
        Image::from_layer(layer)
            .write()
            .to_file(path("luminance.exr"))
            .expect("write a Y-only EXR");
    }
    let (code, _, err) = run(&[a.clone(), s(&path("luminance.exr"))]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("luminance.exr") && err.contains("R, G, B"),
        "{err}"
    );
    // A NaN pixel and a coverage mismatch fail (exit 1) without any --max.
    let mut nan = gradient.clone();
    nan[20][1] = f32::NAN;
    write_exr_rgba(&path("nan.exr"), 16, 8, &nan).expect("nan");
    let (code, _, err) = run(&[s(&path("nan.exr")), a.clone()]);
    assert_eq!(code, Some(1));
    assert!(err.contains("NaN or infinite"), "{err}");
    let mut holes = gradient.clone();
    holes[5][3] = 0.0;
    write_exr_rgba(&path("holes.exr"), 16, 8, &holes).expect("holes");
    let (code, out, err) = run(&[s(&path("holes.exr")), a.clone()]);
    assert_eq!(code, Some(1), "{out}\n{err}");
    assert!(err.contains("covered in one image"), "{err}");
    assert!(out.contains("coverage mismatches: 1"), "{out}");

    // No PNG unless asked; with --diff, the heat map and both images.
    let pngs = |d: &Path| {
        std::fs::read_dir(d)
            .expect("dir")
            .filter_map(|e| e.ok())
            .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
            .count()
    };
    assert_eq!(pngs(&dir), 0, "compare wrote a PNG it was not asked for");
    let (code, out, err) = run(&[b.clone(), a.clone(), "--diff".into(), s(&path("d.png"))]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    for name in ["d.png", "d-actual.png", "d-expected.png"] {
        let img = image::open(path(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(img.width() >= 16 && img.height() >= 8, "{name}");
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");

    // PNG inputs, in display space; a PNG against an EXR is refused.
    write_png_tonemapped(&path("a.png"), 16, 8, &gradient, 1.0).expect("a.png");
    write_png_tonemapped(&path("b.png"), 16, 8, &brighter, 1.0).expect("b.png");
    let (code, out, err) = run(&[s(&path("b.png")), s(&path("a.png"))]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("Display"), "{out}");
    let (code, _, err) = run(&[s(&path("a.png")), a.clone()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("PNG") && err.contains("EXR"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_fit_times_each_lobe_count() {
    let dir = temp_dir("bench-fit");
    let env = dir.join("input-sky.exr");
    write_map(&env, 64, 32, |x, y| {
        if (x, y) == (20, 8) {
            [5e3; 3]
        } else {
            [0.5 + y as f32 / 32.0; 3]
        }
    });
    let env_s = env.to_str().expect("utf8");
    let stdout = succeeds(bin().args([
        "bench", "fit", "--env", env_s, "--lobes", "1,4", "--frames", "2",
    ]));
    for j in ["J =  1: sg fit min", "J =  4: sg fit min"] {
        assert!(stdout.contains(j), "{j}: {stdout}");
    }
    let bad = bin()
        .args(["bench", "fit", "--env", env_s, "--frames", "0"])
        .output()
        .expect("run");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("timed run"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The reference method renders the full Sadeghi model (velvet: two threads, tangent curves,
/// masking, reweighting); the SG method refuses it, naming what it uses.
#[test]
fn every_method_renders_the_full_model() {
    let dir = temp_dir("full-model");
    let env = dir.join("input-sky.exr");
    write_map(&env, 64, 32, |x, y| {
        if (x, y) == (12, 8) {
            [500.0, 400.0, 300.0]
        } else {
            [0.5 + y as f32 / 32.0; 3]
        }
    });
    let env_s = env.to_str().expect("utf8");
    let out = dir.join("out.exr");
    let out_s = out.to_str().expect("utf8");
    let args = |method: &'static str| {
        [
            "render",
            "--env",
            env_s,
            "--size",
            "8x8",
            "--fabric",
            "sadeghi-velvet",
            "--method",
            method,
            "--out",
            out_s,
        ]
    };
    for method in ["sg", "reference", "monte-carlo"] {
        let _ = std::fs::remove_file(&out);
        // --sources 20 makes the bright texel a source: a spot light for the SG method.
        let run = bin()
            .args(args(method))
            .args(["--sources", "20"])
            .output()
            .expect("run sgcloth");
        if method == "sg" {
            let stdout = String::from_utf8_lossy(&run.stdout);
            assert!(
                stdout.contains("and 1 source(s) as spot lights"),
                "{stdout}"
            );
        }
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(out.exists() && dir.join("out.png").exists());
        let image = exr::prelude::read_first_rgba_layer_from_file(
            &out,
            |size, _| vec![[0f32; 4]; size.width() * size.height()],
            |px: &mut Vec<[f32; 4]>, pos, (r, g, b, a): (f32, f32, f32, f32)| {
                px[pos.y() * 8 + pos.x()] = [r, g, b, a];
            },
        )
        .expect("read the render");
        let pixels = &image.layer_data.channel_data.pixels;
        assert!(pixels.iter().flatten().all(|x| x.is_finite() && *x >= 0.0));
        assert!(
            pixels.iter().any(|p| p[3] == 1.0 && p[0] > 0.0),
            "{method}: no lit covered pixel: {pixels:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The lines of `stdout` that report a frame.
fn frame_lines(stdout: &str) -> Vec<&str> {
    stdout.lines().filter(|l| l.starts_with("frame ")).collect()
}

/// A turntable of the bundled map: one fit (or cache read) for the sequence, the same fit
/// error in every frame, only the shade pass after the first; `--frame-range 4..7` writes
/// exactly those frames, bit for bit as the whole run (EXRs and PNGs: one exposure, frame
/// 0's); a camera orbit generates the G-buffer again and nothing else; bad sequences fail
/// without output.
#[test]
fn turntables_fit_once_and_frame_ranges_render_as_the_whole_sequence() {
    let dir = temp_dir("turntable");
    let run = |extra: &[&str], out: &str| {
        let stdout = succeeds(
            bin()
                .args(["render", "--size", "64x64", "--fabric", "satin-charmeuse"])
                .args(["--frames", "12", "--animate", "rotation:0:330"])
                .args(extra)
                .arg("--out")
                .arg(dir.join(out)),
        );
        stdout
    };
    let whole = run(&[], "all.exr");
    let fits: Vec<&str> = whole.lines().filter(|l| l.starts_with("fit:")).collect();
    assert_eq!(fits.len(), 1, "one fit for the sequence:\n{whole}");
    let frames = frame_lines(&whole);
    assert_eq!(frames.len(), 12, "{whole}");
    let error = |line: &str| {
        line.split("fit error ")
            .nth(1)
            .and_then(|s| s.split('%').next())
            .map(str::to_string)
            .unwrap_or_else(|| panic!("no fit error in {line}"))
    };
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(error(f), error(frames[0]), "the fit error moved: {f}");
        assert!(
            f.starts_with(&format!("frame {k}: rotation {:.2} deg", 30.0 * k as f64)),
            "{f}"
        );
        if k > 0 {
            assert!(
                !f.contains("gbuffer") && !f.contains("table") && f.contains("shade"),
                "{f}"
            );
        }
    }
    let part = run(&["--frame-range", "4..7"], "part.exr");
    assert!(
        part.contains("frame 0: ") && part.contains("not written"),
        "{part}"
    );
    let mut written: Vec<String> = std::fs::read_dir(&dir)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("part_"))
        .collect();
    written.sort();
    let want: Vec<String> = (4..=7)
        .flat_map(|k| [format!("part_{k:04}.exr"), format!("part_{k:04}.png")])
        .collect();
    assert_eq!(written, want);
    for k in 4..=7 {
        for ext in ["exr", "png"] {
            let a = std::fs::read(dir.join(format!("all_{k:04}.{ext}"))).expect("whole run");
            let b = std::fs::read(dir.join(format!("part_{k:04}.{ext}"))).expect("range");
            assert!(
                a == b,
                "frame {k}: the range's {ext} differs from the whole run's"
            );
        }
    }
    let stdout = succeeds(
        bin()
            .args(["render", "--size", "16x16", "--lobes", "2", "--frames", "3"])
            .args(["--animate", "orbit:0:60", "--animate", "fov:40:30", "--out"])
            .arg(dir.join("orbit.exr")),
    );
    for f in &frame_lines(&stdout)[1..] {
        assert!(
            f.contains("gbuffer") && f.contains("shade") && !f.contains("table"),
            "{f}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let bad = temp_dir("turntable-bad");
    let g = bad.join("input-g.exr");
    let texel = sgcloth::gbuffer::GBufferTexel {
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.0, 0.0],
        view: [0.0, 0.0, 1.0],
        coverage: 1.0,
        depth: None,
        albedo: None,
    };
    sgcloth::gbuffer::GBuffer {
        width: 4,
        height: 4,
        texels: vec![texel; 16],
        invalid: 0,
    }
    .save(&g)
    .expect("save G-buffer");
    let g = g.to_str().expect("utf8");
    let seq = ["render", "--lobes", "2", "--size", "8x8", "--frames", "12"];
    let out = bad.join("o.exr");
    let out = out.to_str().expect("utf8");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--frame-range", "5..3"],
            vec!["--frame-range", "after"],
        ),
        (
            vec!["--frame-range", "0..12"],
            vec!["--frame-range", "past the last"],
        ),
        (vec!["--frame-range", "x"], vec!["--frame-range", "A..B"]),
        (
            vec!["--animate", "rotation:0:1", "--animate", "rotation:0:2"],
            vec!["twice"],
        ),
        (
            vec!["--animate", "position:0:1"],
            vec!["--animate", "scene file"],
        ),
        (vec!["--animate", "fov:40:190"], vec!["frame 11", "fov"]),
        (
            vec!["--animate", "orbit:0:90", "--gbuffer", g],
            vec!["camera"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args: Vec<&str> = seq.to_vec();
        if extra.contains(&"--gbuffer") {
            args.retain(|a| *a != "--size" && *a != "8x8");
        }
        args.extend(extra);
        args.extend(["--out", out]);
        fails(&args, &needles, &bad);
    }
    let _ = std::fs::remove_dir_all(&bad);
}

/// A scene file's `[animation]`: linear channels and keys render as a sequence (the
/// camera's keys generate the G-buffer again in each frame), `--frames` stretches the
/// linear channels, and bad animations name the file, line and key.
#[test]
fn scene_animations_render_and_bad_ones_name_file_line_and_key() {
    let dir = temp_dir("scene-animation");
    let scene = dir.join("input-turn.toml");
    let body = "[camera]\nsize = [12, 10]\n[[object]]\nshape = \"sphere\"\n\
                [quality]\nlobes = 2\n[animation]\nframes = 3\nrotation = [0, 90]\n\
                [[animation.key]]\nframe = 0\nfov = 40\nposition = [0, 0, 3.2]\n\
                [[animation.key]]\nframe = 2\nfov = 30\nposition = [0, 1, 3]\n";
    std::fs::write(&scene, body).expect("scene");
    let stdout = succeeds(
        bin()
            .args(["render", "--scene"])
            .arg(&scene)
            .arg("--out")
            .arg(dir.join("turn.exr")),
    );
    assert!(
        stdout.contains("animated: rotation, position, fov"),
        "{stdout}"
    );
    let frames = frame_lines(&stdout);
    assert_eq!(frames.len(), 3, "{stdout}");
    assert!(
        frames[2].starts_with("frame 2: rotation 90.00 deg"),
        "{}",
        frames[2]
    );
    assert!(frames[1].contains("gbuffer"), "{}", frames[1]);
    let stdout = succeeds(
        bin()
            .args(["render", "--scene"])
            .arg(&scene)
            .args([
                "--frames",
                "5",
                "--frame-range",
                "4..4",
                "--exposure",
                "1",
                "--out",
            ])
            .arg(dir.join("longer.exr")),
    );
    assert!(stdout.contains("frame 4: rotation 90.00 deg"), "{stdout}");
    assert!(
        !stdout.contains("frame 0:"),
        "a given exposure needs no frame 0: {stdout}"
    );
    let bad_dir = temp_dir("scene-animation-bad");
    let cases = [
        ("[animation]\nrotation = [0, 90]\n", "animation.frames"),
        (
            "[animation]\nframes = 3\n[[animation.key]]\nframe = 5\nfov = 30\n",
            "animation.key[0].frame",
        ),
        (
            "[animation]\nframes = 3\nfov = [40, 30]\n[[animation.key]]\nframe = 1\nfov = 30\n",
            "already linear",
        ),
        (
            "[animation]\nframes = 3\n[[animation.key]]\nfov = 30\n",
            "needs the frame",
        ),
        ("[animation]\nframes = 3\nspin = [0, 1]\n", "spin"),
        ("[animation]\nframes = 3\nkd = [0, 2]\n", "frame 2"),
    ];
    for (section, needle) in cases {
        let path = bad_dir.join("input-bad.toml");
        std::fs::write(&path, format!("[[object]]\nshape = \"sphere\"\n{section}")).expect("scene");
        let p = path.to_str().expect("utf8").to_string();
        let out = bad_dir.join("o.exr");
        fails(
            &[
                "render",
                "--scene",
                &p,
                "--size",
                "4x4",
                "--lobes",
                "1",
                "--out",
                out.to_str().expect("utf8"),
            ],
            &["input-bad.toml", needle],
            &bad_dir,
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&bad_dir);
}

/// A mesh far from the origin (as simulation outputs are) is framed when no camera is
/// placed; a camera placed away from it warns, naming the mesh; the camera options take
/// their values or refuse bad ones by name.
#[test]
fn meshes_are_framed_unless_a_camera_is_placed() {
    let dir = temp_dir("framing");
    // The bundled drape, moved to x in 300..303 and scaled by 1.5.
    let drape = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/meshes/drape.obj"),
    )
    .expect("drape.obj");
    let moved: String = drape
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(rest) => {
                let p: Vec<f32> = rest
                    .split_whitespace()
                    .map(|c| c.parse().expect("coordinate"))
                    .collect();
                format!(
                    "v {} {} {}\n",
                    300.0 + 1.5 * p[0],
                    20.0 + 1.5 * p[1],
                    1.5 * p[2]
                )
            }
            None => format!("{l}\n"),
        })
        .collect();
    let mesh = dir.join("input-far.obj");
    std::fs::write(&mesh, moved).expect("mesh");
    let render = |extra: &[&str], out: &str| {
        let o = bin()
            .args(["render", "--size", "24x16", "--lobes", "2", "--mesh"])
            .arg(&mesh)
            .args(extra)
            .arg("--out")
            .arg(dir.join(out))
            .output()
            .expect("run");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (_, _, px) = sgcloth::output::read_exr_rgba(&dir.join(out)).expect("exr");
        let covered = px.iter().filter(|p| p[3] > 0.0).count();
        (covered, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (covered, stderr) = render(&[], "framed.exr");
    assert!(
        covered > 24 * 16 / 4,
        "the framed mesh covers {covered} of 384 pixels"
    );
    assert!(!stderr.contains("covers no pixel"), "{stderr}");
    let (covered, stderr) = render(
        &["--camera-position", "0,0,3", "--camera-target", "0,0,0"],
        "away.exr",
    );
    assert_eq!(covered, 0);
    assert!(
        stderr.contains("covers no pixel") && stderr.contains("input-far.obj"),
        "{stderr}"
    );
    // A glTF file (the Khronos BoxTextured sample), framed, from the command line and from
    // a scene file.
    let gltf =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/BoxTextured.gltf");
    let scene = dir.join("input-box.toml");
    std::fs::write(
        &scene,
        format!(
            "[camera]\nsize = [16, 16]\n[[object]]\nmesh = {:?}\nfabric = \"satin-charmeuse\"\n",
            gltf
        ),
    )
    .expect("scene");
    for source in [
        ["--mesh", gltf.to_str().expect("utf8")],
        ["--scene", scene.to_str().expect("utf8")],
    ] {
        let out = dir.join("box.exr");
        succeeds(
            bin()
                .args(["render", "--lobes", "2", "--size", "16x16"])
                .args(source)
                .arg("--out")
                .arg(&out),
        );
        let (_, _, px) = sgcloth::output::read_exr_rgba(&out).expect("exr");
        let covered = px.iter().filter(|p| p[3] > 0.0).count();
        assert!(covered > 40, "{source:?}: the box covers {covered} pixels");
    }
    // Only the target given: the eye of the framing, the target given.
    let (covered, _) = render(
        &["--camera-target", "301.5,20,0", "--fov", "30"],
        "aimed.exr",
    );
    assert!(covered > 0);
    let bad = temp_dir("framing-bad");
    let m = mesh.to_str().expect("utf8");
    let out = bad.join("o.exr");
    let out = out.to_str().expect("utf8");
    for (args, needle) in [
        (vec!["--camera-position", "1,2"], "--camera-position"),
        (vec!["--camera-target", "a,b,c"], "--camera-target"),
        (
            vec!["--camera-position", "0,0,0", "--camera-target", "0,0,0"],
            "--camera-position",
        ),
        (vec!["--fov", "180"], "fov"),
    ] {
        let mut a = vec!["render", "--mesh", m, "--lobes", "1", "--size", "4x4"];
        a.extend(args);
        a.extend(["--out", out]);
        fails(&a, &[needle], &bad);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&bad);
}

/// `--save-gbuffer` writes what `--gbuffer` reads: rendering the saved G-buffer gives the
/// same image bit for bit, the background (the map along the camera ray) included, for a
/// shape and for a mesh; a sequence or the output's own path is refused.
#[test]
fn saved_gbuffers_render_the_same_image() {
    let dir = temp_dir("save-gbuffer");
    let drape = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/meshes/drape.obj");
    for (name, source) in [
        ("sphere", vec!["--shape", "sphere"]),
        ("mesh", vec!["--mesh", drape.to_str().expect("utf8")]),
    ] {
        let g = dir.join(format!("{name}-gbuffer.exr"));
        let first = dir.join(format!("{name}.exr"));
        let again = dir.join(format!("{name}-again.exr"));
        let common = [
            "--lobes",
            "3",
            "--fabric",
            "satin-charmeuse",
            "--exposure",
            "1",
        ];
        succeeds(
            bin()
                .args(["render", "--size", "20x14"])
                .args(&source)
                .args(common)
                .arg("--save-gbuffer")
                .arg(&g)
                .arg("--out")
                .arg(&first),
        );
        succeeds(
            bin()
                .args(["render", "--gbuffer"])
                .arg(&g)
                .args(common)
                .arg("--out")
                .arg(&again),
        );
        let (w, h, a) = sgcloth::output::read_exr_rgba(&first).expect("first");
        let (w2, h2, b) = sgcloth::output::read_exr_rgba(&again).expect("again");
        assert_eq!((w, h), (w2, h2));
        let background = a.iter().filter(|p| p[3] == 0.0 && p[0] > 0.0).count();
        assert!(
            background > 20,
            "{name}: {background} background pixels show the map"
        );
        assert!(a == b, "{name}: the saved G-buffer renders another image");
    }
    let bad = temp_dir("save-gbuffer-bad");
    let g = bad.join("g.exr");
    let g_s = g.to_str().expect("utf8");
    let o = bad.join("o.exr");
    let o_s = o.to_str().expect("utf8");
    fails(
        &[
            "render",
            "--size",
            "4x4",
            "--lobes",
            "1",
            "--frames",
            "2",
            "--save-gbuffer",
            g_s,
            "--out",
            o_s,
        ],
        &["--save-gbuffer"],
        &bad,
    );
    fails(
        &[
            "render",
            "--size",
            "4x4",
            "--lobes",
            "1",
            "--save-gbuffer",
            o_s,
            "--out",
            o_s,
        ],
        &["--save-gbuffer"],
        &bad,
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&bad);
}

/// Textures as a user brings them: the Khronos box's own logo over its UVs and a rotation
/// PNG on the sphere render with every method; a textured render's saved G-buffer (which
/// keeps the albedo factors) renders the same image; bad textures and misplaced texture
/// options fail cleanly, naming the file or value, without output.
#[test]
fn textures_render_round_trip_and_fail_cleanly() {
    let dir = temp_dir("textures");
    let map = dir.join("input-sky.exr");
    common::write_small_sky(&map, 32);
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf");
    let logo = data.join("CesiumLogoFlat.png");
    let box_file = data.join("BoxTextured.gltf");
    let rotation = dir.join("input-rotation.png");
    image::GrayImage::from_fn(8, 8, |x, _| image::Luma([(x * 16) as u8]))
        .save(&rotation)
        .expect("png");
    let common_args = |c: &mut Command| {
        c.arg("--env")
            .arg(&map)
            .args(["--lobes", "3", "--exposure", "1"]);
    };
    let g = dir.join("box-gbuffer.exr");
    let first = dir.join("box.exr");
    let again = dir.join("box-again.exr");
    let mut c = bin();
    c.args(["render", "--size", "24x24", "--mesh"])
        .arg(&box_file)
        .arg("--albedo-texture")
        .arg(&logo)
        .arg("--save-gbuffer")
        .arg(&g)
        .arg("--out")
        .arg(&first);
    common_args(&mut c);
    succeeds(&mut c);
    let mut c = bin();
    c.args(["render", "--gbuffer"])
        .arg(&g)
        .arg("--out")
        .arg(&again);
    common_args(&mut c);
    succeeds(&mut c);
    let (_, _, a) = sgcloth::output::read_exr_rgba(&first).expect("first");
    let (_, _, b) = sgcloth::output::read_exr_rgba(&again).expect("again");
    assert!(a == b, "the saved textured G-buffer renders another image");
    let saved = sgcloth::gbuffer::load(&g).expect("saved G-buffer");
    let factors: Vec<[f32; 3]> = saved
        .texels
        .iter()
        .filter(|t| t.coverage > 0.0)
        // A texel where the logo is pure white has factors of 1, which load as none.
        .map(|t| t.albedo.unwrap_or([1.0; 3]))
        .collect();
    assert!(factors.len() > 100, "{} covered", factors.len());
    let distinct = factors
        .iter()
        .filter(|f| (f[0] - factors[0][0]).abs() > 0.05)
        .count();
    assert!(
        distinct > 10,
        "the logo's colours: {distinct} texels differ"
    );
    let textured = saved.texels.iter().filter(|t| t.albedo.is_some()).count();
    assert!(
        textured * 2 > factors.len(),
        "{textured} texels with factors"
    );
    assert!(factors.iter().flatten().all(|c| (0.0..=1.0).contains(c)));
    for method in ["sg", "reference", "monte-carlo"] {
        let out = dir.join(format!("sphere-{method}.exr"));
        let mut c = bin();
        c.args(["render", "--size", "10x10", "--method", method])
            .args(["--fabric", "sadeghi-silk-shot", "--tangent-samples", "2"])
            .args(["--samples", "4", "--texture-scale", "2,1"])
            .arg("--albedo-texture")
            .arg(&logo)
            .arg("--rotation-texture")
            .arg(&rotation)
            .arg("--out")
            .arg(&out);
        common_args(&mut c);
        succeeds(&mut c);
    }

    let bad = temp_dir("textures-bad");
    let o = bad.join("o.exr");
    let o_s = o.to_str().expect("utf8");
    let map_s = map.to_str().expect("utf8");
    let corrupt = bad.join("input-corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nnot really").expect("write");
    let bright = bad.join("input-bright.exr");
    write_map(&bright, 4, 2, |x, _| {
        [if x == 3 { 1.5 } else { 0.5 }, 0.5, 0.5]
    });
    let missing = bad.join("input-missing.png");
    let base = [
        "render", "--size", "4x4", "--lobes", "1", "--env", map_s, "--out", o_s,
    ];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    let corrupt_s = corrupt.to_str().expect("utf8");
    let bright_s = bright.to_str().expect("utf8");
    let missing_s = missing.to_str().expect("utf8");
    let logo_s = logo.to_str().expect("utf8");
    fails(
        &with(&base, &["--albedo-texture", missing_s]),
        &["input-missing.png"],
        &bad,
    );
    fails(
        &with(&base, &["--albedo-texture", corrupt_s]),
        &["input-corrupt.png", "PNG"],
        &bad,
    );
    fails(
        &with(&base, &["--albedo-texture", bright_s]),
        &["input-bright.exr", "(column 3, row 0)", "1.5", "[0, 1]"],
        &bad,
    );
    fails(
        &with(&base, &["--albedo-texture", logo_s, "--texture-scale", "0"]),
        &["texture scale", "positive"],
        &bad,
    );
    fails(
        &with(
            &base,
            &["--albedo-texture", logo_s, "--texture-scale", "a,b"],
        ),
        &["--texture-scale", "a,b"],
        &bad,
    );
    let g_s = g.to_str().expect("utf8");
    fails(
        &[
            "render",
            "--gbuffer",
            g_s,
            "--albedo-texture",
            logo_s,
            "--out",
            o_s,
        ],
        &["--albedo-texture"],
        &bad,
    );
    let scene = bad.join("input-scene.toml");
    std::fs::write(
        &scene,
        format!("[[object]]\ngbuffer = {g_s:?}\n[object.texture]\nalbedo = {logo_s:?}\n"),
    )
    .expect("scene");
    fails(
        &with(&base, &["--scene", scene.to_str().expect("utf8")]),
        &["input-scene.toml:3", "object[0].texture", "UVs"],
        &bad,
    );
    std::fs::write(
        &scene,
        "[[object]]\nshape = \"sphere\"\n[object.texture]\nscale = 2\n",
    )
    .expect("scene");
    fails(
        &with(&base, &["--scene", scene.to_str().expect("utf8")]),
        &["object[0].texture", "names no texture"],
        &bad,
    );
}

/// Each option's `[default: ...]` in the help, as clap prints it or as a doc comment writes
/// it, keyed by the long option.
fn help_defaults(args: &[&str]) -> std::collections::HashMap<String, String> {
    let out = bin().args(args).arg("--help").output().expect("run");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut map = std::collections::HashMap::new();
    let mut current: Option<(String, String)> = None;
    let mut flush = |c: Option<(String, String)>| {
        if let Some((name, body)) = c {
            if let Some(start) = body.find("[default: ") {
                let rest = &body[start + 10..];
                let end = rest.find(']').unwrap_or(rest.len());
                map.insert(name, rest[..end].trim().to_string());
            }
        }
    };
    for line in text.lines() {
        let t = line.trim_start();
        let t = t
            .strip_prefix("-")
            .and_then(|r| r.get(3..))
            .filter(|_| t.as_bytes().get(2) == Some(&b','))
            .unwrap_or(t);
        if let Some(rest) = t.strip_prefix("--") {
            flush(current.take());
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            current = Some((format!("--{name}"), t.to_string()));
        } else if let Some((_, body)) = current.as_mut() {
            body.push(' ');
            body.push_str(t);
        }
    }
    flush(current);
    map
}

/// The defaults the help states are the ones the code applies: every `[default: ...]`
/// written by hand in a doc comment is checked against the constant it names.
#[test]
fn help_defaults_are_the_code_defaults() {
    use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape, TableConfig};
    use sgcloth::fabric::TangentRule;
    let render = help_defaults(&["render"]);
    let fit = FitConfig::default();
    let shade = ShadeConfig::default();
    let table = TableConfig::default();
    let get = |m: &std::collections::HashMap<String, String>, k: &str| {
        m.get(k)
            .cloned()
            .unwrap_or_else(|| panic!("no [default: ...] for {k}"))
    };
    assert_eq!(get(&render, "--lobes"), fit.lobes.to_string());
    assert_eq!(get(&render, "--intervals"), shade.intervals.to_string());
    assert_eq!(
        get(&render, "--visibility-points"),
        shade.visibility_points.to_string()
    );
    let TangentRule::Spaced(spacing) = shade.tangent_rule else {
        panic!("the default tangent rule is a spacing");
    };
    assert_eq!(get(&render, "--tangent-spacing"), spacing.to_string());
    assert_eq!(
        get(&render, "--fov"),
        Camera::default_for(Shape::Sphere).fov_y_deg.to_string()
    );
    assert_eq!(
        get(&render, "--table-size"),
        format!("{}x{}", table.lambda_samples, table.u_samples)
    );
    assert!(get(&render, "--size").ends_with("512x512"));
    assert_eq!(get(&render, "--lambda-phi"), shade.lambda_phi.name());
    let pieces = format!("{:?}", shade.pieces).to_lowercase();
    assert!(get(&render, "--pieces").starts_with(&format!("{pieces};")));
    assert_eq!(get(&render, "--fit-steps"), fit.steps.to_string());
    assert_eq!(get(&render, "--fit-grid"), fit.grid_width.to_string());
    let frame = help_defaults(&["bench", "frame"]);
    assert!(get(&frame, "--lobes").starts_with(&format!("{},", fit.lobes)));
    // bench fit's list is hidden from clap and written by hand.
    let listed = get(&help_defaults(&["bench", "fit"]), "--lobes");
    use clap::Parser;
    let cli = sgcloth::cli::Cli::try_parse_from(["sgcloth", "bench", "fit"]).expect("parse");
    let sgcloth::cli::Command::Bench(sgcloth::cli::BenchCommand::Fit(args)) = cli.command else {
        panic!("bench fit parsed as another command");
    };
    let parsed: Vec<String> = args.lobes.iter().map(|j| j.to_string()).collect();
    assert_eq!(listed, parsed.join(","));
    // The widths' range, written in the help of --gamma-s and --gamma-v.
    let out = bin().args(["render", "--help"]).output().expect("run");
    let help = String::from_utf8_lossy(&out.stdout);
    let range = format!("degrees in [{}, 90]", sgcloth::fabric::MIN_WIDTH_DEG);
    assert_eq!(help.matches(&range).count(), 2, "{range} in render --help");
}

/// `--env` takes a bundled map's name as `--fabric` takes a preset's; a file of that name in
/// the working directory would win, and an unknown bare name is a missing file.
#[test]
fn bundled_maps_are_taken_by_name() {
    let dir = temp_dir("env-names");
    let out = dir.join("studio.exr");
    let stderr = |c: &mut Command| {
        let o = c.output().expect("run sgcloth");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (ok, err) = stderr(
        bin()
            .args([
                "render",
                "--env",
                "studio",
                "--size",
                "4x4",
                "--lobes",
                "1",
                "--no-cache",
            ])
            .arg("--out")
            .arg(&out),
    );
    assert!(ok, "{err}");
    assert!(out.exists());
    let bad = temp_dir("env-names-bad");
    let o = bad.join("o.exr");
    let o_s = o.to_str().expect("utf8");
    fails(
        &[
            "render",
            "--env",
            "nosuchmap",
            "--size",
            "4x4",
            "--out",
            o_s,
        ],
        &["nosuchmap"],
        &bad,
    );
}
