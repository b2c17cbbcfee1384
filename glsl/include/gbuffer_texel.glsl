// What a G-buffer texel's fields mean to the passes that read one: whether it shows a
// surface, its depth, and the object index of a composited G-buffer (the layout is
// GpuGBufferTexel in layouts.glsl). No bindings here.
#ifndef SGCLOTH_GBUFFER_TEXEL_GLSL
#define SGCLOTH_GBUFFER_TEXEL_GLSL

#include "common.glsl"
#include "layouts.glsl"

// Whether the texel shows a surface, as the shade pass decides it: coverage > 0 and a
// finite, non-zero tangent and view. Other texels are background.
bool texel_covered(GpuGBufferTexel g) {
    return clamp(g.normal_coverage.w, 0.0, 1.0) > 0.0
        && scaled_direction(g.tangent.xyz) != vec3(0.0)
        && scaled_direction(g.view.xyz) != vec3(0.0);
}

// The depth a texel composites at: view.w (the distance from the eye) when positive, else
// +inf, "no depth", behind every surface that has one (NaN included).
float texel_depth(GpuGBufferTexel g) {
    return g.view.w > 0.0 ? g.view.w : uintBitsToFloat(0x7f800000u);
}

// The object a texel of a composited G-buffer shows (tangent.w holds it as a float).
uint texel_object(GpuGBufferTexel g) {
    return uint(g.tangent.w);
}

#endif
