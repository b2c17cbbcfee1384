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
    /// That camera's aspect ratio (width / height), where the file gives one.
    pub camera_aspect: Option<f32>,
    /// What was left out (primitives of points or lines), one line each.
    pub notes: Vec<String>,
    /// The triangles' material names, per primitive ([`super::MaterialPart`]).
    pub parts: Vec<super::MaterialPart>,
}

/// Deepest node hierarchy walked: a file whose nodes nest deeper (or loop, which glTF
/// forbids) is refused.
const MAX_NODE_DEPTH: usize = 256;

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
    camera_aspect: Option<f32>,
    notes: Vec<String>,
    parts: Vec<super::MaterialPart>,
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
        walk(path, &node, Mat4::IDENTITY, &buffers, &mut g, 0)?;
    }
    if g.indices.is_empty() || g.positions.len() > u32::MAX as usize {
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
        camera_aspect: g.camera_aspect,
        notes: g.notes,
        parts: g.parts,
    })
}

/// Checks that `accessor` (of `what`) can be read as `dimensions` of one of `types`: not
/// empty, strided no tighter than its elements (the `gltf` crate asserts these).
fn check_accessor(
    accessor: &gltf::Accessor<'_>,
    what: &str,
    dimensions: gltf::accessor::Dimensions,
    types: &[gltf::accessor::DataType],
) -> std::result::Result<(), String> {
    if accessor.count() == 0 {
        return Err(format!("{what}: accessor {} is empty", accessor.index()));
    }
    if accessor.dimensions() != dimensions || !types.contains(&accessor.data_type()) {
        return Err(format!(
            "{what}: accessor {} is {:?} of {:?}, expected {dimensions:?} of {types:?}",
            accessor.index(),
            accessor.dimensions(),
            accessor.data_type()
        ));
    }
    if let Some(view) = accessor.view() {
        let element = accessor.size();
        if view.stride().is_some_and(|s| s < element) {
            return Err(format!(
                "{what}: accessor {}'s stride is below its {element}-byte elements",
                accessor.index()
            ));
        }
    }
    Ok(())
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
    depth: usize,
) -> Result<()> {
    if depth > MAX_NODE_DEPTH {
        return Err(Error::file(
            path,
            format!(
                "node {}: the node hierarchy is deeper than {MAX_NODE_DEPTH} (or loops)",
                node.index()
            ),
        ));
    }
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
                g.camera_aspect = p.aspect_ratio().filter(|a| a.is_finite() && *a > 0.0);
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
                g.notes.push(format!(
                    "{}: {}: mode {:?} left out (only triangle lists are read)",
                    path.display(),
                    part(),
                    prim.mode()
                ));
                continue;
            }
            let bad = |m: String| Error::file(path, format!("{}: {m}", part()));
            use gltf::accessor::{DataType as T, Dimensions as D};
            use gltf::Semantic;
            let Some(pos) = prim.get(&Semantic::Positions) else {
                return Err(bad("no POSITION".into()));
            };
            check_accessor(&pos, "POSITION", D::Vec3, &[T::F32]).map_err(bad)?;
            let Some(uv) = prim.get(&Semantic::TexCoords(0)) else {
                return Err(bad("no TEXCOORD_0; thread tangents need UVs".into()));
            };
            check_accessor(&uv, "TEXCOORD_0", D::Vec2, &[T::F32, T::U8, T::U16]).map_err(bad)?;
            let normal = prim.get(&Semantic::Normals);
            if let Some(a) = &normal {
                check_accessor(a, "NORMAL", D::Vec3, &[T::F32]).map_err(bad)?;
            }
            let tangent = prim.get(&Semantic::Tangents);
            if let Some(a) = &tangent {
                check_accessor(a, "TANGENT", D::Vec4, &[T::F32]).map_err(bad)?;
            }
            if let Some(a) = prim.indices() {
                check_accessor(&a, "indices", D::Scalar, &[T::U8, T::U16, T::U32]).map_err(bad)?;
            }
            let unreadable = |what: &str| bad(format!("{what} lies outside its buffer"));
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| unreadable("POSITION"))?
                .collect();
            let n = positions.len();
            // glTF's v runs down from the image's top row; the mesh's (OBJ's) runs up.
            let uvs: Vec<[f32; 2]> = reader
                .read_tex_coords(0)
                .ok_or_else(|| unreadable("TEXCOORD_0"))?
                .into_f32()
                .map(|[u, v]| [u, 1.0 - v])
                .collect();
            let count = |what: &str, k: usize| {
                if k == n {
                    Ok(())
                } else {
                    Err(bad(format!("{k} {what} for {n} positions")))
                }
            };
            count("TEXCOORD_0", uvs.len())?;
            let indices: Vec<u32> = match prim.indices() {
                Some(_) => reader
                    .read_indices()
                    .ok_or_else(|| unreadable("indices"))?
                    .into_u32()
                    .collect(),
                None => (0..n as u32).collect(),
            };
            if !indices.len().is_multiple_of(3) {
                return Err(bad(format!(
                    "{} indices is not a whole number of triangles",
                    indices.len()
                )));
            }
            if let Some(i) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(bad(format!("index {i} out of range of {n} vertices")));
            }
            let normals: Option<Vec<[f32; 3]>> = match normal {
                Some(_) => Some(
                    reader
                        .read_normals()
                        .ok_or_else(|| unreadable("NORMAL"))?
                        .collect(),
                ),
                None => None,
            };
            let tangents: Option<Vec<[f32; 4]>> = match tangent {
                Some(_) => Some(
                    reader
                        .read_tangents()
                        .ok_or_else(|| unreadable("TANGENT"))?
                        .collect(),
                ),
                None => None,
            };
            let base = g.positions.len() as u32;
            g.positions.extend(
                positions
                    .iter()
                    .map(|p| world.transform_point3(Vec3::from(*p)).to_array()),
            );
            g.uvs.extend(uvs);
            match normals {
                Some(normals) => {
                    count("NORMAL", normals.len())?;
                    g.normals.extend(normals.iter().map(|v| {
                        (normal_matrix * Vec3::from(*v))
                            .normalize_or_zero()
                            .to_array()
                    }));
                }
                None => g.all_normals = false,
            }
            match tangents {
                Some(tangents) => {
                    count("TANGENT", tangents.len())?;
                    g.tangents.extend(tangents.iter().map(|t| {
                        let v = world
                            .transform_vector3(Vec3::from_slice(&t[..3]))
                            .normalize_or_zero();
                        Vec4::from((v, t[3])).to_array()
                    }));
                }
                None => g.all_tangents = false,
            }
            let name = prim.material().name().map(str::to_string);
            g.parts.push((name, g.indices.len() / 3, indices.len() / 3));
            g.indices.extend(indices.iter().map(|i| i + base));
        }
    }
    for child in node.children() {
        walk(path, &child, world, buffers, g, depth + 1)?;
    }
    Ok(())
}
