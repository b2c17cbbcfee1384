// Monte Carlo pass: equation (1) of docs/method.md estimated with N samples per pixel drawn from
// the map in proportion to max(rgb) times solid angle (an alias table: one slot uniformly,
// then the slot's texel or its alias). Each sample is a texel centre, so the estimate
// converges to the reference pass's sum, with error ~ 1/sqrt(N). Samples arrive in chunks
// (one submission each) and are added, divided by N, to a compensated per-pixel sum.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "model.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;

layout(push_constant) uniform Push { MonteCarloParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) readonly buffer AliasBuf { MonteCarloTexel texels[]; };
layout(set = 0, binding = 2) buffer AccumBuf { ReferenceAccum accum[]; };

// Jarzynski and Olano's pcg3d: three decorrelated 32-bit words per (pixel, sample, seed).
uvec3 pcg3d(uvec3 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    return v;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    if (px.x >= width || px.y >= pc.params.dims.y) {
        return;
    }
    uint index = px.y * width + px.x;
    vec3 t, n, b, view;
    if (!texel_frame(gbuffer[index], t, n, b, view)) {
        return;
    }
    FibreDir o = fibre_dir(t, n, b, view);

    float f0 = pc.params.fabric.x;
    float gamma_s = pc.params.fabric.y;
    float gamma_v = pc.params.fabric.z;
    float kd = pc.params.albedo_kd.w;
    vec3 albedo = pc.params.albedo_kd.rgb;
    uint slots = pc.params.dims.z;
    uint seed = pc.params.dims.w;
    uint first = pc.params.samples.x;
    uint last = first + pc.params.samples.y;
    float inv_n = 1.0 / float(pc.params.samples.z);
    precise vec3 sum = vec3(0.0);
    precise vec3 comp = vec3(0.0);
    for (uint s = first; s < last; ++s) {
        uvec3 r = pcg3d(uvec3(index, s, seed));
        // Slot floor(r.x * slots / 2^32): uniform over the slots without float rounding.
        uint slot, low;
        umulExtended(r.x, slots, slot, low);
        MonteCarloTexel k = texels[slot];
        float keep = float(r.y >> 8u) * (1.0 / 16777216.0);
        if (keep >= k.direction_keep.w) {
            k = texels[k.alias.x];
        }
        vec3 w = k.direction_keep.xyz;
        vec3 terms = scattering_terms(fibre_dir(t, n, b, w), o, f0, gamma_s, gamma_v, kd);
        vec3 value = inv_n * k.weight.rgb * (terms.x + albedo * (terms.y + terms.z));
        precise vec3 y = value - comp;
        precise vec3 s2 = sum + y;
        comp = (s2 - sum) - y;
        sum = s2;
    }
    ReferenceAccum a = accum[index];
    precise vec3 y = sum - a.compensation.rgb;
    precise vec3 s = a.sum.rgb + y;
    a.compensation.rgb = (s - a.sum.rgb) - y;
    a.sum = vec4(s, 1.0);
    accum[index] = a;
}
