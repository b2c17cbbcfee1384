// Azimuthal table pass: N_p(lambda, u) = T_p(lambda, u) / (2 pi e^{-lambda} I0(lambda)) for
// p = 1..10 into a 3-layer RGBA32F array (layer 0: p = 1..4, 1: 5..8, 2: 9, 10, 0, 0).
//
//   T_p(lambda, u) = Integral_{-pi..pi} |cos(x/2)|^p exp(lambda (cos(x - u) - 1)) dx.
//
// With x = u + y the weight is exp(-2 lambda sin^2(y/2)), negligible beyond
// |y| = R = min(pi, 9 / sqrt(lambda)) (e^-40). The numerator has a kink where u + y = pi, so
// the range is split there; each piece is integrated by composite Simpson, and the
// denominator 2 pi e^{-lambda} I0(lambda) = Integral exp(-2 lambda sin^2(y/2)) dy by the
// same rule on the same nodes, so that N_p lies in [0, 1] and N_p -> 1 for p = 0.
// Texel (k, i): lambda_k = exp(ln_min + k (ln_max - ln_min) / (W - 1)), u_i = pi i / (H - 1).
#version 460
#include "common.glsl"
#include "layouts.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
// Highest power p the enabled effects need (1..10); higher powers are left 0.
layout(constant_id = 2) const int POWERS = 10;
layout(push_constant) uniform Push { TableParams params; } pc;
layout(set = 0, binding = 0, rgba32f) writeonly uniform image2DArray table;

void accumulate(float lambda, float u, float y0, float y1, uint nodes,
                inout float num[10], inout float den) {
    if (!(y1 > y0)) {
        return;
    }
    uint n = nodes + (nodes & 1u); // Simpson needs an even number of panels
    float h = (y1 - y0) / float(n);
    for (uint k = 0u; k <= n; ++k) {
        float y = y0 + float(k) * h;
        float wk = (k == 0u || k == n) ? 1.0 : ((k & 1u) == 1u ? 4.0 : 2.0);
        float sh = sin(0.5 * y);
        float weight = wk * h / 3.0 * exp(-2.0 * lambda * sh * sh);
        float c = abs(cos(0.5 * (u + y)));
        float cp = 1.0;
        for (int p = 0; p < POWERS; ++p) {
            cp *= c;
            num[p] += weight * cp;
        }
        den += weight;
    }
}

void main() {
    uvec2 id = gl_GlobalInvocationID.xy;
    uint w = pc.params.sizes.x;
    uint h = pc.params.sizes.y;
    if (id.x >= w || id.y >= h) {
        return;
    }
    float ln_min = pc.params.lambda_range.x;
    float ln_max = pc.params.lambda_range.y;
    float lambda = exp(ln_min + float(id.x) * (ln_max - ln_min) / float(max(w - 1u, 1u)));
    float u = PI * float(id.y) / float(max(h - 1u, 1u));
    float r = min(PI, 9.0 * inversesqrt(lambda));
    float kink = PI - u; // u + y = pi
    float num[10];
    for (int p = 0; p < 10; ++p) {
        num[p] = 0.0;
    }
    float den = 0.0;
    uint nodes = pc.params.sizes.z;
    if (kink < r) {
        accumulate(lambda, u, -r, kink, nodes, num, den);
        accumulate(lambda, u, kink, r, nodes, num, den);
    } else {
        accumulate(lambda, u, -r, r, nodes, num, den);
    }
    float inv = 1.0 / den;
    imageStore(table, ivec3(id, 0), vec4(num[0], num[1], num[2], num[3]) * inv);
    imageStore(table, ivec3(id, 1), vec4(num[4], num[5], num[6], num[7]) * inv);
    imageStore(table, ivec3(id, 2), vec4(num[8] * inv, num[9] * inv, 0.0, 0.0));
}
