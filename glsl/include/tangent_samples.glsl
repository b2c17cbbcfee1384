// The full model's tangent samples and visibility (docs/method.md §6): the surface frame of a
// G-buffer texel (n unit, T orthonormalised against n, the weft along n x T), the tilted frame
// of one tangent sample, and the shadowing-masking / reweighting pair factors by tilt.
// Twins: FullFrames, tilted_frame and pair_factor of src/reference/full.rs. No bindings here.
#ifndef SGCLOTH_TANGENT_SAMPLES_GLSL
#define SGCLOTH_TANGENT_SAMPLES_GLSL

#include "common.glsl"
#include "layouts.glsl"
#include "terms.glsl"

// The unit normal n, warp t1 (T orthonormalised against n) and weft t2 = n x t1 of a texel
// already known to be covered (texel_covered); a tangent parallel to the normal takes any
// perpendicular.
void surface_frame(GpuGBufferTexel g, out vec3 n, out vec3 t1, out vec3 t2) {
    n = normalize(scaled_direction(g.normal_coverage.xyz));
    vec3 t = scaled_direction(g.tangent.xyz);
    t = t - dot(t, n) * n;
    if (length(t) < 1e-6) {
        vec3 helper = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
        t = helper - dot(helper, n) * n;
    }
    t1 = normalize(t);
    t2 = cross(n, t1);
}

// The frame of a thread direction u tilted by alpha toward n: t' = u cos + n sin, the tilted
// normal n' = n cos - u sin, b' = t' x n'.
FibreFrame tilted_frame(vec3 u, vec3 n, float cos_alpha, float sin_alpha) {
    FibreFrame f;
    f.t = u * cos_alpha + n * sin_alpha;
    f.n = n * cos_alpha - u * sin_alpha;
    f.b = cross(f.t, f.n);
    return f;
}

// A direction's projections on a thread's frame of tilt 0: (w . u, w . n, w . b), b = u x n.
// Tilting by alpha rotates (u, n) and keeps b (b' = t' x n' = u x n), so for every sample of
// the thread w . n' = (w . n) cos alpha - (w . u) sin alpha, and psi = psi_0 + alpha: psi's
// difference between two directions, and |(w . t', w . n')|, do not depend on alpha.
vec3 thread_projection(vec3 w, vec3 u, vec3 n) {
    return vec3(dot(w, u), dot(w, n), dot(w, cross(u, n)));
}

// u(d) of the reweighting pair factor for two directions' thread projections: the same for
// every tilt.
float psi_blend(vec3 pi, vec3 po, float blend) {
    float d = wrap_angle(atan(pi.x, pi.y) - atan(po.x, po.y));
    return exp(-0.5 * d * d / (blend * blend));
}

// (M, P) of the sample of tilt (cos_alpha, sin_alpha) from the thread projections pi, po of
// wi, wo (thread_projection) and P's blend u_psi (psi_blend), each 1 when off: M with one
// atan, P with none (twin: FullFrames::factors, by the angles in the tilted frame).
vec2 tilted_factors(vec3 pi, vec3 po, float cos_alpha, float sin_alpha, float u_psi,
                    bool masking, bool reweighting, float blend) {
    float ni = pi.y * cos_alpha - pi.x * sin_alpha;
    float no = po.y * cos_alpha - po.x * sin_alpha;
    float m = 1.0;
    if (masking) {
        float fi = max(ni, 0.0) / max(length(vec2(ni, pi.z)), 1e-30);
        float fo = max(no, 0.0) / max(length(vec2(no, po.z)), 1e-30);
        float d = atan(pi.z * no - ni * po.z, ni * no + pi.z * po.z);
        float u = exp(-0.5 * d * d / (blend * blend));
        m = (1.0 - u) * fi * fo + u * min(fi, fo);
    }
    float p = 1.0;
    if (reweighting) {
        float fi = max(ni, 0.0) / max(length(pi.xy), 1e-30);
        float fo = max(no, 0.0) / max(length(po.xy), 1e-30);
        p = (1.0 - u_psi) * fi * fo + u_psi * min(fi, fo);
    }
    return vec2(m, p);
}

#endif
