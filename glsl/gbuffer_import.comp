// G-buffer import: an embedding application's G-buffer images into the G-buffer texels the
// shade passes read (GpuGBufferTexel), one invocation per pixel. The images are rgba32f
// storage images in GENERAL layout, each the field of the same name of GpuGBufferTexel:
// normal (xyz) and coverage (w), thread tangent (xyz; w unused), direction toward the
// viewer (xyz) and depth (w, unused by the shading). Vectors need not be unit; the albedo
// is the fabric's (no factors).
#version 460
#include "layouts.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(push_constant) uniform Push { ImageIoParams params; } pc;
layout(set = 0, binding = 0, rgba32f) uniform readonly image2D normal_coverage;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D tangent;
layout(set = 0, binding = 2, rgba32f) uniform readonly image2D view;
layout(set = 0, binding = 3) writeonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    if (px.x >= width || px.y >= pc.params.dims.y) {
        return;
    }
    ivec2 at = ivec2(px);
    // The object index of a composited G-buffer (tangent.w) is 0: one material.
    vec4 t = vec4(imageLoad(tangent, at).xyz, 0.0);
    gbuffer[px.y * width + px.x] =
        GpuGBufferTexel(imageLoad(normal_coverage, at), t, imageLoad(view, at), vec4(0.0));
}
