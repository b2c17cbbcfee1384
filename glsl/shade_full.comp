// Shade pass of the full Sadeghi model (docs/method.md §6.3): for every G-buffer texel, the
// material's threads and tangent samples from the fabric buffers (one GpuFabric per
// material), each sample's SG closed form in its tilted frame, weighted by the visibility
// rule of masking and reweighting. The paper's one-thread model is shade.comp; both share
// shade_lobe.glsl.
#version 460
#include "shade_lobe.glsl"
#include "full_model.glsl"

// Some material of the dispatch has masking or reweighting: the visibility rule runs (its
// flags, per material, say which factors).
layout(constant_id = 13) const bool VISIBILITY = false;
// The pair factor's blend width, radians (reference::full::MASKING_BLEND_DEG).
layout(constant_id = 14) const float MASKING_BLEND = 0.34906585;
// The visibility rule's points per lobe, on a cap of CAP_WIDTHS lobe widths
// (reference::sg_full::VISIBILITY_POINTS, CAP_WIDTHS).
layout(constant_id = 15) const uint VISIBILITY_POINTS = 64;
layout(constant_id = 16) const float CAP_WIDTHS = 3.0;

layout(set = 0, binding = 6) readonly buffer FabricBuf { GpuFabric fabrics[]; };
layout(set = 0, binding = 7) readonly buffer SampleBuf { GpuTangentSample tangent_samples[]; };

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

// Adds value with weight exp(ln_w): relative to the larger of ln_w and the running top,
// with one exp (a new top rescales the sums by it; otherwise it is the weight) and selects
// instead of a branch, whose both sides lavapipe would run.
void log_mean_add(inout LogMean m, float ln_w, float value) {
    float e = exp(-abs(ln_w - m.top));
    bool up = ln_w > m.top;
    float k = up ? e : 1.0;
    float w = up ? 1.0 : e;
    m.num = m.num * k + w * value;
    m.den = m.den * k + w;
    m.top = max(m.top, ln_w);
}

float log_mean(LogMean m) {
    return m.den > 0.0 ? m.num / m.den : 0.0;
}

// A direction's projections on a thread's frame of tilt 0, (w . u, w . n, w . b) with
// b = u x n (tangent_frame's b' for every tilt).
vec3 thread_projection(vec3 w, vec3 u, vec3 n) {
    return vec3(dot(w, u), dot(w, n), dot(w, cross(u, n)));
}

// The projections (w . t', w . n', w . b') on the frame of tilt (cos_a, sin_a) from those on
// the untilted frame p (thread_projection): t' = u cos a + n sin a, n' = n cos a - u sin a,
// b' = b; what frame_projection(tangent_frame(...), w) gives, without forming the frame.
vec3 tilt_projection(vec3 p, float cos_a, float sin_a) {
    return vec3(p.x * cos_a + p.y * sin_a, p.y * cos_a - p.x * sin_a, p.z);
}

// The visibility rule's points on the cap around a lobe's axis, in order (twin:
// sg_full::cap_points): uniform in solid angle, z_k = 1 - (1 - cos R)(k + 1/2) / N along the
// axis, azimuth k golden angles from e1. The azimuth's cosine and sine advance by one
// rotation per point, without trigonometry.
struct CapWalk {
    vec3 axis;
    vec3 e1;
    vec3 e2;
    float one_minus_cos_r;
    vec2 azimuth; // (cos, sin) of the next point's azimuth
};

// (cos, sin) of the golden angle pi (3 - sqrt 5).
const vec2 GOLDEN_TURN = vec2(-0.7373688780783197, 0.6754902942615238);

CapWalk cap_walk(vec3 axis, vec3 e1, vec3 e2, float one_minus_cos_r) {
    return CapWalk(axis, e1, e2, one_minus_cos_r, vec2(1.0, 0.0));
}

// Point k of the walk; the walk must visit k = 0, 1, ... in order.
vec3 cap_next(inout CapWalk w, uint k) {
    float z = 1.0 - w.one_minus_cos_r * (float(k) + 0.5) / float(VISIBILITY_POINTS);
    float rho = sqrt(max(1.0 - z * z, 0.0));
    vec3 x = z * w.axis + rho * (w.azimuth.x * w.e1 + w.azimuth.y * w.e2);
    w.azimuth = vec2(w.azimuth.x * GOLDEN_TURN.x - w.azimuth.y * GOLDEN_TURN.y,
                     w.azimuth.y * GOLDEN_TURN.x + w.azimuth.x * GOLDEN_TURN.y);
    return x;
}

// The full model (docs/method.md §6.3; twin: reference::sg_full::shade_full):
// sum_j sum_s w_s sum_p W_sjp L_sjp, L_sjp part p of lobe j's closed form in sample s's
// tilted frame, W_sjp the visibility M P / Q averaged over the lobe with the part's
// longitudinal Gaussian as weight, at VISIBILITY_POINTS points of a cap around the axis;
// lobes lobe_first .. lobe_end - 1.
vec3 full_model_radiance(GpuGBufferTexel g, vec3 wo, GpuFabric fab, uint lobe_first,
                         uint lobe_end) {
    SurfaceFrame sf;
    vec3 view;
    full_texel_frame(g, sf, view);
    vec3 n = sf.n;
    bool masking = (fab.counts.w & FABRIC_MASKING) != 0u;
    bool reweighting = (fab.counts.w & FABRIC_REWEIGHTING) != 0u;
    bool visible = VISIBILITY && (masking || reweighting);
    if (visible && masking && dot(wo, n) <= 0.0) {
        return vec3(0.0);
    }
    uint first = fab.counts.y;
    uint samples = fab.counts.z;
    float gaps = fab.fresnel.z * max(dot(wo, n), 0.0);
    // The view's projections on each thread's untilted frame, for Q (thread_projection).
    vec3 po[2] = vec3[2](thread_projection(wo, sf.t1, n), thread_projection(wo, sf.t2, n));
    vec3 sum = vec3(0.0);
    for (uint j = lobe_first; j < lobe_end; ++j) {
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
            CapWalk walk = cap_walk(axis, e1, e2, one_minus_cos_r);
            for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                vec3 x = cap_next(walk, k);
                bool lit = !masking || dot(x, n) > 0.0;
                float qk = 1.0;
                if (reweighting) {
                    vec3 px[2] = vec3[2](thread_projection(x, sf.t1, n),
                                         thread_projection(x, sf.t2, n));
                    qk = gaps;
                    for (uint s = first; s < first + samples; ++s) {
                        vec4 tw = tangent_samples[s].tilt_weight;
                        uint th = tw.w > 0.5 ? 1u : 0u;
                        qk += tw.z * full_factors(tilt_projection(px[th], tw.x, tw.y),
                                                  tilt_projection(po[th], tw.x, tw.y), false,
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
                vec3 o = frame_projection(fs, wo);
                LogMean m[TERM_COUNT];
                for (int t = 0; t < TERM_COUNT; ++t) {
                    m[t] = LogMean(-3.0e38, 0.0, 0.0);
                }
                CapWalk walk = cap_walk(axis, e1, e2, one_minus_cos_r);
                for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                    vec3 x = cap_next(walk, k);
                    float w = 0.0;
                    if (q[k] > 0.0) {
                        vec2 mp = full_factors(frame_projection(fs, x), o, masking, reweighting,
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
    uint index;
    GpuGBufferTexel g;
    FibreFrame f;
    vec3 wo;
    if (!shade_texel(index, g, f, wo)) {
        return;
    }
    // This dispatch's lobes (lobe_range; the host sizes them to lavapipe's loop limit) add to
    // the earlier dispatches' partial sum; the last clamps and stores.
    uint first = pc.params.lobe_range.x;
    uint end = min(pc.params.lobe_range.y, shade_lobe_count());
    vec3 sum = first > 0u ? radiance[index].rgb : vec3(0.0);
    sum += full_model_radiance(g, wo, fabrics[pc.params.dims.w], first, end);
    if (pc.params.lobe_range.z != 0u) {
        shade_store(index, g, sum);
    } else {
        radiance[index] = vec4(sum, 0.0);
    }
}
