// Monte Carlo pass: equation (1) of docs/method.md estimated with N directions per pixel, by
// importance sampling of the map, of the cloth model, or both combined by multiple importance
// sampling (docs/method.md §2.1). Twin: src/reference/sampling.rs.
//
// Map samples are texel centres drawn in proportion to max(rgb) times solid angle (an alias
// table: one slot uniformly, then the slot's texel or its alias), weighted L omega / p_k.
// BSDF samples are continuous directions drawn from a mixture over the model's three parts;
// the integrand they see is piecewise constant over the map's texels: f_s cos(theta_i) at the
// centre of the texel the direction falls in, times L omega_mid / omega_exact. Its integral
// over a texel is the reference pass's term f_s cos L omega_mid, so both strategies estimate
// exactly the reference pass's sum. The MIS weights are the power heuristic of the two
// strategies' densities at the texel (the BSDF's at the texel centre), functions of the texel
// only, so that w_map + w_bsdf = 1 texel by texel. Samples arrive in chunks (one submission
// each) and are added, divided by their strategy's sample count, to a compensated per-pixel
// sum.
//
// With FULL_MODEL the integrand is the full Sadeghi model of the fabric in FabricBuf and its
// tangent samples (docs/method.md §6.2, full_model.glsl) at the texel centre, by the same
// strategies: map samples as above; BSDF samples pick a tangent sample in proportion to its
// weight, then draw from its thread's mixture in its tilted frame, with the density of the
// mixture over all tangent samples.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "model.glsl"
#include "gbuffer_texel.glsl"
#include "full_model.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
// Least share of each mixture component (reference::sampling::MIXTURE_FLOOR).
layout(constant_id = 2) const float MIXTURE_FLOOR = 0.05;
// Smallest cos(theta) a density per solid angle divides by (reference::sampling::MIN_COS_THETA).
layout(constant_id = 3) const float MIN_COS_THETA = 1e-20;
// Entries of the mixture table (reference::sampling::MIXTURE_ENTRIES).
layout(constant_id = 4) const uint MIXTURE_ENTRIES = 33u;
// The full model (passes::monte_carlo::MonteCarloSpec::FullModel); false: the paper's model.
layout(constant_id = 5) const bool FULL_MODEL = false;
// Width of the masking blend u(d), radians (model::visibility::MASKING_BLEND_DEG).
layout(constant_id = 6) const float MASKING_BLEND = 0.34906585;

layout(push_constant) uniform Push { MonteCarloParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) readonly buffer AliasBuf { MonteCarloTexel texels[]; };
layout(set = 0, binding = 2) buffer AccumBuf { ReferenceAccum accum[]; };
layout(set = 0, binding = 3) readonly buffer RadianceBuf { MonteCarloRadiance radiance[]; };
// Directional integrals of the model's parts (indexed by TERM_*) at
// |theta_o| = (pi / 2) k / (MIXTURE_ENTRIES - 1) (reference::sampling::MixtureTable); the
// full model's thread k has its table at entries k MIXTURE_ENTRIES onwards.
layout(set = 0, binding = 4) readonly buffer MixtureBuf { vec4 mixture_table[]; };
// The full model's fabric (fabrics[0]) and its tangent samples; a placeholder without
// FULL_MODEL.
layout(set = 0, binding = 5) readonly buffer FabricBuf { GpuFabric fabrics[]; };
layout(set = 0, binding = 6) readonly buffer TangentBuf { GpuTangentSample tangent_samples[]; };

// Jarzynski and Olano's pcg3d: three decorrelated 32-bit words per (pixel, sample, seed). It
// is a bijection of uvec3, so pcg3d(pcg3d(v)) gives three more words, distinct per input.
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

// The top 24 bits of a word as a uniform number in [0, 1), exact in fp32.
float unit24(uint r) {
    return float(r >> 8u) * (1.0 / 16777216.0);
}

// Shares of the mixture's components (indexed by TERM_*) for a view at theta_o: the tabulated
// directional integrals interpolated in |theta_o|, each at least MIXTURE_FLOOR of their sum,
// normalised (MixtureTable::shares).
vec3 mixture_shares(float theta_o) {
    float x = min(abs(theta_o) / HALF_PI, 1.0) * float(MIXTURE_ENTRIES - 1u);
    uint k = min(uint(x), MIXTURE_ENTRIES - 2u);
    float f = x - float(k);
    vec3 a = mixture_table[k].xyz;
    vec3 raw = a + f * (mixture_table[k + 1u].xyz - a);
    vec3 w = max(raw, MIXTURE_FLOOR * (raw.x + raw.y + raw.z));
    float total = w.x + w.y + w.z;
    return total > 0.0 ? w / total : vec3(1.0 / 3.0);
}

// The mixture's density per solid angle at i for the view o (sampling::density):
// (s_s N(theta_i; -theta_o, 2 gamma_s) c / 4 + s_v N(theta_i; -theta_o, 2 gamma_v) / 2 pi)
// / cos(theta_i) + s_i / 4 pi, with c = cos(phi_d / 2) = |p_i + p_o| / 2.
float bsdf_density(FibreDir i, FibreDir o, vec3 shares, float gamma_s, float gamma_v) {
    float c = 0.5 * length(i.perp + o.perp);
    float d = i.theta + o.theta;
    float ps = unit_gaussian(2.0 * gamma_s, d) * 0.25 * c;
    float pv = unit_gaussian(2.0 * gamma_v, d) * (0.5 / PI);
    return (shares[TERM_SURFACE] * ps + shares[TERM_VOLUME_GAUSSIAN] * pv)
               / max(i.cos_theta, MIN_COS_THETA)
           + shares[TERM_VOLUME_ISOTROPIC] * (0.25 / PI);
}

// Draws a direction from the mixture for the view o with four uniform numbers
// (sampling::sample): u.x picks the component, u.y and u.z give a standard normal
// (Box-Muller) or sin(theta), u.w the azimuth. False for a failed sample (|theta_i| >= pi / 2),
// which contributes zero: the density is the untruncated Gaussian's.
bool sample_bsdf(FibreDir o, vec3 shares, float gamma_s, float gamma_v, vec4 u,
                 out FibreDir i) {
    float z = sqrt(-2.0 * log(1.0 - u.y)) * cos(TWO_PI * u.z);
    float theta;
    vec2 perp;
    if (u.x < shares[TERM_SURFACE]) {
        // Surface: theta_i ~ N(-theta_o, 2 gamma_s), phi_d = 2 asin(2 xi - 1) with density
        // cos(phi_d / 2) / 4; p_i is p_o turned by phi_d.
        theta = -o.theta + 2.0 * gamma_s * z;
        float phi_d = 2.0 * asin(2.0 * u.w - 1.0);
        float cd = cos(phi_d);
        float sd = sin(phi_d);
        perp = vec2(cd * o.perp.x - sd * o.perp.y, sd * o.perp.x + cd * o.perp.y);
    } else {
        // Volume: theta_i ~ N(-theta_o, 2 gamma_v); isotropic: sin(theta_i) uniform. Both
        // with a uniform azimuth.
        theta = u.x < shares[TERM_SURFACE] + shares[TERM_VOLUME_GAUSSIAN]
              ? -o.theta + 2.0 * gamma_v * z
              : asin(2.0 * u.y - 1.0);
        float phi = TWO_PI * u.w;
        perp = vec2(cos(phi), sin(phi));
    }
    i.theta = theta;
    i.psi = HALF_PI - abs(theta);
    i.cos_theta = sin(i.psi);
    i.perp = perp;
    return i.psi > 0.0;
}

// The map texel whose lat-long cell holds d (docs/method.md §7; EnvMap::texel_of): columns
// wrap, rows clamp. theta = atan2(|d.xz|, d.y) keeps full precision at the map's poles.
uint map_texel(vec3 d, uint width, uint height) {
    float theta = atan(length(d.xz), d.y);
    float phi = (d.x == 0.0 && d.z == 0.0) ? 0.0 : atan(d.z, d.x);
    if (phi < 0.0) {
        phi += TWO_PI;
    }
    uint i = uint(phi * (float(width) / TWO_PI)) % width;
    uint j = min(uint(theta * (float(height) / PI)), height - 1u);
    return j * width + i;
}

// Power-heuristic weights (map, bsdf) from a = n_map p_map and b = n_bsdf p_bsdf at one texel
// (sampling::mis_weights for counts both positive): both scaled by their maximum, so no square
// overflows; where neither density is positive the BSDF strategy takes the texel.
vec2 mis_weights(float a, float b) {
    float m = max(a, b);
    if (!(m > 0.0)) {
        return vec2(0.0, 1.0);
    }
    a /= m;
    b /= m;
    a *= a;
    b *= b;
    return vec2(a, b) / (a + b);
}

// Shares of the mixture's components for thread k of the full model at theta_o: as
// mixture_shares, from the thread's table (entries k MIXTURE_ENTRIES onwards).
vec3 thread_mixture_shares(uint k, float theta_o) {
    uint base = k * MIXTURE_ENTRIES;
    float x = min(abs(theta_o) / HALF_PI, 1.0) * float(MIXTURE_ENTRIES - 1u);
    uint j = min(uint(x), MIXTURE_ENTRIES - 2u);
    float f = x - float(j);
    vec3 a = mixture_table[base + j].xyz;
    vec3 raw = a + f * (mixture_table[base + j + 1u].xyz - a);
    vec3 w = max(raw, MIXTURE_FLOOR * (raw.x + raw.y + raw.z));
    float total = w.x + w.y + w.z;
    return total > 0.0 ? w / total : vec3(1.0 / 3.0);
}

// The full model's BSDF density per solid angle at w for the view: the mixture over the
// tangent samples s (probability w_s / W, inv_weight = 1 / W) of bsdf_density in each
// sample's tilted frame with its thread's shares and widths.
float full_bsdf_density(SurfaceFrame sf, GpuFabric fabric, vec3 w, vec3 view,
                        float inv_weight) {
    uint first = fabric.counts.y;
    uint last = first + fabric.counts.z;
    float p = 0.0;
    for (uint j = first; j < last; ++j) {
        GpuTangentSample ts = tangent_samples[j];
        if (ts.tilt_weight.z == 0.0) {
            continue;
        }
        FibreFrame f = tangent_frame(sf, ts);
        uint k = tangent_thread(ts);
        FibreDir o = fibre_dir(f, view);
        GpuThread thread = fabric.threads[k];
        p += ts.tilt_weight.z * bsdf_density(fibre_dir(f, w), o, thread_mixture_shares(k, o.theta),
                                             thread.widths.x, thread.widths.y);
    }
    return p * inv_weight;
}

// The chunk's samples of the full model at pixel `index`, added to its compensated sum, by
// the strategy of main: a map sample as there; a BSDF sample picks tangent sample j with
// probability w_j / W (a scan of the running weights against u W; rounding past the end takes
// the last sample of positive weight), draws a direction from its thread's mixture in its
// tilted frame (sample_bsdf), and divides by full_bsdf_density at the drawn direction. The
// integrand is the full model's over the texel the direction lands in as the reference
// takes it (its centre; with masking, its part above the horizon, §6.4); the MIS
// weights are main's, with full_bsdf_density at the texel centre. Each sample loops over the
// tangent samples up to four times (the pass sizes its chunks for it). Twin of the BSDF
// strategy: FullMixture in src/reference/sampling.rs.
void estimate_full_model(uint index) {
    SurfaceFrame sf;
    vec3 view;
    if (!full_texel_frame(gbuffer[index], sf, view)) {
        return;
    }
    GpuFabric fabric = fabric_with_albedo(fabrics[0], texel_albedo(gbuffer[index]));
    uint first_sample = fabric.counts.y;
    uint last_sample = first_sample + fabric.counts.z;
    uint slots = pc.params.dims.z;
    uint seed = pc.params.dims.w;
    uint first = pc.params.samples.x;
    uint last = first + pc.params.samples.y;
    uint total = pc.params.samples.z;
    uint sampling = pc.params.samples.w;
    uint map_width = pc.params.map.x;
    uint map_height = pc.params.map.y;
    bool masking = (fabric.counts.w & FABRIC_MASKING) != 0u;
    float half_theta = 0.5 * PI / float(map_height);
    float half_phi = PI / float(map_width);
    uint n_map = sampling == SAMPLING_MAP ? total
                                          : (sampling == SAMPLING_BSDF ? 0u : (total + 1u) / 2u);
    uint n_bsdf = total - n_map;
    float inv_map = n_map > 0u ? 1.0 / float(n_map) : 0.0;
    float inv_bsdf = n_bsdf > 0u ? 1.0 / float(n_bsdf) : 0.0;
    bool weighted = sampling == SAMPLING_MIS && n_bsdf > 0u;
    // W, the tangent samples' total weight, and the last sample of positive weight.
    float total_weight = 0.0;
    uint last_positive = first_sample;
    if (n_bsdf > 0u) {
        for (uint j = first_sample; j < last_sample; ++j) {
            float w = tangent_samples[j].tilt_weight.z;
            total_weight += w;
            last_positive = w > 0.0 ? j : last_positive;
        }
    }
    float inv_weight = total_weight > 0.0 ? 1.0 / total_weight : 0.0;

    precise vec3 sum = vec3(0.0);
    precise vec3 comp = vec3(0.0);
    for (uint s = first; s < last; ++s) {
        uvec3 r = pcg3d(uvec3(index, s, seed));
        bool from_map = sampling == SAMPLING_MAP || (sampling == SAMPLING_MIS && (s & 1u) == 0u);
        uint texel;
        vec3 factor;
        if (from_map) {
            uint slot, low;
            umulExtended(r.x, slots, slot, low);
            texel = unit24(r.y) < texels[slot].direction_keep.w ? slot : texels[slot].alias.x;
            factor = texels[texel].weight.rgb * inv_map;
        } else {
            if (!(total_weight > 0.0)) {
                continue; // every thread of coverage 0: the integrand is 0
            }
            uvec3 r2 = pcg3d(r);
            uvec3 r3 = pcg3d(r2);
            float target = unit24(r3.x) * total_weight;
            uint chosen = last_positive;
            float running = 0.0;
            for (uint j = first_sample; j < last_sample; ++j) {
                float w = tangent_samples[j].tilt_weight.z;
                running += w;
                if (w > 0.0 && running > target) {
                    chosen = j;
                    break;
                }
            }
            GpuTangentSample ts = tangent_samples[chosen];
            FibreFrame f = tangent_frame(sf, ts);
            uint k = tangent_thread(ts);
            GpuThread thread = fabric.threads[k];
            FibreDir o = fibre_dir(f, view);
            vec4 u = vec4(unit24(r.z), unit24(r2.x), unit24(r2.y), unit24(r2.z));
            FibreDir i;
            if (!sample_bsdf(o, thread_mixture_shares(k, o.theta), thread.widths.x,
                             thread.widths.y, u, i)) {
                continue;
            }
            vec3 w = sin(i.theta) * f.t + i.cos_theta * (i.perp.x * f.n + i.perp.y * f.b);
            texel = map_texel(w, map_width, map_height);
            factor = radiance[texel].radiance_density.rgb
                     * (inv_bsdf / full_bsdf_density(sf, fabric, w, view, inv_weight));
        }
        // The texel's value is the reference's (§6.4): with masking, its part above the
        // horizon at that part's direction; MIS weighs the strategies at its centre c.
        vec3 c = texels[texel].direction_keep.xyz;
        vec4 part = vec4(c, 1.0);
        if (masking) {
            part = texel_above_horizon(c, sf.n, half_theta, half_phi);
        }
        if (factor == vec3(0.0) || part.w == 0.0 || !full_visible(sf, fabric, part.xyz, view)) {
            continue;
        }
        float weight = 1.0;
        if (weighted) {
            vec2 mis = mis_weights(float(n_map) * radiance[texel].radiance_density.w,
                                   float(n_bsdf)
                                       * full_bsdf_density(sf, fabric, c, view, inv_weight));
            weight = from_map ? mis.x : mis.y;
        }
        FullSum fs = full_sum_begin(sf, fabric, view);
        for (uint j = first_sample; j < last_sample; ++j) {
            full_sum_add(fs, sf, fabric, tangent_samples[j], part.xyz, view, MASKING_BLEND);
        }
        vec3 value = (weight * part.w) * factor * full_sum_value(fs, fabric);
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
        estimate_full_model(index);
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
    uint slots = pc.params.dims.z;
    uint seed = pc.params.dims.w;
    uint first = pc.params.samples.x;
    uint last = first + pc.params.samples.y;
    uint total = pc.params.samples.z;
    uint sampling = pc.params.samples.w;
    uint map_width = pc.params.map.x;
    uint map_height = pc.params.map.y;
    // Samples per strategy: MIS alternates, the map first (sampling::alternating_counts).
    uint n_map = sampling == SAMPLING_MAP ? total
                                          : (sampling == SAMPLING_BSDF ? 0u : (total + 1u) / 2u);
    uint n_bsdf = total - n_map;
    float inv_map = n_map > 0u ? 1.0 / float(n_map) : 0.0;
    float inv_bsdf = n_bsdf > 0u ? 1.0 / float(n_bsdf) : 0.0;
    bool weighted = sampling == SAMPLING_MIS && n_bsdf > 0u;
    vec3 shares = mixture_shares(o.theta);

    precise vec3 sum = vec3(0.0);
    precise vec3 comp = vec3(0.0);
    for (uint s = first; s < last; ++s) {
        uvec3 r = pcg3d(uvec3(index, s, seed));
        bool from_map = sampling == SAMPLING_MAP || (sampling == SAMPLING_MIS && (s & 1u) == 0u);
        // The texel the sample lands in, and what multiplies f_s cos(theta_i) at its centre
        // (before the MIS weight): L omega / (p_k n_map) for the map, L omega_mid /
        // (omega_exact p_B n_bsdf) for the BSDF, p_B at the sampled direction.
        uint texel;
        vec3 factor;
        if (from_map) {
            // Slot floor(r.x * slots / 2^32): uniform over the slots without float rounding.
            uint slot, low;
            umulExtended(r.x, slots, slot, low);
            texel = unit24(r.y) < texels[slot].direction_keep.w ? slot : texels[slot].alias.x;
            factor = texels[texel].weight.rgb * inv_map;
        } else {
            uvec3 r2 = pcg3d(r);
            vec4 u = vec4(unit24(r.z), unit24(r2.x), unit24(r2.y), unit24(r2.z));
            FibreDir i;
            if (!sample_bsdf(o, shares, gamma_s, gamma_v, u, i)) {
                continue;
            }
            vec3 w = sin(i.theta) * f.t + i.cos_theta * (i.perp.x * f.n + i.perp.y * f.b);
            texel = map_texel(w, map_width, map_height);
            factor = radiance[texel].radiance_density.rgb
                     * (inv_bsdf / bsdf_density(i, o, shares, gamma_s, gamma_v));
        }
        if (factor == vec3(0.0)) {
            continue; // a black texel
        }
        FibreDir c = fibre_dir(f, texels[texel].direction_keep.xyz);
        float weight = 1.0;
        if (weighted) {
            vec2 w = mis_weights(float(n_map) * radiance[texel].radiance_density.w,
                                 float(n_bsdf) * bsdf_density(c, o, shares, gamma_s, gamma_v));
            weight = from_map ? w.x : w.y;
        }
        float terms[TERM_COUNT] = scattering_terms(c, o, f0, eta_exact, gamma_s, gamma_v, kd);
        vec3 value = weight * factor * SUM_TERMS(terms, albedo);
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
