// Shade pass: SG-integrated cloth radiance for every G-buffer texel (docs/method.md §3).
// L_o = sum_j mu_j (S_j + A (V_j + I_j)), each term integrated in closed form in phi (the
// azimuthal table) and by piecewise-linear Gaussian quadrature in theta_i.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "envmap.glsl"
#include "gbuffer_texel.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const int INTERVALS = 4;
layout(constant_id = 3) const uint MAX_LOBES = 64;
// Which terms are evaluated (a disabled term costs nothing; term_enabled) and how lambda_phi
// is formed.
layout(constant_id = 4) const bool ENABLE_SURFACE = true;
layout(constant_id = 5) const bool ENABLE_VOLUME = true;
layout(constant_id = 6) const bool ENABLE_ISOTROPIC = true;
layout(constant_id = 7) const bool FROZEN_LAMBDA_PHI = false;
// Background pixels show the environment map (built-in shapes) or stay 0 (G-buffer input).
layout(constant_id = 8) const bool BACKGROUND_ENV = false;
// Schlick Fresnel; off: F_r = F_t = 1 (the surface term then needs only N_1, the volume none).
layout(constant_id = 9) const bool FRESNEL = true;
// Scenes of several objects: the G-buffer is composited (tangent.w = object index) and this
// dispatch shades only the pixels whose object has material dims.w (object_material maps
// objects to materials); material 0 also writes the background. Off: every pixel.
layout(constant_id = 10) const bool SELECT_MATERIAL = false;
// Whether some lobe's sharpness may exceed the table's last column (the host knows: the fit
// bounds it, given lobes are read). Off, lambda_phi <= lambda never leaves the table and the
// Gauss–Hermite path beyond it is compiled out: lavapipe evaluates both sides of every
// branch, so that path cost a fifth of the pass even where no lane took it.
layout(constant_id = 11) const bool SHARP_LOBES = true;
// F_r is the degree-5 polynomial of the push constants (the fit to the exact Fresnel,
// Scattering::fresnel_polynomial); off: Schlick's with F0, by the formula the golden images were
// made with.
layout(constant_id = 12) const bool FRESNEL_POLYNOMIAL = false;
// The full Sadeghi model (docs/method.md §6.3): the material's threads and tangent samples
// from the fabric buffers, each sample's closed form in its tilted frame. Off: the paper's
// one-thread model from the push constants, as the golden images were made.
layout(constant_id = 13) const bool FULL_MODEL = false;
// Some material of the dispatch has masking or reweighting: the visibility rule runs (its
// flags, per material, say which factors).
layout(constant_id = 14) const bool VISIBILITY = false;
// The pair factor's blend width, radians (reference::full::MASKING_BLEND_DEG).
layout(constant_id = 15) const float MASKING_BLEND = 0.34906585;
// The visibility rule's points per lobe, on a cap of CAP_WIDTHS lobe widths
// (reference::sg_full::VISIBILITY_POINTS, CAP_WIDTHS).
layout(constant_id = 16) const uint VISIBILITY_POINTS = 64;
layout(constant_id = 17) const float CAP_WIDTHS = 3.0;

layout(push_constant) uniform Push { ShadeParams params; } pc;
layout(set = 0, binding = 0) readonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) readonly buffer LobeBuf { GpuLobe lobes[]; };
layout(set = 0, binding = 2) uniform sampler2DArray azimuthal_table;
layout(set = 0, binding = 3) uniform sampler2D environment;
layout(set = 0, binding = 4) writeonly buffer OutBuf { vec4 radiance[]; };
layout(set = 0, binding = 5) readonly buffer ObjectMaterialBuf { uint object_material[]; };
layout(set = 0, binding = 6) readonly buffer FabricBuf { GpuFabric fabrics[]; };
layout(set = 0, binding = 7) readonly buffer SampleBuf { GpuTangentSample tangent_samples[]; };

// Table texel centres: lambda_k = exp(ln_min + k (ln_max - ln_min) / (W - 1)),
// u_i = pi i / (H - 1); texture coordinate of a sample x in [0, 1]: (x (W - 1) + 0.5) / W.
vec4 table_fetch(float lambda_phi, float u, int layer) {
    float ln_min = pc.params.table_lambda.x;
    float ln_max = pc.params.table_lambda.y;
    float w = pc.params.table_lambda.z;
    float h = pc.params.table_lambda.w;
    float x = clamp((log(max(lambda_phi, 1e-30)) - ln_min) / (ln_max - ln_min), 0.0, 1.0);
    float y = clamp(u / PI, 0.0, 1.0);
    vec2 st = vec2((x * (w - 1.0) + 0.5) / w, (y * (h - 1.0) + 0.5) / h);
    return textureLod(azimuthal_table, vec3(st, float(layer)), 0.0);
}

// Whether lambda_phi lies above the last tabulated sharpness.
bool beyond_table(float lambda_phi) {
    return log(max(lambda_phi, 1e-30)) > pc.params.table_lambda.y;
}

// b_0 = 1, b_1 .. b_5 of F_r(x) = sum_k b_k x^k.
float[6] fresnel_coefficients() {
    vec4 low = pc.params.fresnel_low;
    return float[6](1.0, low.x, low.y, low.z, low.w, pc.params.fresnel_high.x);
}

#include "cloth.glsl"
#include "full_model.glsl"

// Whether a term (TERM_*) is evaluated: constant for a constant argument, so that a disabled
// term is compiled out.
bool term_enabled(int term) {
    return term == TERM_SURFACE ? ENABLE_SURFACE
         : (term == TERM_VOLUME_GAUSSIAN ? ENABLE_VOLUME : ENABLE_ISOTROPIC);
}

// One thread's parameters as the closed form reads them.
struct ThreadParams {
    float f0;
    float gamma_s;
    float gamma_v;
    vec3 albedo;
    float kd;
};

// The parts S_j, V_j, I_j of one lobe of unit amplitude in the frame f, the view's fibre
// angles ang_o (docs/method.md §3), the volume parts without the albedo.
float[TERM_COUNT] lobe_terms(FibreFrame f, vec3 ang_o, GpuLobe lobe, ThreadParams p) {
    float theta_o = ang_o.x;
    float psi_o = ang_o.z;
    bool frozen = FROZEN_LAMBDA_PHI;
    vec3 ang = fibre_angles(f, lobe.axis_sharpness.xyz);
    LobeInFrame l;
    l.lambda = lobe.axis_sharpness.w;
    l.theta_xi = ang.x;
    l.cos_theta_xi = sin(ang.z);
    l.u = abs(wrap_angle(ang.y - ang_o.y));
    float terms[TERM_COUNT] = float[TERM_COUNT](0.0, 0.0, 0.0);
    if (term_enabled(TERM_SURFACE)) {
        terms[TERM_SURFACE] =
            surface_integral(p.gamma_s, theta_o, psi_o, l, p.f0, INTERVALS, frozen);
    }
    if (term_enabled(TERM_VOLUME_GAUSSIAN) || term_enabled(TERM_VOLUME_ISOTROPIC)) {
        vec2 vi = volume_isotropic_integrals(p.gamma_v, theta_o, psi_o, l, p.f0, INTERVALS,
                                             frozen);
        if (term_enabled(TERM_VOLUME_GAUSSIAN)) {
            terms[TERM_VOLUME_GAUSSIAN] = (1.0 - p.kd) * vi.x;
        }
        if (term_enabled(TERM_VOLUME_ISOTROPIC)) {
            terms[TERM_VOLUME_ISOTROPIC] = p.kd * vi.y;
        }
    }
    return terms;
}

// mu_j (S_j + A (V_j + I_j)) of one lobe (lobe_terms).
vec3 lobe_radiance(FibreFrame f, vec3 ang_o, GpuLobe lobe, ThreadParams p) {
    float terms[TERM_COUNT] = lobe_terms(f, ang_o, lobe, p);
    return lobe.amplitude.rgb * SUM_TERMS(terms, p.albedo);
}

// theta of a direction in a fibre frame, asin(w . t) as atan(w . t, |w_perp|): full
// precision near the thread axis, where asin loses half the digits.
float longitude(FibreFrame f, vec3 w) {
    float wt = dot(w, f.t);
    return atan(wt, length(w - wt * f.t));
}

// A self-normalised weighted mean accumulated in log weights (twin: sg_full's LogMean).
struct LogMean {
    float top;
    float num;
    float den;
};

void log_mean_add(inout LogMean m, float ln_w, float value) {
    if (ln_w > m.top) {
        float k = exp(m.top - ln_w);
        m.num *= k;
        m.den *= k;
        m.top = ln_w;
    }
    float w = exp(ln_w - m.top);
    m.num += w * value;
    m.den += w;
}

float log_mean(LogMean m) {
    return m.den > 0.0 ? m.num / m.den : 0.0;
}

// Point k of the visibility rule's cap around axis (twin: sg_full::cap_points): uniform in
// solid angle, z = 1 - (1 - cos R)(k + 1/2) / N along the axis, golden-angle azimuths.
vec3 cap_point(vec3 axis, vec3 e1, vec3 e2, float one_minus_cos_r, uint k) {
    float z = 1.0 - one_minus_cos_r * (float(k) + 0.5) / float(VISIBILITY_POINTS);
    float rho = sqrt(max(1.0 - z * z, 0.0));
    float a = GOLDEN_ANGLE * float(k);
    return z * axis + rho * (cos(a) * e1 + sin(a) * e2);
}

// The full model (docs/method.md §6.3; twin: reference::sg_full::shade_full):
// sum_j sum_s w_s sum_p W_sjp L_sjp, L_sjp part p of lobe j's closed form in sample s's
// tilted frame, W_sjp the visibility M P / Q averaged over the lobe with the part's
// longitudinal Gaussian as weight, at VISIBILITY_POINTS points of a cap around the axis.
vec3 full_model_radiance(GpuGBufferTexel g, vec3 wo, GpuFabric fab, uint count) {
    SurfaceFrame sf;
    vec3 view;
    full_texel_frame(g, sf, view);
    vec3 n = sf.n;
    vec3 t1 = sf.t1;
    vec3 t2 = sf.t2;
    bool masking = (fab.counts.w & FABRIC_MASKING) != 0u;
    bool reweighting = (fab.counts.w & FABRIC_REWEIGHTING) != 0u;
    bool visible = VISIBILITY && (masking || reweighting);
    if (visible && masking && dot(wo, n) <= 0.0) {
        return vec3(0.0);
    }
    uint first = fab.counts.y;
    uint samples = fab.counts.z;
    float gaps = fab.fresnel.z * max(dot(wo, n), 0.0);
    // The view's projections on each thread's untilted frame (tilted_factors).
    vec3 po[2] = vec3[2](thread_projection(wo, t1, n), thread_projection(wo, t2, n));
    vec3 sum = vec3(0.0);
    for (uint j = 0u; j < count; ++j) {
        GpuLobe lobe = lobes[j];
        if (lobe.amplitude.w == 0.0) {
            break;
        }
        vec3 axis = lobe.axis_sharpness.xyz;
        float lambda = max(lobe.axis_sharpness.w, 0.0);
        // The cap's frame and Q at its points (0: unlit or Q = 0), shared by the samples.
        vec3 helper = abs(axis.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
        vec3 e1 = normalize(helper - dot(helper, axis) * axis);
        vec3 e2 = cross(axis, e1);
        float one_minus_cos_r = 1.0 - cos(min(CAP_WIDTHS / sqrt(max(lambda, 1e-30)), 0.5 * PI));
        float q[VISIBILITY_POINTS];
        if (visible) {
            for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                vec3 x = cap_point(axis, e1, e2, one_minus_cos_r, k);
                bool lit = !masking || dot(x, n) > 0.0;
                float qk = 1.0;
                if (reweighting) {
                    vec3 px[2] = vec3[2](thread_projection(x, t1, n), thread_projection(x, t2, n));
                    float up[2] = float[2](psi_blend(px[0], po[0], MASKING_BLEND),
                                           psi_blend(px[1], po[1], MASKING_BLEND));
                    qk = gaps;
                    for (uint s = first; s < first + samples; ++s) {
                        vec4 tw = tangent_samples[s].tilt_weight;
                        uint th = tw.w > 0.5 ? 1u : 0u;
                        qk += tw.z * tilted_factors(px[th], po[th], tw.x, tw.y, up[th], false,
                                                    true, MASKING_BLEND).y;
                    }
                }
                q[k] = lit && qk > 0.0 ? qk : 0.0;
            }
        }
        for (uint s = first; s < first + samples; ++s) {
            GpuTangentSample ts = tangent_samples[s];
            FibreFrame fs = tangent_frame(sf, ts);
            GpuThread th = fab.threads[tangent_thread(ts)];
            ThreadParams p;
            p.f0 = fab.fresnel.x;
            p.gamma_s = th.widths.x;
            p.gamma_v = th.widths.y;
            p.albedo = th.albedo_kd.rgb;
            p.kd = th.albedo_kd.w;
            float vis[TERM_COUNT] = float[TERM_COUNT](1.0, 1.0, 1.0);
            if (visible) {
                float theta_o = longitude(fs, wo);
                LogMean m[TERM_COUNT];
                for (int t = 0; t < TERM_COUNT; ++t) {
                    m[t] = LogMean(-3.0e38, 0.0, 0.0);
                }
                uint thread = tangent_thread(ts);
                vec3 u = thread == 0u ? t1 : t2;
                for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                    vec3 x = cap_point(axis, e1, e2, one_minus_cos_r, k);
                    float w = 0.0;
                    if (q[k] > 0.0) {
                        vec3 px = thread_projection(x, u, n);
                        float up = reweighting ? psi_blend(px, po[thread], MASKING_BLEND) : 0.0;
                        vec2 mp = tilted_factors(px, po[thread], ts.tilt_weight.x,
                                                 ts.tilt_weight.y, up, masking, reweighting,
                                                 MASKING_BLEND);
                        w = mp.x * mp.y / q[k];
                    }
                    float theta_h = 0.5 * (longitude(fs, x) + theta_o);
                    float ln_g = lambda * (dot(x, axis) - 1.0);
                    float hs = theta_h / p.gamma_s;
                    float hv = theta_h / p.gamma_v;
                    log_mean_add(m[TERM_SURFACE], ln_g - 0.5 * hs * hs, w);
                    log_mean_add(m[TERM_VOLUME_GAUSSIAN], ln_g - 0.5 * hv * hv, w);
                    log_mean_add(m[TERM_VOLUME_ISOTROPIC], ln_g, w);
                }
                for (int t = 0; t < TERM_COUNT; ++t) {
                    vis[t] = log_mean(m[t]);
                }
            }
            if (vis[0] == 0.0 && vis[1] == 0.0 && vis[2] == 0.0) {
                continue;
            }
            float terms[TERM_COUNT] = lobe_terms(fs, fibre_angles(fs, wo), lobe, p);
            for (int t = 0; t < TERM_COUNT; ++t) {
                terms[t] *= vis[t];
            }
            sum += ts.tilt_weight.z * lobe.amplitude.rgb * SUM_TERMS(terms, p.albedo);
        }
    }
    return sum;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    uint height = pc.params.dims.y;
    if (px.x >= width || px.y >= height) {
        return;
    }
    uint index = px.y * width + px.x;
    GpuGBufferTexel g = gbuffer[index];
    float coverage = clamp(g.normal_coverage.w, 0.0, 1.0);
    // The orthonormal fibre frame (docs/method.md §1) and the view.
    FibreFrame f;
    vec3 view;
    bool valid = texel_frame(g, f, view);
    uint material = pc.params.dims.w;
    if (!valid) {
        if (SELECT_MATERIAL && material != 0u) {
            return;
        }
        // Background: coverage 0; built-in shapes show the map along the camera ray.
        vec4 bg = vec4(0.0);
        if (BACKGROUND_ENV && view != vec3(0.0)) {
            bg = vec4(textureLod(environment, latlong_uv(-view), 0.0).rgb, 0.0);
        }
        radiance[index] = bg;
        return;
    }
    if (SELECT_MATERIAL) {
        uint object = texel_object(g);
        if (object >= uint(object_material.length()) || object_material[object] != material) {
            return;
        }
    }

    vec3 wo = view;
    vec3 sum = vec3(0.0);
    uint count = min(pc.params.dims.z, MAX_LOBES);
    if (FULL_MODEL) {
        sum = full_model_radiance(g, wo, fabrics[material], count);
    } else {
        vec3 ang_o = fibre_angles(f, wo);
        ThreadParams p;
        p.f0 = pc.params.fabric.x;
        p.gamma_s = pc.params.fabric.y;
        p.gamma_v = pc.params.fabric.z;
        p.albedo = pc.params.albedo_kd.rgb;
        p.kd = pc.params.albedo_kd.w;
        for (uint j = 0u; j < count; ++j) {
            GpuLobe lobe = lobes[j];
            // Unused lobes come last (the fit's pursuit, sg::gpu_lobes): every lane reads
            // the same lobe, so all leave the loop together and the rest cost nothing.
            if (lobe.amplitude.w == 0.0) {
                break;
            }
            sum += lobe_radiance(f, ang_o, lobe, p);
        }
    }
    radiance[index] = vec4(max(sum, vec3(0.0)), coverage);
}
