// GLSL twins of the #[repr(C)] structs in src/layouts.rs; a test checks the offsets.
#ifndef SGCLOTH_LAYOUTS_GLSL
#define SGCLOTH_LAYOUTS_GLSL

// One spherical Gaussian: axis.xyz, sharpness in axis.w; RGB amplitude, amplitude.w 1 for a
// used lobe and 0 for an unused one (unused lobes come last).
struct GpuLobe {
    vec4 axis_sharpness;
    vec4 amplitude;
};

// One G-buffer texel, world space: normal.xyz + coverage in normal.w; tangent.xyz;
// view.xyz (unit direction toward the viewer; for background pixels the negated ray).
// tangent.w: in the composited G-buffer of several objects, the index of the object seen
// (as a float), elsewhere unused. view.w: depth, the distance from the eye to the surface
// point; not positive means no depth (composited behind every object that has one).
struct GpuGBufferTexel {
    vec4 normal_coverage;
    vec4 tangent;
    vec4 view;
    vec4 albedo;          // albedo texture's factors (xyz) when w = 1; w = 0: all 1
};

// Azimuthal table: lambda axis (x) log-spaced in [lambda_min, lambda_max], u axis (y) in [0, pi].
struct TableParams {
    vec4 lambda_range;   // ln lambda_min, ln lambda_max, width (lambda samples), height (u samples)
    uvec4 sizes;         // width, height, quadrature nodes, unused
};

// Per-dispatch shading parameters (push constants).
struct ShadeParams {
    vec4 albedo_kd;      // RGB albedo, k_d
    vec4 fabric;         // F0, gamma_s, gamma_v (radians), eta for exact Fresnel (0: Schlick)
    vec4 table_lambda;   // ln lambda_min, ln lambda_max, table width, table height
    uvec4 dims;          // image width, height, lobe count, material index
    vec4 fresnel_low;    // b_1 .. b_4 of F_r(x) = 1 + sum_k b_k x^k (FRESNEL_POLYNOMIAL)
    vec4 fresnel_high;   // b_5; the background's rotation (turns: the map is read at u + this); unused x2
    uvec4 lobe_range;    // full model: first lobe, end lobe, last dispatch (1) or not (0); row band (first row | step << 16)
};

#endif

#ifndef SGCLOTH_FIT_LAYOUTS
#define SGCLOTH_FIT_LAYOUTS
// One texel of a map grid: radiance (rgb: the texel mean; in the fit, the prefiltered map)
// and solid angle (w); centre direction.
struct FitTexel {
    vec4 radiance_weight;
    vec4 direction;
};

// Optimiser state of one lobe: parameters (axis vector xyz, ln lambda; ln mu' rgb, the peak of
// the lobe seen through the prefilter) and the
// Adam moments of each.
struct FitLobeState {
    vec4 p0;
    vec4 p1;
    vec4 m0;
    vec4 m1;
    vec4 v0;
    vec4 v1;
};

// Push constants of the fit kernels.
struct FitParams {
    uvec4 dims;     // fit width, fit height, lobe count, step / lobe index / sweeps
    uvec4 source;   // source width, source height, block size, sharpness level count
    vec4 adam;      // learning rate of ln parameters, of the axis, beta1, beta2
    vec4 limits;    // ln lambda_min, ln lambda_max, prefilter kappa, stopping gain (of |B|^2)
    vec4 hemisphere; // the hemispheres' term: weight (0: off), floor (of the mean), unused x2
};

// One sharpness level of the fit's matching pursuit: its candidates are the texel centres of
// one lat-long grid (the fit grid or a coarser one).
struct FitLevel {
    uvec4 grid;       // candidate grid width, height, unused, first candidate
    vec4 sharpness;   // blurred sharpness lambda', unused x3
};
#endif

#ifndef SGCLOTH_GBUFFER_LAYOUTS
#define SGCLOTH_GBUFFER_LAYOUTS
// Camera and shape of the G-buffer pass.
struct GBufferParams {
    vec4 eye_tan;         // camera position, tan(fov_y / 2)
    vec4 forward_aspect;  // forward (unit), width / height
    vec4 right;           // right (unit)
    vec4 up;              // up (unit)
    uvec4 dims;           // width, height, shape (GBUFFER_SHAPE_*), unused (raster: tiles per row)
    vec4 texture;         // repetitions per unit of u and v, albedo texture (1) or none (0),
                          // rotation texture (1) or none (0)
};

const uint GBUFFER_SHAPE_SPHERE = 0u;
const uint GBUFFER_SHAPE_DRAPE = 1u;

// Push constants of the composite pass.
struct CompositeParams {
    uvec4 dims;           // width, height, object index, 1 for the first object (initialises)
};

// Parameters of the background pass.
struct BackgroundParams {
    uvec4 dims;           // width, height, 1 to show the map (shapes, meshes) else 0, unused
};

// Parameters of the passes between an embedding application's images and the buffers
// (gbuffer_import, radiance_export).
struct ImageIoParams {
    uvec4 dims;           // width, height, unused, unused
};
#endif

#ifndef SGCLOTH_REFERENCE_LAYOUTS
#define SGCLOTH_REFERENCE_LAYOUTS
// Parameters of one chunk of the brute-force reference pass.
struct ReferenceParams {
    vec4 albedo_kd;   // RGB albedo, k_d
    vec4 fabric;      // F0, gamma_s, gamma_v (radians), eta for exact Fresnel (0: Schlick)
    uvec4 dims;       // image width, height, unused, unused
    uvec4 map;        // map width, map height, first texel of the chunk, texels in the chunk
};

// Compensated per-pixel sum: sum.rgb and the running compensation (Kahan).
struct ReferenceAccum {
    vec4 sum;
    vec4 compensation;
};
#endif

#ifndef SGCLOTH_FABRIC_LAYOUTS
#define SGCLOTH_FABRIC_LAYOUTS
// A fabric of the full model (docs/method.md §6), one per material (GpuFabric::pack).
const uint FABRIC_MASKING = 1u;     // GpuFabric.counts.w flags
const uint FABRIC_REWEIGHTING = 2u;
struct GpuThread {
    vec4 albedo_kd;      // RGB albedo, k_d
    vec4 widths;         // gamma_s, gamma_v (radians), coverage, unused
};
struct GpuFabric {
    vec4 fresnel;        // F0, eta for exact Fresnel (0: Schlick), gaps 1 - sum a_k, unused
    uvec4 counts;        // thread count, first tangent sample, sample count, flags
    vec4 fresnel_low;    // b_1 .. b_4 of F_r(x) = 1 + sum_k b_k x^k
    vec4 fresnel_high;   // b_5, unused x3
    GpuThread threads[2];
};
// One tangent sample: cos alpha, sin alpha, weight a_k / N_k, thread index.
struct GpuTangentSample {
    vec4 tilt_weight;  // cos alpha, sin alpha, weight, thread
};
#endif

#ifndef SGCLOTH_RASTER_LAYOUTS
#define SGCLOTH_RASTER_LAYOUTS
// One triangle of the raster pass: first vertex and the edges to the other two (w unused).
struct GpuTriangle {
    vec4 p0;
    vec4 e1;
    vec4 e2;
};

// Vertex normals (xyz; w = the vertex's u) and tangents (xyz; w = its v) of one triangle.
struct GpuTriangleShading {
    vec4 n0;
    vec4 n1;
    vec4 n2;
    vec4 t0;
    vec4 t1;
    vec4 t2;
};
#endif

#ifndef SGCLOTH_MONTE_CARLO_LAYOUTS
#define SGCLOTH_MONTE_CARLO_LAYOUTS
// One slot of the Monte Carlo pass's alias table, and the texel it stands for: centre
// direction (xyz) and the probability of keeping this texel when its slot is drawn (w);
// estimator weight L omega / p (rgb); the alias texel taken otherwise (x).
struct MonteCarloTexel {
    vec4 direction_keep;
    vec4 weight;
    uvec4 alias;
};

// One texel of the map as the BSDF strategy sees it: the radiance of the piecewise-constant
// integrand, L omega_mid / omega_exact (rgb), and the map strategy's density per solid angle
// there, p_k / omega_exact (w).
struct MonteCarloRadiance {
    vec4 radiance_density;
};

// Parameters of one chunk of the Monte Carlo pass.
struct MonteCarloParams {
    vec4 albedo_kd;   // RGB albedo, k_d
    vec4 fabric;      // F0, gamma_s, gamma_v (radians), eta for exact Fresnel (0: Schlick)
    uvec4 dims;       // image width, height, alias-table slots, seed
    uvec4 samples;    // first sample of the chunk, samples in the chunk, total N, SAMPLING_*
    uvec4 map;        // map width, map height, unused, unused
};

// Sampling strategies (src/passes/monte_carlo.rs, Sampling::id).
const uint SAMPLING_MAP = 0u;
const uint SAMPLING_BSDF = 1u;
const uint SAMPLING_MIS = 2u;
#endif
