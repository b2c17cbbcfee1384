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
// The pair factor's blend width, radians (model::visibility::MASKING_BLEND_DEG).
layout(constant_id = 14) const float MASKING_BLEND = 0.34906585;
// The visibility rule's points per lobe, on a cap of CAP_WIDTHS lobe widths
// (model::visibility::VISIBILITY_POINTS, CAP_WIDTHS).
layout(constant_id = 15) const uint VISIBILITY_POINTS = 64;
layout(constant_id = 16) const float CAP_WIDTHS = 3.0;
// Entries per thread of the table of Q over a direction's angle psi about the thread
// (model::visibility::Q_TABLE_SIZE).
layout(constant_id = 19) const uint Q_TABLE_SIZE = 64;

layout(set = 0, binding = 6) readonly buffer FabricBuf { GpuFabric fabrics[]; };
layout(set = 0, binding = 7) readonly buffer SampleBuf { GpuTangentSample tangent_samples[]; };

// The rule's theta_h^2 from cos(theta_i + theta_o) (twin: model::visibility::
// half_angle_square): y^2 = sin^2 theta_h = (1 - cos(theta_i + theta_o)) / 2 and the first
// four terms of asin(y)^2's series, increasing in |theta_h|; no arctangent per point and node.
float half_angle_square(float cos_sum) {
    float y2 = clamp(0.5 * (1.0 - cos_sum), 0.0, 1.0);
    return y2 * (1.0 + y2 * (1.0 / 3.0 + y2 * (8.0 / 45.0 + y2 * (4.0 / 35.0))));
}

// The largest angle by which theta_h = (theta(x) + theta_o) / 2 can lie closer to 0 at a
// point x of a cap of radius r than at its axis is r / 2 (a latitude moves no faster than
// the direction); the part's log weight -h / (2 gamma^2), h = half_angle_square, is shifted
// by its least value over the cap, h at max(|theta_h(axis)| - r / 2, 0) (h increases with
// |theta_h|), so that its largest over the cap is near 0 and a narrow band far from the cap
// cannot underflow every weight. A self-normalised mean does not depend on the shift: the
// twin (sg_full's LogMean) takes the running largest weight instead. Returns that least h.
float band_least(float theta_h_axis, float half_radius) {
    float t = min(max(abs(theta_h_axis) - half_radius, 0.0), 0.5 * PI);
    return half_angle_square(cos(2.0 * t));
}

// The blend u(d) = exp(-d^2 / (2 blend^2)) of two unit 2D vectors from the cosine c of the
// angle d between them: d^2 = acos(c)^2 = 2x + x^2 / 3 + 4x^3 / 45 + x^4 / 35 + ... with
// x = 1 - c, four terms (within 1e-5 of u where d <= 80 degrees; u < 1e-11 at 180 degrees,
// where the series falls short): the pair factors without an arctangent.
float blend_from_cos(float c, float blend) {
    float x = 1.0 - c;
    float d2 = x * (2.0 + x * (1.0 / 3.0 + x * (4.0 / 45.0 + x * (1.0 / 35.0))));
    return exp(-0.5 * d2 / (blend * blend));
}

// 1 / |a|, 0 for the zero vector.
float inverse_length(vec2 a) {
    float r2 = dot(a, a);
    return r2 > 0.0 ? inversesqrt(r2) : 0.0;
}

// A 2D vector over its length ((1, 0) for the zero vector, whose angle is 0 as atan2(0, 0)
// in the twin).
vec2 unit_or_x(vec2 a) {
    float ir = inverse_length(a);
    return ir > 0.0 ? a * ir : vec2(1.0, 0.0);
}

// u(d) of the angle d between the 2D vectors a_i and a_o (a zero vector has angle 0, as in
// full_pair_factor), by blend_from_cos.
float pair_blend(vec2 a_i, vec2 a_o, float blend) {
    return blend_from_cos(dot(unit_or_x(a_i), unit_or_x(a_o)), blend);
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

// Q of reweighting as a table per thread (twin: sg_full::QTable): Q(x) = gaps +
// sum_k Q_k(psi_k(x)), psi_k = atan2(x . u_k, x . n) the direction's angle in thread k's
// (u, n) plane, which the tilt alpha_s turns (P's angle in sample s's frame is psi + alpha_s
// and u(d) sees psi_i - psi_o), so that thread k's share of Q is a function of psi alone for
// the pixel's view: Q_k(psi) = sum_{s of k} w_s pair(max(cos(psi + alpha_s), 0), F_o,s,
// u(psi - psi_o)), tabulated at Q_TABLE_SIZE angles h apart over [-range, range] (range
// pi / 2 with masking, whose lit directions have x . n > 0, pi without; h = 2 range /
// (Q_TABLE_SIZE - 2)), one of them at psi_o, where every sample's min(F_i, F_o) has its
// kink, and interpolated linearly; a direction with no part in the plane takes q_axis
// (F = 1 for every sample).
// The table is the invocation's own (module-scope private variables, not a value passed
// to each lookup, which would copy it).
float q_entries[2][Q_TABLE_SIZE];
float q_axis[2];
float q_origin[2]; // each thread's first angle, psi_o less a whole number of steps
float q_step;

void q_table(SurfaceFrame sf, GpuFabric fab, vec3 po[2], bool masking) {
    float range = masking ? 0.5 * PI : PI;
    uint first = fab.counts.y;
    uint samples = fab.counts.z;
    // The view's unit vectors (cos psi_o, sin psi_o) and 1 / length per thread.
    vec2 uo0 = unit_or_x(po[0].yx);
    vec2 uo1 = unit_or_x(po[1].yx);
    float iro0 = inverse_length(po[0].xy);
    float iro1 = inverse_length(po[1].xy);
    q_step = 2.0 * range / float(Q_TABLE_SIZE - 2u);
    // psi_o - origin a whole number of steps, origin in (-range - step, -range].
    q_origin[0] = -range - q_step * fract(-(atan(uo0.y, uo0.x) + range) / q_step);
    q_origin[1] = -range - q_step * fract(-(atan(uo1.y, uo1.x) + range) / q_step);
    for (uint i = 0u; i < Q_TABLE_SIZE; ++i) {
        float psi0 = q_origin[0] + q_step * float(i);
        float psi1 = q_origin[1] + q_step * float(i);
        vec2 ui0 = vec2(cos(psi0), sin(psi0));
        vec2 ui1 = vec2(cos(psi1), sin(psi1));
        float b0 = blend_from_cos(dot(ui0, uo0), MASKING_BLEND);
        float b1 = blend_from_cos(dot(ui1, uo1), MASKING_BLEND);
        float q0 = 0.0;
        float q1 = 0.0;
        for (uint s = first; s < first + samples; ++s) {
            vec4 tw = tangent_samples[s].tilt_weight;
            bool second = tw.w > 0.5;
            vec3 pv = second ? po[1] : po[0];
            float iro = second ? iro1 : iro0;
            vec2 ui = second ? ui1 : ui0;
            float fi = max(ui.x * tw.x - ui.y * tw.y, 0.0);
            float xo = pv.y * tw.x - pv.x * tw.y;
            float fo = iro > 0.0 ? max(xo * iro, 0.0) : 1.0;
            float v = tw.z * pair_combine(fi, fo, second ? b1 : b0);
            q0 += second ? 0.0 : v;
            q1 += second ? v : 0.0;
        }
        q_entries[0][i] = q0;
        q_entries[1][i] = q1;
    }
    // A direction along b: angle 0 (unit_or_x) and F = 1.
    float a0 = 0.0;
    float a1 = 0.0;
    float ba0 = blend_from_cos(uo0.x, MASKING_BLEND);
    float ba1 = blend_from_cos(uo1.x, MASKING_BLEND);
    for (uint s = first; s < first + samples; ++s) {
        vec4 tw = tangent_samples[s].tilt_weight;
        bool second = tw.w > 0.5;
        vec3 pv = second ? po[1] : po[0];
        float iro = second ? iro1 : iro0;
        float xo = pv.y * tw.x - pv.x * tw.y;
        float fo = iro > 0.0 ? max(xo * iro, 0.0) : 1.0;
        float v = tw.z * pair_combine(1.0, fo, second ? ba1 : ba0);
        a0 += second ? 0.0 : v;
        a1 += second ? v : 0.0;
    }
    q_axis[0] = a0;
    q_axis[1] = a1;
}

// Thread k's share of Q at a direction of projections p on its untilted frame
// (thread_projection).
float q_table_share(uint k, vec3 p) {
    if (dot(p.xy, p.xy) <= 0.0) {
        return q_axis[k];
    }
    float x = clamp((atan(p.x, p.y) - q_origin[k]) / q_step, 0.0, float(Q_TABLE_SIZE - 1u));
    uint i = min(uint(x), Q_TABLE_SIZE - 2u);
    float f = x - float(i);
    return mix(q_entries[k][i], q_entries[k][i + 1u], f);
}

// The full model lit by the spot light of a source lobe (docs/method.md §5.1): the rule over
// the reference pass's integrand, every tangent node; with masking, a spot within 3 sigma
// of the horizon counts its part above it, Phi(h / sigma) for an axis h above the horizon,
// taken at that part's centroid, sigma phi(h / sigma) / Phi(h / sigma) from the axis toward
// the normal; one lower adds nothing. The view is above the horizon (the caller returns 0
// otherwise).
vec3 full_spot_radiance(SurfaceFrame sf, vec3 wo, GpuFabric fab, GpuLobe lobe, bool masking) {
    Spot d = lobe_spot(lobe);
    uint first = fab.counts.y;
    uint samples = fab.counts.z;
    float eta = FRESNEL ? fab.fresnel.y : -1.0;
    bvec3 parts = bvec3(term_enabled(TERM_SURFACE), term_enabled(TERM_VOLUME_GAUSSIAN),
                        term_enabled(TERM_VOLUME_ISOTROPIC));
    // The axis's angle above the horizon in deviations.
    float nc = dot(d.axis, sf.n);
    vec3 up = sf.n - nc * d.axis;
    float up_length = length(up);
    float t = atan(nc, up_length) / d.sigma;
    uint points = SPOT_POINTS;
    float share = 1.0;
    vec3 centre = d.axis;
    if (masking && t < SPOT_HORIZON) {
        if (t <= -SPOT_HORIZON) {
            return vec3(0.0);
        }
        // Phi(t) = erfc(-t / sqrt 2) / 2.
        float tail = 0.5 * gaussian_tail(t * 0.70710678).erfc_abs;
        share = t >= 0.0 ? 1.0 - tail : tail;
        float offset = d.sigma * 0.39894228 * exp(-0.5 * t * t) / max(share, 1e-30);
        vec3 toward = up_length > 0.0 ? up / up_length : d.e1;
        centre = normalize(cos(offset) * d.axis + sin(offset) * toward);
        points = 1u;
    }
    vec3 sum = vec3(0.0);
    for (uint k = 0u; k < points; ++k) {
        vec3 x = points == 1u ? centre : spot_point(d, k);
        if (!full_visible(sf, fab, x, wo)) {
            continue;
        }
        FullSum f = full_sum_begin(sf, fab, wo);
        for (uint s = first; s < first + samples; ++s) {
            full_sum_add_parts(f, sf, fab, tangent_samples[s], x, wo, MASKING_BLEND, eta,
                               parts);
        }
        sum += (points == 1u ? 1.0 : spot_weight(k)) * full_sum_value(f, fab);
    }
    return share * d.energy * sum;
}

// The full model (docs/method.md §6.3; twin: reference::sg_full::shade_full):
// sum_j sum_s w_s sum_p W_sjp L_sjp, L_sjp part p of lobe j's closed form in sample s's
// tilted frame, W_sjp the visibility M P / Q averaged over the lobe with the rest of the
// part's integrand as weight, at VISIBILITY_POINTS points of a cap around the axis;
// lobes lobe_first .. lobe_end - 1, those from shade_first_spot() on as spot lights.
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
    // The inverses of their lengths in each thread's (u, n) plane (0 for a view along b:
    // F = 1), which a tilt rotates: P's angles psi turn by the tilt, so the lengths and the
    // difference psi_i - psi_o are the same for every tangent sample of a thread (only M's
    // azimuths need each sample's frame).
    float iro0 = inverse_length(po[0].xy);
    float iro1 = inverse_length(po[1].xy);
    // Q's table for the pixel's view, shared by the lobes.
    if (visible && reweighting) {
        q_table(sf, fab, po, masking);
    }
    vec3 sum = vec3(0.0);
    // The map's sources, lobes first_spot on, as spot lights.
    uint first_spot = shade_first_spot();
    for (uint j = max(lobe_first, first_spot); j < lobe_end; ++j) {
        GpuLobe lobe = lobes[j];
        if (lobe.amplitude.w == 0.0) {
            break;
        }
        sum += full_spot_radiance(sf, wo, fab, lobe, masking);
    }
    for (uint j = lobe_first; j < min(lobe_end, first_spot); ++j) {
        GpuLobe lobe = lobes[j];
        if (lobe.amplitude.w == 0.0) {
            break;
        }
        vec3 axis = lobe.axis_sharpness.xyz;
        float lambda = max(lobe.axis_sharpness.w, 0.0);
        // The cap's frame, and at its points (shared by the samples) 1 / Q (0: unlit or Q = 0),
        // the lobe's weight G (in [e^-4.5, 1] on a cap of 3 widths, and above e^-7.3 on the
        // whole sphere of a lobe broader than that: no underflow) and P's blend
        // u(psi_i - psi_o) per thread; Q from its table (q_table).
        vec3 e1 = any_perpendicular(axis);
        vec3 e2 = cross(axis, e1);
        float radius = min(CAP_WIDTHS / sqrt(max(lambda, 1e-30)), PI);
        float one_minus_cos_r = 1.0 - cos(radius);
        float q[VISIBILITY_POINTS];
        float lobe_weight[VISIBILITY_POINTS];
        float blend_p[2][VISIBILITY_POINTS];
        if (visible) {
            CapWalk walk = cap_walk(axis, e1, e2, one_minus_cos_r);
            for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                vec3 x = cap_next(walk, k);
                bool lit = !masking || dot(x, n) > 0.0;
                lobe_weight[k] = exp(lambda * (dot(x, axis) - 1.0));
                float qk = 1.0;
                if (reweighting) {
                    // Per thread: the point's projections, P's blend and Q from its table.
                    vec3 p0 = thread_projection(x, sf.t1, n);
                    vec3 p1 = thread_projection(x, sf.t2, n);
                    blend_p[0][k] = pair_blend(p0.yx, po[0].yx, MASKING_BLEND);
                    blend_p[1][k] = pair_blend(p1.yx, po[1].yx, MASKING_BLEND);
                    qk = gaps + q_table_share(0u, p0) + q_table_share(1u, p1);
                }
                q[k] = lit && qk > 0.0 ? 1.0 / qk : 0.0;
            }
        }
        for (uint s = first; s < first + samples; ++s) {
            GpuTangentSample ts = tangent_samples[s];
            FibreFrame fs = tangent_frame(sf, ts);
            uint thread = tangent_thread(ts);
            GpuThread th = fab.threads[thread];
            ThreadParams p;
            p.f0 = fab.fresnel.x;
            p.gamma_s = th.widths.x;
            p.gamma_v = th.widths.y;
            p.albedo = th.albedo_kd.rgb;
            p.kd = th.albedo_kd.w;
            float vis[TERM_COUNT] = float[TERM_COUNT](1.0, 1.0, 1.0);
            if (visible) {
                vec3 u = thread == 0u ? sf.t1 : sf.t2;
                float cos_a = ts.tilt_weight.x;
                float sin_a = ts.tilt_weight.y;
                vec3 o = tilt_projection(po[thread], cos_a, sin_a);
                float cos_o = length(o.yz);
                float theta_o = atan(o.x, cos_o);
                vec3 pa = tilt_projection(thread_projection(axis, u, n), cos_a, sin_a);
                float theta_h_axis = 0.5 * (atan(pa.x, length(pa.yz)) + theta_o);
                // Each band's -1 / (2 gamma^2) and shift; the view's side of M and P.
                float scale_s = -0.5 / (p.gamma_s * p.gamma_s);
                float scale_v = -0.5 / (p.gamma_v * p.gamma_v);
                float least = band_least(theta_h_axis, 0.5 * radius);
                float shift_s = -least * scale_s;
                float shift_v = -least * scale_v;
                vec2 uo_m = unit_or_x(o.yz);
                float fo_m = max(uo_m.x, 0.0);
                float f0 = fab.fresnel.x;
                float iro = thread == 0u ? iro0 : iro1;
                float fo_p = iro > 0.0 ? max(o.y * iro, 0.0) : 1.0;
                // (sum of weight x W, sum of weights) per part.
                vec2 mean[TERM_COUNT] = vec2[TERM_COUNT](vec2(0.0), vec2(0.0), vec2(0.0));
                CapWalk walk = cap_walk(axis, e1, e2, one_minus_cos_r);
                for (uint k = 0u; k < VISIBILITY_POINTS; ++k) {
                    vec3 x = cap_next(walk, k);
                    vec3 px = thread_projection(x, u, n);
                    vec3 xi = tilt_projection(px, cos_a, sin_a);
                    // cos theta_i, the length of the part normal to t' (full precision near
                    // the thread axis), and the azimuth's unit vector in the (n', b') plane.
                    float r2 = dot(xi.yz, xi.yz);
                    float ir_i = r2 > 0.0 ? inversesqrt(r2) : 0.0;
                    float cos_i = r2 * ir_i;
                    vec2 ui = ir_i > 0.0 ? xi.yz * ir_i : vec2(1.0, 0.0);
                    float cos_phi = dot(ui, uo_m);
                    float w = 0.0;
                    float inv_q = q[k];
                    if (inv_q > 0.0) {
                        float m = masking ? pair_combine(max(ui.x, 0.0), fo_m,
                                                         blend_from_cos(cos_phi, MASKING_BLEND))
                                          : 1.0;
                        float pp = 1.0;
                        if (reweighting) {
                            float ir = inverse_length(px.xy);
                            float fi = ir > 0.0 ? max(xi.y * ir, 0.0) : 1.0;
                            pp = pair_combine(fi, fo_p, blend_p[thread][k]);
                        }
                        w = m * pp * inv_q;
                    }
                    // theta_h^2 from cos(theta_i + theta_o); the parts' other factors
                    // (part_shapes): cos^2(theta_d) = (1 + cos(theta_i - theta_o)) / 2,
                    // c = cos(phi_d / 2), Schlick's F_r at cos(theta_d) c.
                    float h2 = half_angle_square(cos_i * cos_o - xi.x * o.x);
                    float cos2_d = 0.5 * (1.0 + cos_i * cos_o + xi.x * o.x);
                    float c = sqrt(max(0.5 * (1.0 + cos_phi), 0.0));
                    float fr = 1.0;
                    float ft = 1.0;
                    if (FRESNEL) {
                        float y = 1.0 - sqrt(max(cos2_d, 0.0)) * c;
                        float y2 = y * y;
                        fr = f0 + (1.0 - f0) * y2 * y2 * y;
                        ft = 1.0 - fr;
                    }
                    float cos_sum = cos_i + cos_o;
                    float inverse = 1.0 / max(cos2_d * cos_sum, 1e-30);
                    float gk = lobe_weight[k];
                    float gv = gk * ft * ft * cos_i * inverse;
                    float ws = gk * fr * c * cos_i * cos_sum * inverse * exp(shift_s + h2 * scale_s);
                    float wv = gv * exp(shift_v + h2 * scale_v);
                    mean[TERM_SURFACE] += vec2(ws * w, ws);
                    mean[TERM_VOLUME_GAUSSIAN] += vec2(wv * w, wv);
                    mean[TERM_VOLUME_ISOTROPIC] += vec2(gv * w, gv);
                }
                for (int t = 0; t < TERM_COUNT; ++t) {
                    vis[t] = mean[t].y > 0.0 ? mean[t].x / mean[t].y : 0.0;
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
    GpuFabric fabric = fabric_with_albedo(fabrics[pc.params.dims.w], texel_albedo(g));
    sum += full_model_radiance(g, wo, fabric, first, end);
    if (pc.params.lobe_range.z != 0u) {
        shade_store(index, g, sum);
    } else {
        radiance[index] = vec4(sum, 0.0);
    }
}
