// The shade passes' shared part (docs/method.md §3): specialization constants 0-12, push
// constants and bindings 0-5, the table fetch, and one lobe's closed form in a fibre frame.
// Included by shade.comp (the paper's model) and shade_full.comp (the full model, §6.3).
#ifndef SGCLOTH_SHADE_LOBE_GLSL
#define SGCLOTH_SHADE_LOBE_GLSL

#include "common.glsl"
#include "layouts.glsl"
#include "envmap.glsl"
#include "gbuffer_texel.glsl"
#include "fresnel_basis.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const int INTERVALS = 4;
layout(constant_id = 3) const uint MAX_LOBES = 64;
// Which terms are evaluated (a disabled term costs nothing; term_enabled) and how lambda_phi
// is formed.
layout(constant_id = 4) const bool ENABLE_SURFACE = true;
layout(constant_id = 5) const bool ENABLE_VOLUME = true;
layout(constant_id = 6) const bool ENABLE_ISOTROPIC = true;
layout(constant_id = 7) const bool FROZEN_LAMBDA_PHI = false;
// Background pixels show the environment map (built-in shapes) or stay 0 (G-buffer input).
layout(constant_id = 8) const bool BACKGROUND_ENV = false;
// Schlick Fresnel; off: F_r = F_t = 1 (the surface term then needs only N_1, the volume none).
layout(constant_id = 9) const bool FRESNEL = true;
// Scenes of several objects: the G-buffer is composited (tangent.w = object index) and this
// dispatch shades only the pixels whose object has material dims.w (object_material maps
// objects to materials); material 0 also writes the background. Off: every pixel.
layout(constant_id = 10) const bool SELECT_MATERIAL = false;
// Whether some lobe's sharpness may exceed the table's last column (the host knows: the fit
// bounds it, given lobes are read). Off, lambda_phi <= lambda never leaves the table and the
// Gauss–Hermite path beyond it is compiled out: lavapipe evaluates both sides of every
// branch, so that path cost a fifth of the pass even where no lane took it.
layout(constant_id = 11) const bool SHARP_LOBES = true;
// F_r is the degree-5 polynomial of the push constants (the fit to the exact Fresnel,
// Scattering::fresnel_polynomial); off: Schlick's with F0, by the formula the golden images were
// made with.
layout(constant_id = 12) const bool FRESNEL_POLYNOMIAL = false;
// Every quadrature node reads the azimuthal table (the paper's); off: each part reads it at
// three points and interpolates (cloth.glsl TableReads, docs/method.md §3.4).
layout(constant_id = 17) const bool TABLE_AT_NODES = false;
// Each pair of a part's intervals integrates the parabola through its three nodes, graded
// partitions taking more intervals (cloth.glsl longitudinal_integrals, docs/method.md §3.5);
// off: h linear between consecutive nodes (the paper's).
layout(constant_id = 18) const bool QUADRATIC_PIECES = true;
// Each part reads its basis layer's moments, one read per point instead of two (surface) or
// three (volume) (fresnel_basis.glsl; docs/method.md §3.4): Schlick's Fresnel only, read
// per part.
const bool SCHLICK_BASES = FRESNEL && !FRESNEL_POLYNOMIAL && !TABLE_AT_NODES
                        && !FROZEN_LAMBDA_PHI;
layout(push_constant) uniform Push { ShadeParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
// A uniform block, not a storage buffer: lavapipe cannot tell that lobes[j] is the same
// address in every lane, and loads a storage buffer lane by lane with a bounds check each
// (11% of the paper's pass, docs/method.md §3.8); the host binds MAX_LOBES lobes
// (sg::LOBE_BUFFER_BYTES).
layout(set = 0, binding = 1, std140) uniform LobeBuf { GpuLobe lobes[MAX_LOBES]; };
layout(set = 0, binding = 2) uniform sampler2DArray azimuthal_table;
layout(set = 0, binding = 3) uniform sampler2D environment;
// Written by both programs; read back by shade_full.comp, whose lobes may take several
// dispatches.
layout(set = 0, binding = 4) buffer OutBuf { vec4 radiance[]; };
layout(set = 0, binding = 5) readonly buffer ObjectMaterialBuf { uint object_material[]; };
// Table texel centres: lambda_k = exp(ln_min + k (ln_max - ln_min) / (W - 1)),
// u_i = pi i / (H - 1); texture coordinate of a sample x in [0, 1]: (x (W - 1) + 0.5) / W.
vec4 table_fetch(float lambda_phi, float u, int layer) {
    float ln_min = pc.params.table_lambda.x;
    float ln_max = pc.params.table_lambda.y;
    float w = pc.params.table_lambda.z;
    float h = pc.params.table_lambda.w;
    float x = clamp((log(max(lambda_phi, 1e-30)) - ln_min) / (ln_max - ln_min), 0.0, 1.0);
    float y = clamp(u / PI, 0.0, 1.0);
    vec2 st = vec2((x * (w - 1.0) + 0.5) / w, (y * (h - 1.0) + 0.5) / h);
    return textureLod(azimuthal_table, vec3(st, float(layer)), 0.0);
}

// Whether lambda_phi lies above the last tabulated sharpness.
bool beyond_table(float lambda_phi) {
    return log(max(lambda_phi, 1e-30)) > pc.params.table_lambda.y;
}

// b_0 = 1, b_1 .. b_5 of F_r(x) = sum_k b_k x^k.
float[6] fresnel_coefficients() {
    vec4 low = pc.params.fresnel_low;
    return float[6](1.0, low.x, low.y, low.z, low.w, pc.params.fresnel_high.x);
}

#include "cloth.glsl"
#include "model.glsl"

// Whether a term (TERM_*) is evaluated: constant for a constant argument, so that a disabled
// term is compiled out.
bool term_enabled(int term) {
    return term == TERM_SURFACE ? ENABLE_SURFACE
         : (term == TERM_VOLUME_GAUSSIAN ? ENABLE_VOLUME : ENABLE_ISOTROPIC);
}

// One thread's parameters as the closed form reads them.
struct ThreadParams {
    float f0;
    float gamma_s;
    float gamma_v;
    vec3 albedo;
    float kd;
};

// The parts S_j, V_j, I_j of one lobe of unit amplitude in the frame f, the view's fibre
// angles ang_o (docs/method.md §3), the volume parts without the albedo.
float[TERM_COUNT] lobe_terms(FibreFrame f, vec3 ang_o, GpuLobe lobe, ThreadParams p) {
    ViewInFrame v = view_in_frame(ang_o);
    bool frozen = FROZEN_LAMBDA_PHI;
    // The axis is a unit vector: cos(theta_xi) is the length of its projection on the normal
    // plane, with no angle taken.
    vec3 axis = lobe.axis_sharpness.xyz;
    float x = dot(axis, f.n);
    float y = dot(axis, f.b);
    LobeInFrame l;
    l.lambda = lobe.axis_sharpness.w;
    l.cos_theta_xi = length(vec2(x, y));
    l.theta_xi = atan(clamp(dot(axis, f.t), -1.0, 1.0), l.cos_theta_xi);
    float phi_xi = (x == 0.0 && y == 0.0) ? 0.0 : atan(y, x);
    l.u = abs(wrap_angle(phi_xi - ang_o.y));
    float terms[TERM_COUNT] = float[TERM_COUNT](0.0, 0.0, 0.0);
    if (term_enabled(TERM_SURFACE)) {
        terms[TERM_SURFACE] =
            surface_integral(p.gamma_s, v, l, p.f0, INTERVALS, frozen);
    }
    if (term_enabled(TERM_VOLUME_GAUSSIAN) || term_enabled(TERM_VOLUME_ISOTROPIC)) {
        vec2 vi = volume_isotropic_integrals(p.gamma_v, v, l, p.f0, INTERVALS, frozen);
        if (term_enabled(TERM_VOLUME_GAUSSIAN)) {
            terms[TERM_VOLUME_GAUSSIAN] = (1.0 - p.kd) * vi.x;
        }
        if (term_enabled(TERM_VOLUME_ISOTROPIC)) {
            terms[TERM_VOLUME_ISOTROPIC] = p.kd * vi.y;
        }
    }
    return terms;
}

// mu_j (S_j + A (V_j + I_j)) of one lobe (lobe_terms).
vec3 lobe_radiance(FibreFrame f, vec3 ang_o, GpuLobe lobe, ThreadParams p) {
    float terms[TERM_COUNT] = lobe_terms(f, ang_o, lobe, p);
    return lobe.amplitude.rgb * SUM_TERMS(terms, p.albedo);
}

// Whether a lobe is a source of the map shaded as a spot light (amplitude.w, sg::GPU_SPOT;
// such lobes come after the others, from pc.params.fresnel_high.z on).
bool lobe_is_spot(GpuLobe lobe) {
    return lobe.amplitude.w > 1.5;
}

// The spot light of a source lobe (docs/method.md §5.1): the lobe's own profile
// exp(lambda (w . xi - 1)) about its axis, taken as the 2D Gaussian of deviation
// sigma = 1 / sqrt(lambda) per axis of the tangent plane, and its energy
// 2 pi mu (1 - e^(-2 lambda)) / lambda, per channel.
struct Spot {
    vec3 axis;
    vec3 e1;
    vec3 e2;
    float sigma;
    vec3 energy;
};

Spot lobe_spot(GpuLobe lobe) {
    Spot d;
    d.axis = lobe.axis_sharpness.xyz;
    float lambda = max(lobe.axis_sharpness.w, 1e-6);
    d.e1 = any_perpendicular(d.axis);
    d.e2 = cross(d.axis, d.e1);
    d.sigma = 1.0 / sqrt(lambda);
    d.energy = 2.0 * PI * lobe.amplitude.rgb * ((1.0 - exp(-2.0 * lambda)) / lambda);
    return d;
}

// The 7-point rule of degree 5 for the 2D Gaussian: the centre with weight 1/2 and six
// points at 2 sigma, 60 degrees apart, 1/12 each.
// (twin: reference::spot::WEIGHTS, passes::shade_full::SPOT_POINTS)
layout(constant_id = 114) const uint SPOT_POINTS = 7u;
// With masking, a spot whose axis lies at least this many deviations above the horizon is
// taken whole, one as far below adds nothing (Phi(3) = 0.99865).
// (twin: reference::spot::HORIZON)
layout(constant_id = 115) const float SPOT_HORIZON = 3.0;

float spot_weight(uint k) {
    return k == 0u ? 0.5 : 1.0 / 12.0;
}

// Point k of the rule on spot d.
vec3 spot_point(Spot d, uint k) {
    if (k == 0u) {
        return d.axis;
    }
    float a = (PI / 3.0) * float(k - 1u);
    float rho = 2.0 * d.sigma;
    return normalize(cos(rho) * d.axis + sin(rho) * (cos(a) * d.e1 + sin(a) * d.e2));
}

// The paper's model lit by the spot light of a source lobe: the rule over its scattering
// f_s cos(theta_i) (the reference pass's integrand), the enabled parts only; without
// FRESNEL, F_r = F_t = 1.
vec3 spot_radiance(FibreFrame f, vec3 wo, GpuLobe lobe, ThreadParams p, float eta_exact) {
    Spot d = lobe_spot(lobe);
    FibreDir o = fibre_dir(f, wo);
    float eta = FRESNEL ? eta_exact : -1.0;
    vec3 sum = vec3(0.0);
    for (uint k = 0u; k < SPOT_POINTS; ++k) {
        float terms[TERM_COUNT] = scattering_terms(fibre_dir(f, spot_point(d, k)), o, p.f0,
                                                   eta, p.gamma_s, p.gamma_v, p.kd);
        for (int t = 0; t < TERM_COUNT; ++t) {
            terms[t] = term_enabled(t) ? terms[t] : 0.0;
        }
        sum += spot_weight(k) * SUM_TERMS(terms, p.albedo);
    }
    return d.energy * sum;
}

// The index of the first spot light among the lobes (pc.params.fresnel_high.z).
uint shade_first_spot() {
    return uint(pc.params.fresnel_high.z);
}

// The texel of this invocation if this dispatch shades it: false for a pixel outside the
// image, of another material, or uncovered (the background, written here where this
// dispatch owns it: material 0, or every pixel without material selection). f and view: the
// orthonormal fibre frame (docs/method.md §1) and the view.
bool shade_texel(out uint index, out GpuGBufferTexel g, out FibreFrame f, out vec3 view) {
    // A dispatch may shade every step-th row from a first one (lobe_range.w: the first row
    // in the low 16 bits, the step in the high 16, 0 meaning 1): the host splits long frames
    // into such bands to report progress; the texels do not depend on the split.
    uint band = pc.params.lobe_range.w;
    uint step = max(band >> 16, 1u);
    uvec2 px = uvec2(gl_GlobalInvocationID.x, (band & 0xffffu) + gl_GlobalInvocationID.y * step);
    uint width = pc.params.dims.x;
    uint height = pc.params.dims.y;
    index = px.y * width + px.x;
    if (px.x >= width || px.y >= height) {
        return false;
    }
    g = gbuffer[index];
    bool valid = texel_frame(g, f, view);
    uint material = pc.params.dims.w;
    if (!valid) {
        if (SELECT_MATERIAL && material != 0u) {
            return false;
        }
        // Background: coverage 0; built-in shapes show the map along the camera ray, turned
        // with the environment (the sampler repeats in u).
        vec4 bg = vec4(0.0);
        if (BACKGROUND_ENV && view != vec3(0.0)) {
            vec2 uv = latlong_uv(-view) + vec2(pc.params.fresnel_high.y, 0.0);
            bg = vec4(textureLod(environment, uv, 0.0).rgb, 0.0);
        }
        radiance[index] = bg;
        return false;
    }
    if (SELECT_MATERIAL) {
        uint object = texel_object(g);
        if (object >= uint(object_material.length()) || object_material[object] != material) {
            return false;
        }
    }
    return true;
}

// The number of lobes to shade.
uint shade_lobe_count() {
    return min(pc.params.dims.z, MAX_LOBES);
}

// Writes a shaded texel: the radiance (clamped at 0) and the G-buffer's coverage.
void shade_store(uint index, GpuGBufferTexel g, vec3 sum) {
    float coverage = clamp(g.normal_coverage.w, 0.0, 1.0);
    radiance[index] = vec4(max(sum, vec3(0.0)), coverage);
}

#endif
