// The full Sadeghi model (docs/method.md §6 and §6.1; Sadeghi et al. 2013): one or two
// threads, each a set of tilted tangents sampled from its offset curve, shadowing-masking M,
// reweighting P and the normalisation 1 / Q, for one light direction and the view. fp32 twin
// of FullFrames::integrand in src/reference/full.rs (the ground truth it is tested against).
// No bindings here: the caller reads the GpuFabric and loops over its GpuTangentSamples.
//
//   n := N / |N|,  t1 := normalize(T - (T . n) n),  t2 := n x t1
//   per tangent sample (cos alpha, sin alpha, weight a_k / N_k, thread k), u = t1 or t2:
//     t' = u cos(alpha) + n sin(alpha),  n' = n cos(alpha) - u sin(alpha),  b' = t' x n'
//     phi = atan2(w . b', w . n'),  psi = atan2(w . t', w . n')
//   integrand(w_i) = [sum_s w_s f_s(t'_s) M_s P_s cos(theta_i,s)] / Q(w_i)
//   Q = sum_s w_s P_s(w_i, w_o) + (1 - sum_k a_k) max(w_o . n, 0)
//
// M_s is 1 without masking; P_s and Q are 1 without reweighting. With masking, light comes
// from the upper hemisphere of n only and a view below it renders 0; where Q = 0 the
// integrand is 0.
#ifndef SGCLOTH_FULL_MODEL_GLSL
#define SGCLOTH_FULL_MODEL_GLSL

#include "common.glsl"
#include "layouts.glsl"
#include "model.glsl"
#include "gbuffer_texel.glsl"

// The surface frame of a shaded point by the full model's convention (docs/method.md §6):
// unit normal n, the warp t1 (the G-buffer tangent orthonormalised against n) and the weft
// t2 = n x t1.
struct SurfaceFrame {
    vec3 n;
    vec3 t1;
    vec3 t2;
};

// The surface frame and the view of a G-buffer texel; false for background and degenerate
// texels (texel_covered). Unlike texel_frame (the paper's convention, n orthonormalised
// against T), T is orthonormalised against n. Where the f64 FullFrames::new has no frame
// the GPU still takes one, so that every covered pixel is finite: a zero or non-finite
// normal is replaced by any perpendicular of T, a tangent within 1e-6 (in sine) of the
// normal by any perpendicular of n.
bool full_texel_frame(GpuGBufferTexel g, out SurfaceFrame s, out vec3 view) {
    vec3 t = scaled_direction(g.tangent.xyz);
    view = scaled_direction(g.view.xyz);
    s.n = vec3(0.0);
    s.t1 = vec3(0.0);
    s.t2 = vec3(0.0);
    if (!texel_covered(g)) {
        return false;
    }
    vec3 n = scaled_direction(g.normal_coverage.xyz);
    if (n == vec3(0.0)) {
        n = any_perpendicular(t);
    }
    vec3 t1 = t - dot(t, n) * n;
    s.n = n;
    s.t1 = length(t1) < 1e-6 ? any_perpendicular(n) : normalize(t1);
    s.t2 = cross(n, s.t1);
    return true;
}

// The sums over a point's tangent samples for one light direction: the scattering sum
// (RGB, albedo applied) and Q.
struct FullSum {
    vec3 value;
    float q;
};

// Whether the light direction wi and the view wo take part at all: with masking both must
// lie in the upper hemisphere of n (docs/method.md §6, Domain).
bool full_visible(SurfaceFrame s, GpuFabric fabric, vec3 wi, vec3 wo) {
    return (fabric.counts.w & FABRIC_MASKING) == 0u
        || (dot(wi, s.n) > 0.0 && dot(wo, s.n) > 0.0);
}

// The part of a lat-long texel of unit centre w above the horizon of the unit normal n
// (docs/method.md §6.4; twin: full::texel_above_horizon): (direction, share), the share of
// the texel's solid angle where w . n > 0 and the direction at which that part is taken.
// half_theta = pi / (2 H) and half_phi = pi / W are the cell's half extents. In the tangent
// plane at w the cell is the rectangle |x| <= sin(theta) half_phi (east), |y| <= half_theta
// (south), the height above the horizon h = w.n + x g_x + y g_y to first order; the share is
// the rectangle's where h > 0 (a trapezoid's tail: the sum of two uniform variables), the
// direction w moved along the gradient to the middle (w.n + r) / 2 of the heights above 0,
// r the largest |h - w.n| over the cell. Wholly above: (w, 1); wholly below: (w, 0).
vec4 texel_above_horizon(vec3 w, vec3 n, float half_theta, float half_phi) {
    float h0 = dot(w, n);
    float sin_theta = length(w.xz);
    vec3 east = sin_theta > 0.0 ? vec3(w.z, 0.0, -w.x) / sin_theta : vec3(1.0, 0.0, 0.0);
    vec3 south = cross(w, east);
    float gx = dot(n, east);
    float gy = dot(n, south);
    float a = abs(gx) * sin_theta * half_phi;
    float b = abs(gy) * half_theta;
    float r = a + b;
    if (h0 >= r) {
        return vec4(w, 1.0);
    }
    if (h0 <= -r) {
        return vec4(w, 0.0);
    }
    float big = max(a, b);
    float small = min(a, b);
    float c = -h0;
    float ramp = max(8.0 * big * small, 1e-30);
    float rise = c + big + small;
    float fall = big + small - c;
    float share = c < small - big ? 1.0 - rise * rise / ramp
                : c <= big - small ? 0.5 - c / (2.0 * big)
                : fall * fall / ramp;
    float shift = 0.5 * (r - h0) / (gx * gx + gy * gy);
    return vec4(normalize(w + shift * (gx * east + gy * south)), share);
}

// The sums before the first tangent sample: nothing scattered, Q = the gaps' share
// (1 - sum a_k, GpuFabric.fresnel.z) times max(w_o . n, 0).
FullSum full_sum_begin(SurfaceFrame s, GpuFabric fabric, vec3 wo) {
    FullSum sum;
    sum.value = vec3(0.0);
    sum.q = fabric.fresnel.z * max(dot(wo, s.n), 0.0);
    return sum;
}

// The pair factor from its single factors F_i, F_o and the blend u(d): the product for
// independent directions, the minimum for nearly equal ones.
float pair_combine(float fi, float fo, float u) {
    return (1.0 - u) * fi * fo + u * min(fi, fo);
}

// Sadeghi's pair factor (2013, eq. 17-18; pair_factor of full.rs) of the angles of the 2D
// vectors a_i and a_o (x: the cosine's axis): (1 - u(d)) F_i F_o + u(d) min(F_i, F_o) with
// F = max(cos, 0) and u(d) = exp(-d^2 / (2 blend^2)), d the angle between them in [-pi, pi]
// (atan2 of their cross and dot products: the wrapped difference, without forming either
// angle). A zero vector has angle 0, as atan2(0, 0) in the twin.
float full_pair_factor(vec2 a_i, vec2 a_o, float blend) {
    float ri = length(a_i);
    float ro = length(a_o);
    vec2 ui = ri > 0.0 ? a_i / ri : vec2(1.0, 0.0);
    vec2 uo = ro > 0.0 ? a_o / ro : vec2(1.0, 0.0);
    float fi = max(ui.x, 0.0);
    float fo = max(uo.x, 0.0);
    float d = atan(uo.x * ui.y - uo.y * ui.x, dot(ui, uo));
    float u = exp(-0.5 * d * d / (blend * blend));
    return pair_combine(fi, fo, u);
}

// The thread (0 or 1) of a tangent sample.
uint tangent_thread(GpuTangentSample ts) {
    return ts.tilt_weight.w > 0.5 ? 1u : 0u;
}

// The tilted frame (t', n', b') of tangent sample ts at the point s: u = t1 or t2 by its
// thread, t' = u cos(alpha) + n sin(alpha), n' = n cos(alpha) - u sin(alpha), b' = t' x n'.
FibreFrame tangent_frame(SurfaceFrame s, GpuTangentSample ts) {
    float cos_a = ts.tilt_weight.x;
    float sin_a = ts.tilt_weight.y;
    vec3 u = tangent_thread(ts) == 0u ? s.t1 : s.t2;
    FibreFrame f;
    f.t = u * cos_a + s.n * sin_a;
    f.n = s.n * cos_a - u * sin_a;
    f.b = cross(f.t, f.n);
    return f;
}

// The fabric with every thread's volume albedo scaled by a texel's factors (texel_albedo).
GpuFabric fabric_with_albedo(GpuFabric fabric, vec3 factor) {
    for (int k = 0; k < 2; ++k) {
        fabric.threads[k].albedo_kd.rgb *= factor;
    }
    return fabric;
}

// (M, P) of a tangent sample for light wi and view wo from their projections on the sample's
// tilted frame, i = (wi . t', wi . n', wi . b') and o likewise: M the pair factor of the
// azimuths phi = atan2(w . b', w . n'), P of the angles psi = atan2(w . t', w . n'), each 1
// when its flag is off (twin: FullFrames::factors).
vec2 full_factors(vec3 i, vec3 o, bool masking, bool reweighting, float blend) {
    float m = masking ? full_pair_factor(i.yz, o.yz, blend) : 1.0;
    float p = reweighting ? full_pair_factor(i.yx, o.yx, blend) : 1.0;
    return vec2(m, p);
}

// (w . t', w . n', w . b') of a direction w in the fibre frame f.
vec3 frame_projection(FibreFrame f, vec3 w) {
    return vec3(dot(w, f.t), dot(w, f.n), dot(w, f.b));
}

// Adds one tangent sample ts of the point s to the sums for light wi and view wo: Q gains
// w_s P_s, the scattering sum w_s f_s M_s P_s cos(theta_i) in the tilted frame (t', n', b')
// with the sample's thread's parameters; Fresnel by eta_exact (fresnel_terms: the fabric's
// fresnel.y, or -1 for none), only the parts TERM_* where `parts` is true. blend: the width
// of u(d), radians.
void full_sum_add_parts(inout FullSum sum, SurfaceFrame s, GpuFabric fabric,
                        GpuTangentSample ts, vec3 wi, vec3 wo, float blend, float eta_exact,
                        bvec3 parts) {
    float weight = ts.tilt_weight.z;
    uint k = tangent_thread(ts);
    FibreFrame f = tangent_frame(s, ts);
    uint flags = fabric.counts.w;
    bool reweighting = (flags & FABRIC_REWEIGHTING) != 0u;
    vec2 mp = full_factors(frame_projection(f, wi), frame_projection(f, wo),
                           (flags & FABRIC_MASKING) != 0u, reweighting, blend);
    if (reweighting) {
        sum.q += weight * mp.y;
    }
    float scale = weight * mp.x * mp.y;
    if (scale == 0.0) {
        return;
    }
    GpuThread thread = fabric.threads[k];
    float terms[TERM_COUNT] = scattering_terms(fibre_dir(f, wi), fibre_dir(f, wo),
                                               fabric.fresnel.x, eta_exact,
                                               thread.widths.x, thread.widths.y,
                                               thread.albedo_kd.w);
    for (int t = 0; t < TERM_COUNT; ++t) {
        terms[t] = parts[t] ? terms[t] : 0.0;
    }
    sum.value += scale * SUM_TERMS(terms, thread.albedo_kd.rgb);
}

// full_sum_add_parts with the fabric's Fresnel and every part.
void full_sum_add(inout FullSum sum, SurfaceFrame s, GpuFabric fabric, GpuTangentSample ts,
                  vec3 wi, vec3 wo, float blend) {
    full_sum_add_parts(sum, s, fabric, ts, wi, wo, blend, fabric.fresnel.y, bvec3(true));
}

// The integrand from the sums: the scattering sum over Q with reweighting (0 where Q = 0),
// the scattering sum without.
vec3 full_sum_value(FullSum sum, GpuFabric fabric) {
    if ((fabric.counts.w & FABRIC_REWEIGHTING) == 0u) {
        return sum.value;
    }
    return sum.q > 0.0 ? sum.value / sum.q : vec3(0.0);
}

#endif
