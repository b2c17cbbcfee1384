//! Triangle meshes: OBJ input (`tobj`), per-vertex thread tangents from the UVs (MikkTSpace),
//! and a few generated meshes.
//!
//! The thread tangent is the MikkTSpace tangent: the direction of increasing `u` on the
//! surface, orthogonalised against the normal. `u` runs along the warp.

use std::collections::HashMap;
use std::f32::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::error::{Error, Result};

pub mod gltf;

/// An indexed triangle mesh with one normal, tangent and UV per vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// MikkTSpace tangents: unit direction of increasing u in xyz, bitangent sign in w
    /// (xyz is zero where the UVs give no direction).
    pub tangents: Vec<[f32; 4]>,
    /// Texture coordinates, v up (OBJ's convention: v = 0 is an image's bottom row; glTF's
    /// are flipped on load).
    pub uvs: Vec<[f32; 2]>,
    /// Three vertex indices per triangle, counter-clockwise seen from the normal's side.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// The mesh of the triangles of `runs`, `(first triangle, count)` each (their vertices
    /// only, renumbered; normals, tangents and UVs kept).
    pub fn part(&self, runs: &[(usize, usize)]) -> Mesh {
        let mut map: HashMap<u32, u32> = HashMap::new();
        let mut out = Mesh {
            positions: Vec::new(),
            normals: Vec::new(),
            tangents: Vec::new(),
            uvs: Vec::new(),
            indices: Vec::new(),
        };
        let triangles = runs.iter().flat_map(|&(first, count)| {
            let end = (first + count).min(self.triangle_count());
            first.min(end)..end
        });
        for i in triangles.flat_map(|t| self.indices[3 * t..3 * t + 3].to_vec()) {
            let k = *map.entry(i).or_insert_with(|| {
                let v = i as usize;
                out.positions.push(self.positions[v]);
                out.normals.push(self.normals[v]);
                out.tangents.push(self.tangents[v]);
                out.uvs.push(self.uvs[v]);
                out.positions.len() as u32 - 1
            });
            out.indices.push(k);
        }
        out
    }

    /// The box of the vertices the triangles use: `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.indices.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &i| {
                let p = Vec3::from(self.positions[i as usize]);
                (lo.min(p), hi.max(p))
            },
        )
    }

    /// Builds a mesh from positions, UVs, indices and (optionally) normals; computes the
    /// normals when absent and the tangents always. `name` names the source in errors.
    pub fn from_parts(
        name: &Path,
        positions: Vec<[f32; 3]>,
        normals: Option<Vec<[f32; 3]>>,
        uvs: Vec<[f32; 2]>,
        indices: Vec<u32>,
    ) -> Result<Mesh> {
        let bad = |m: String| Error::file(name, m);
        if positions.is_empty() || indices.is_empty() {
            return Err(bad("mesh has no triangles".into()));
        }
        if !indices.len().is_multiple_of(3) {
            return Err(bad(format!(
                "{} indices is not a whole number of triangles",
                indices.len()
            )));
        }
        if uvs.len() != positions.len() {
            return Err(bad(format!(
                "{} UVs for {} vertices",
                uvs.len(),
                positions.len()
            )));
        }
        if let Some(i) = indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(bad(format!(
                "index {i} out of range of {} vertices",
                positions.len()
            )));
        }
        if let Some(k) = positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(bad(format!(
                "vertex {k} has a non-finite position {:?}",
                positions[k]
            )));
        }
        if let Some(k) = uvs.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(bad(format!("vertex {k} has a non-finite UV {:?}", uvs[k])));
        }
        let area: f64 = indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(positions[t[k] as usize]));
                (b - a).cross(c - a).length() as f64 * 0.5
            })
            .sum();
        if !area.is_finite() || area <= 0.0 {
            return Err(bad(format!(
                "mesh is degenerate (total area {area} over {} triangles)",
                indices.len() / 3
            )));
        }
        let normals = match normals {
            Some(n) => {
                if n.len() != positions.len() {
                    return Err(bad(format!(
                        "{} normals for {} vertices",
                        n.len(),
                        positions.len()
                    )));
                }
                if let Some(k) = n.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
                    return Err(bad(format!(
                        "vertex {k} has a non-finite normal {:?}",
                        n[k]
                    )));
                }
                let computed = vertex_normals(&positions, &indices);
                n.iter()
                    .zip(&computed)
                    .map(|(v, c)| Vec3::from(*v).try_normalize().map_or(*c, |v| v.into()))
                    .collect()
            }
            None => vertex_normals(&positions, &indices),
        };
        let mut mesh = Mesh {
            positions,
            normals,
            tangents: Vec::new(),
            uvs,
            indices,
        };
        mesh.tangents = tangents(&mesh);
        Ok(mesh)
    }

    /// Replaces the MikkTSpace tangents by `given` (a file's own, one per vertex: xyz the
    /// direction of increasing u, w the bitangent sign), where finite and not zero; `name`
    /// names the source in errors.
    pub fn use_tangents(&mut self, name: &Path, given: &[[f32; 4]]) -> Result<()> {
        if given.len() != self.positions.len() {
            return Err(Error::file(
                name,
                format!(
                    "{} tangents for {} vertices",
                    given.len(),
                    self.positions.len()
                ),
            ));
        }
        for (t, g) in self.tangents.iter_mut().zip(given) {
            let v = Vec3::new(g[0], g[1], g[2]);
            if v.is_finite() && g[3].is_finite() && v.length_squared() > 0.0 {
                *t = *g;
            }
        }
        Ok(())
    }

    /// The mesh as OBJ text (positions, UVs, normals, faces), after `header` as `#` comments.
    pub fn to_obj(&self, header: &str) -> String {
        let mut s = String::new();
        for line in header.lines() {
            let _ = writeln!(s, "# {line}");
        }
        for p in &self.positions {
            let _ = writeln!(s, "v {:.6} {:.6} {:.6}", p[0], p[1], p[2]);
        }
        for t in &self.uvs {
            let _ = writeln!(s, "vt {:.6} {:.6}", t[0], t[1]);
        }
        for n in &self.normals {
            let _ = writeln!(s, "vn {:.5} {:.5} {:.5}", n[0], n[1], n[2]);
        }
        for t in self.indices.chunks_exact(3) {
            let [a, b, c] = [t[0] + 1, t[1] + 1, t[2] + 1];
            let _ = writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
        }
        s
    }
}

/// Area-weighted vertex normals, shared between vertices at the same position (so that UV
/// seams stay smooth); +z where a vertex touches only degenerate triangles.
fn vertex_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let key = |p: &[f32; 3]| p.map(|c| (c + 0.0).to_bits());
    let mut sums: HashMap<[u32; 3], Vec3> = HashMap::new();
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(positions[t[k] as usize]));
        let n = (b - a).cross(c - a);
        for &i in t {
            *sums.entry(key(&positions[i as usize])).or_default() += n;
        }
    }
    positions
        .iter()
        .map(|p| {
            sums.get(&key(p))
                .and_then(|n| n.try_normalize())
                .unwrap_or(Vec3::Z)
                .into()
        })
        .collect()
}

struct MikkGeometry<'a> {
    mesh: &'a Mesh,
    sums: Vec<Vec3>,
    signs: Vec<f32>,
}

impl bevy_mikktspace::Geometry for MikkGeometry<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.indices.len() / 3
    }

    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }

    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.indices[face * 3 + vert] as usize]
    }

    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.normals[self.mesh.indices[face * 3 + vert] as usize]
    }

    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.mesh.uvs[self.mesh.indices[face * 3 + vert] as usize]
    }

    fn set_tangent(
        &mut self,
        tangent_space: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        // A corner MikkTSpace leaves without a value (a degenerate face without neighbours)
        // gets the reference implementation's default frame, as the C library writes.
        let tangent = tangent_space.unwrap_or_default().tangent_encoded();
        let i = self.mesh.indices[face * 3 + vert] as usize;
        let t = Vec3::new(tangent[0], tangent[1], tangent[2]);
        if t.is_finite() {
            self.sums[i] += t;
        }
        self.signs[i] = tangent[3];
    }
}

/// MikkTSpace tangents per vertex. MikkTSpace answers per face corner; corners of one vertex
/// that get different tangents (a vertex shared across a tangent-space split) are averaged.
fn tangents(mesh: &Mesh) -> Vec<[f32; 4]> {
    let mut g = MikkGeometry {
        mesh,
        sums: vec![Vec3::ZERO; mesh.positions.len()],
        signs: vec![1.0; mesh.positions.len()],
    };
    // Infallible: the error type has no variants.
    let _ = bevy_mikktspace::generate_tangents::<_, bevy_mikktspace::StdOps>(&mut g);
    let mut t: Vec<Vec3> = g
        .sums
        .iter()
        .map(|t| t.try_normalize().unwrap_or(Vec3::ZERO))
        .collect();
    weld_seams(mesh, &mut t);
    t.iter()
        .zip(&g.signs)
        .map(|(t, s)| [t.x, t.y, t.z, *s])
        .collect()
}

/// Across a UV seam where the texture wraps (vertices at one position with one normal but
/// different UVs), MikkTSpace sees only one side per vertex. Where the tangents of such
/// vertices agree (within 25 degrees), gives them all their mean, so that the thread
/// direction is continuous across the wrap; tangents that disagree (a real discontinuity of
/// the mapping) are kept.
fn weld_seams(mesh: &Mesh, tangents: &mut [Vec3]) {
    let key = |i: usize| {
        let p = mesh.positions[i].map(|c| (c + 0.0).to_bits());
        let n = mesh.normals[i].map(|c| (c + 0.0).to_bits());
        [p[0], p[1], p[2], n[0], n[1], n[2]]
    };
    let mut groups: HashMap<[u32; 6], Vec<usize>> = HashMap::new();
    for i in 0..mesh.positions.len() {
        groups.entry(key(i)).or_default().push(i);
    }
    let cos_max = 25f32.to_radians().cos();
    for members in groups.values().filter(|m| m.len() > 1) {
        let first = tangents[members[0]];
        let agree = members.iter().all(|&i| tangents[i].dot(first) > cos_max);
        if !agree {
            continue;
        }
        let sum: Vec3 = members.iter().map(|&i| tangents[i]).sum();
        if let Some(mean) = sum.try_normalize() {
            for &i in members {
                tangents[i] = mean;
            }
        }
    }
}

/// Refuses a face (`f` line) of fewer than three vertices, which the OBJ reader would drop
/// silently, naming its line.
fn check_faces(path: &Path, bytes: &[u8]) -> Result<()> {
    for (k, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = String::from_utf8_lossy(line);
        let mut words = line.split_whitespace();
        if words.next() == Some("f") {
            let corners = words.take_while(|w| !w.starts_with('#')).count();
            if corners < 3 {
                return Err(Error::file_at(
                    path,
                    k + 1,
                    "",
                    format!("a face of {corners} vertices; faces need at least 3"),
                ));
            }
        }
    }
    Ok(())
}

/// Loads an OBJ file (all its objects as one mesh), triangulating polygons. The file must
/// have UVs; normals are computed when absent. Errors name the file.
pub fn load_obj(path: impl AsRef<Path>) -> Result<Mesh> {
    load_obj_parts(path.as_ref()).map(|(m, _)| m)
}

/// [`load_obj`], with each object's or group's material name (from the materials of its
/// `mtllib` files, read beside it; an absent or unreadable one leaves the names out).
fn load_obj_parts(path: &Path) -> Result<(Mesh, Vec<MaterialPart>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    check_faces(path, &bytes)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let (models, materials) =
        tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |mtl| {
            // Only the materials' names are used; a missing library leaves them out.
            Ok(tobj::load_mtl(dir.join(mtl)).unwrap_or_default())
        })
        .map_err(|e| Error::file(path, format!("not a valid OBJ file: {e}")))?;
    let materials = materials.unwrap_or_default();
    let mut parts: Vec<MaterialPart> = Vec::new();
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut indices = Vec::new();
    let mut all_normals = true;
    for model in &models {
        let m = &model.mesh;
        if m.indices.is_empty() {
            continue;
        }
        let n = m.positions.len() / 3;
        if m.texcoords.len() != 2 * n {
            return Err(Error::file(
                path,
                format!(
                    "object '{}' has no texture coordinates (vt); tangents need UVs",
                    model.name
                ),
            ));
        }
        let base = positions.len() as u32;
        positions.extend(m.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
        uvs.extend(m.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]));
        if m.normals.len() == 3 * n {
            normals.extend(m.normals.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
        } else {
            all_normals = false;
        }
        let name = m
            .material_id
            .and_then(|k| materials.get(k))
            .map(|mat| mat.name.clone());
        parts.push((name, indices.len() / 3, m.indices.len() / 3));
        indices.extend(m.indices.iter().map(|i| i + base));
    }
    let normals = (all_normals && !normals.is_empty()).then_some(normals);
    let mesh = Mesh::from_parts(path, positions, normals, uvs, indices)?;
    Ok((mesh, parts))
}

/// A run of a mesh's triangles with one material: `(name, first triangle, count)`.
pub type MaterialPart = (Option<String>, usize, usize);

/// A mesh file as loaded: the mesh, the file's camera (a glTF scene's first), and what was
/// left out of it, one line each.
pub struct LoadedMesh {
    /// Every triangle, in world space.
    pub mesh: Mesh,
    /// The triangles' materials by name, in runs covering every triangle in order (an OBJ's
    /// `usemtl` names from its `mtllib`, a glTF primitive's material name).
    pub parts: Vec<MaterialPart>,
    /// The file's own camera.
    pub camera: Option<crate::config::Camera>,
    /// Its aspect ratio (width / height), where the file gives one (a glTF camera's
    /// `aspectRatio`): the image's shape when no size is asked for.
    pub camera_aspect: Option<f32>,
    /// Parts left out (a glTF primitive of lines, say), for the caller to print.
    pub notes: Vec<String>,
}

/// Loads a mesh file by its extension: OBJ ([`load_obj`]), or glTF 2.0 `.gltf`/`.glb`
/// ([`gltf::load`], with the scene's first camera). Errors name the file.
pub fn load(path: impl AsRef<Path>) -> Result<LoadedMesh> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "obj" => {
            let (mesh, parts) = load_obj_parts(path)?;
            Ok(LoadedMesh {
                mesh,
                parts,
                camera: None,
                camera_aspect: None,
                notes: Vec::new(),
            })
        }
        "gltf" | "glb" => {
            let g = gltf::load(path)?;
            Ok(LoadedMesh {
                mesh: g.mesh,
                parts: g.parts,
                camera: g.camera,
                camera_aspect: g.camera_aspect,
                notes: g.notes,
            })
        }
        _ => Err(Error::file(
            path,
            "not a mesh file this reads: .obj, .gltf or .glb",
        )),
    }
}

fn generated(name: &str) -> PathBuf {
    PathBuf::from(format!("<generated {name}>"))
}

/// The square [-1, 1]^2 in the plane z = 0, normal +z, as an `n` x `n` grid of quads;
/// u = (x + 1) / 2, v = (y + 1) / 2 (v up, as OBJ's), so the tangent is +x.
pub fn uv_plane(n: u32) -> Mesh {
    let n = n.max(1);
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            positions.push([2.0 * u - 1.0, 1.0 - 2.0 * v, 0.0]);
            uvs.push([u, 1.0 - v]);
        }
    }
    let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
    Mesh::from_parts(
        &generated("plane"),
        positions,
        Some(normals),
        uvs,
        grid_indices(n, n),
    )
    .expect("the plane is a valid mesh")
}

/// Indices of a `(cols + 1) x (rows + 1)` vertex grid, row-major with rows going down (-y),
/// counter-clockwise seen from +z.
fn grid_indices(cols: u32, rows: u32) -> Vec<u32> {
    let w = cols + 1;
    let mut idx = Vec::new();
    for j in 0..rows {
        for i in 0..cols {
            let a = j * w + i;
            let (b, c, d) = (a + 1, a + w, a + w + 1);
            idx.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    idx
}

/// The unit sphere at the origin with `lat` rings and `lon` segments:
/// p = (sin t cos f, cos t, sin t sin f) for t in [0, pi], f in [0, 2 pi], u = f / (2 pi),
/// v = 1 - t / pi (v up, as OBJ's); analytic normals. The tangent is d p / d f:
/// (-sin f, 0, cos f).
pub fn uv_sphere(lat: u32, lon: u32) -> Mesh {
    let (lat, lon) = (lat.max(2), lon.max(3));
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for j in 0..=lat {
        let v = j as f32 / lat as f32;
        let t = v * PI;
        for i in 0..=lon {
            let u = i as f32 / lon as f32;
            // The seam's two columns get bit-identical positions.
            let f = (i % lon) as f32 / lon as f32 * 2.0 * PI;
            positions.push([t.sin() * f.cos(), t.cos(), t.sin() * f.sin()]);
            uvs.push([u, 1.0 - v]);
        }
    }
    let normals = positions.clone();
    // Rows go down from the north pole; seen from outside, f increases clockwise around +y,
    // so reverse the grid's winding.
    let mut indices = grid_indices(lon, lat);
    for t in indices.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    Mesh::from_parts(&generated("sphere"), positions, Some(normals), uvs, indices)
        .expect("the sphere is a valid mesh")
}

/// Height of the draped cloth z = h(x, y) on [-1.2, 1.2] x [-1, 1] (the built-in drape's
/// surface) and its gradient.
fn drape_height(x: f32, y: f32) -> (f32, f32, f32) {
    let fold = 0.5 + 0.5 * (1.0 - y);
    let phase = 5.0 * x + 0.6 * (2.0 * y).sin();
    let h = 0.15 * fold * phase.sin() - 0.1 * y * y;
    let dh_dx = 0.15 * fold * 5.0 * phase.cos();
    let dh_dy = -0.075 * phase.sin() + 0.15 * fold * phase.cos() * 1.2 * (2.0 * y).cos() - 0.2 * y;
    (h, dh_dx, dh_dy)
}

/// A hanging cloth with vertical folds as a `cols` x `rows` grid over [-1.2, 1.2] x [-1, 1]:
/// the built-in drape's surface, u = (x + 1.2) / 2.4 along the warp (across the folds),
/// v = (y + 1) / 2 (v up, as OBJ's), analytic normals. `assets/meshes/drape.obj` is `drape(40, 30)`.
pub fn drape(cols: u32, rows: u32) -> Mesh {
    let (cols, rows) = (cols.max(1), rows.max(1));
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    for j in 0..=rows {
        for i in 0..=cols {
            let (u, v) = (i as f32 / cols as f32, j as f32 / rows as f32);
            let (x, y) = (2.4 * u - 1.2, 1.0 - 2.0 * v);
            let (h, hx, hy) = drape_height(x, y);
            positions.push([x, y, h]);
            normals.push(Vec3::new(-hx, -hy, 1.0).normalize().into());
            uvs.push([u, 1.0 - v]);
        }
    }
    Mesh::from_parts(
        &generated("drape"),
        positions,
        Some(normals),
        uvs,
        grid_indices(cols, rows),
    )
    .expect("the drape is a valid mesh")
}

/// The header of `assets/meshes/drape.obj`.
pub const DRAPE_OBJ_HEADER: &str =
    "Draped cloth for sgcloth: a 40 x 30 grid over [-1.2, 1.2] x [-1, 1] with vertical folds,
z = h(x, y) as in glsl/gbuffer.comp, u along the warp (across the folds), v up.
Generated by sgcloth::mesh::drape(40, 30).to_obj(DRAPE_OBJ_HEADER); regenerate with
  SGCLOTH_WRITE_DRAPE=1 cargo test --test it mesh::bundled_drape_matches_its_generator";
