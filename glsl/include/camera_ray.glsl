// The perspective camera of the G-buffer passes (gbuffer.comp, raster.comp): the unit ray
// through a point of the image. No bindings here.
#ifndef SGCLOTH_CAMERA_RAY_GLSL
#define SGCLOTH_CAMERA_RAY_GLSL

#include "layouts.glsl"

// The camera ray of p (GBufferParams) through the point `pixel` of the image, in pixels from
// its top-left corner, +y down (a pixel's centre is at + 0.5).
vec3 camera_ray(GBufferParams p, vec2 pixel) {
    vec2 ndc = vec2(pixel.x / float(p.dims.x) * 2.0 - 1.0, 1.0 - pixel.y / float(p.dims.y) * 2.0);
    float tan_half = p.eye_tan.w;
    float aspect = p.forward_aspect.w;
    return normalize(p.forward_aspect.xyz + ndc.x * tan_half * aspect * p.right.xyz
                     + ndc.y * tan_half * p.up.xyz);
}

#endif
