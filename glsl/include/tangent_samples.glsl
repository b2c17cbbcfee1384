// The full model's tangent samples and visibility (docs/method.md §6): the surface frame of a
// G-buffer texel (n unit, T orthonormalised against n, the weft along n x T), the tilted frame
// of one tangent sample, and the shadowing-masking / reweighting pair factor. Twins:
// FullFrames, tilted_frame and pair_factor of src/reference/full.rs. No bindings here.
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

// (1 - u(d)) F(a_i) F(a_o) + u(d) min(F(a_i), F(a_o)), F = max(cos, 0), d = a_i - a_o wrapped,
// u(d) = exp(-d^2 / (2 blend^2)) (blend: MASKING_BLEND_DEG in radians).
float pair_factor(float a_i, float a_o, float blend) {
    float fi = max(cos(a_i), 0.0);
    float fo = max(cos(a_o), 0.0);
    float d = wrap_angle(a_i - a_o);
    float u = exp(-0.5 * d * d / (blend * blend));
    return (1.0 - u) * fi * fo + u * min(fi, fo);
}

// (M, P) of one tangent sample's frame f for the pair (wi, wo), each 1 when off.
vec2 sample_factors(FibreFrame f, vec3 wi, vec3 wo, bool masking, bool reweighting,
                    float blend) {
    float in_ = dot(wi, f.n);
    float on = dot(wo, f.n);
    float m = masking ? pair_factor(atan(dot(wi, f.b), in_), atan(dot(wo, f.b), on), blend)
                      : 1.0;
    float p = reweighting ? pair_factor(atan(dot(wi, f.t), in_), atan(dot(wo, f.t), on), blend)
                          : 1.0;
    return vec2(m, p);
}

#endif
