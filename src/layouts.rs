//! Structs shared with GLSL. Each is `#[repr(C)]` + `Pod` with `vec4`-sized fields; its twin
//! of the same name is in `glsl/include/layouts.glsl`, and `tests/it/layouts.rs` checks the
//! member offsets against the compiled SPIR-V.

use bytemuck::{Pod, Zeroable};

/// One spherical Gaussian: `axis_sharpness = (xi, lambda)`, `amplitude = (mu, used)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuLobe {
    /// Unit axis in xyz, sharpness in w.
    pub axis_sharpness: [f32; 4],
    /// RGB amplitude; w is 1 for a used lobe, 0 for an unused one (unused lobes come last,
    /// and the shade pass stops at the first).
    pub amplitude: [f32; 4],
}

/// One G-buffer texel, world space.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuGBufferTexel {
    /// Normal in xyz, coverage in w (0 = background).
    pub normal_coverage: [f32; 4],
    /// Thread tangent in xyz; w: in the composited G-buffer of a scene of several objects,
    /// the index of the object seen (a small integer as a float), elsewhere unused.
    pub tangent: [f32; 4],
    /// Unit direction toward the viewer in xyz (for background: the negated camera ray);
    /// w: depth, the distance from the eye to the surface point, or 0 (or anything not
    /// positive) for "no depth", which composites behind every object that has one.
    pub view: [f32; 4],
    /// The volume albedo's factors from the object's albedo texture in xyz (each in
    /// [0, 1]) when w is 1; w = 0: untextured, every factor 1 (the passes read it as
    /// [`GpuGBufferTexel::albedo_factor`] does).
    pub albedo: [f32; 4],
}

impl GpuGBufferTexel {
    /// The factors the passes scale the fabric's volume albedo by: `albedo.xyz` when
    /// `albedo.w > 0`, else 1.
    pub fn albedo_factor(&self) -> [f32; 3] {
        let a = self.albedo;
        if a[3] > 0.0 {
            [a[0], a[1], a[2]]
        } else {
            [1.0; 3]
        }
    }
}

/// Push constants of the composite pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct CompositeParams {
    /// Image width, height, object index, 1 for the first object composited (it initialises
    /// every texel) else 0.
    pub dims: [u32; 4],
}

/// Parameters of the background pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BackgroundParams {
    /// Image width, height, 1 to show the map (shapes and meshes) else 0 (given texels),
    /// unused.
    pub dims: [u32; 4],
}

/// Parameters of the azimuthal table pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TableParams {
    /// ln lambda_min, ln lambda_max, width, height.
    pub lambda_range: [f32; 4],
    /// width, height, Simpson panels per piece, unused.
    pub sizes: [u32; 4],
}

/// Per-dispatch parameters of the shade pass (push constants).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ShadeParams {
    /// RGB albedo, k_d.
    pub albedo_kd: [f32; 4],
    /// F0, gamma_s, gamma_v (radians), eta with exact Fresnel else 0 ([`Scattering::gpu_params`]).
    ///
    /// [`Scattering::gpu_params`]: crate::fabric::Scattering::gpu_params
    pub fabric: [f32; 4],
    /// ln lambda_min, ln lambda_max, table width, table height.
    pub table_lambda: [f32; 4],
    /// Image width, height, lobe count, material index (in a scene of several objects, the
    /// dispatch shades the pixels whose object has this material; material 0 also writes
    /// the background).
    pub dims: [u32; 4],
    /// `b_1 .. b_4` of `F_r(x) = 1 + sum_k b_k x^k`, read with `FRESNEL_POLYNOMIAL`
    /// ([`Scattering::fresnel_polynomial`]).
    ///
    /// [`Scattering::fresnel_polynomial`]: crate::fabric::Scattering::fresnel_polynomial
    pub fresnel_low: [f32; 4],
    /// `b_5`; the background's rotation in turns (the map is read at `u` + this: the
    /// environment's rotation / 360, [`crate::scene::EnvironmentSpec::rotation_deg`]'s
    /// convention); unused x2.
    pub fresnel_high: [f32; 4],
    /// The full model's lobes of this dispatch, `[first, end)`, and whether it is the last
    /// of the pixel's dispatches (1: clamp and store; 0: store the partial sum)
    /// ([`crate::passes::shade_full::lobes_per_dispatch`]; the paper's model shades every
    /// lobe in one dispatch); the rows it shades, every `step`-th from `first`, as
    /// `first | step << 16` (0: every row; [`crate::passes::shade::ShadeMaterial::band`]).
    pub lobe_range: [u32; 4],
}

/// One texel of the fit grid.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FitTexel {
    /// Radiance (rgb: the texel mean; in the fit, the prefiltered map) and solid angle (w).
    pub radiance_weight: [f32; 4],
    /// Centre direction.
    pub direction: [f32; 4],
}

/// Optimiser state of one lobe.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FitLobeState {
    /// Axis vector, ln lambda.
    pub p0: [f32; 4],
    /// ln mu' (rgb): the peak of the lobe seen through the prefilter.
    pub p1: [f32; 4],
    /// First moments.
    pub m0: [f32; 4],
    /// First moments.
    pub m1: [f32; 4],
    /// Second moments.
    pub v0: [f32; 4],
    /// Second moments.
    pub v1: [f32; 4],
}

/// Push constants of the fit kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FitParams {
    /// Fit width, fit height, lobe count, and the step index (optimiser), lobe index
    /// (matching pursuit) or sweep count (amplitude solve).
    pub dims: [u32; 4],
    /// Source width, source height, block size, sharpness level count.
    pub source: [u32; 4],
    /// Learning rate of ln parameters, of the axis, beta1, beta2.
    pub adam: [f32; 4],
    /// ln lambda_min, ln lambda_max, prefilter sharpness kappa, stopping gain (fraction of
    /// the prefiltered map's squared norm).
    pub limits: [f32; 4],
    /// The hemispheres' term of the loss: its weight (0: off), the floor of each normal's
    /// irradiance (a fraction of their mean), unused x2.
    pub hemisphere: [f32; 4],
}

/// One sharpness level of the fit's matching pursuit: its candidates are the texel centres of
/// one lat-long grid (the fit grid or a coarser one).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FitLevel {
    /// Candidate grid width, height, unused, first candidate.
    pub grid: [u32; 4],
    /// Blurred sharpness lambda', unused x3.
    pub sharpness: [f32; 4],
}

/// Parameters of the G-buffer pass for built-in shapes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GBufferParams {
    /// Camera position, tan(fov_y / 2).
    pub eye_tan: [f32; 4],
    /// Camera forward (unit), aspect ratio.
    pub forward_aspect: [f32; 4],
    /// Camera right (unit).
    pub right: [f32; 4],
    /// Camera up (unit).
    pub up: [f32; 4],
    /// Image width, height, shape, unused (the raster pass: tiles per row).
    pub dims: [u32; 4],
    /// The object's textures: repetitions per unit of u and v, 1 when it has an albedo
    /// texture else 0, 1 when it has a rotation texture else 0.
    pub texture: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuLobe>() == 32);
const _: () = assert!(std::mem::size_of::<GpuGBufferTexel>() == 64);
const _: () = assert!(std::mem::size_of::<TableParams>() == 32);
const _: () = assert!(std::mem::size_of::<ShadeParams>() == 112);
const _: () = assert!(std::mem::size_of::<FitTexel>() == 32);
const _: () = assert!(std::mem::size_of::<FitLobeState>() == 96);
const _: () = assert!(std::mem::size_of::<FitParams>() == 80);
const _: () = assert!(std::mem::size_of::<FitLevel>() == 32);
const _: () = assert!(std::mem::size_of::<GBufferParams>() == 96);
const _: () = assert!(std::mem::size_of::<CompositeParams>() == 16);
const _: () = assert!(std::mem::size_of::<BackgroundParams>() == 16);
const _: () = assert!(std::mem::size_of::<ImageIoParams>() == 16);

/// Parameters of the passes between an embedding application's images and the renderer's
/// buffers (`gbuffer_import`, `radiance_export`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ImageIoParams {
    /// Image width, height, unused, unused.
    pub dims: [u32; 4],
}

/// Parameters of one chunk of the reference pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ReferenceParams {
    /// RGB albedo, k_d.
    pub albedo_kd: [f32; 4],
    /// F0, gamma_s, gamma_v (radians), eta with exact Fresnel else 0.
    pub fabric: [f32; 4],
    /// Image width, height, unused, unused.
    pub dims: [u32; 4],
    /// Map width, map height, first texel of the chunk, texels in the chunk.
    pub map: [u32; 4],
}

/// Compensated per-pixel sum of the reference pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ReferenceAccum {
    /// RGB sum, coverage in w.
    pub sum: [f32; 4],
    /// Kahan compensation.
    pub compensation: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<ReferenceParams>() == 64);
const _: () = assert!(std::mem::size_of::<ReferenceAccum>() == 32);

/// One thread of a [`GpuFabric`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuThread {
    /// RGB albedo, k_d.
    pub albedo_kd: [f32; 4],
    /// gamma_s, gamma_v (radians), coverage, unused.
    pub widths: [f32; 4],
}

/// A fabric of the full model (docs/method.md §6) as the passes read it, one per material in
/// a storage buffer; its tangent samples lie in a second buffer ([`GpuFabric::pack`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuFabric {
    /// F0, eta with exact Fresnel else 0, the gaps' share `1 - sum a_k` (in `Q`), unused.
    pub fresnel: [f32; 4],
    /// Thread count, first tangent sample, sample count, flags ([`FABRIC_MASKING`],
    /// [`FABRIC_REWEIGHTING`]).
    pub counts: [u32; 4],
    /// b_1 .. b_4 of `F_r(x) = 1 + sum_k b_k x^k` (the SG path's Fresnel polynomial).
    pub fresnel_low: [f32; 4],
    /// b_5, unused x3.
    pub fresnel_high: [f32; 4],
    /// The threads (the second unused with one).
    pub threads: [GpuThread; crate::fabric::MAX_THREADS],
}

/// [`GpuFabric::counts`] flag: shadowing-masking on.
pub const FABRIC_MASKING: u32 = 1;
/// [`GpuFabric::counts`] flag: reweighting on.
pub const FABRIC_REWEIGHTING: u32 = 2;

/// One tangent sample of a [`GpuFabric`]: `(cos alpha, sin alpha, w_s, thread k)`, `w_s` the
/// thread's coverage `a_k` times the node's share of it (`1 / N_k` per sample).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuTangentSample {
    /// cos alpha, sin alpha, weight w_s, thread index (0 or 1, as a float).
    pub tilt_weight: [f32; 4],
}

impl GpuFabric {
    /// The materials' fabrics, each with its tangent samples reduced by its rule
    /// ([`crate::fabric::Fabric::tangent_nodes`]), the samples concatenated in material
    /// order (material `m`'s are `counts.y .. counts.y + counts.z`).
    pub fn pack(
        fabrics: &[(crate::fabric::Fabric, crate::fabric::TangentRule)],
    ) -> (Vec<GpuFabric>, Vec<GpuTangentSample>) {
        let mut samples = Vec::new();
        let packed = fabrics
            .iter()
            .map(|(f, rule)| {
                let first = samples.len() as u32;
                for k in 0..f.threads.len() {
                    let coverage = f.threads[k].coverage;
                    samples.extend(f.tangent_nodes(k, *rule).iter().map(|node| {
                        let (sin_a, cos_a) = node.alpha.sin_cos();
                        GpuTangentSample {
                            tilt_weight: [
                                cos_a as f32,
                                sin_a as f32,
                                (coverage * node.weight) as f32,
                                k as f32,
                            ],
                        }
                    }));
                }
                let b = f.scattering(0).fresnel_polynomial().map(|x| x as f32);
                let (_, params) = f.scattering(0).gpu_params();
                let covered: f64 = f.threads.iter().map(|t| t.coverage).sum();
                let mut threads = [GpuThread::default(); crate::fabric::MAX_THREADS];
                for (k, t) in f.threads.iter().enumerate() {
                    let (albedo_kd, _) = f.scattering(k).gpu_params();
                    threads[k] = GpuThread {
                        albedo_kd,
                        widths: [t.gamma_s as f32, t.gamma_v as f32, t.coverage as f32, 0.0],
                    };
                }
                GpuFabric {
                    fresnel: [params[0], params[3], (1.0 - covered).max(0.0) as f32, 0.0],
                    counts: [
                        f.threads.len() as u32,
                        first,
                        samples.len() as u32 - first,
                        (u32::from(f.masking) * FABRIC_MASKING)
                            | (u32::from(f.reweighting) * FABRIC_REWEIGHTING),
                    ],
                    fresnel_low: [b[1], b[2], b[3], b[4]],
                    fresnel_high: [b[5], 0.0, 0.0, 0.0],
                    threads,
                }
            })
            .collect();
        (packed, samples)
    }
}

const _: () = assert!(std::mem::size_of::<GpuThread>() == 32);
const _: () = assert!(std::mem::size_of::<GpuFabric>() == 128);
const _: () = assert!(std::mem::size_of::<GpuTangentSample>() == 16);

/// One triangle of the raster pass: first vertex and the two edges from it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuTriangle {
    /// First vertex, unused w.
    pub p0: [f32; 4],
    /// Second vertex minus the first, unused w.
    pub e1: [f32; 4],
    /// Third vertex minus the first, unused w.
    pub e2: [f32; 4],
}

/// Vertex normals, tangents and UVs of one triangle of the raster pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuTriangleShading {
    /// Normal of the first vertex (xyz), its u (w).
    pub n0: [f32; 4],
    /// Normal of the second vertex, its u.
    pub n1: [f32; 4],
    /// Normal of the third vertex, its u.
    pub n2: [f32; 4],
    /// Tangent of the first vertex (xyz), its v (w).
    pub t0: [f32; 4],
    /// Tangent of the second vertex.
    pub t1: [f32; 4],
    /// Tangent of the third vertex.
    pub t2: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuTriangle>() == 48);
const _: () = assert!(std::mem::size_of::<GpuTriangleShading>() == 96);

/// One slot of the Monte Carlo pass's alias table (Walker/Vose), and the texel it stands for.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MonteCarloTexel {
    /// Texel centre direction (xyz); probability of keeping this texel when its slot is
    /// drawn (w), else the alias is taken.
    pub direction_keep: [f32; 4],
    /// Estimator weight `L omega / p` (rgb), unused w.
    pub weight: [f32; 4],
    /// Alias texel (x), unused yzw.
    pub alias: [u32; 4],
}

/// Parameters of one chunk of the Monte Carlo pass.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MonteCarloParams {
    /// RGB albedo, k_d.
    pub albedo_kd: [f32; 4],
    /// F0, gamma_s, gamma_v (radians), eta with exact Fresnel else 0.
    pub fabric: [f32; 4],
    /// Image width, height, alias-table slots, seed.
    pub dims: [u32; 4],
    /// First sample of the chunk, samples in the chunk, total samples N, strategy
    /// (`Sampling::id`).
    pub samples: [u32; 4],
    /// Map width, map height, unused, unused.
    pub map: [u32; 4],
}

/// One texel of the map as the Monte Carlo pass's BSDF strategy sees it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MonteCarloRadiance {
    /// Radiance of the piecewise-constant integrand, `L omega_mid / omega_exact` (rgb); the
    /// map strategy's density per solid angle, `p_k / omega_exact` (w).
    pub radiance_density: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<MonteCarloTexel>() == 48);
const _: () = assert!(std::mem::size_of::<MonteCarloParams>() == 80);
const _: () = assert!(std::mem::size_of::<MonteCarloRadiance>() == 16);
