//! glTF 2.0 meshes (`.gltf` with its buffers, or `.glb`), over the `gltf` crate: every
//! triangle primitive of the default scene (else the first), placed by its node's world
//! transform, merged into one [`Mesh`]; and the scene's first perspective camera.
//!
//! Each primitive needs `POSITION` and `TEXCOORD_0` (the warp runs along increasing u);
//! `NORMAL` is used when present (else computed), `TANGENT` when present (else MikkTSpace,
//! the convention glTF's tangents follow). Errors name the file and the part: mesh and
//! primitive by index and name, the attribute.

use std::path::Path;

use glam::{Mat3, Mat4, Vec3, Vec4};

use super::Mesh;
use crate::config::Camera;
use crate::error::{Error, Result};

/// What a glTF file holds for a render: its triangles as one mesh and its first camera.
pub struct GltfScene {
    /// Every triangle primitive of the scene, in world space.
    pub mesh: Mesh,
    /// The first perspective camera met walking the scene (`None` without one).
    pub camera: Option<Camera>,
}

/// Vertices gathered from the primitives, in world space.
#[derive(Default)]
struct Gathered {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    all_normals: bool,
    tangents: Vec<[f32; 4]>,
    all_tangents: bool,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
    camera: Option<Camera>,
}

/// Loads the glTF (or GLB) file at `path`.
pub fn load(path: &Path) -> Result<GltfScene> {
    let gltf = gltf::Gltf::open(path).map_err(|e| Error::file(path, gltf_error(&e)))?;
    let base = path.parent();
    let buffers = gltf::import_buffers(&gltf.document, base, gltf.blob.clone())
        .map_err(|e| Error::file(path, format!("reading its buffers: {e}")))?;
    let doc = &gltf.document;
    let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) else {
        return Err(Error::file(path, "no scene"));
    };
    let mut g = Gathered {
        all_normals: true,
        all_tangents: true,
        ..Gathered::default()
    };
    for node in scene.nodes() {
        walk(path, &node, Mat4::IDENTITY, &buffers, &mut g)?;
    }
    if g.indices.is_empty() {
        return Err(Error::file(
            path,
            format!(
                "scene {} has no triangle primitive",
                scene
                    .name()
                    .map_or(scene.index().to_string(), |n| format!("'{n}'"))
            ),
        ));
    }
    let normals = g.all_normals.then_some(g.normals);
    let mut mesh = Mesh::from_parts(path, g.positions, normals, g.uvs, g.indices)?;
    if g.all_tangents {
        mesh.use_tangents(path, &g.tangents)?;
    }
    Ok(GltfScene {
        mesh,
        camera: g.camera,
    })
}

/// The message of a `gltf` error, without its debug form.
fn gltf_error(e: &gltf::Error) -> String {
    match e {
        gltf::Error::Validation(list) => {
            let parts: Vec<String> = list
                .iter()
                .take(4)
                .map(|(path, err)| format!("{}: {err}", path.as_str()))
                .collect();
            format!("not a valid glTF 2.0 file: {}", parts.join("; "))
        }
        other => format!("not a readable glTF 2.0 file: {other}"),
    }
}

/// Adds `node`'s primitives (under `parent`'s world transform) and its children's.
fn walk(
    path: &Path,
    node: &gltf::Node<'_>,
    parent: Mat4,
    buffers: &[gltf::buffer::Data],
    g: &mut Gathered,
) -> Result<()> {
    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if !world.is_finite() {
        return Err(Error::file(
            path,
            format!("node {}: its transform is not finite", node.index()),
        ));
    }
    if let (None, Some(camera)) = (&g.camera, node.camera()) {
        if let gltf::camera::Projection::Perspective(p) = camera.projection() {
            // glTF cameras look along their local -Z, +Y up.
            let eye = world.transform_point3(Vec3::ZERO);
            let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
            let c = Camera {
                eye,
                target: eye + forward,
                fov_y_deg: p.yfov().to_degrees(),
            };
            if c.validate().is_ok() {
                g.camera = Some(c);
            }
        }
    }
    if let Some(mesh) = node.mesh() {
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        for prim in mesh.primitives() {
            let part = || {
                format!(
                    "mesh {}{}, primitive {}",
                    mesh.index(),
                    mesh.name().map_or(String::new(), |n| format!(" '{n}'")),
                    prim.index()
                )
            };
            if prim.mode() != gltf::mesh::Mode::Triangles {
                return Err(Error::file(
                    path,
                    format!(
                        "{}: mode {:?}; only triangle lists are read",
                        part(),
                        prim.mode()
                    ),
                ));
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(positions) = reader.read_positions() else {
                return Err(Error::file(path, format!("{}: no POSITION", part())));
            };
            let positions: Vec<[f32; 3]> = positions.collect();
            let Some(uvs) = reader.read_tex_coords(0) else {
                return Err(Error::file(
                    path,
                    format!("{}: no TEXCOORD_0; thread tangents need UVs", part()),
                ));
            };
            let uvs: Vec<[f32; 2]> = uvs.into_f32().collect();
            let n = positions.len();
            if uvs.len() != n {
                return Err(Error::file(
                    path,
                    format!("{}: {} TEXCOORD_0 for {n} positions", part(), uvs.len()),
                ));
            }
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(i) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(Error::file(
                    path,
                    format!("{}: index {i} out of range of {n} vertices", part()),
                ));
            }
            let base = g.positions.len() as u32;
            g.positions.extend(
                positions
                    .iter()
                    .map(|p| world.transform_point3(Vec3::from(*p)).to_array()),
            );
            g.uvs.extend(uvs);
            match reader.read_normals() {
                Some(normals) => g.normals.extend(normals.map(|v| {
                    (normal_matrix * Vec3::from(v))
                        .normalize_or_zero()
                        .to_array()
                })),
                None => g.all_normals = false,
            }
            match reader.read_tangents() {
                Some(tangents) => g.tangents.extend(tangents.map(|t| {
                    let v = world
                        .transform_vector3(Vec3::from_slice(&t[..3]))
                        .normalize_or_zero();
                    Vec4::from((v, t[3])).to_array()
                })),
                None => g.all_tangents = false,
            }
            g.indices.extend(indices.iter().map(|i| i + base));
        }
    }
    for child in node.children() {
        walk(path, &child, world, buffers, g)?;
    }
    Ok(())
}
