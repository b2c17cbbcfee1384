//! Raster pass (`glsl/raster.comp`): a triangle mesh seen by a perspective camera, into the
//! G-buffer, by ray casting in compute (no draw calls, so lavapipe's timestamps stay right).
//!
//! The host bins the triangles on two levels by the bounding box of their projected
//! vertices: a small triangle (its box holds at most [`SMALL_TRIANGLE_PIXELS`] pixel centres)
//! goes into the list of each pixel whose centre its box holds (widened by
//! [`BIN_SLACK_PIXELS`]); a larger one, or one reaching behind the camera plane, into the list
//! of each screen tile (one workgroup) its box touches. Each pixel's ray then tests its own
//! list and its tile's: about the triangles that can cover its centre, so that a mesh of a
//! million triangles costs tens of tests per pixel rather than the thousand of a tile.

use std::sync::Arc;

use ash::vk;
use glam::Vec3;

use super::gbuffer::TextureImages;
use super::{spirv, workgroup_2d, MAX_LOOP_ITERATIONS};
use crate::error::{Error, Result};
use crate::frame::{Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, ComputePipeline, Context};
use crate::layouts::{GBufferParams, GpuTriangle, GpuTriangleShading};
use crate::mesh::Mesh;

/// Largest number of pixel centres in a triangle's projected box for it to be binned per
/// pixel; larger triangles are binned per tile.
pub const SMALL_TRIANGLE_PIXELS: u32 = 16;

/// How far, in pixels, a triangle's projected box is widened before the pixel centres in it
/// are taken: the host's projection and the shader's rays round differently (and the ray
/// test has a barycentric slack), so a centre just outside the box may still hit.
pub const BIN_SLACK_PIXELS: f32 = 0.05;

/// The mesh on the GPU, its bins and the pipeline that rasterises it.
pub struct RasterPass {
    pipeline: ComputePipeline,
    params: GBufferParams,
    _buffers: Vec<Buffer>,
    /// Triangle references in all bins (a measure of the binning's work).
    pub binned: usize,
}

fn v4(v: Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}

/// Lists of triangle indices per cell, as offsets (`cells + 1`) into one list, filled by
/// counting first (no list per cell).
struct Bins {
    start: Vec<u32>,
    list: Vec<u32>,
}

/// Most triangle references the bins of one mesh may hold (128 MiB of indices, what one
/// storage buffer holds on lavapipe).
pub const MAX_BIN_ENTRIES: u64 = 1 << 25;

/// The number of `(cell, triangle)` entries per cell.
fn count<I: Iterator<Item = (u32, u32)>>(cells: usize, entries: I) -> Vec<u64> {
    let mut counts = vec![0u64; cells];
    for (c, _) in entries {
        counts[c as usize] += 1;
    }
    counts
}

impl Bins {
    /// The bins of `counts` ([`count`]), filled from `entries` (the same entries again, in the
    /// same order, so each cell's triangles keep their index order); at most
    /// [`MAX_BIN_ENTRIES`] in all (checked by the caller).
    fn fill<I: Iterator<Item = (u32, u32)>>(counts: &[u64], entries: I) -> Bins {
        let mut start = Vec::with_capacity(counts.len() + 1);
        start.push(0u32);
        let mut total = 0u32;
        for &c in counts {
            total += c as u32;
            start.push(total);
        }
        let cells = counts.len();
        let mut fill = start.clone();
        let mut list = vec![0u32; start[cells] as usize];
        for (c, t) in entries {
            let at = &mut fill[c as usize];
            list[*at as usize] = t;
            *at += 1;
        }
        Bins { start, list }
    }
}

/// Where a triangle goes: the pixel centres of its box (columns, rows, inclusive), the
/// tiles of its box, or nowhere (behind the camera, off screen, between pixel centres).
#[derive(Clone, Copy)]
enum Footprint {
    Pixels([u32; 4]),
    Tiles([u32; 4]),
    None,
}

/// Each triangle's [`Footprint`] for the camera in `params`, with `tile` pixels per tile.
fn footprints(mesh: &Mesh, params: &GBufferParams, tile: [u32; 2]) -> Vec<Footprint> {
    let [wi, hi] = [params.dims[0], params.dims[1]];
    let [w, h] = [wi as f32, hi as f32];
    let eye = Vec3::from_slice(&params.eye_tan[..3]);
    let tan_half = params.eye_tan[3];
    let aspect = params.forward_aspect[3];
    let forward = Vec3::from_slice(&params.forward_aspect[..3]);
    let right = Vec3::from_slice(&params.right[..3]);
    let up = Vec3::from_slice(&params.up[..3]);
    let [tiles_x, tiles_y] = [wi.div_ceil(tile[0]), hi.div_ceil(tile[1])];
    let all_tiles = Footprint::Tiles([0, tiles_x - 1, 0, tiles_y - 1]);
    // Camera space of every vertex once.
    let cam: Vec<Vec3> = mesh
        .positions
        .iter()
        .map(|p| {
            let p = Vec3::from(*p) - eye;
            Vec3::new(p.dot(right), p.dot(up), p.dot(forward))
        })
        .collect();
    mesh.indices
        .chunks_exact(3)
        .map(|t| {
            let c = [0, 1, 2].map(|k| cam[t[k] as usize]);
            if c.iter().all(|c| c.z <= 0.0) {
                return Footprint::None;
            }
            if c.iter().any(|c| c.z <= 1e-6) {
                return all_tiles;
            }
            // Pixel coordinates (x right, y down; pixel centres at +0.5).
            let px = c.map(|c| {
                let ndc_x = c.x / (c.z * tan_half * aspect);
                let ndc_y = c.y / (c.z * tan_half);
                ((ndc_x + 1.0) * 0.5 * w, (1.0 - ndc_y) * 0.5 * h)
            });
            let s = BIN_SLACK_PIXELS;
            let min_x = px.iter().map(|p| p.0).fold(f32::INFINITY, f32::min) - s;
            let max_x = px.iter().map(|p| p.0).fold(f32::NEG_INFINITY, f32::max) + s;
            let min_y = px.iter().map(|p| p.1).fold(f32::INFINITY, f32::min) - s;
            let max_y = px.iter().map(|p| p.1).fold(f32::NEG_INFINITY, f32::max) + s;
            if !(max_x >= 0.0 && max_y >= 0.0 && min_x <= w && min_y <= h) {
                return Footprint::None;
            }
            // The pixel centres i + 0.5 within [min, max], clamped to the image.
            let first = |v: f32, n: u32| ((v - 0.5).ceil().max(0.0) as u32).min(n);
            let last = |v: f32, n: u32| (v - 0.5).floor().clamp(-1.0, n as f32 - 1.0);
            let (x0, y0) = (first(min_x, wi), first(min_y, hi));
            let (x1, y1) = (last(max_x, wi), last(max_y, hi));
            if x1 < x0 as f32 || y1 < y0 as f32 {
                return Footprint::None;
            }
            let (x1, y1) = (x1 as u32, y1 as u32);
            let centres = (x1 - x0 + 1) as u64 * (y1 - y0 + 1) as u64;
            if centres <= SMALL_TRIANGLE_PIXELS as u64 {
                Footprint::Pixels([x0, x1, y0, y1])
            } else {
                Footprint::Tiles([x0 / tile[0], x1 / tile[0], y0 / tile[1], y1 / tile[1]])
            }
        })
        .collect()
}

impl RasterPass {
    /// Uploads `mesh`, bins it for the camera in `params` (dims: width, height) and binds the
    /// pipeline to write `gbuffer`.
    pub fn new(
        ctx: &Arc<Context>,
        mesh: &Mesh,
        params: GBufferParams,
        gbuffer: &Buffer,
        textures: &TextureImages,
    ) -> Result<Self> {
        let position = |i: u32| Vec3::from(mesh.positions[i as usize]);
        let triangles: Vec<GpuTriangle> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| {
                let p0 = position(t[0]);
                GpuTriangle {
                    p0: v4(p0),
                    e1: v4(position(t[1]) - p0),
                    e2: v4(position(t[2]) - p0),
                }
            })
            .collect();
        let shading: Vec<GpuTriangleShading> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| {
                // The UV rides in the w components: u with the normal, v with the tangent.
                let uv = |k: usize| mesh.uvs[t[k] as usize];
                let n = |k: usize| {
                    let n = mesh.normals[t[k] as usize];
                    [n[0], n[1], n[2], uv(k)[0]]
                };
                let tg = |k: usize| {
                    let g = mesh.tangents[t[k] as usize];
                    [g[0], g[1], g[2], uv(k)[1]]
                };
                GpuTriangleShading {
                    n0: n(0),
                    n1: n(1),
                    n2: n(2),
                    t0: tg(0),
                    t1: tg(1),
                    t2: tg(2),
                }
            })
            .collect();
        // One tile per workgroup.
        let pipeline = ComputePipeline::new(ctx, "raster", spirv::RASTER, &workgroup_2d())?;
        let [tile_w, tile_h, _] = pipeline.pipeline().local_size();
        let [tiles_x, tiles_y, _] =
            pipeline
                .pipeline()
                .groups_for([params.dims[0], params.dims[1], 1]);
        let (w, h) = (params.dims[0], params.dims[1]);
        let feet = footprints(mesh, &params, [tile_w, tile_h]);
        let each = |want_pixels: bool| {
            let feet = &feet;
            move || {
                feet.iter().enumerate().flat_map(move |(i, f)| {
                    let (r, row) = match (*f, want_pixels) {
                        (Footprint::Pixels(r), true) => (r, w),
                        (Footprint::Tiles(r), false) => (r, tiles_x),
                        _ => ([1, 0, 1, 0], 0),
                    };
                    (r[2]..=r[3])
                        .flat_map(move |y| (r[0]..=r[1]).map(move |x| (y * row + x, i as u32)))
                })
            }
        };
        // Counted first: each invocation loops over its pixel's and its tile's triangles (see
        // MAX_LOOP_ITERATIONS), and the lists must fit one buffer, before any list is made.
        let pixel_counts = count((w * h) as usize, each(true)());
        let tile_counts = count((tiles_x * tiles_y) as usize, each(false)());
        let densest = (0..(w * h) as usize)
            .map(|k| {
                let (x, y) = (k as u32 % w, k as u32 / w);
                pixel_counts[k] + tile_counts[((y / tile_h) * tiles_x + x / tile_w) as usize]
            })
            .max()
            .unwrap_or(0);
        let triangles_shown = format!("{} triangles", mesh.indices.len() / 3);
        if densest > MAX_LOOP_ITERATIONS as u64 {
            return Err(Error::param(
                "mesh",
                triangles_shown,
                format!(
                    "{densest} triangles may cover one pixel; at most {MAX_LOOP_ITERATIONS} can \
                     (decimate the mesh, render it larger, or move the camera out of it: \
                     triangles crossing the eye's plane are tested by every pixel)"
                ),
            ));
        }
        let entries: u64 = pixel_counts.iter().chain(&tile_counts).sum();
        if entries > MAX_BIN_ENTRIES {
            return Err(Error::param(
                "mesh",
                triangles_shown,
                format!(
                    "its bins would hold {entries} triangle references for this camera, more \
                     than the {MAX_BIN_ENTRIES} one buffer takes (decimate the mesh or render \
                     it smaller)"
                ),
            ));
        }
        let pixels = Bins::fill(&pixel_counts, each(true)());
        let tiles = Bins::fill(&tile_counts, each(false)());
        let mut params = params;
        params.dims[2] = triangles.len() as u32;
        params.dims[3] = tiles_x;
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let storage = |name: &str, bytes: &[u8]| -> Result<Buffer> {
            if bytes.is_empty() {
                Buffer::with_data(ctx, name, &[0u32], usage)
            } else {
                Buffer::with_data(ctx, name, bytes, usage)
            }
        };
        let buffers = vec![
            storage("raster triangles", bytemuck::cast_slice(&triangles))?,
            storage("raster shading", bytemuck::cast_slice(&shading))?,
            storage("raster tile starts", bytemuck::cast_slice(&tiles.start))?,
            storage("raster tile lists", bytemuck::cast_slice(&tiles.list))?,
            storage("raster pixel starts", bytemuck::cast_slice(&pixels.start))?,
            storage("raster pixel lists", bytemuck::cast_slice(&pixels.list))?,
        ];
        let names = [
            "TriangleBuf",
            "ShadingBuf",
            "TileStartBuf",
            "TileListBuf",
            "PixelStartBuf",
            "PixelListBuf",
        ];
        let mut bound = vec![("GBufferBuf", Resource::Buffer(gbuffer))];
        bound.extend(names.into_iter().zip(buffers.iter().map(Resource::Buffer)));
        bound.push(("albedo_texture", Resource::Sampled(&textures.albedo)));
        bound.push(("rotation_texture", Resource::Sampled(&textures.rotation)));
        pipeline.bind(&bound)?;
        Ok(RasterPass {
            pipeline,
            params,
            binned: tiles.list.len() + pixels.list.len(),
            _buffers: buffers,
        })
    }
}

impl Pass for RasterPass {
    const NAME: &'static str = "raster";

    fn record(&self, c: &Commands<'_>) {
        self.pipeline.dispatch_threads(
            c.cmd,
            [self.params.dims[0], self.params.dims[1], 1],
            bytemuck::bytes_of(&self.params),
        );
    }
}
