// SG fit pass (docs/method.md §5): fits J spherical Gaussians to a lat-long map as seen
// through a normalised von Mises-Fisher prefilter of sharpness kappa. A lobe of sharpness
// lambda seen through that prefilter is taken as the SG of sharpness
// lambda' = lambda kappa / (lambda + kappa) with the same integral ("blurred lobe"); the fit
// compares blurred lobes with the prefiltered map B and stores the unblurred lobes.
// One module, several kernels selected by the specialization constant KERNEL (the Rust enum
// `passes::sg_fit::Kernel`):
//   0 DOWNSAMPLE  source map -> fit grid: energy and luminance-weighted light_dir per texel
//   1 BLUR        per fit texel: B = sum over texels of energy x vMF(light_dir), rows windowed
//   2 PROJECT     per candidate (sharpness level, texel of the level's grid): P = <B, e_c>
//   3 SCORE       per candidate: gain in squared error of adding it to the current lobes
//   4 SELECT      one workgroup: the best candidate becomes lobe j; amplitudes re-solved
//                 by NNLS on the closed-form Gram matrix (matching pursuit)
//   5 LOSS_GRAD   per fit texel: d loss / d model of the linear, solid-angle weighted L2
//   6 ADAM        one workgroup per lobe: gradient w.r.t. (axis, ln lambda, ln mu), one step
//   7 GRAM        normal equations of the amplitudes on the fit grid
//   8 NNLS        non-negative least squares of the amplitudes (projected Gauss-Seidel)
//   9 ERROR       relative L2 error of the blurred lobes against B, solid-angle weighted
//  10 HEMI_TARGET   one workgroup per normal of the hemispheres' term: B's irradiance E_n
//  11 HEMI_RESIDUAL one workgroup per normal: the model's irradiance, the term's d / d E_n
//  12 HEMI_GRADIENT per fit texel: the term's d loss / d model added to LOSS_GRAD's
//  13 HEMI_LOBES    one workgroup per (lobe, normal): the blurred lobe's irradiance
//  14 HEMI_GRAM     the hemispheres' term added to GRAM's normal equations
// The hemispheres' term (weight pc.params.hemisphere.x, 0: off) adds to the L2 loss the mean
// squared relative error of the cosine-weighted irradiance at HEMISPHERE_NORMALS normals
// spread over the sphere: a masked fabric's point sees only its normal's hemisphere, and
// the L2 loss alone leaves the dim half of a map (the ground) to whatever the bright half's
// lobes spill.
// Every reduction runs in a fixed order inside one workgroup, so the fit is deterministic.
// A lobe whose amplitude.w is 0 is unused (the matching pursuit found nothing worth adding):
// its amplitude stays 0 through the optimiser and the amplitude solve.
#version 460
#include "common.glsl"
#include "envmap.glsl"
#include "layouts.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint KERNEL = 0u;
layout(constant_id = 2) const uint MAX_LOBES = 64u;
layout(constant_id = 3) const uint MAX_LOOP_ITERATIONS = 32768u;
layout(constant_id = 4) const uint HEMISPHERE_NORMALS = 64u;

const uint DOWNSAMPLE = 0u;
const uint BLUR = 1u;
const uint PROJECT = 2u;
const uint SCORE = 3u;
const uint SELECT = 4u;
const uint LOSS_GRAD = 5u;
const uint ADAM = 6u;
const uint GRAM = 7u;
const uint NNLS = 8u;
const uint ERROR = 9u;
const uint HEMI_TARGET = 10u;
const uint HEMI_RESIDUAL = 11u;
const uint HEMI_GRADIENT = 12u;
const uint HEMI_LOBES = 13u;
const uint HEMI_GRAM = 14u;

// Sweeps of the amplitude solve after each matching-pursuit step (fewer when J is large, to
// stay within MAX_LOOP_ITERATIONS; every step starts from the previous solution).
const uint GREEDY_SWEEPS = 64u;
// Window of a Gaussian exp(s (cos - 1)): beyond s (1 - cos) = 18 it is below 1.6e-8.
const float WINDOW_EXPONENT = 18.0;

layout(push_constant) uniform Push { FitParams params; } pc;
layout(set = 0, binding = 0) uniform sampler2D source_map;
layout(set = 0, binding = 1) buffer FitGrid { FitTexel grid[]; };        // B on the fit grid
layout(set = 0, binding = 2) buffer Scratch { vec4 scratch[]; };         // energy, light_dir / dloss
layout(set = 0, binding = 3) coherent buffer Lobes { GpuLobe lobes[]; };
layout(set = 0, binding = 4) buffer State { FitLobeState state[]; };
layout(set = 0, binding = 5) coherent buffer Normal { float normal_eq[]; };      // G (J x J), b (J x 3)
layout(set = 0, binding = 6) buffer Stats { vec4 stats[]; };            // [0] error, [1] |B|^2
layout(set = 0, binding = 7) buffer Candidates { vec4 candidates[]; };  // P rgb, gain
layout(set = 0, binding = 8) readonly buffer Levels { FitLevel levels[]; };
// The hemispheres' term, N normals: [0, N) B's irradiance per normal, [N, 2N) the normals,
// [2N, 2N + J N) each blurred lobe's irradiance per unit amplitude (x), [2N + J N,
// 3N + J N) the loss's derivative by the model's irradiance.
layout(set = 0, binding = 9) buffer Hemisphere { vec4 hemisphere[]; };

shared float red[1024];
shared uint red_index[1024];

float luminance(vec3 c) {
    return dot(c, vec3(0.2126, 0.7152, 0.0722));
}

float kappa() {
    return pc.params.limits.z;
}

uint texel_count() {
    return pc.params.dims.x * pc.params.dims.y;
}

uint lobe_count() {
    return pc.params.dims.z;
}

uint level_count() {
    return pc.params.source.w;
}

uint candidate_count() {
    FitLevel last = levels[level_count() - 1u];
    return last.grid.w + last.grid.x * last.grid.y;
}

// (1 - e^{-2x}) / x: the integral of exp(x (w.xi - 1)) over the sphere divided by 2 pi.
float sg_mass(float x) {
    return -expm1_safe(-2.0 * x) / x;
}

// Sharpness of a lobe of sharpness lambda seen through the prefilter.
float blurred_sharpness(float lambda) {
    return lambda * kappa() / (lambda + kappa());
}

// Peak of the blurred lobe per unit amplitude of the lobe: the same integral at lambda'.
float blur_scale(float lambda, float blurred) {
    return sg_mass(lambda) / sg_mass(blurred);
}

// 2x / (e^{2x} - 1), which tends to 1 at 0 and to 0 at infinity.
float mass_slope(float x) {
    return x > 40.0 ? 0.0 : 2.0 * x / expm1_safe(2.0 * x);
}

// exp(s (w . xi - 1)) with 1 - w.xi = |w - xi|^2 / 2 (no cancellation near the axis).
float sg_shape(vec3 w, vec3 xi, float s) {
    vec3 d = w - xi;
    return exp(-0.5 * s * dot(d, d));
}

// Integral over the sphere of exp(a (w.xa - 1)) exp(b (w.xb - 1)):
// 2 pi e^{r - a - b} (1 - e^{-2r}) / r with r = |a xa + b xb|, the exponent
// r - a - b = -2ab (1 - xa.xb) / (r + a + b) computed without cancellation.
float sg_inner(vec3 xa, float a, vec3 xb, float b) {
    vec3 d = xa - xb;
    float one_minus_cos = 0.5 * dot(d, d);
    float r2 = (a - b) * (a - b) + 2.0 * a * b * (2.0 - one_minus_cos);
    float r = sqrt(max(r2, 0.0));
    float exponent = -2.0 * a * b * one_minus_cos / (r + a + b);
    return TWO_PI * exp(exponent) * sg_mass(r);
}

// Half-width in rows of the band where exp(s (cos - 1)) exceeds e^{-18}, on a grid of
// `rows` rows (all rows when the Gaussian is that broad), plus one row of margin.
int window_rows(float s, uint rows) {
    float c = WINDOW_EXPONENT / s;
    if (c >= 2.0) {
        return int(rows);
    }
    float half_angle = acos(1.0 - c);
    return int(ceil(half_angle * float(rows) / PI)) + 1;
}

// Centre direction of texel (i, j) of a w x h lat-long grid.
vec3 grid_direction(uint i, uint j, uint w, uint h) {
    return latlong_direction(vec2((float(i) + 0.5) / float(w), (float(j) + 0.5) / float(h)));
}

float row_solid_angle(uint j, uint w, uint h) {
    float theta = PI * (float(j) + 0.5) / float(h);
    return (TWO_PI / float(w)) * (PI / float(h)) * sin(theta);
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
    uint fh = pc.params.dims.y;
    uint i = idx % fw;
    uint j = idx / fw;
    uint r = pc.params.source.z;
    uint sw = pc.params.source.x;
    uint sh = pc.params.source.y;
    vec3 energy = vec3(0.0);
    vec3 light_dir = vec3(0.0);
    float weight = 0.0;
    for (uint b = 0u; b < r; ++b) {
        uint row = j * r + b;
        float omega = row_solid_angle(row, sw, sh);
        for (uint a = 0u; a < r; ++a) {
            vec3 c = texelFetch(source_map, ivec2(i * r + a, row), 0).rgb;
            energy += omega * c;
            light_dir += omega * luminance(c) * grid_direction(i * r + a, row, sw, sh);
        }
        weight += omega * float(r);
    }
    vec3 centre = grid_direction(i, j, fw, fh);
    float len = length(light_dir);
    // The luminance-weighted mean direction of the texel's light; its centre when dark.
    vec3 point = len > 0.0 ? light_dir / len : centre;
    grid[idx].radiance_weight = vec4(0.0, 0.0, 0.0, weight);
    grid[idx].direction = vec4(centre, 0.0);
    scratch[2u * idx] = vec4(energy, weight);
    scratch[2u * idx + 1u] = vec4(point, 0.0);
}

void blur() {
    uint idx = gl_GlobalInvocationID.x;
    if (idx >= texel_count()) {
        return;
    }
    uint fw = pc.params.dims.x;
    uint fh = pc.params.dims.y;
    int row = int(idx / fw);
    vec3 w = grid[idx].direction.xyz;
    float k = kappa();
    int half_rows = window_rows(k, fh);
    uint first = uint(max(row - half_rows, 0));
    uint last = uint(min(row + half_rows, int(fh) - 1));
    // Normalised vMF: kappa / (2 pi (1 - e^{-2 kappa})) exp(kappa (w.c - 1)).
    float norm = 1.0 / (TWO_PI * sg_mass(k));
    vec3 sum = vec3(0.0);
    for (uint s = first * fw; s < (last + 1u) * fw; ++s) {
        vec4 e = scratch[2u * s];
        sum += e.rgb * sg_shape(w, scratch[2u * s + 1u].xyz, k);
    }
    grid[idx].radiance_weight.rgb = norm * sum;
}

// The sharpness level of candidate c, and c's texel index within the level's grid.
uint candidate_level(uint c, out uint t) {
    uint k = 0u;
    while (k + 1u < level_count() && levels[k + 1u].grid.w <= c) {
        k += 1u;
    }
    t = c - levels[k].grid.w;
    return k;
}

// Direction of candidate t of a level: the centre of texel t of its candidate grid.
vec3 candidate_direction(FitLevel level, uint t) {
    uint w = level.grid.x;
    return grid_direction(t % w, t / w, w, level.grid.y);
}

void project() {
    uint c = gl_GlobalInvocationID.x;
    if (c >= candidate_count()) {
        return;
    }
    uint t;
    FitLevel level = levels[candidate_level(c, t)];
    float s = level.sharpness.x;
    vec3 xi = candidate_direction(level, t);
    // The candidate's row on the fit grid, and the rows its Gaussian reaches.
    uint fw = pc.params.dims.x;
    uint fh = pc.params.dims.y;
    int row = int((float(t / level.grid.x) + 0.5) * float(fh) / float(level.grid.y));
    int half_rows = window_rows(s, fh);
    uint first = uint(max(row - half_rows, 0));
    uint last = uint(min(row + half_rows, int(fh) - 1));
    vec3 sum = vec3(0.0);
    for (uint u = first * fw; u < (last + 1u) * fw; ++u) {
        FitTexel f = grid[u];
        sum += f.radiance_weight.w * f.radiance_weight.rgb * sg_shape(f.direction.xyz, xi, s);
    }
    candidates[c] = vec4(sum, 0.0);
}

void score() {
    uint c = gl_GlobalInvocationID.x;
    if (c >= candidate_count()) {
        return;
    }
    uint t;
    FitLevel level = levels[candidate_level(c, t)];
    float s = level.sharpness.x;
    vec3 xi = candidate_direction(level, t);
    // Correlation of the residual B - sum_i mu_i g_i with the candidate's shape e_c.
    vec3 corr = candidates[c].rgb;
    for (uint i = 0u; i < pc.params.dims.w; ++i) {
        GpuLobe l = lobes[i];
        float lb = blurred_sharpness(l.axis_sharpness.w);
        float g = blur_scale(l.axis_sharpness.w, lb) * sg_inner(l.axis_sharpness.xyz, lb, xi, s);
        corr -= l.amplitude.rgb * g;
    }
    vec3 gain = max(corr, vec3(0.0));
    candidates[c].w = dot(gain, gain) / sg_inner(xi, s, xi, s);
}

void select_lobe() {
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint j = pc.params.dims.w;
    uint count = lobe_count();
    uint total = candidate_count();
    if (j == 0u) {
        // |B|^2 on the fit grid, for the stopping rule and the optimiser's normalisation.
        float e2 = 0.0;
        for (uint t = lid; t < texel_count(); t += wg) {
            FitTexel f = grid[t];
            e2 += f.radiance_weight.w * dot(f.radiance_weight.rgb, f.radiance_weight.rgb);
        }
        red[lid] = e2;
        reduce_sum();
        if (lid == 0u) {
            stats[1] = vec4(red[0], 0.0, 0.0, 0.0);
        }
        barrier();
    }
    // Best gain, lowest index on ties.
    float best = -1.0;
    uint best_c = 0u;
    for (uint c = lid; c < total; c += wg) {
        float g = candidates[c].w;
        if (g > best) {
            best = g;
            best_c = c;
        }
    }
    red[lid] = best;
    red_index[lid] = best_c;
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
    float gain = red[0];
    uint c = red_index[0];
    float e2 = stats[1].x;
    barrier();
    // Nothing worth a lobe: this and every later lobe stay unused (a constant map is one
    // broad lobe, not J).
    bool used = gain > pc.params.limits.w * e2 && e2 > 0.0
        && (j == 0u || lobes[j - 1u].amplitude.w > 0.0);
    uint t;
    FitLevel level = levels[candidate_level(c, t)];
    float s = level.sharpness.x;
    vec3 xi = candidate_direction(level, t);
    float k = kappa();
    float lambda = clamp(s * k / (k - s), exp(pc.params.limits.x), exp(pc.params.limits.y));
    float lb = blurred_sharpness(lambda);
    float scale = blur_scale(lambda, lb);
    if (lid == 0u) {
        lobes[j].axis_sharpness = used ? vec4(xi, lambda)
                                       : vec4(0.0, 1.0, 0.0, exp(pc.params.limits.x));
        lobes[j].amplitude = vec4(0.0, 0.0, 0.0, used ? 1.0 : 0.0);
        uint base = count * count + 3u * j;
        vec3 b = used ? scale * candidates[c].rgb : vec3(0.0);
        normal_eq[base] = b.r;
        normal_eq[base + 1u] = b.g;
        normal_eq[base + 2u] = b.b;
    }
    // Row and column j of the closed-form Gram matrix of the blurred lobes.
    for (uint i = lid; i <= j; i += wg) {
        vec4 axis_sharpness = i == j ? vec4(xi, lambda) : lobes[i].axis_sharpness;
        float li = blurred_sharpness(axis_sharpness.w);
        float g = used ? scale * blur_scale(axis_sharpness.w, li)
                             * sg_inner(axis_sharpness.xyz, li, xi, lb)
                       : 0.0;
        normal_eq[i * count + j] = g;
        normal_eq[j * count + i] = g;
    }
    memoryBarrierBuffer();
    barrier();
    if (lid >= 3u || !used) {
        return;
    }
    // Projected Gauss-Seidel on lobes 0..j for channel lid, from the previous amplitudes.
    uint n = j + 1u;
    uint sweeps = clamp((MAX_LOOP_ITERATIONS - 2u * wg) / (n * (n + 1u) + 1u), 1u, GREEDY_SWEEPS);
    float x[MAX_LOBES];
    for (uint i = 0u; i < n; ++i) {
        x[i] = lobes[i].amplitude[lid];
    }
    for (uint sweep = 0u; sweep < sweeps; ++sweep) {
        for (uint i = 0u; i < n; ++i) {
            float r = normal_eq[count * count + 3u * i + lid];
            for (uint m = 0u; m < n; ++m) {
                if (m != i) {
                    r -= normal_eq[i * count + m] * x[m];
                }
            }
            float d = normal_eq[i * count + i];
            x[i] = d > 0.0 ? max(0.0, r / (d * (1.0 + 1e-6))) : 0.0;
        }
    }
    for (uint i = 0u; i < n; ++i) {
        lobes[i].amplitude[lid] = x[i];
    }
}

// The blurred lobes of this workgroup: axis and lambda', amplitude times the blur scale.
shared vec4 blurred_axis[MAX_LOBES];
shared vec3 blurred_amplitude[MAX_LOBES];

// Loads the blurred lobes into shared memory; every invocation of the workgroup calls it.
void load_blurred_lobes() {
    for (uint j = gl_LocalInvocationID.x; j < lobe_count(); j += gl_WorkGroupSize.x) {
        GpuLobe l = lobes[j];
        float lb = blurred_sharpness(l.axis_sharpness.w);
        blurred_axis[j] = vec4(l.axis_sharpness.xyz, lb);
        blurred_amplitude[j] = l.amplitude.rgb * blur_scale(l.axis_sharpness.w, lb);
    }
    barrier();
}

// The blurred model at w (after load_blurred_lobes).
vec3 fitted(vec3 w) {
    vec3 sum = vec3(0.0);
    for (uint j = 0u; j < lobe_count(); ++j) {
        vec4 a = blurred_axis[j];
        sum += blurred_amplitude[j] * sg_shape(w, a.xyz, a.w);
    }
    return sum;
}

void loss_grad() {
    load_blurred_lobes();
    uint t = gl_GlobalInvocationID.x;
    if (t >= texel_count()) {
        return;
    }
    FitTexel g = grid[t];
    vec3 model = fitted(g.direction.xyz);
    vec3 r = model - g.radiance_weight.rgb;
    // Loss sum_t w_t |model - B|^2 / |B|^2: scale-free, so Adam's epsilon never matters.
    scratch[t] = vec4(2.0 * g.radiance_weight.w * r / max(stats[1].x, 1e-30), 0.0);
    // The model at the texel, for the hemispheres' term (BLUR is done with this half).
    scratch[texel_count() + t] = vec4(model, 0.0);
}

// Normal n of the hemispheres' term: a Fibonacci spiral, uniform over the sphere
// (HEMI_TARGET stores them beside B's irradiance; later kernels read them there).
vec3 hemisphere_normal(uint n) {
    float z = 1.0 - (2.0 * float(n) + 1.0) / float(HEMISPHERE_NORMALS);
    float rho = sqrt(max(1.0 - z * z, 0.0));
    float phi = 2.39996323 * float(n);
    return vec3(rho * cos(phi), z, rho * sin(phi));
}

// The normal n as HEMI_TARGET stored it.
vec3 stored_normal(uint n) {
    return hemisphere[HEMISPHERE_NORMALS + n].xyz;
}

// The hemispheres' term's weight of normal n: weight / (N (Y_n + floor mean(Y))^2), Y_n the
// luminance of B's irradiance at n: a relative error, floored at pc.params.hemisphere.y of
// the mean so that a black hemisphere does not take every lobe.
float hemisphere_weight(uint n) {
    float mean = 0.0;
    for (uint m = 0u; m < HEMISPHERE_NORMALS; ++m) {
        mean += luminance(hemisphere[m].rgb);
    }
    mean /= float(HEMISPHERE_NORMALS);
    float y = luminance(hemisphere[n].rgb) + pc.params.hemisphere.y * mean;
    return y > 0.0 ? pc.params.hemisphere.x / (float(HEMISPHERE_NORMALS) * y * y) : 0.0;
}

shared vec3 red3[1024];

// sum_t w_t v_t max(n . w_t, 0) over the fit grid within one workgroup (one reduction of
// vec3 in a fixed order), v_t = B (model false) or the model LOSS_GRAD stored (model true).
vec3 grid_irradiance(vec3 normal, bool model) {
    uint lid = gl_LocalInvocationID.x;
    vec3 sum = vec3(0.0);
    for (uint t = lid; t < texel_count(); t += gl_WorkGroupSize.x) {
        FitTexel g = grid[t];
        vec3 v = model ? scratch[texel_count() + t].rgb : g.radiance_weight.rgb;
        sum += g.radiance_weight.w * max(dot(normal, g.direction.xyz), 0.0) * v;
    }
    red3[lid] = sum;
    for (uint s = gl_WorkGroupSize.x / 2u; s > 0u; s >>= 1u) {
        barrier();
        if (lid < s) {
            red3[lid] += red3[lid + s];
        }
    }
    barrier();
    return red3[0];
}

void hemi_target() {
    uint n = gl_WorkGroupID.x;
    vec3 normal = hemisphere_normal(n);
    vec3 e = grid_irradiance(normal, false);
    if (gl_LocalInvocationID.x == 0u) {
        hemisphere[n] = vec4(e, 0.0);
        hemisphere[HEMISPHERE_NORMALS + n] = vec4(normal, 0.0);
    }
}

void hemi_residual() {
    uint n = gl_WorkGroupID.x;
    vec3 e = grid_irradiance(stored_normal(n), true);
    if (gl_LocalInvocationID.x == 0u) {
        hemisphere[(2u + lobe_count()) * HEMISPHERE_NORMALS + n] =
            vec4(2.0 * hemisphere_weight(n) * (e - hemisphere[n].rgb), 0.0);
    }
}

void hemi_gradient() {
    uint t = gl_GlobalInvocationID.x;
    if (t >= texel_count()) {
        return;
    }
    FitTexel g = grid[t];
    vec3 sum = vec3(0.0);
    for (uint n = 0u; n < HEMISPHERE_NORMALS; ++n) {
        float c = max(dot(stored_normal(n), g.direction.xyz), 0.0);
        sum += c * hemisphere[(2u + lobe_count()) * HEMISPHERE_NORMALS + n].rgb;
    }
    scratch[t].rgb += g.radiance_weight.w * sum;
}

// The irradiance of blurred lobe i per unit amplitude at normal n (HEMI_LOBES).
float lobe_irradiance(uint i, uint n) {
    return hemisphere[(2u + i) * HEMISPHERE_NORMALS + n].x;
}

void hemi_lobes() {
    // One workgroup per (lobe, normal): a strided sum and one reduction, so that no
    // invocation loops over the whole grid.
    uint id = gl_WorkGroupID.x;
    uint i = id / HEMISPHERE_NORMALS;
    uint n = id % HEMISPHERE_NORMALS;
    uint lid = gl_LocalInvocationID.x;
    GpuLobe l = lobes[i];
    float lb = blurred_sharpness(l.axis_sharpness.w);
    vec3 normal = stored_normal(n);
    float sum = 0.0;
    for (uint t = lid; t < texel_count(); t += gl_WorkGroupSize.x) {
        FitTexel g = grid[t];
        vec3 w = g.direction.xyz;
        sum += g.radiance_weight.w * max(dot(normal, w), 0.0)
             * sg_shape(w, l.axis_sharpness.xyz, lb);
    }
    red[lid] = sum;
    reduce_sum();
    if (lid == 0u) {
        hemisphere[(2u + i) * HEMISPHERE_NORMALS + n] =
            vec4(blur_scale(l.axis_sharpness.w, lb) * red[0]);
    }
}

void adam() {
    uint j = gl_WorkGroupID.x;
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint n = texel_count();
    GpuLobe l = lobes[j];
    if (l.amplitude.w == 0.0) {
        return;
    }
    vec3 xi = l.axis_sharpness.xyz;
    float lambda = l.axis_sharpness.w;
    vec3 mu = l.amplitude.rgb;
    float lb = blurred_sharpness(lambda);
    float scale = blur_scale(lambda, lb);
    float k = kappa();
    // Parameters: the axis, ln lambda and ln mu'_c, the peak of the blurred lobe
    // (mu'_c = mu_c s, s = mass(lambda) / mass(lambda')), so that a change of sharpness
    // changes the blurred lobe's shape only, not its height. v_c = mu'_c exp(-lambda' q),
    // q = |w - xi|^2 / 2, lambda' = lambda k / (lambda + k), beta = d ln lambda' / d ln lambda
    // = k / (lambda + k): d v / d ln mu'_c = v_c; d v / d ln lambda = -beta lambda' q v;
    // d v / d xi = v lambda' w (projected onto the tangent plane of xi below).
    float beta = k / (lambda + k);
    vec3 g_mu = vec3(0.0);
    float g_lambda = 0.0;
    vec3 g_xi = vec3(0.0);
    for (uint t = lid; t < n; t += wg) {
        FitTexel g = grid[t];
        vec3 w = g.direction.xyz;
        vec3 d = w - xi;
        float q = 0.5 * dot(d, d);
        float v = scale * exp(-lb * q);
        vec3 dg = scratch[t].rgb * mu * v;
        float sum = dg.r + dg.g + dg.b;
        g_mu += dg;
        g_lambda -= sum * beta * lb * q;
        g_xi += sum * lb * w;
    }
    float grads[7] = float[7](g_xi.x, g_xi.y, g_xi.z, g_lambda, g_mu.r, g_mu.g, g_mu.b);
    float total[7];
    for (int m = 0; m < 7; ++m) {
        red[lid] = grads[m];
        reduce_sum();
        total[m] = red[0];
        barrier();
    }
    if (lid != 0u) {
        return;
    }
    uint step = pc.params.dims.w;
    FitLobeState st = state[j];
    if (step == 0u) {
        // Amplitudes of 0 (a channel the lobe does not carry) start at a tiny value.
        st.p0 = vec4(xi, log(lambda));
        st.p1 = vec4(log(max(mu * scale, vec3(1e-30))), 0.0);
        st.m0 = vec4(0.0);
        st.m1 = vec4(0.0);
        st.v0 = vec4(0.0);
        st.v1 = vec4(0.0);
    }
    vec3 gx = vec3(total[0], total[1], total[2]);
    gx -= dot(gx, xi) * xi;
    vec4 g0 = vec4(gx, total[3]);
    vec4 g1 = vec4(total[4], total[5], total[6], 0.0);
    float beta1 = pc.params.adam.z;
    float beta2 = pc.params.adam.w;
    float count = float(step + 1u);
    st.m0 = beta1 * st.m0 + (1.0 - beta1) * g0;
    st.m1 = beta1 * st.m1 + (1.0 - beta1) * g1;
    st.v0 = beta2 * st.v0 + (1.0 - beta2) * g0 * g0;
    st.v1 = beta2 * st.v1 + (1.0 - beta2) * g1 * g1;
    float c1 = 1.0 - pow(beta1, count);
    float c2 = 1.0 - pow(beta2, count);
    vec4 lr0 = vec4(vec3(pc.params.adam.y), pc.params.adam.x);
    vec4 d0 = lr0 * (st.m0 / c1) / (sqrt(st.v0 / c2) + 1e-20);
    vec4 d1 = pc.params.adam.x * (st.m1 / c1) / (sqrt(st.v1 / c2) + 1e-20);
    st.p0 -= d0;
    st.p1 -= d1;
    st.p0.xyz = normalize(st.p0.xyz);
    st.p0.w = clamp(st.p0.w, pc.params.limits.x, pc.params.limits.y);
    st.p1.xyz = clamp(st.p1.xyz, vec3(-80.0), vec3(80.0));
    state[j] = st;
    float sharpness = exp(st.p0.w);
    lobes[j].axis_sharpness = vec4(st.p0.xyz, sharpness);
    lobes[j].amplitude = vec4(exp(st.p1.xyz) / blur_scale(sharpness, blurred_sharpness(sharpness)), 1.0);
}

void gram() {
    // Invocation (i, k): k < J gives G_ik, k == J gives b_i (rgb), of the blurred lobes.
    uint count = lobe_count();
    uint id = gl_GlobalInvocationID.x;
    if (id >= count * (count + 1u)) {
        return;
    }
    uint i = id / (count + 1u);
    uint k = id % (count + 1u);
    GpuLobe li = lobes[i];
    float lbi = blurred_sharpness(li.axis_sharpness.w);
    float si = blur_scale(li.axis_sharpness.w, lbi);
    uint n = texel_count();
    if (k < count) {
        GpuLobe lk = lobes[k];
        float lbk = blurred_sharpness(lk.axis_sharpness.w);
        float sk = blur_scale(lk.axis_sharpness.w, lbk);
        float sum = 0.0;
        for (uint t = 0u; t < n; ++t) {
            FitTexel g = grid[t];
            vec3 w = g.direction.xyz;
            sum += g.radiance_weight.w * sg_shape(w, li.axis_sharpness.xyz, lbi)
                 * sg_shape(w, lk.axis_sharpness.xyz, lbk);
        }
        normal_eq[i * count + k] = si * sk * sum;
    } else {
        vec3 sum = vec3(0.0);
        for (uint t = 0u; t < n; ++t) {
            FitTexel g = grid[t];
            sum += g.radiance_weight.w * g.radiance_weight.rgb
                 * sg_shape(g.direction.xyz, li.axis_sharpness.xyz, lbi);
        }
        sum *= si;
        uint base = count * count + 3u * i;
        normal_eq[base] = sum.r;
        normal_eq[base + 1u] = sum.g;
        normal_eq[base + 2u] = sum.b;
    }
}

void hemi_gram() {
    // Invocation (i, k) as in GRAM: the hemispheres' term added to G_ik (k < J) or b_i
    // (k == J), in the normal equations of sum_t w_t |model - B|^2, which is |B|^2 times
    // the loss. Its own kernel: GRAM's loop over the grid leaves no room under the loop
    // limit on the widest grid.
    uint count = lobe_count();
    uint id = gl_GlobalInvocationID.x;
    if (id >= count * (count + 1u)) {
        return;
    }
    uint i = id / (count + 1u);
    uint k = id % (count + 1u);
    if (k < count) {
        float h = 0.0;
        for (uint m = 0u; m < HEMISPHERE_NORMALS; ++m) {
            h += hemisphere_weight(m) * lobe_irradiance(i, m) * lobe_irradiance(k, m);
        }
        normal_eq[i * count + k] += stats[1].x * h;
    } else {
        vec3 h = vec3(0.0);
        for (uint m = 0u; m < HEMISPHERE_NORMALS; ++m) {
            h += hemisphere_weight(m) * lobe_irradiance(i, m) * hemisphere[m].rgb;
        }
        uint base = count * count + 3u * i;
        normal_eq[base] += stats[1].x * h.r;
        normal_eq[base + 1u] += stats[1].x * h.g;
        normal_eq[base + 2u] += stats[1].x * h.b;
    }
}

void nnls() {
    // One invocation per colour channel: minimise x^T G x / 2 - b^T x subject to x >= 0 by
    // projected Gauss-Seidel, starting from the optimiser's amplitudes. A ridge of 1e-6 of
    // each diagonal entry keeps G positive definite when lobes nearly coincide (relative to
    // the entry: a sharp lobe's is many orders below a broad one's); unused lobes stay 0.
    uint c = gl_LocalInvocationID.x;
    if (c >= 3u) {
        return;
    }
    uint count = lobe_count();
    float x[MAX_LOBES];
    for (uint i = 0u; i < count; ++i) {
        x[i] = lobes[i].amplitude[c];
    }
    // dims.w sweeps per dispatch (the host splits them: see MAX_LOOP_ITERATIONS).
    for (uint sweep = 0u; sweep < pc.params.dims.w; ++sweep) {
        for (uint i = 0u; i < count; ++i) {
            if (lobes[i].amplitude.w == 0.0) {
                continue;
            }
            float r = normal_eq[count * count + 3u * i + c];
            for (uint k = 0u; k < count; ++k) {
                if (k != i) {
                    r -= normal_eq[i * count + k] * x[k];
                }
            }
            float d = normal_eq[i * count + i];
            x[i] = d > 0.0 ? max(0.0, r / (d * (1.0 + 1e-6))) : 0.0;
        }
    }
    for (uint i = 0u; i < count; ++i) {
        lobes[i].amplitude[c] = x[i];
    }
}

void fit_error() {
    load_blurred_lobes();
    uint lid = gl_LocalInvocationID.x;
    uint wg = gl_WorkGroupSize.x;
    uint n = texel_count();
    float err = 0.0;
    float ref = 0.0;
    for (uint t = lid; t < n; t += wg) {
        FitTexel g = grid[t];
        vec3 d = fitted(g.direction.xyz) - g.radiance_weight.rgb;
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
    // One case per kernel, each calling one function: the Rust enum `Kernel` names the
    // cases, and a test reads them back from the SPIR-V.
    switch (KERNEL) {
    case DOWNSAMPLE: downsample(); break;
    case BLUR: blur(); break;
    case PROJECT: project(); break;
    case SCORE: score(); break;
    case SELECT: select_lobe(); break;
    case LOSS_GRAD: loss_grad(); break;
    case ADAM: adam(); break;
    case GRAM: gram(); break;
    case NNLS: nnls(); break;
    case ERROR: fit_error(); break;
    case HEMI_TARGET: hemi_target(); break;
    case HEMI_RESIDUAL: hemi_residual(); break;
    case HEMI_GRADIENT: hemi_gradient(); break;
    case HEMI_LOBES: hemi_lobes(); break;
    case HEMI_GRAM: hemi_gram(); break;
    default: break;
    }
}
