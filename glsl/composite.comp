// Composite pass: the G-buffers of a scene's objects, all seen by one camera, into one
// G-buffer, one object per dispatch. The first object dispatched initialises every texel
// (so background texels keep its view: the camera ray when it is a shape or a mesh). Each
// later object replaces the texels it covers where it is nearer: a smaller depth (view.w,
// the distance from the eye; none = +inf, see gbuffer_texel.glsl), or an equal depth and a
// smaller object index, so that the result does not depend on the order of the dispatches
// and ties go to the object listed first. The texel written is the object's own, with the
// object's index in tangent.w; the shade pass selects a material's pixels by it.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "gbuffer_texel.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(push_constant) uniform Push { CompositeParams params; } pc;
layout(set = 0, binding = 0) readonly buffer ObjectBuf { GpuGBufferTexel object_texels[]; };
layout(set = 0, binding = 1) buffer SceneBuf { GpuGBufferTexel scene_texels[]; };

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    uint height = pc.params.dims.y;
    if (px.x >= width || px.y >= height) {
        return;
    }
    uint index = px.y * width + px.x;
    uint object = pc.params.dims.z;
    bool first = pc.params.dims.w != 0u;
    GpuGBufferTexel g = object_texels[index];
    if (!first) {
        if (!texel_covered(g)) {
            return;
        }
        GpuGBufferTexel current = scene_texels[index];
        if (texel_covered(current)) {
            float depth = texel_depth(g);
            float current_depth = texel_depth(current);
            bool nearer = depth < current_depth
                || (depth == current_depth && object < texel_object(current));
            if (!nearer) {
                return;
            }
        }
    }
    g.tangent.w = float(object);
    scene_texels[index] = g;
}
