// Background pass: the pixels that show no surface get, for a built-in shape or a mesh, the
// map along the camera ray, coverage 0, exactly as the shade pass writes them (the same
// texture read), else 0; the reference and Monte Carlo frames run it after their
// integration, on their accumulator. Covered pixels are left as the integration wrote them.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "envmap.glsl"
#include "gbuffer_texel.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(push_constant) uniform Push { BackgroundParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) uniform sampler2D environment;
layout(set = 0, binding = 2) buffer AccumBuf { ReferenceAccum accum[]; };

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    if (px.x >= width || px.y >= pc.params.dims.y) {
        return;
    }
    uint index = px.y * width + px.x;
    GpuGBufferTexel g = gbuffer[index];
    if (texel_covered(g)) {
        return;
    }
    vec3 view = scaled_direction(g.view.xyz);
    vec4 bg = vec4(0.0);
    if (pc.params.dims.z != 0u && view != vec3(0.0)) {
        bg = vec4(textureLod(environment, latlong_uv(-view), 0.0).rgb, 0.0);
    }
    accum[index] = ReferenceAccum(bg, vec4(0.0));
}
