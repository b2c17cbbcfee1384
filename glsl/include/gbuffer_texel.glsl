// What a G-buffer texel's fields mean to the passes that read one: whether it shows a
// surface, its fibre frame and view, its depth, and the object index of a composited
// G-buffer (the layout is GpuGBufferTexel in layouts.glsl). No bindings here.
#ifndef SGCLOTH_GBUFFER_TEXEL_GLSL
#define SGCLOTH_GBUFFER_TEXEL_GLSL

#include "common.glsl"
#include "layouts.glsl"
#include "terms.glsl"

// Whether the texel shows a surface, as the shade pass decides it: coverage > 0 and a
// finite, non-zero tangent and view. Other texels are background.
bool texel_covered(GpuGBufferTexel g) {
    return clamp(g.normal_coverage.w, 0.0, 1.0) > 0.0
        && scaled_direction(g.tangent.xyz) != vec3(0.0)
        && scaled_direction(g.view.xyz) != vec3(0.0);
}

// The orthonormal fibre frame of a G-buffer texel (docs/method.md §1) and its view, both
// unit; false for background and degenerate texels (texel_covered), whose frame is zero (the
// view is formed either way: a background pixel looks along it). Vectors need not be unit:
// scaled_direction scales them by the largest component first, so that length() neither
// overflows (1e20) nor underflows (1e-30) in fp32. When the normal is parallel to the
// tangent, missing or not finite, any perpendicular serves: f_s depends on phi only through
// phi_d (the f64 FibreFrame::new refuses such a normal instead).
bool texel_frame(GpuGBufferTexel g, out FibreFrame f, out vec3 view) {
    f.t = scaled_direction(g.tangent.xyz);
    view = scaled_direction(g.view.xyz);
    f.n = vec3(0.0);
    f.b = vec3(0.0);
    if (!texel_covered(g)) {
        return false;
    }
    vec3 n = scaled_direction(g.normal_coverage.xyz);
    n = n - dot(n, f.t) * f.t;
    if (length(n) < 1e-6) {
        vec3 helper = abs(f.t.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
        n = helper - dot(helper, f.t) * f.t;
    }
    f.n = normalize(n);
    f.b = cross(f.t, f.n);
    return true;
}

// The depth a texel composites at: view.w (the distance from the eye) when positive, else
// +inf, "no depth", behind every surface that has one (NaN included).
float texel_depth(GpuGBufferTexel g) {
    return g.view.w > 0.0 ? g.view.w : uintBitsToFloat(0x7f800000u);
}

// The factors of the fabric's volume albedo at a texel: its albedo texture's (albedo.w = 1),
// else 1 (twin: GpuGBufferTexel::albedo_factor).
vec3 texel_albedo(GpuGBufferTexel g) {
    return g.albedo.w > 0.0 ? g.albedo.xyz : vec3(1.0);
}

// The object a texel of a composited G-buffer shows (tangent.w holds it as a float).
uint texel_object(GpuGBufferTexel g) {
    return uint(g.tangent.w);
}

#endif
