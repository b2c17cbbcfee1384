//! Meshes: MikkTSpace tangents of UV-mapped shapes against their analytic values, the GPU
//! raster pass against analytic ray casts, OBJ errors, and the bundled draped cloth.

use crate::common;

use std::path::PathBuf;
use std::sync::Arc;

use glam::Vec3;
use sgcloth::config::{Camera, ShadeConfig};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Scattering;
use sgcloth::frame::{submit, Pass};
use sgcloth::gpu::{Context, Timestamps};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::mesh::{self, Mesh};
use sgcloth::passes::gbuffer::{GBufferInput, GBufferPass};
use sgcloth::passes::raster::RasterPass;
use sgcloth::render::{render, LobeSource, SceneSettings};
use sgcloth::sg::Lobe;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn v3(a: [f32; 4]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Angle in radians between two directions (0 when either is zero: callers check lengths).
fn angle(a: Vec3, b: Vec3) -> f32 {
    a.normalize_or_zero()
        .dot(b.normalize_or_zero())
        .clamp(-1.0, 1.0)
        .acos()
}

/// Tolerance of MikkTSpace tangents on the plane: fp32 rounding.
const PLANE_TANGENT_TOL: f32 = 1e-5;
/// Tolerance (radians) of MikkTSpace tangents on a 32 x 64 sphere away from the poles.
const SPHERE_TANGENT_TOL: f32 = 2e-3;

#[test]
fn plane_tangents_are_plus_x() {
    let m = mesh::uv_plane(6);
    assert_eq!(m.triangle_count(), 72);
    for (t, n) in m.tangents.iter().zip(&m.normals) {
        assert!((v3(*t) - Vec3::X).length() < PLANE_TANGENT_TOL, "{t:?}");
        assert_eq!(*n, [0.0, 0.0, 1.0]);
        assert_eq!(t[3].abs(), 1.0);
    }
}

#[test]
fn sphere_tangents_follow_the_parallels() {
    let m = mesh::uv_sphere(32, 64);
    let mut checked = 0;
    let mut worst = 0.0f32;
    for ((p, t), uv) in m.positions.iter().zip(&m.tangents).zip(&m.uvs) {
        let theta = uv[1] * std::f32::consts::PI;
        if theta.sin() < 0.2 {
            continue;
        }
        let f = uv[0] * 2.0 * std::f32::consts::PI;
        let want = Vec3::new(-f.sin(), 0.0, f.cos());
        let got = v3(*t);
        assert!((got.length() - 1.0).abs() < 1e-4, "unit tangent at {p:?}");
        worst = worst.max(angle(got, want));
        checked += 1;
    }
    assert!(checked > 1500, "{checked}");
    assert!(
        worst < SPHERE_TANGENT_TOL,
        "worst tangent error {worst} rad"
    );
    eprintln!("sphere: worst MikkTSpace tangent error {worst:.2e} rad");
}

/// Rasterises `mesh` at `w` x `h` and reads the texels back.
fn raster(
    ctx: &Arc<Context>,
    mesh: &Mesh,
    camera: Camera,
    w: u32,
    h: u32,
) -> (Vec<GpuGBufferTexel>, f64) {
    let pass =
        GBufferPass::new(ctx, w, h, &GBufferInput::Mesh(mesh.clone(), camera), None).expect("pass");
    assert!(pass.is_shape());
    let times = submit(ctx, &mut Timestamps::new(ctx), |rec| pass.record(rec))
        .expect("submit")
        .pass_ms;
    assert_eq!(times.len(), 1);
    assert_eq!(times[0].0, RasterPass::NAME);
    (pass.buffer.read().expect("read"), times[0].1)
}

/// The camera ray through the centre of pixel (i, j), as gbuffer.comp computes it.
fn ray(camera: &Camera, i: u32, j: u32, w: u32, h: u32) -> Vec3 {
    let forward = (camera.target - camera.eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let tan_half = (camera.fov_y_deg.to_radians() * 0.5).tan();
    let x = (i as f32 + 0.5) / w as f32 * 2.0 - 1.0;
    let y = 1.0 - (j as f32 + 0.5) / h as f32 * 2.0;
    (forward + x * tan_half * (w as f32 / h as f32) * right + y * tan_half * up).normalize()
}

/// Tolerance of rasterised directions against the analytic ones at pixel centres: fp32 for
/// the flat plane; for the 48 x 96 sphere, the faceting (the interpolated normal and tangent
/// differ from the sphere's at the hit of the inscribed polygon by O(h^2)).
const PLANE_RASTER_TOL: f32 = 1e-4;
const SPHERE_RASTER_TOL: f32 = 5e-3;

#[test]
fn raster_of_the_plane_matches_the_analytic_plane() {
    let camera = Camera {
        eye: Vec3::new(0.3, -0.2, 3.0),
        target: Vec3::ZERO,
        fov_y_deg: 45.0,
    };
    let (w, h) = (64, 48);
    let m = mesh::uv_plane(4);
    let (texels, _) = common::with_gpu(|ctx| raster(ctx, &m, camera, w, h));
    let (mut inside, mut outside) = (0, 0);
    for j in 0..h {
        for i in 0..w {
            let g = &texels[(j * w + i) as usize];
            let d = ray(&camera, i, j, w, h);
            assert!((v3(g.view) + d).length() < 1e-5, "view at ({i}, {j})");
            let s = -camera.eye.z / d.z;
            let p = camera.eye + s * d;
            let margin = 1.0 - p.x.abs().max(p.y.abs());
            if margin.abs() < 1e-3 {
                continue;
            }
            if margin > 0.0 {
                inside += 1;
                assert_eq!(g.normal_coverage[3], 1.0, "coverage at ({i}, {j})");
                assert!(angle(v3(g.normal_coverage), Vec3::Z) < PLANE_RASTER_TOL);
                assert!(angle(v3(g.tangent), Vec3::X) < PLANE_RASTER_TOL);
            } else {
                outside += 1;
                assert_eq!(g.normal_coverage, [0.0; 4], "background at ({i}, {j})");
                assert_eq!(g.tangent, [0.0; 4]);
            }
        }
    }
    assert!(inside > 500 && outside > 500, "{inside} {outside}");
}

#[test]
fn raster_of_the_sphere_matches_the_analytic_sphere() {
    let camera = Camera {
        eye: Vec3::new(0.0, 0.0, 3.2),
        target: Vec3::ZERO,
        fov_y_deg: 40.0,
    };
    let (w, h) = (64, 64);
    let m = mesh::uv_sphere(48, 96);
    let (texels, _) = common::with_gpu(|ctx| raster(ctx, &m, camera, w, h));
    let (mut checked, mut background) = (0, 0);
    let (mut worst_n, mut worst_t) = (0.0f32, 0.0f32);
    for j in 0..h {
        for i in 0..w {
            let g = &texels[(j * w + i) as usize];
            let d = ray(&camera, i, j, w, h);
            let b = camera.eye.dot(d);
            let disc = b * b - (camera.eye.length_squared() - 1.0);
            // Distance of the ray from the centre: 1 at the silhouette.
            let miss = (camera.eye.length_squared() - b * b).sqrt();
            if miss > 1.0 + 1e-3 {
                background += 1;
                assert_eq!(g.normal_coverage[3], 0.0, "background at ({i}, {j})");
                continue;
            }
            let p = camera.eye + (-b - disc.max(0.0).sqrt()) * d;
            // Away from the silhouette (where the inscribed mesh is missed) and the poles.
            if p.dot(-d) < 0.3 || (1.0 - p.y * p.y).sqrt() < 0.3 {
                continue;
            }
            assert_eq!(g.normal_coverage[3], 1.0, "coverage at ({i}, {j})");
            let f = p.z.atan2(p.x);
            let want_t = Vec3::new(-f.sin(), 0.0, f.cos());
            worst_n = worst_n.max(angle(v3(g.normal_coverage), p));
            worst_t = worst_t.max(angle(v3(g.tangent), want_t));
            assert!(v3(g.tangent).dot(v3(g.normal_coverage)).abs() < 1e-5);
            checked += 1;
        }
    }
    assert!(checked > 800 && background > 800, "{checked} {background}");
    eprintln!("sphere raster: worst normal {worst_n:.2e} rad, tangent {worst_t:.2e} rad");
    assert!(worst_n < SPHERE_RASTER_TOL, "normal error {worst_n} rad");
    assert!(worst_t < SPHERE_RASTER_TOL, "tangent error {worst_t} rad");
}

/// A mesh's camera moved on the pass (binned again) rasterises what a new pass with that
/// camera does, bit for bit.
#[test]
fn a_moved_mesh_camera_rasterises_as_a_new_pass() {
    let camera = Camera {
        eye: Vec3::new(0.0, 0.0, 3.2),
        target: Vec3::ZERO,
        fov_y_deg: 40.0,
    };
    let moved = Camera {
        eye: Vec3::new(1.5, 0.8, 2.0),
        target: Vec3::new(0.1, 0.0, 0.0),
        fov_y_deg: 30.0,
    };
    let m = mesh::uv_sphere(24, 48);
    let (w, h) = (40, 32);
    let (a, b, first) = common::with_gpu(|ctx| {
        let mut pass = GBufferPass::new(ctx, w, h, &GBufferInput::Mesh(m.clone(), camera), None)
            .expect("pass");
        submit(ctx, &mut Timestamps::new(ctx), |rec| pass.record(rec)).expect("submit");
        let first = pass.buffer.read::<GpuGBufferTexel>().expect("read");
        pass.set_camera(ctx, &moved).expect("move");
        submit(ctx, &mut Timestamps::new(ctx), |rec| pass.record(rec)).expect("submit");
        let a = pass.buffer.read::<GpuGBufferTexel>().expect("read");
        (a, raster(ctx, &m, moved, w, h).0, first)
    });
    assert_eq!(a, b, "the moved camera's texels");
    assert_ne!(a, first, "the camera moved");
}

/// Small triangles (binned per pixel) in front of large ones (binned per tile) and one that
/// reaches behind the camera (every tile): each pixel's nearest hit is the one a brute force
/// over every triangle finds (f64, Moller-Trumbore), coverage and depth, away from edges.
#[test]
fn two_level_bins_find_the_nearest_of_all_triangles() {
    let sphere = mesh::uv_sphere(32, 64);
    let plane = mesh::uv_plane(2);
    let mut positions = sphere.positions.clone();
    let mut uvs = sphere.uvs.clone();
    let mut indices = sphere.indices.clone();
    let base = positions.len() as u32;
    positions.extend(
        plane
            .positions
            .iter()
            .map(|p| [3.0 * p[0], 3.0 * p[1], -0.5]),
    );
    uvs.extend(&plane.uvs);
    indices.extend(plane.indices.iter().map(|i| i + base));
    // A long sliver from behind the eye to the front of the sphere.
    let base = positions.len() as u32;
    positions.extend([[-0.6, -0.55, 5.0], [-0.5, -0.6, 5.0], [0.1, -0.3, 0.9]]);
    uvs.extend([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    indices.extend([base, base + 1, base + 2]);
    let m = Mesh::from_parts(std::path::Path::new("mixed"), positions, None, uvs, indices)
        .expect("mesh");
    let camera = Camera {
        eye: Vec3::new(0.2, 0.1, 3.0),
        target: Vec3::ZERO,
        fov_y_deg: 50.0,
    };
    let (w, h) = (48, 40);
    let (texels, _) = common::with_gpu(|ctx| raster(ctx, &m, camera, w, h));
    let eye = camera.eye.as_dvec3();
    let (mut checked, mut covered) = (0, 0);
    for j in 0..h {
        for i in 0..w {
            let d = ray(&camera, i, j, w, h).as_dvec3();
            // Nearest hit, and how close to an edge of its triangle (barycentric).
            let mut best: Option<(f64, f64)> = None;
            for t in m.indices.chunks_exact(3) {
                let p = [0, 1, 2].map(|k| Vec3::from(m.positions[t[k] as usize]).as_dvec3());
                let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
                let pv = d.cross(e2);
                let det = e1.dot(pv);
                if det.abs() < 1e-12 {
                    continue;
                }
                let tv = eye - p[0];
                let u = tv.dot(pv) / det;
                let qv = tv.cross(e1);
                let v = d.dot(qv) / det;
                let s = e2.dot(qv) / det;
                let edge = u.min(v).min(1.0 - u - v);
                if edge >= -1e-9 && s > 0.0 && best.is_none_or(|b| s < b.0) {
                    best = Some((s, edge));
                }
            }
            let g = &texels[(j * w + i) as usize];
            match best {
                Some((_, edge)) if edge < 1e-4 => {}
                Some((s, _)) => {
                    covered += 1;
                    checked += 1;
                    assert_eq!(g.normal_coverage[3], 1.0, "coverage at ({i}, {j})");
                    assert!(
                        ((g.view[3] as f64) - s).abs() < 1e-4 * s,
                        "depth at ({i}, {j})"
                    );
                }
                None => {
                    checked += 1;
                    assert_eq!(g.normal_coverage[3], 0.0, "background at ({i}, {j})");
                }
            }
        }
    }
    assert!(checked > 1800 && covered > 1000, "{checked} {covered}");
}

use crate::common::TempDir;

#[test]
fn bad_obj_files_are_errors_naming_the_file() {
    let dir = TempDir::new("mesh-bad");
    let tri_uv = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n";
    let two = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 2/2\n";
    let cases: [(&str, &[u8], &str); 8] = [
        (
            "no_uvs.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            "texture coordinates",
        ),
        ("garbage.obj", b"\xff\xfe\x00binary\x80 garbage\n", "OBJ"),
        ("bad_face.obj", b"v 0 0 0\nvt 0 0\nf 1/1 7/1 9/1\n", "OBJ"),
        ("empty.obj", b"# nothing\n", "no triangles"),
        (
            "nan.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
            "non-finite",
        ),
        (
            "degenerate.obj",
            b"v 0 0 0\nv 1 1 1\nv 2 2 2\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
            "degenerate",
        ),
        // A face of two vertices (the reader would drop it): named with its line.
        ("two.obj", two.as_bytes(), ":8: a face of 2 vertices"),
        ("ok.obj", tri_uv.as_bytes(), ""),
    ];
    for (name, bytes, want) in cases {
        let path = dir.0.join(name);
        std::fs::write(&path, bytes).unwrap();
        match mesh::load_obj(&path) {
            Ok(m) => {
                assert!(want.is_empty(), "{name} loaded");
                assert_eq!(m.triangle_count(), 1);
                // Normals computed: +z for this counter-clockwise triangle.
                assert_eq!(m.normals[0], [0.0, 0.0, 1.0]);
                assert!((v3(m.tangents[0]) - Vec3::X).length() < 1e-6);
            }
            Err(e) => {
                let e = e.to_string();
                assert!(!want.is_empty(), "{name}: {e}");
                assert!(e.contains(name) && e.contains(want), "{name}: {e}");
            }
        }
    }
    let e = mesh::load_obj(dir.0.join("absent.obj"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.obj"), "{e}");
}

fn drape_path() -> PathBuf {
    root().join("assets/meshes/drape.obj")
}

/// The bundled file is the generator's output, to the 6 decimals written (set
/// SGCLOTH_WRITE_DRAPE=1 to rewrite it).
#[test]
fn bundled_drape_matches_its_generator() {
    let generated = mesh::drape(40, 30);
    if std::env::var_os("SGCLOTH_WRITE_DRAPE").is_some() {
        std::fs::write(drape_path(), generated.to_obj(mesh::DRAPE_OBJ_HEADER)).unwrap();
    }
    let bytes = std::fs::metadata(drape_path())
        .expect("assets/meshes/drape.obj")
        .len();
    assert!(bytes < 300_000, "{bytes} bytes");
    let bundled = mesh::load_obj(drape_path()).expect("drape.obj");
    // Compared corner by corner: the loader numbers vertices in order of first use.
    assert_eq!(bundled.indices.len(), generated.indices.len());
    let close = |a: &[f32], b: &[f32], tol: f32| a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol);
    for (k, (&i, &j)) in bundled.indices.iter().zip(&generated.indices).enumerate() {
        let (i, j) = (i as usize, j as usize);
        assert!(
            close(&bundled.positions[i], &generated.positions[j], 2e-6),
            "corner {k}"
        );
        assert!(
            close(&bundled.uvs[i], &generated.uvs[j], 2e-6),
            "uv of corner {k}"
        );
        assert!(
            close(&bundled.normals[i], &generated.normals[j], 2e-5),
            "normal of corner {k}"
        );
        assert!(
            close(&bundled.tangents[i], &generated.tangents[j], 1e-3),
            "tangent of corner {k}"
        );
    }
}

#[test]
fn bundled_drape_loads_and_renders_finite() {
    let m = mesh::load_obj(drape_path()).expect("drape.obj");
    assert_eq!(m.triangle_count(), 2400);
    assert_eq!(m.positions.len(), 41 * 31);
    // The warp runs across the folds: tangents have no y component and are unit.
    for t in &m.tangents {
        assert!(
            t[1].abs() < 0.05 && (v3(*t).length() - 1.0).abs() < 1e-4,
            "{t:?}"
        );
    }
    let camera = Camera::default_for(sgcloth::config::Shape::Drape);
    let (texels, ms) = common::with_gpu(|ctx| raster(ctx, &m, camera, 512, 512));
    eprintln!("raster of drape.obj at 512x512: {ms:.2} ms (GPU timestamps)");
    let covered = texels
        .iter()
        .filter(|t| t.normal_coverage[3] == 1.0)
        .count();
    assert!(covered > 512 * 512 / 4, "{covered}");
    for t in &texels {
        let all: Vec<f32> = [t.normal_coverage, t.tangent, t.view].concat();
        assert!(all.iter().all(|c| c.is_finite()));
        if t.normal_coverage[3] == 1.0 {
            assert!((v3(t.normal_coverage).length() - 1.0).abs() < 1e-4);
            assert!((v3(t.tangent).length() - 1.0).abs() < 1e-4);
        }
    }

    // The whole pipeline on it: finite radiance, the map in the background.
    let env = envmap::load(
        &root().join("assets/envmaps/sunrise.exr"),
        NonFinitePolicy::Error,
    )
    .expect("map")
    .downsample(128);
    let lobes = vec![
        Lobe {
            axis: [0.0, 1.0, 0.0],
            sharpness: 4.0,
            amplitude: [1.0, 0.9, 0.8],
            source: false,
        },
        Lobe {
            axis: [0.6, 0.0, 0.8],
            sharpness: 20.0,
            amplitude: [2.0, 1.5, 1.0],
            source: false,
        },
    ];
    let settings = SceneSettings::single(
        48,
        40,
        GBufferInput::Mesh(m, camera),
        Scattering::linen_plain(),
        LobeSource::Given(lobes),
        ShadeConfig::default(),
    );
    let out = common::with_gpu(|ctx| render(ctx, &env, &settings)).expect("render");
    assert!(out.pass_ms.iter().any(|p| p.0 == "raster"));
    let covered = out.rgba.iter().filter(|p| p[3] > 0.0).count();
    assert!(covered > 48 * 40 / 4 && covered < 48 * 40, "{covered}");
    for p in &out.rgba {
        assert!(p.iter().all(|c| c.is_finite() && *c >= 0.0), "{p:?}");
    }
    let background_lit = out.rgba.iter().any(|p| p[3] == 0.0 && p[0] > 0.0);
    assert!(background_lit, "the map shows in the background");
}

fn gltf_path(name: &str) -> PathBuf {
    root().join("tests/data/gltf").join(name)
}

/// The Khronos BoxTextured sample (a node matrix turning +Y to -Z over a cube with normals
/// and UVs): its 12 triangles, in world space, every normal outward once transformed with
/// the positions, and MikkTSpace tangents (the file has none) orthogonal to the normals.
#[test]
fn a_gltf_sample_loads_in_world_space() {
    let loaded = mesh::load(gltf_path("BoxTextured.gltf")).expect("BoxTextured");
    let (m, camera) = (loaded.mesh, loaded.camera);
    assert!(camera.is_none());
    assert_eq!((m.triangle_count(), m.positions.len()), (12, 24));
    let (lo, hi) = m.bounds();
    assert!((lo + Vec3::splat(0.5)).length() < 1e-6 && (hi - Vec3::splat(0.5)).length() < 1e-6);
    // The first vertex's normal is +Z in the file; the node turns it to +Y.
    assert!(
        (Vec3::from(m.normals[0]) - Vec3::Y).length() < 1e-6,
        "{:?}",
        m.normals[0]
    );
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let (p, n) = (Vec3::from(*p), Vec3::from(*n));
        assert!(p.dot(n) > 0.49, "normal {n} not outward at {p}");
    }
    for (t, n) in m.tangents.iter().zip(&m.normals) {
        let t = Vec3::new(t[0], t[1], t[2]);
        assert!((t.length() - 1.0).abs() < 1e-4 && t.dot(Vec3::from(*n)).abs() < 1e-4);
    }
}

/// A GLB container of `json` and the binary chunk `bin`.
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

/// One triangle (positions, UVs, tangents, indices in one binary chunk) under a translated
/// and scaled node, and a camera node: the GLB loads with the file's tangents (turned by the
/// node) and camera; broken files are errors naming the file and the part.
#[test]
fn gltf_tangents_cameras_and_bad_files() {
    let f = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut bin = f(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // 36 B positions
    bin.extend(f(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0])); // 24 B UVs
    bin.extend(f(&[
        0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0,
    ])); // 48 B tangents
    bin.extend([0u16, 1, 2].iter().flat_map(|i| i.to_le_bytes())); // 6 B indices
    let json = |attributes: &str, mode: u32| {
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0,
            "scenes": [{{"nodes": [0, 1]}}],
            "nodes": [
              {{"mesh": 0, "translation": [10, 0, 0], "scale": [2, 2, 2]}},
              {{"camera": 0, "translation": [10.5, 0.5, 6]}}],
            "cameras": [{{"type": "perspective",
              "perspective": {{"yfov": 0.5, "aspectRatio": 2.0, "znear": 0.1}}}}],
            "meshes": [{{"name": "cloth", "primitives": [{{"attributes": {{{attributes}}},
              "indices": 3, "mode": {mode}, "material": 0}}]}}],
            "materials": [{{"name": "Silk"}}],
            "buffers": [{{"byteLength": {len}}}],
            "bufferViews": [
              {{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
              {{"buffer": 0, "byteOffset": 36, "byteLength": 24}},
              {{"buffer": 0, "byteOffset": 60, "byteLength": 48}},
              {{"buffer": 0, "byteOffset": 108, "byteLength": 6}}],
            "accessors": [
              {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                "min": [0, 0, 0], "max": [1, 1, 0]}},
              {{"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}},
              {{"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"}},
              {{"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"}}]}}"#,
            len = bin.len()
        )
    };
    let all = r#""POSITION": 0, "TEXCOORD_0": 1, "TANGENT": 2"#;
    let dir = TempDir::new("gltf");
    let good = dir.0.join("tri.glb");
    std::fs::write(&good, glb(&json(all, 4), &bin)).expect("write");
    let loaded = mesh::load(&good).expect("GLB");
    assert_eq!(loaded.parts, [(Some("Silk".to_string()), 0, 1)]);
    assert_eq!(loaded.camera_aspect, Some(2.0));
    // As a render takes it: without a size, 512 high at the camera's aspect; the scene file's
    // field of view, given without placing the camera, holds over the file camera's.
    let request = |args: &[&str]| {
        let out = dir.0.join("out.exr");
        let argv = ["sgcloth", "render"]
            .into_iter()
            .chain(args.iter().copied())
            .chain(["--out", out.to_str().expect("utf8")]);
        match <sgcloth::cli::Cli as clap::Parser>::try_parse_from(argv)
            .expect("parse")
            .command
        {
            sgcloth::cli::Command::Render(a) => {
                sgcloth::request::RenderRequest::from_args(&a).expect("request")
            }
            _ => unreachable!("a render command"),
        }
    };
    let glb_path = good.to_str().expect("utf8");
    let r = request(&["--mesh", glb_path]);
    assert_eq!((r.settings.width, r.settings.height), (1024, 512));
    assert!(
        r.notes.iter().any(|n| n.contains("aspect ratio 2")),
        "{:?}",
        r.notes
    );
    let r = request(&["--mesh", glb_path, "--size", "64x64"]);
    assert_eq!((r.settings.width, r.settings.height), (64, 64));
    assert!((r.camera.expect("camera").fov_y_deg - 0.5f32.to_degrees()).abs() < 1e-4);
    let toml = dir.0.join("fov.toml");
    std::fs::write(
        &toml,
        format!(
            "[camera]\nfov = 25\n[[object]]\nmesh = \"{}\"\n",
            glb_path.replace('\\', "/")
        ),
    )
    .expect("write");
    let r = request(&["--scene", toml.to_str().expect("utf8")]);
    let c = r.camera.expect("camera");
    assert_eq!(c.fov_y_deg, 25.0, "the scene's fov over the file camera's");
    assert_eq!(c.eye, Vec3::new(10.5, 0.5, 6.0), "the file camera's place");
    assert_eq!((r.settings.width, r.settings.height), (1024, 512));
    let (m, camera) = (loaded.mesh, loaded.camera);
    assert_eq!(m.positions[1], [12.0, 0.0, 0.0]);
    // The file's tangent (0, 1, 0), not the UVs' direction of increasing u (+X).
    assert_eq!(m.tangents[0], [0.0, 1.0, 0.0, 1.0]);
    let c = camera.expect("the file's camera");
    assert_eq!(c.eye, Vec3::new(10.5, 0.5, 6.0));
    assert!((c.target - Vec3::new(10.5, 0.5, 5.0)).length() < 1e-6);
    assert!((c.fov_y_deg - 0.5f32.to_degrees()).abs() < 1e-4);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "no-uv.glb",
            glb(&json(r#""POSITION": 0"#, 4), &bin),
            "TEXCOORD_0",
        ),
        (
            "lines.glb",
            glb(&json(all, 1), &bin),
            "no triangle primitive",
        ),
        (
            "vec4-uv.glb",
            glb(&json(r#""POSITION": 0, "TEXCOORD_0": 2"#, 4), &bin),
            "TEXCOORD_0: accessor 2 is Vec4",
        ),
        ("short.glb", glb(&json(all, 4), &bin[..50]), "buffer 0"),
        (
            "broken.gltf",
            b"{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [".to_vec(),
            "glTF",
        ),
        ("empty.glb", Vec::new(), "glTF"),
        ("cloth.fbx", b"Kaydara".to_vec(), ".obj, .gltf or .glb"),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.0.join(name);
        std::fs::write(&p, bytes).expect("write");
        let e = mesh::load(&p).map(|_| ()).expect_err(name).to_string();
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
    let e = mesh::load(dir.0.join("absent.gltf"))
        .map(|_| ())
        .expect_err("absent")
        .to_string();
    assert!(e.contains("absent.gltf"), "{e}");
}
