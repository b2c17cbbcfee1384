// SG fit pass (docs/method.md §5): fits J spherical Gaussians to a lat-long map.
// One module, several kernels selected by the specialization constant KERNEL:
//   0 DOWNSAMPLE  source map -> fit grid, solid-angle weighted box average (energy preserved)
//   1 GREEDY      one workgroup: J times, place a lobe on the brightest residual texel, its
//                 sharpness from the solid angle of the half-maximum region, subtract it
//   2 LOSS_GRAD   per texel: d loss / d L^ of the log-space loss
//                 sum_t w_t sum_c (ln(L^_tc + e_c) - ln(L_tc + e_c))^2
//   3 ADAM        one workgroup per lobe: gradient of the loss w.r.t. the lobe's parameters
//                 (axis, ln lambda, ln mu), fixed-order reduction, one Adam step
//   4 GRAM        normal equations of the amplitudes: G_ij = sum_t w_t g_i g_j, b_ic
//   5 NNLS        non-negative least squares of the amplitudes (projected Gauss-Seidel)
//   6 ERROR       relative L2 error of the fit, solid-angle weighted
// Every reduction runs in a fixed order inside one workgroup, so the fit is deterministic.
#version 460
#include "common.glsl"
#include "layouts.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint KERNEL = 0u;
layout(constant_id = 2) const uint MAX_LOBES = 64u;

const uint DOWNSAMPLE = 0u;
const uint GREEDY = 1u;
const uint LOSS_GRAD = 2u;
const uint ADAM = 3u;
const uint GRAM = 4u;
const uint NNLS = 5u;
const uint ERROR = 6u;

layout(push_constant) uniform Push { FitParams params; } pc;
layout(set = 0, binding = 0) uniform sampler2D source_map;
layout(set = 0, binding = 1) buffer FitGrid { FitTexel grid[]; };
layout(set = 0, binding = 2) coherent buffer Scratch { vec4 scratch[]; };    // residual / dloss per texel
layout(set = 0, binding = 3) buffer Lobes { GpuLobe lobes[]; };
layout(set = 0, binding = 4) buffer State { FitLobeState state[]; };
layout(set = 0, binding = 5) buffer Normal { float normal_eq[]; };  // G (J x J), b (J x 3)
layout(set = 0, binding = 6) buffer Stats { vec4 stats[]; };        // [0]: error, energies

shared float red[1024];
shared uint red_index[1024];

float luminance(vec3 c) {
    return dot(c, vec3(0.2126, 0.7152, 0.0722));
}

// exp(lambda (w . xi - 1)) with 1 - w.xi = |w - xi|^2 / 2 (no cancellation near the axis).
float sg_shape(vec3 w, vec3 xi, float lambda) {
    vec3 d = w - xi;
    return exp(-0.5 * lambda * dot(d, d));
}

// A lobe seen through a fit texel: the SG convolved with the texel's footprint, taken as a
// Gaussian of variance s2 = omega / (2 pi) per axis (the Gaussian whose peak 1 / (2 pi s2)
// equals the height 1 / omega of a box of area omega). The sharpness becomes
// lambda' = lambda / (1 + lambda s2) and the peak scales by lambda' / lambda, so the lobe's
// energy 2 pi mu / lambda is kept however sharp it is: a one-texel sun is matched by a lobe
// of the right energy instead of one that falls between texel centres.
float sg_on_texel(vec3 w, vec3 xi, float lambda, float s2) {
    float scale = 1.0 / (1.0 + lambda * s2);
    vec3 d = w - xi;
    return scale * exp(-0.5 * lambda * scale * dot(d, d));
}

float footprint(FitTexel g) {
    return g.radiance_weight.w / TWO_PI;
}

uint texel_count() {
    return pc.params.dims.x * pc.params.dims.y;
}

// Makes this workgroup's writes to the scratch buffer visible to all its invocations.
void sync_scratch() {
    memoryBarrierBuffer();
    barrier();
}

// Sum of red[0..n) into red[0] in a fixed order (n = workgroup size, a power of two).
void reduce_sum() {
    for (uint s = gl_WorkGroupSize.x / 2u; s > 0u; s >>= 1u) {
        barrier();
        if (gl_LocalInvocationID.x < s) {
            red[gl_LocalInvocationID.x] += red[gl_LocalInvocationID.x + s];
        }
    }
    barrier();
}

void downsample() {
    uint idx = gl_GlobalInvocationID.x;
    if (idx >= texel_count()) {
        return;
    }
    uint fw = pc.params.dims.x;
    uint i = idx % fw;
    uint j = idx / fw;
    uint r = pc.params.source.z;
    uint sw = pc.params.source.x;
    uint sh = pc.params.source.y;
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (uint b = 0u; b < r; ++b) {
        uint row = j * r + b;
        float theta = PI * (float(row) + 0.5) / float(sh);
        float omega = (TWO_PI / float(sw)) * (PI / float(sh)) * sin(theta);
        for (uint a = 0u; a < r; ++a) {
            sum += omega * texelFetch(source_map, ivec2(i * r + a, row), 0).rgb;
        }
        weight += omega * float(r);
    }
    float u = (float(i) + 0.5) / float(fw);
    float v = (float(j) + 0.5) / float(pc.params.dims.y);
    float phi = TWO_PI * u;
    float theta = PI * v;
    grid[idx].radiance_weight = vec4(sum / weight, weight);
    grid[idx].direction = vec4(sin(theta) * cos(phi), cos(theta), sin(theta) * sin(phi), 0.0);
    scratch[idx] = vec4(sum / weight, 0.0);
}

void greedy() {
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint n = texel_count();
    uint count = pc.params.dims.z;
    float ln_min = pc.params.limits.x;
    float ln_max = pc.params.limits.y;
    for (uint j = 0u; j < count; ++j) {
        sync_scratch();
        // Brightest residual (luminance), lowest index on ties.
        float best = -1.0;
        uint best_i = 0u;
        for (uint t = lid; t < n; t += wg) {
            float l = luminance(scratch[t].rgb);
            if (l > best) {
                best = l;
                best_i = t;
            }
        }
        red[lid] = best;
        red_index[lid] = best_i;
        for (uint s = wg / 2u; s > 0u; s >>= 1u) {
            barrier();
            if (lid < s) {
                float o = red[lid + s];
                uint oi = red_index[lid + s];
                if (o > red[lid] || (o == red[lid] && oi < red_index[lid])) {
                    red[lid] = o;
                    red_index[lid] = oi;
                }
            }
        }
        barrier();
        uint peak_i = red_index[0];
        float peak = red[0];
        vec3 axis = grid[peak_i].direction.xyz;
        vec3 mu = max(scratch[peak_i].rgb, vec3(0.0));
        barrier();
        // Solid angle of the half-maximum region within 60 degrees of the peak.
        float omega = 0.0;
        for (uint t = lid; t < n; t += wg) {
            if (luminance(scratch[t].rgb) >= 0.5 * peak && dot(grid[t].direction.xyz, axis) > 0.5) {
                omega += grid[t].radiance_weight.w;
            }
        }
        red[lid] = omega;
        reduce_sum();
        omega = max(red[0], 1e-12);
        barrier();
        // exp(lambda (cos r - 1)) = 1/2 on a cap of solid angle 2 pi (1 - cos r).
        float lambda = clamp(TWO_PI * log(2.0) / omega, exp(ln_min), exp(ln_max));
        // The peak texel sees the lobe scaled by 1 / (1 + lambda s2).
        mu *= 1.0 + lambda * footprint(grid[peak_i]);
        if (!(peak > 0.0)) {
            mu = vec3(0.0);
        }
        for (uint t = lid; t < n; t += wg) {
            scratch[t].rgb -= mu * sg_on_texel(grid[t].direction.xyz, axis, lambda, footprint(grid[t]));
        }
        if (lid == 0u) {
            lobes[j].axis_sharpness = vec4(axis, lambda);
            lobes[j].amplitude = vec4(mu, 0.0);
            // Amplitudes start at least at a small fraction of the map's mean so ln mu is finite.
            vec3 floor_mu = vec3(1e-6) + 1e-4 * pc.params.limits.w;
            state[j].p0 = vec4(axis, log(lambda));
            state[j].p1 = vec4(log(max(mu, floor_mu)), 0.0);
            state[j].m0 = vec4(0.0);
            state[j].m1 = vec4(0.0);
            state[j].v0 = vec4(0.0);
            state[j].v1 = vec4(0.0);
        }
        sync_scratch();
    }
}

vec3 fitted(FitTexel g) {
    vec3 sum = vec3(0.0);
    uint count = pc.params.dims.z;
    float s2 = footprint(g);
    for (uint j = 0u; j < count; ++j) {
        GpuLobe l = lobes[j];
        sum += l.amplitude.rgb * sg_on_texel(g.direction.xyz, l.axis_sharpness.xyz,
                                             l.axis_sharpness.w, s2);
    }
    return sum;
}

void loss_grad() {
    uint t = gl_GlobalInvocationID.x;
    if (t >= texel_count()) {
        return;
    }
    FitTexel g = grid[t];
    vec3 eps = vec3(pc.params.limits.z);
    vec3 fit = fitted(g);
    vec3 r = log(fit + eps) - log(g.radiance_weight.rgb + eps);
    // Normalised by the total solid angle 4 pi.
    scratch[t] = vec4(2.0 * g.radiance_weight.w / (4.0 * PI) * r / (fit + eps), 0.0);
}

void adam() {
    uint j = gl_WorkGroupID.x;
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint n = texel_count();
    GpuLobe l = lobes[j];
    vec3 xi = l.axis_sharpness.xyz;
    float lambda = l.axis_sharpness.w;
    vec3 mu = l.amplitude.rgb;
    // Gradient of the texel-filtered lobe v = a exp(-lambda a q), a = 1 / (1 + lambda s2),
    // q = |w - xi|^2 / 2: d/d ln mu_c -> D_c mu_c v, d/d ln lambda -> (a - 1 - a lambda a q)
    // D.mu v, d/d xi -> D.mu v lambda a w (projected onto the tangent plane of xi below).
    vec3 g_mu = vec3(0.0);
    float g_lambda = 0.0;
    vec3 g_xi = vec3(0.0);
    for (uint t = lid; t < n; t += wg) {
        FitTexel g = grid[t];
        vec3 w = g.direction.xyz;
        vec3 d = w - xi;
        float a = 1.0 / (1.0 + lambda * footprint(g));
        float q = 0.5 * dot(d, d);
        float la = lambda * a;
        float v = a * exp(-la * q);
        vec3 dg = scratch[t].rgb * mu * v;
        float s = dg.r + dg.g + dg.b;
        g_mu += dg;
        g_lambda += s * (a - 1.0 - a * la * q);
        g_xi += s * la * w;
    }
    float grads[7] = float[7](g_xi.x, g_xi.y, g_xi.z, g_lambda, g_mu.r, g_mu.g, g_mu.b);
    float total[7];
    for (int k = 0; k < 7; ++k) {
        red[lid] = grads[k];
        reduce_sum();
        total[k] = red[0];
        barrier();
    }
    if (lid != 0u) {
        return;
    }
    FitLobeState st = state[j];
    vec3 gx = vec3(total[0], total[1], total[2]);
    gx -= dot(gx, xi) * xi;
    vec4 g0 = vec4(gx, total[3]);
    vec4 g1 = vec4(total[4], total[5], total[6], 0.0);
    float beta1 = pc.params.adam.z;
    float beta2 = pc.params.adam.w;
    float step = float(pc.params.dims.w + 1u);
    st.m0 = beta1 * st.m0 + (1.0 - beta1) * g0;
    st.m1 = beta1 * st.m1 + (1.0 - beta1) * g1;
    st.v0 = beta2 * st.v0 + (1.0 - beta2) * g0 * g0;
    st.v1 = beta2 * st.v1 + (1.0 - beta2) * g1 * g1;
    float c1 = 1.0 - pow(beta1, step);
    float c2 = 1.0 - pow(beta2, step);
    vec4 lr0 = vec4(vec3(pc.params.adam.y), pc.params.adam.x);
    vec4 d0 = lr0 * (st.m0 / c1) / (sqrt(st.v0 / c2) + 1e-12);
    vec4 d1 = pc.params.adam.x * (st.m1 / c1) / (sqrt(st.v1 / c2) + 1e-12);
    st.p0 -= d0;
    st.p1 -= d1;
    st.p0.xyz = normalize(st.p0.xyz);
    st.p0.w = clamp(st.p0.w, pc.params.limits.x, pc.params.limits.y);
    st.p1.xyz = clamp(st.p1.xyz, vec3(-80.0), vec3(80.0));
    state[j] = st;
    lobes[j].axis_sharpness = vec4(st.p0.xyz, exp(st.p0.w));
    lobes[j].amplitude = vec4(exp(st.p1.xyz), 0.0);
}

void gram() {
    // Invocation (i, k): k < J gives G_ik, k == J gives b_i (rgb).
    uint count = pc.params.dims.z;
    uint id = gl_GlobalInvocationID.x;
    if (id >= count * (count + 1u)) {
        return;
    }
    uint i = id / (count + 1u);
    uint k = id % (count + 1u);
    GpuLobe li = lobes[i];
    uint n = texel_count();
    if (k < count) {
        GpuLobe lk = lobes[k];
        float sum = 0.0;
        for (uint t = 0u; t < n; ++t) {
            FitTexel g = grid[t];
            vec3 w = g.direction.xyz;
            float s2 = footprint(g);
            sum += g.radiance_weight.w
                 * sg_on_texel(w, li.axis_sharpness.xyz, li.axis_sharpness.w, s2)
                 * sg_on_texel(w, lk.axis_sharpness.xyz, lk.axis_sharpness.w, s2);
        }
        normal_eq[i * count + k] = sum;
    } else {
        vec3 sum = vec3(0.0);
        for (uint t = 0u; t < n; ++t) {
            FitTexel g = grid[t];
            sum += g.radiance_weight.w * g.radiance_weight.rgb
                 * sg_on_texel(g.direction.xyz, li.axis_sharpness.xyz, li.axis_sharpness.w,
                               footprint(g));
        }
        uint base = count * count + 3u * i;
        normal_eq[base] = sum.r;
        normal_eq[base + 1u] = sum.g;
        normal_eq[base + 2u] = sum.b;
    }
}

void nnls() {
    // One invocation per colour channel: minimise x^T G x / 2 - b^T x subject to x >= 0 by
    // projected Gauss-Seidel, starting from the optimiser's amplitudes. A small ridge on
    // the diagonal keeps G positive definite when lobes nearly coincide.
    uint c = gl_LocalInvocationID.x;
    if (c >= 3u) {
        return;
    }
    uint count = pc.params.dims.z;
    float trace = 0.0;
    for (uint i = 0u; i < count; ++i) {
        trace += normal_eq[i * count + i];
    }
    float ridge = 1e-6 * trace / float(count);
    float x[MAX_LOBES];
    for (uint i = 0u; i < count; ++i) {
        x[i] = lobes[i].amplitude[c];
    }
    // dims.w sweeps per dispatch (the host splits them: see MAX_LOOP_ITERATIONS).
    for (uint sweep = 0u; sweep < pc.params.dims.w; ++sweep) {
        for (uint i = 0u; i < count; ++i) {
            float r = normal_eq[count * count + 3u * i + c];
            for (uint k = 0u; k < count; ++k) {
                if (k != i) {
                    r -= normal_eq[i * count + k] * x[k];
                }
            }
            x[i] = max(0.0, r / (normal_eq[i * count + i] + ridge));
        }
    }
    for (uint i = 0u; i < count; ++i) {
        lobes[i].amplitude[c] = x[i];
    }
}

void fit_error() {
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint n = texel_count();
    float err = 0.0;
    float ref = 0.0;
    for (uint t = lid; t < n; t += wg) {
        FitTexel g = grid[t];
        vec3 d = fitted(g) - g.radiance_weight.rgb;
        err += g.radiance_weight.w * dot(d, d);
        ref += g.radiance_weight.w * dot(g.radiance_weight.rgb, g.radiance_weight.rgb);
    }
    red[lid] = err;
    reduce_sum();
    float total_err = red[0];
    barrier();
    red[lid] = ref;
    reduce_sum();
    float total_ref = red[0];
    if (lid == 0u) {
        stats[0] = vec4(sqrt(total_err / max(total_ref, 1e-30)), total_err, total_ref, 0.0);
    }
}

void main() {
    if (KERNEL == DOWNSAMPLE) {
        downsample();
    } else if (KERNEL == GREEDY) {
        greedy();
    } else if (KERNEL == LOSS_GRAD) {
        loss_grad();
    } else if (KERNEL == ADAM) {
        adam();
    } else if (KERNEL == GRAM) {
        gram();
    } else if (KERNEL == NNLS) {
        nnls();
    } else {
        fit_error();
    }
}
