//! Property tests of every parser, by seeded random mutation of valid inputs (and random
//! bytes): scene TOML, fabric TOML, lobe JSON, OBJ, the EXR and Radiance map reader, the
//! G-buffer reader and the command line's values. No input panics; each either parses to
//! values inside their documented ranges or fails with an error naming the file (the option
//! for the command line). A failing case prints its parser and seed: add the seed to
//! `REGRESSION_SEEDS` to keep it.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use clap::Parser;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use sgcloth::cli::{Cli, Command};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::gbuffer::{GBuffer, GBufferTexel};
use sgcloth::sg::{self, Lobe};

/// Mutated inputs per parser (each parse takes microseconds to a millisecond).
const CASES: u64 = 400;

/// Seeds that once failed, replayed first (none so far).
const REGRESSION_SEEDS: &[u64] = &[];

/// Values that have broken parsers elsewhere: out of range, non-finite, huge, negative.
const HOSTILE: &[&str] = &[
    "1e400",
    "-1e400",
    "nan",
    "inf",
    "-inf",
    "1e38",
    "3.4028236e38",
    "-1",
    "0",
    "-0",
    "99999999999999999999",
    "1e-45",
    "\"\"",
    "[]",
    "{}",
    "true",
    "0x10",
    "1_000",
    "\u{feff}",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

use crate::common::TempDir;

/// One to four random edits of `seed`: a byte changed, a run deleted or repeated, random
/// bytes or a hostile value inserted, a line duplicated, the tail cut.
fn mutate(rng: &mut StdRng, seed: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..rng.gen_range(1..=4) {
        let n = b.len();
        let at = if n == 0 { 0 } else { rng.gen_range(0..n) };
        match rng.gen_range(0..7) {
            0 if n > 0 => b[at] = rng.gen(),
            1 if n > 0 => {
                let end = (at + rng.gen_range(1..16)).min(n);
                b.drain(at..end);
            }
            2 if n > 0 => {
                let end = (at + rng.gen_range(1..32)).min(n);
                let run = b[at..end].to_vec();
                b.splice(at..at, run);
            }
            3 => {
                let len = rng.gen_range(1..8);
                let bytes: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
                b.splice(at..at, bytes);
            }
            4 => {
                let v = HOSTILE[rng.gen_range(0..HOSTILE.len())].as_bytes().to_vec();
                // Replace the number under `at`, if any, else insert.
                let is_num = |c: u8| c.is_ascii_digit() || c == b'.' || c == b'-' || c == b'e';
                let (mut s, mut e) = (at, at);
                while s > 0 && is_num(b[s - 1]) {
                    s -= 1;
                }
                while e < n && is_num(b[e]) {
                    e += 1;
                }
                b.splice(s..e, v);
            }
            5 if n > 0 => {
                let text = b.clone();
                let lines: Vec<&[u8]> = text.split(|&c| c == b'\n').collect();
                let k = rng.gen_range(0..lines.len());
                let mut out = Vec::new();
                for (i, l) in lines.iter().enumerate() {
                    out.extend_from_slice(l);
                    out.push(b'\n');
                    if i == k {
                        out.extend_from_slice(l);
                        out.push(b'\n');
                    }
                }
                b = out;
            }
            _ => b.truncate(at),
        }
    }
    b
}

/// Runs `check` on `CASES` mutations of the seeds (and on random bytes), each seeded by
/// its index; a panic or a failed property is reported with the parser's name and seed.
/// `check` says whether the input parsed; some of the mutations must (the properties of
/// parsed values are exercised too).
fn property(name: &str, seeds: &[Vec<u8>], check: impl Fn(&[u8]) -> Result<bool, String>) {
    let indices = REGRESSION_SEEDS.iter().copied().chain(0..CASES);
    let mut parsed = 0;
    for case in indices {
        let mut rng = StdRng::seed_from_u64(case ^ 0x5eed_0000);
        let input = if case % 17 == 16 {
            let len = rng.gen_range(0..256);
            (0..len).map(|_| rng.gen()).collect()
        } else {
            mutate(&mut rng, &seeds[case as usize % seeds.len()])
        };
        match catch_unwind(AssertUnwindSafe(|| check(&input))) {
            Ok(Ok(ok)) => parsed += usize::from(ok),
            Ok(Err(why)) => panic!(
                "{name}, seed {case}: {why}\ninput: {:?}",
                String::from_utf8_lossy(&input)
            ),
            Err(_) => panic!(
                "{name}, seed {case}: the parser panicked\ninput: {:?}",
                String::from_utf8_lossy(&input)
            ),
        }
    }
    println!("{name}: {parsed} of {CASES} mutated inputs parsed");
    assert!(parsed >= 4, "{name}: only {parsed} mutated inputs parsed");
}

/// A parse error must name the file it is about (`Ok(false)`: not parsed).
fn names(e: &sgcloth::Error, file: &str) -> Result<bool, String> {
    let s = e.to_string();
    if s.contains(file) && !s.trim().is_empty() {
        Ok(false)
    } else {
        Err(format!("the error does not name {file}: {s}"))
    }
}

fn files_in(dir: &Path, ext: &str) -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = std::fs::read_dir(dir)
        .expect("read dir")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .map(|p| std::fs::read(p).expect("read"))
        .collect();
    out.sort();
    out
}

#[test]
fn scene_files() {
    let seeds = files_in(&root().join("assets/scenes"), "toml");
    assert!(!seeds.is_empty());
    let path = root().join("assets/scenes/mutated.toml");
    property("scene", &seeds, |bytes| {
        let text = String::from_utf8_lossy(bytes);
        match sgcloth::scene::parse(&text, &path) {
            Ok(s) => {
                let e = &s.environment;
                if !(e.intensity.is_finite() && e.intensity >= 0.0 && e.rotation_deg.is_finite()) {
                    return Err(format!("environment out of range: {e:?}"));
                }
                let c = &s.camera;
                if !(c.fov_deg > 0.0 && c.fov_deg < 180.0 && c.width >= 1 && c.height >= 1) {
                    return Err(format!("camera out of range: {c:?}"));
                }
                if s.objects.is_empty() {
                    return Err("no object".into());
                }
                for o in &s.objects {
                    o.fabric
                        .validate()
                        .map_err(|e| format!("fabric accepted: {e}"))?;
                }
                Ok(true)
            }
            Err(e) => names(&e, "mutated.toml"),
        }
    });
}

#[test]
fn fabric_files() {
    let seeds = files_in(&root().join("assets/fabrics"), "toml");
    assert!(seeds.len() >= 8);
    let path = Path::new("fabrics/mutated.toml");
    property("fabric", &seeds, |bytes| {
        let text = String::from_utf8_lossy(bytes);
        match sgcloth::fabric::file::parse(&text, path) {
            Ok(f) => f
                .validate()
                .map(|()| true)
                .map_err(|e| format!("fabric accepted: {e}")),
            Err(e) => names(&e, "mutated.toml"),
        }
    });
}

#[test]
fn lobe_files() {
    let dir = TempDir::new("parsers-lobes");
    let good = dir.0.join("good.json");
    let lobes = [
        Lobe {
            axis: [0.0, 1.0, 0.0],
            sharpness: 3.5,
            amplitude: [1.0, 2.0, 3.0],
            source: false,
        },
        Lobe {
            axis: [0.6, 0.0, 0.8],
            sharpness: 1200.0,
            amplitude: [1e4, 9e3, 8e3],
            source: false,
        },
    ];
    sg::save_lobes(&good, &lobes).expect("save");
    let seeds = vec![std::fs::read(&good).expect("read")];
    let path = dir.0.join("mutated.json");
    property("lobe file", &seeds, |bytes| {
        std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
        match sg::load_lobes(&path) {
            Ok(l) => {
                sg::validate_lobes(&l, &path).map_err(|e| format!("lobes accepted: {e}"))?;
                for lobe in &l {
                    let len = lobe.axis.iter().map(|a| a * a).sum::<f64>().sqrt();
                    if (len - 1.0).abs() > 1e-12 {
                        return Err(format!("axis not renormalised: {lobe:?}"));
                    }
                }
                Ok(true)
            }
            Err(e) => names(&e, "mutated.json"),
        }
    });
}

#[test]
fn obj_files() {
    let dir = TempDir::new("parsers-obj");
    let quad = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
                 vn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n# a comment\nf 1/1/1 2/2/1 3/3/1\n";
    // The bundled drape's first 60 lines and its faces' lines are seeds too.
    let drape = std::fs::read_to_string(root().join("assets/meshes/drape.obj")).expect("drape");
    let head: String = drape.lines().take(60).collect::<Vec<_>>().join("\n");
    let faces: String = drape
        .lines()
        .filter(|l| !l.starts_with('f'))
        .chain(drape.lines().filter(|l| l.starts_with('f')).take(20))
        .collect::<Vec<_>>()
        .join("\n");
    let seeds = vec![quad.to_vec(), head.into_bytes(), faces.into_bytes()];
    let path = dir.0.join("mutated.obj");
    property("obj", &seeds, |bytes| {
        std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
        match sgcloth::mesh::load_obj(&path) {
            Ok(m) => {
                if m.triangle_count() == 0 {
                    return Err("a mesh of no triangles".into());
                }
                let finite = m.positions.iter().flatten().all(|c| c.is_finite())
                    && m.normals.iter().flatten().all(|c| c.is_finite())
                    && m.tangents.iter().flatten().all(|c| c.is_finite());
                if !finite {
                    return Err("non-finite vertex data accepted".into());
                }
                Ok(true)
            }
            Err(e) => names(&e, "mutated.obj"),
        }
    });
}

#[test]
fn gltf_files() {
    let dir = TempDir::new("parsers-gltf");
    // The Khronos sample, and a compact copy of it (the mutations then reach the buffers).
    let sample = std::fs::read(root().join("tests/data/gltf/BoxTextured.gltf")).expect("sample");
    let compact: serde_json::Value = serde_json::from_slice(&sample).expect("json");
    let seeds = vec![sample, compact.to_string().into_bytes()];
    let path = dir.0.join("mutated.gltf");
    property("gltf", &seeds, |bytes| {
        std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
        match sgcloth::mesh::load(&path) {
            Ok(loaded) => {
                let m = loaded.mesh;
                let finite = m.positions.iter().flatten().all(|c| c.is_finite())
                    && m.normals.iter().flatten().all(|c| c.is_finite())
                    && m.tangents.iter().flatten().all(|c| c.is_finite());
                if m.triangle_count() == 0 || !finite {
                    return Err("an empty or non-finite mesh accepted".into());
                }
                Ok(true)
            }
            Err(e) => names(&e, "mutated.gltf"),
        }
    });
}

#[test]
fn environment_maps() {
    let dir = TempDir::new("parsers-maps");
    let exr = dir.0.join("good.exr");
    crate::common::write_map(&exr, 16, 8, |x, y| [x as f32 * 0.5, y as f32, 1.0]);
    // A small Radiance file: header, resolution line, flat RGBE pixels.
    let mut hdr = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 8\n".to_vec();
    for k in 0..32u8 {
        hdr.extend_from_slice(&[100 + k, 90, 80, 129]);
    }
    let seeds = vec![std::fs::read(&exr).expect("read"), hdr];
    for (ext, policy) in [
        ("exr", NonFinitePolicy::Error),
        ("hdr", NonFinitePolicy::Replace),
    ] {
        let path = dir.0.join(format!("mutated.{ext}"));
        property(&format!("map .{ext}"), &seeds, |bytes| {
            std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
            match envmap::load(&path, policy) {
                Ok(m) => {
                    if m.width != 2 * m.height && !(m.width == 2 && m.height == 1) {
                        return Err(format!("a {}x{} map accepted", m.width, m.height));
                    }
                    if !m
                        .texels
                        .iter()
                        .flatten()
                        .all(|c| c.is_finite() && *c >= 0.0)
                    {
                        return Err("a texel not finite or negative".into());
                    }
                    Ok(true)
                }
                Err(e) => names(&e, &format!("mutated.{ext}")),
            }
        });
    }
}

#[test]
fn textures() {
    use sgcloth::texture::{Texture, TextureKind};
    let dir = TempDir::new("parsers-textures");
    let exr = dir.0.join("good.exr");
    crate::common::write_map(&exr, 6, 4, |x, y| [x as f32 * 0.1, y as f32 * 0.2, 0.5]);
    let png = dir.0.join("good.png");
    image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([(x * 40) as u8, (y * 60) as u8, 7]))
        .save(&png)
        .expect("png");
    let seeds = vec![
        std::fs::read(&exr).expect("read"),
        std::fs::read(&png).expect("read"),
    ];
    for kind in [TextureKind::Albedo, TextureKind::Rotation] {
        let path = dir.0.join("mutated.tex");
        property(&format!("texture {kind:?}"), &seeds, |bytes| {
            std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
            match Texture::load(&path, kind) {
                Ok(t) => {
                    let last = t.levels.last().ok_or("no levels")?;
                    if (last.width, last.height) != (1, 1) {
                        return Err(format!("the chain ends at {}x{}", last.width, last.height));
                    }
                    for l in &t.levels {
                        if l.texels.len() != (l.width * l.height) as usize {
                            return Err("a level of the wrong size".into());
                        }
                        let ok = l.texels.iter().all(|c| match kind {
                            TextureKind::Albedo => c[..3].iter().all(|v| (0.0..=1.0).contains(v)),
                            TextureKind::Rotation => {
                                c.iter().all(|v| v.is_finite()) && c[0].hypot(c[1]) <= 1.0 + 1e-5
                            }
                        });
                        if !ok {
                            return Err(format!("a texel outside the kind's range: {kind:?}"));
                        }
                    }
                    Ok(true)
                }
                Err(e) => names(&e, "mutated.tex"),
            }
        });
    }
}

#[test]
fn gbuffers() {
    let dir = TempDir::new("parsers-gbuffer");
    let good = dir.0.join("good.exr");
    let texel = GBufferTexel {
        normal: [0.0, 0.0, 1.0],
        tangent: [1.0, 0.2, 0.0],
        view: [0.0, 0.3, 1.0],
        coverage: 1.0,
        depth: Some(2.0),
        albedo: None,
    };
    let mut texels = vec![texel; 12];
    texels[3].coverage = 0.0;
    GBuffer {
        width: 4,
        height: 3,
        texels,
        invalid: 0,
    }
    .save(&good)
    .expect("save");
    let seeds = vec![std::fs::read(&good).expect("read")];
    let path = dir.0.join("mutated.exr");
    property("G-buffer", &seeds, |bytes| {
        std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
        match sgcloth::gbuffer::load(&path) {
            Ok(g) => {
                if g.texels.len() != (g.width * g.height) as usize || g.width == 0 {
                    return Err(format!(
                        "{}x{} with {} texels",
                        g.width,
                        g.height,
                        g.texels.len()
                    ));
                }
                for t in &g.texels {
                    if !(0.0..=1.0).contains(&t.coverage) {
                        return Err(format!("coverage {} accepted", t.coverage));
                    }
                    if t.depth.is_some_and(|d| !(d.is_finite() && d > 0.0)) {
                        return Err(format!("depth {:?} accepted", t.depth));
                    }
                }
                Ok(true)
            }
            Err(e) => names(&e, "mutated.exr"),
        }
    });
}

#[test]
fn command_line_values() {
    // Each option with random and hostile values: clap refuses naming the option, or the
    // request refuses naming it, or the value lies in its range.
    let options = [
        "--size",
        "--lobes",
        "--tangent-spacing",
        "--sources",
        "--gamma-v",
        "--kd",
        "--exposure",
        "--visibility-points",
        "--tangent-samples",
        "--intervals",
    ];
    let dir = TempDir::new("parsers-cli");
    let map = dir.0.join("map.exr");
    crate::common::write_map(&map, 16, 8, |_, y| [1.0 + y as f32; 3]);
    let map = map.to_str().expect("utf8").to_string();
    let seeds: Vec<Vec<u8>> = [
        "64x64", "10", "1.5", "on", "20", "0.3", "1.5", "64", "8", "2",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    for (option, seed) in options.iter().zip(&seeds) {
        property(option, std::slice::from_ref(seed), |bytes| {
            let value = String::from_utf8_lossy(bytes).into_owned();
            let argv = [
                "sgcloth",
                "render",
                "--env",
                map.as_str(),
                option,
                value.as_str(),
                "--out",
                "x.exr",
            ];
            let cli = match Cli::try_parse_from(argv) {
                Ok(cli) => cli,
                Err(e) => {
                    let s = e.to_string();
                    // Negative numbers reach the option's parser, whose error names it;
                    // a token that is no number and starts with '-' (`-1e4\n0`) is an
                    // unknown flag to clap, as a forgotten value must stay.
                    let rest = value.trim_start_matches('-');
                    let numeric = rest.starts_with(|c: char| c.is_ascii_digit())
                        && rest.parse::<f64>().is_ok();
                    let flag = value.starts_with('-') && !numeric;
                    return if s.contains(option) || (flag && s.contains("unexpected argument")) {
                        Ok(false)
                    } else {
                        Err(format!("clap's error does not name {option}: {s}"))
                    };
                }
            };
            let Command::Render(args) = cli.command else {
                return Err("not a render".into());
            };
            match sgcloth::request::RenderRequest::from_args(&args) {
                Ok(r) => {
                    let s = &r.settings;
                    if s.width == 0 || s.height == 0 || s.objects.is_empty() {
                        return Err("an empty request accepted".into());
                    }
                    for o in &s.objects {
                        o.fabric
                            .validate()
                            .map_err(|e| format!("fabric accepted: {e}"))?;
                        o.shade
                            .validate()
                            .map_err(|e| format!("shade accepted: {e}"))?;
                    }
                    Ok(true)
                }
                Err(e) => {
                    let s = e.to_string();
                    let bare = option.trim_start_matches("--");
                    let spelled = [
                        bare.to_string(),
                        bare.replace('-', "_"),
                        bare.replace('-', " "),
                    ];
                    if spelled.iter().any(|b| s.contains(b.as_str())) {
                        Ok(false)
                    } else {
                        Err(format!("the error does not name {option}: {s}"))
                    }
                }
            }
        });
    }
}
