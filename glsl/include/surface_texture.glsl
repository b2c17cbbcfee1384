// An object's textures over its UVs (docs/method.md §7), sampled by the G-buffer passes
// (gbuffer.comp, raster.comp) with mipmaps, from the UV's derivatives over one pixel: the
// albedo texture's factors into GpuGBufferTexel.albedo, and the warp turned about the normal
// by the rotation texture's angle, stored as its (cos, sin) so that filtering averages
// directions. No bindings here: each pass binds its two textures.
#ifndef SGCLOTH_SURFACE_TEXTURE_GLSL
#define SGCLOTH_SURFACE_TEXTURE_GLSL

#include "layouts.glsl"

// A texture coordinate's derivative when a pass cannot form one (a ray grazing the surface
// at a neighbouring pixel): a whole repetition, the texture's coarsest level.
const vec2 UNKNOWN_UV_DERIVATIVE = vec2(1.0);

// The texture coordinates of UV uv for GBufferParams.texture t: u and v times their
// repetitions, v measured up from the image's bottom row (row 0 is the top, v = 1).
vec2 texture_coordinates(vec2 uv, vec4 t) {
    return vec2(uv.x * t.x, 1.0 - uv.y * t.y);
}

// Applies the textures t says the object has at UV uv, whose change over one pixel in x
// and y is duv_dx, duv_dy, to the covered texel g (unit normal and tangent, orthogonal).
void apply_surface_textures(inout GpuGBufferTexel g, vec2 uv, vec2 duv_dx, vec2 duv_dy,
                            vec4 t, sampler2D albedo_texture, sampler2D rotation_texture) {
    vec2 st = texture_coordinates(uv, t);
    vec2 dx = vec2(duv_dx.x * t.x, -duv_dx.y * t.y);
    vec2 dy = vec2(duv_dy.x * t.x, -duv_dy.y * t.y);
    if (t.z > 0.5) {
        vec3 a = clamp(textureGrad(albedo_texture, st, dx, dy).rgb, 0.0, 1.0);
        g.albedo = vec4(a, 1.0);
    }
    if (t.w > 0.5) {
        vec2 cs = textureGrad(rotation_texture, st, dx, dy).xy;
        float len = length(cs);
        // Directions that cancel over the footprint leave the warp as it is.
        if (len > 1e-6) {
            cs /= len;
            vec3 n = g.normal_coverage.xyz;
            vec3 w = g.tangent.xyz;
            g.tangent.xyz = normalize(cs.x * w + cs.y * cross(n, w));
        }
    }
}

#endif
