//! Raster pass (`glsl/raster.comp`): a triangle mesh seen by a perspective camera, into the
//! G-buffer, by ray casting in compute (no draw calls, so lavapipe's timestamps stay right).
//!
//! The host bins the triangles into screen tiles of one workgroup each, by the bounding box
//! of their projected vertices widened by a pixel; a triangle reaching behind the camera
//! plane goes into every tile. Each pixel then tests only its tile's triangles.

use std::sync::Arc;

use ash::vk;
use glam::Vec3;

use super::{spirv, workgroup_2d, MAX_LOOP_ITERATIONS};
use crate::error::{Error, Result};
use crate::frame::{Commands, Pass};
use crate::gpu::pipeline::Resource;
use crate::gpu::{Buffer, ComputePipeline, Context};
use crate::layouts::{GBufferParams, GpuTriangle, GpuTriangleShading};
use crate::mesh::Mesh;

/// The mesh on the GPU, its tile bins and the pipeline that rasterises it.
pub struct RasterPass {
    pipeline: ComputePipeline,
    params: GBufferParams,
    _triangles: Buffer,
    _shading: Buffer,
    _tile_start: Buffer,
    _tile_list: Buffer,
    /// Triangle references in all tiles (a measure of the binning's work).
    pub binned: usize,
}

fn v4(v: Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}

/// Per tile of `tile` pixels (row-major, `tiles_x` per row), the triangles whose projection
/// may touch it, as offsets (`tiles + 1`) into one list.
fn bin(
    mesh: &Mesh,
    params: &GBufferParams,
    tile: [u32; 2],
    tiles_x: u32,
    tiles_y: u32,
) -> (Vec<u32>, Vec<u32>) {
    let [w, h] = [params.dims[0] as f32, params.dims[1] as f32];
    let eye = Vec3::from_slice(&params.eye_tan[..3]);
    let tan_half = params.eye_tan[3];
    let aspect = params.forward_aspect[3];
    let forward = Vec3::from_slice(&params.forward_aspect[..3]);
    let right = Vec3::from_slice(&params.right[..3]);
    let up = Vec3::from_slice(&params.up[..3]);
    let [tw, th] = [tile[0] as f32, tile[1] as f32];
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); (tiles_x * tiles_y) as usize];
    for (i, t) in mesh.indices.chunks_exact(3).enumerate() {
        let cam = [0, 1, 2].map(|k| {
            let p = Vec3::from(mesh.positions[t[k] as usize]) - eye;
            Vec3::new(p.dot(right), p.dot(up), p.dot(forward))
        });
        if cam.iter().all(|c| c.z <= 0.0) {
            continue;
        }
        let (x0, x1, y0, y1) = if cam.iter().any(|c| c.z <= 1e-6) {
            (0, tiles_x - 1, 0, tiles_y - 1)
        } else {
            // Pixel coordinates (x right, y down; pixel centres at +0.5).
            let px = cam.map(|c| {
                let ndc_x = c.x / (c.z * tan_half * aspect);
                let ndc_y = c.y / (c.z * tan_half);
                ((ndc_x + 1.0) * 0.5 * w, (1.0 - ndc_y) * 0.5 * h)
            });
            let min_x = px.iter().map(|p| p.0).fold(f32::INFINITY, f32::min) - 1.0;
            let max_x = px.iter().map(|p| p.0).fold(f32::NEG_INFINITY, f32::max) + 1.0;
            let min_y = px.iter().map(|p| p.1).fold(f32::INFINITY, f32::min) - 1.0;
            let max_y = px.iter().map(|p| p.1).fold(f32::NEG_INFINITY, f32::max) + 1.0;
            if max_x < 0.0 || max_y < 0.0 || min_x > w || min_y > h {
                continue;
            }
            let tile = |v: f32, size: f32, n: u32| ((v.max(0.0) / size) as u32).min(n - 1);
            (
                tile(min_x, tw, tiles_x),
                tile(max_x, tw, tiles_x),
                tile(min_y, th, tiles_y),
                tile(max_y, th, tiles_y),
            )
        };
        for ty in y0..=y1 {
            for tx in x0..=x1 {
                lists[(ty * tiles_x + tx) as usize].push(i as u32);
            }
        }
    }
    let mut start = Vec::with_capacity(lists.len() + 1);
    let mut list = Vec::new();
    start.push(0);
    for l in &lists {
        list.extend_from_slice(l);
        start.push(list.len() as u32);
    }
    (start, list)
}

impl RasterPass {
    /// Uploads `mesh`, bins it for the camera in `params` (dims: width, height) and binds the
    /// pipeline to write `gbuffer`.
    pub fn new(
        ctx: &Arc<Context>,
        mesh: &Mesh,
        params: GBufferParams,
        gbuffer: &Buffer,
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
                let n = |k: usize| v4(Vec3::from(mesh.normals[t[k] as usize]));
                let tg = |k: usize| mesh.tangents[t[k] as usize];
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
        let (start, list) = bin(mesh, &params, [tile_w, tile_h], tiles_x, tiles_y);
        // Each invocation loops over its tile's triangles (see MAX_LOOP_ITERATIONS).
        let densest = start.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        if densest > MAX_LOOP_ITERATIONS {
            return Err(Error::param(
                "mesh",
                format!("{} triangles", mesh.indices.len() / 3),
                format!(
                    "{densest} triangles overlap one {tile_w}x{tile_h} pixel tile; at most \
                     {MAX_LOOP_ITERATIONS} can (decimate the mesh or render it larger)"
                ),
            ));
        }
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
        let triangle_buffer = storage("raster triangles", bytemuck::cast_slice(&triangles))?;
        let shading_buffer = storage("raster shading", bytemuck::cast_slice(&shading))?;
        let start_buffer = storage("raster tile starts", bytemuck::cast_slice(&start))?;
        let list_buffer = storage("raster tile lists", bytemuck::cast_slice(&list))?;
        pipeline.bind(&[
            Resource::Buffer(gbuffer),
            Resource::Buffer(&triangle_buffer),
            Resource::Buffer(&shading_buffer),
            Resource::Buffer(&start_buffer),
            Resource::Buffer(&list_buffer),
        ])?;
        Ok(RasterPass {
            pipeline,
            params,
            _triangles: triangle_buffer,
            _shading: shading_buffer,
            _tile_start: start_buffer,
            _tile_list: list_buffer,
            binned: list.len(),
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
