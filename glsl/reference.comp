// Reference pass: equation (1) of docs/method.md by brute force over every texel of a lat-long
// map, solid-angle weighted, in chunks of texels added to a compensated per-pixel sum (so
// that a 1024x512 map over a 512x512 image runs as many short submissions). Each texel
// arrives as its radiance times its solid angle and its centre direction (FitTexel);
// zero texels are skipped. With FULL_MODEL the integrand is the full Sadeghi model of the
// fabric in FabricBuf and its tangent samples (docs/method.md §6.1, full_model.glsl; with
// masking, over each texel's part above the horizon, §6.4), else the paper's single thread
// from the push constants.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "model.glsl"
#include "gbuffer_texel.glsl"
#include "full_model.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
// The full model (passes::reference::ReferenceSpec::FullModel); false: the paper's model.
layout(constant_id = 2) const bool FULL_MODEL = false;
// Width of the masking blend u(d), radians (model::visibility::MASKING_BLEND_DEG).
layout(constant_id = 3) const float MASKING_BLEND = 0.34906585;

layout(push_constant) uniform Push { ReferenceParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) readonly buffer MapBuf { FitTexel texels[]; };
layout(set = 0, binding = 2) buffer AccumBuf { ReferenceAccum accum[]; };
// The full model's fabric (fabrics[0]) and its tangent samples; a placeholder without
// FULL_MODEL.
layout(set = 0, binding = 3) readonly buffer FabricBuf { GpuFabric fabrics[]; };
layout(set = 0, binding = 4) readonly buffer TangentBuf { GpuTangentSample tangent_samples[]; };

// The chunk's texels against the full model at pixel `index`, added to its compensated sum.
// Each texel loops over the fabric's tangent samples (the pass sizes its chunks for it).
void integrate_full_model(uint index) {
    SurfaceFrame s;
    vec3 view;
    if (!full_texel_frame(gbuffer[index], s, view)) {
        return;
    }
    GpuFabric fabric = fabric_with_albedo(fabrics[0], texel_albedo(gbuffer[index]));
    uint first_sample = fabric.counts.y;
    uint last_sample = first_sample + fabric.counts.z;
    uint first = pc.params.map.z;
    uint last = first + pc.params.map.w;
    // With masking a texel that straddles the horizon counts its part above it, taken at
    // that part's direction (texel_above_horizon).
    bool masking = (fabric.counts.w & FABRIC_MASKING) != 0u;
    float half_theta = 0.5 * PI / float(pc.params.map.y);
    float half_phi = PI / float(pc.params.map.x);
    precise vec3 sum = vec3(0.0);
    precise vec3 comp = vec3(0.0);
    for (uint k = first; k < last; ++k) {
        vec3 l = texels[k].radiance_weight.rgb;
        if (l == vec3(0.0)) {
            continue;
        }
        vec4 part = vec4(texels[k].direction.xyz, 1.0);
        if (masking) {
            part = texel_above_horizon(part.xyz, s.n, half_theta, half_phi);
        }
        if (part.w == 0.0 || !full_visible(s, fabric, part.xyz, view)) {
            continue;
        }
        FullSum f = full_sum_begin(s, fabric, view);
        for (uint j = first_sample; j < last_sample; ++j) {
            full_sum_add(f, s, fabric, tangent_samples[j], part.xyz, view, MASKING_BLEND);
        }
        vec3 value = (part.w * l) * full_sum_value(f, fabric);
        precise vec3 y = value - comp;
        precise vec3 t = sum + y;
        comp = (t - sum) - y;
        sum = t;
    }
    ReferenceAccum a = accum[index];
    precise vec3 y = sum - a.compensation.rgb;
    precise vec3 t = a.sum.rgb + y;
    a.compensation.rgb = (t - a.sum.rgb) - y;
    a.sum = vec4(t, 1.0);
    accum[index] = a;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    if (px.x >= width || px.y >= pc.params.dims.y) {
        return;
    }
    uint index = px.y * width + px.x;
    if (FULL_MODEL) {
        integrate_full_model(index);
        return;
    }
    FibreFrame f;
    vec3 view;
    if (!texel_frame(gbuffer[index], f, view)) {
        return;
    }
    FibreDir o = fibre_dir(f, view);

    float f0 = pc.params.fabric.x;
    float gamma_s = pc.params.fabric.y;
    float gamma_v = pc.params.fabric.z;
    float eta_exact = pc.params.fabric.w; // 0: Schlick
    float kd = pc.params.albedo_kd.w;
    vec3 albedo = pc.params.albedo_kd.rgb * texel_albedo(gbuffer[index]);
    uint first = pc.params.map.z;
    uint last = first + pc.params.map.w;
    // Kahan sums of the RGB radiance over the chunk.
    // `precise`: the compiler must not reassociate the compensation away.
    precise vec3 sum = vec3(0.0);
    precise vec3 comp = vec3(0.0);
    for (uint k = first; k < last; ++k) {
        vec3 l = texels[k].radiance_weight.rgb;
        if (l == vec3(0.0)) {
            continue;
        }
        vec3 w = texels[k].direction.xyz;
        float terms[TERM_COUNT] = scattering_terms(fibre_dir(f, w), o, f0, eta_exact, gamma_s,
                                                   gamma_v, kd);
        vec3 value = l * SUM_TERMS(terms, albedo);
        precise vec3 y = value - comp;
        precise vec3 s = sum + y;
        comp = (s - sum) - y;
        sum = s;
    }
    // Add the chunk to the pixel's compensated total.
    ReferenceAccum a = accum[index];
    precise vec3 y = sum - a.compensation.rgb;
    precise vec3 s = a.sum.rgb + y;
    a.compensation.rgb = (s - a.sum.rgb) - y;
    a.sum = vec4(s, 1.0);
    accum[index] = a;
}
