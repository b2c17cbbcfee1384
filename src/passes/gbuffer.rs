//! G-buffer pass (`glsl/gbuffer.comp`): built-in shapes seen by a perspective camera, a mesh
//! rasterised by [`super::raster`], or a G-buffer given by the user, in one host-visible
//! buffer the shade pass reads. Shapes and meshes sample the object's textures
//! ([`SurfaceTextures`], `glsl/include/surface_texture.glsl`) as they write each texel.

use std::sync::Arc;

use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;

use super::raster::RasterPass;
use super::{spirv, workgroup_2d};
use crate::error::{Error, Result};
use crate::frame::{Commands, Pass, Recorder};
use crate::gpu::pipeline::Resource;
use crate::gpu::Image;
use crate::gpu::{Buffer, ComputePipeline, Context};
use crate::layouts::{GBufferParams, GpuGBufferTexel};
use crate::mesh::Mesh;
use crate::texture::{SurfaceTextures, Texture};

use crate::config::{Camera, Shape};

/// The shape's id in `glsl/gbuffer.comp` (`dims.z`).
fn shape_id(shape: Shape) -> u32 {
    match shape {
        Shape::Sphere => 0,
        Shape::Drape => 1,
    }
}

/// The pass parameters of `camera` for a `width` x `height` image; `dims.z` = `id`, the
/// object's `textures`.
pub(crate) fn camera_params(
    camera: &Camera,
    id: u32,
    width: u32,
    height: u32,
    textures: &TextureImages,
) -> Result<GBufferParams> {
    camera.validate()?;
    let forward = (camera.target - camera.eye).normalize();
    let world_up = if forward.y.abs() > 0.999 {
        Vec3::Z
    } else {
        Vec3::Y
    };
    let right = forward.cross(world_up).normalize();
    let up = right.cross(forward);
    let tan_half = (camera.fov_y_deg.to_radians() * 0.5).tan();
    let eye = camera.eye;
    Ok(GBufferParams {
        eye_tan: [eye.x, eye.y, eye.z, tan_half],
        forward_aspect: [
            forward.x,
            forward.y,
            forward.z,
            width as f32 / height as f32,
        ],
        right: [right.x, right.y, right.z, 0.0],
        up: [up.x, up.y, up.z, 0.0],
        dims: [width, height, id, 0],
        texture: textures.params,
    })
}

/// Where the G-buffer comes from.
#[derive(Clone, Debug)]
pub enum GBufferInput {
    /// A built-in shape seen by a camera, generated on the GPU.
    Shape(Shape, Camera),
    /// Texels given by the user (row-major, row 0 at the top); the background is black.
    Texels(Vec<GpuGBufferTexel>),
    /// Texels saved from a render (`render --save-gbuffer`): as [`GBufferInput::Texels`],
    /// but its background texels with a view show the map along it, as in that render.
    Rendered(Vec<GpuGBufferTexel>),
    /// A mesh (world space) seen by a camera, rasterised on the GPU.
    Mesh(Mesh, Camera),
}

impl GBufferInput {
    /// Whether its texels come with UVs that textures can follow: shapes and meshes, not
    /// given G-buffers.
    pub fn has_uvs(&self) -> bool {
        matches!(self, GBufferInput::Shape(..) | GBufferInput::Mesh(..))
    }
}

/// A camera move of one G-buffer, made and not yet applied
/// ([`GBufferPass::prepare_camera`]).
pub enum CameraMove {
    /// A shape's new camera parameters.
    Shape(GBufferParams),
    /// A mesh binned for the new camera.
    Mesh(Box<RasterPass>),
}

/// An object's textures on the GPU, as the shape and raster passes bind them: a 1 x 1
/// placeholder for a texture it lacks.
pub struct TextureImages {
    /// The albedo texture (or placeholder).
    pub albedo: Image,
    /// The rotation texture (or placeholder).
    pub rotation: Image,
    /// `GBufferParams::texture`: repetitions of u and v, albedo given, rotation given.
    pub params: [f32; 4],
}

impl TextureImages {
    /// Uploads `textures` (none: two placeholders, nothing sampled).
    pub fn new(ctx: &Arc<Context>, textures: Option<&SurfaceTextures>) -> Result<Self> {
        let upload = |name: &str, t: Option<&Texture>| -> Result<Image> {
            let placeholder = [(1, 1, &[[0.0f32; 4]][..])];
            match t {
                Some(t) => {
                    let levels: Vec<(u32, u32, &[[f32; 4]])> = t
                        .levels
                        .iter()
                        .map(|l| (l.width, l.height, l.texels.as_slice()))
                        .collect();
                    Image::mipmapped(ctx, name, &levels)
                }
                None => Image::mipmapped(ctx, name, &placeholder),
            }
        };
        let albedo = textures.and_then(|t| t.albedo.as_ref());
        let rotation = textures.and_then(|t| t.rotation.as_ref());
        let scale = textures.map_or([1.0; 2], |t| t.scale);
        Ok(TextureImages {
            albedo: upload("albedo texture", albedo)?,
            rotation: upload("rotation texture", rotation)?,
            params: [
                scale[0],
                scale[1],
                f32::from(u8::from(albedo.is_some())),
                f32::from(u8::from(rotation.is_some())),
            ],
        })
    }
}

/// How the texels are generated.
enum Generator {
    Given,
    Shape(ShapePass),
    /// The rasterisation and the mesh (binned again when the camera moves).
    Mesh(Box<RasterPass>, Box<Mesh>),
}

/// The pass of `glsl/gbuffer.comp`: a built-in shape seen by a camera.
pub struct ShapePass {
    pipeline: ComputePipeline,
    params: GBufferParams,
}

impl Pass for ShapePass {
    const NAME: &'static str = "gbuffer";

    fn record(&self, c: &Commands<'_>) {
        let [w, h, _, _] = self.params.dims;
        self.pipeline
            .dispatch_threads(c.cmd, [w, h, 1], bytemuck::bytes_of(&self.params));
    }
}

/// The G-buffer and, for shapes, the pipeline generating it.
pub struct GBufferPass {
    /// The texels, one per pixel.
    pub buffer: Buffer,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    generate: Generator,
    shows_map: bool,
    // After `generate`, whose pipelines read them, so that they are dropped first.
    textures: TextureImages,
}

impl GBufferPass {
    /// Prepares the G-buffer of a `width` x `height` image, with the object's `textures`
    /// (shapes and meshes only: a given G-buffer has no UVs).
    pub fn new(
        ctx: &Arc<Context>,
        width: u32,
        height: u32,
        source: &GBufferInput,
        textures: Option<&SurfaceTextures>,
    ) -> Result<Self> {
        let textured = textures.filter(|t| t.any());
        if textured.is_some() && !source.has_uvs() {
            return Err(Error::param(
                "textures",
                "given",
                "textures follow a shape's or a mesh's UVs; a given G-buffer has none (its \
                 albedo factors, if any, are in the file)",
            ));
        }
        let textures = TextureImages::new(ctx, textured)?;
        let n = width as u64 * height as u64;
        let size = n * std::mem::size_of::<GpuGBufferTexel>() as u64;
        let mut buffer = Buffer::new(
            ctx,
            "gbuffer",
            size,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        let generate = match source {
            GBufferInput::Texels(texels) | GBufferInput::Rendered(texels) => {
                if texels.len() as u64 != n {
                    return Err(Error::param(
                        "gbuffer",
                        texels.len(),
                        format!("expected {width}x{height} = {n} texels"),
                    ));
                }
                buffer.write(bytemuck::cast_slice(texels.as_slice()))?;
                Generator::Given
            }
            GBufferInput::Mesh(mesh, camera) => {
                let params = camera_params(camera, 0, width, height, &textures)?;
                let raster = RasterPass::new(ctx, mesh, params, &buffer, &textures)?;
                Generator::Mesh(Box::new(raster), Box::new(mesh.clone()))
            }
            GBufferInput::Shape(shape, camera) => {
                let params = camera_params(camera, shape_id(*shape), width, height, &textures)?;
                let pipeline =
                    ComputePipeline::new(ctx, "gbuffer", spirv::GBUFFER, &workgroup_2d())?;
                pipeline.bind(&[
                    ("GBufferBuf", Resource::Buffer(&buffer)),
                    ("albedo_texture", Resource::Sampled(&textures.albedo)),
                    ("rotation_texture", Resource::Sampled(&textures.rotation)),
                ])?;
                Generator::Shape(ShapePass { pipeline, params })
            }
        };
        Ok(GBufferPass {
            buffer,
            width,
            height,
            generate,
            shows_map: !matches!(source, GBufferInput::Texels(_)),
            textures,
        })
    }

    /// Whether the G-buffer shows a built-in shape or a mesh seen by a camera (so the
    /// background shows the map).
    pub fn is_shape(&self) -> bool {
        !matches!(self.generate, Generator::Given)
    }

    /// Whether the background shows the map (along each background texel's view): shapes,
    /// meshes and saved renders ([`GBufferInput::Rendered`]).
    pub fn shows_map(&self) -> bool {
        self.shows_map
    }

    /// Moves the camera of a shape or mesh (a mesh is binned again for it); the next
    /// recording generates the texels it sees. No submission writing this G-buffer may be
    /// pending. An error for given texels, which no camera sees, and nothing changed.
    pub fn set_camera(&mut self, ctx: &Arc<Context>, camera: &Camera) -> Result<()> {
        let m = self.prepare_camera(ctx, camera)?;
        self.apply_camera(m);
        Ok(())
    }

    /// What [`GBufferPass::set_camera`] would change, made (a mesh's new bins) but not yet
    /// applied, so that several G-buffers move together or not at all.
    pub fn prepare_camera(&self, ctx: &Arc<Context>, camera: &Camera) -> Result<CameraMove> {
        let (w, h) = (self.width, self.height);
        match &self.generate {
            Generator::Given => Err(Error::param(
                "camera",
                format!("{camera:?}"),
                "a G-buffer given as texels has no camera to move",
            )),
            Generator::Shape(shape) => Ok(CameraMove::Shape(camera_params(
                camera,
                shape.params.dims[2],
                w,
                h,
                &self.textures,
            )?)),
            Generator::Mesh(_, mesh) => {
                let params = camera_params(camera, 0, w, h, &self.textures)?;
                let raster = RasterPass::new(ctx, mesh, params, &self.buffer, &self.textures)?;
                Ok(CameraMove::Mesh(Box::new(raster)))
            }
        }
    }

    /// Applies a move [`GBufferPass::prepare_camera`] made for this G-buffer.
    pub fn apply_camera(&mut self, m: CameraMove) {
        match (&mut self.generate, m) {
            (Generator::Shape(shape), CameraMove::Shape(params)) => shape.params = params,
            (Generator::Mesh(raster, _), CameraMove::Mesh(new)) => *raster = new,
            _ => {}
        }
    }
}

impl GBufferPass {
    /// Records the generation: the shape pass ([`ShapePass`], "gbuffer") or the mesh's
    /// rasterisation ([`RasterPass`], "raster"); nothing for given texels.
    pub fn record(&self, rec: &mut Recorder<'_>) -> Result<()> {
        match &self.generate {
            Generator::Mesh(raster, _) => rec.record(&**raster),
            Generator::Shape(shape) => rec.record(shape),
            Generator::Given => Ok(()),
        }
    }
}
