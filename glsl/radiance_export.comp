// Radiance export: the shade pass's output (linear RGB radiance and coverage per pixel)
// into an embedding application's rgba32f storage image in GENERAL layout, one invocation
// per pixel. Pixels that show no surface get 0 with coverage 0.
#version 460
#include "layouts.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(push_constant) uniform Push { ImageIoParams params; } pc;
layout(set = 0, binding = 0) readonly buffer RadianceBuf { vec4 radiance[]; };
layout(set = 0, binding = 1, rgba32f) uniform writeonly image2D image;

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    if (px.x >= width || px.y >= pc.params.dims.y) {
        return;
    }
    imageStore(image, ivec2(px), radiance[px.y * width + px.x]);
}
