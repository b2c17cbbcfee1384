// Azimuthal table pass: N_p(lambda, u) = T_p(lambda, u) / (2 pi e^{-lambda} I0(lambda)) for
// p = 1..10 into a 5-layer RGBA32F array (layer 0: p = 1..4, 1: 5..8, 2: 9, 10, 0, 0), in
// layer 3 the volume basis's moments M_k = E[v_k(c)] and in layer 4 the surface basis's
// (docs/method.md §3.4, "Fresnel bases"; src/model/fresnel_basis.rs), the same mean of
// the four functions of each basis.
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
// Chebyshev coefficients of the volume basis's functions in s = 2 c - 1: v_k(c) =
// sum_j a(k, j) T_j(s), a(k, j) the constant 32 + 11 k + j (k = 0..3, j = 0..10; host:
// passes::basis_chebyshev). Filled when POWERS is 10 (the volume with Fresnel).
#define BASIS_A(id) layout(constant_id = id) const float BASIS_A##id = 0.0;
BASIS_A(32) BASIS_A(33) BASIS_A(34) BASIS_A(35) BASIS_A(36) BASIS_A(37)
BASIS_A(38) BASIS_A(39) BASIS_A(40) BASIS_A(41) BASIS_A(42)
BASIS_A(43) BASIS_A(44) BASIS_A(45) BASIS_A(46) BASIS_A(47) BASIS_A(48)
BASIS_A(49) BASIS_A(50) BASIS_A(51) BASIS_A(52) BASIS_A(53)
BASIS_A(54) BASIS_A(55) BASIS_A(56) BASIS_A(57) BASIS_A(58) BASIS_A(59)
BASIS_A(60) BASIS_A(61) BASIS_A(62) BASIS_A(63) BASIS_A(64)
BASIS_A(65) BASIS_A(66) BASIS_A(67) BASIS_A(68) BASIS_A(69) BASIS_A(70)
BASIS_A(71) BASIS_A(72) BASIS_A(73) BASIS_A(74) BASIS_A(75)
#define BASIS_COEFFICIENTS(a, b, c, d) vec4(BASIS_A##a, BASIS_A##b, BASIS_A##c, BASIS_A##d)
// The surface basis's, of degree 6: s(k, j) is the constant 76 + 7 k + j (k = 0..3,
// j = 0..6; host: passes::basis_chebyshev). Filled when POWERS >= 6 (the surface with
// Fresnel).
BASIS_A(76) BASIS_A(77) BASIS_A(78) BASIS_A(79) BASIS_A(80) BASIS_A(81) BASIS_A(82)
BASIS_A(83) BASIS_A(84) BASIS_A(85) BASIS_A(86) BASIS_A(87) BASIS_A(88) BASIS_A(89)
BASIS_A(90) BASIS_A(91) BASIS_A(92) BASIS_A(93) BASIS_A(94) BASIS_A(95) BASIS_A(96)
BASIS_A(97) BASIS_A(98) BASIS_A(99) BASIS_A(100) BASIS_A(101) BASIS_A(102) BASIS_A(103)
layout(push_constant) uniform Push { TableParams params; } pc;
layout(set = 0, binding = 0, rgba32f) writeonly uniform image2DArray table;

// (v_0(c), .., v_3(c)) by Clenshaw's recurrence, stable in fp32 (the functions' monomial
// coefficients reach 1e4 and would cancel).
vec4 volume_basis_at(float c) {
    float s2 = 2.0 * (2.0 * c - 1.0);
    vec4 b1 = BASIS_COEFFICIENTS(42, 53, 64, 75);
    vec4 b2 = vec4(0.0);
    vec4 b0;
    b0 = BASIS_COEFFICIENTS(41, 52, 63, 74) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(40, 51, 62, 73) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(39, 50, 61, 72) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(38, 49, 60, 71) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(37, 48, 59, 70) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(36, 47, 58, 69) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(35, 46, 57, 68) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(34, 45, 56, 67) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(33, 44, 55, 66) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    return BASIS_COEFFICIENTS(32, 43, 54, 65) + 0.5 * s2 * b1 - b2;
}

// The surface basis's (w_0(c), .., w_3(c)), as volume_basis_at.
vec4 surface_basis_at(float c) {
    float s2 = 2.0 * (2.0 * c - 1.0);
    vec4 b1 = BASIS_COEFFICIENTS(82, 89, 96, 103);
    vec4 b2 = vec4(0.0);
    vec4 b0;
    b0 = BASIS_COEFFICIENTS(81, 88, 95, 102) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(80, 87, 94, 101) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(79, 86, 93, 100) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(78, 85, 92, 99) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    b0 = BASIS_COEFFICIENTS(77, 84, 91, 98) + s2 * b1 - b2;
    b2 = b1;
    b1 = b0;
    return BASIS_COEFFICIENTS(76, 83, 90, 97) + 0.5 * s2 * b1 - b2;
}

void accumulate(float lambda, float u, float y0, float y1, uint nodes,
                inout float num[10], inout vec4 basis, inout vec4 surface, inout float den) {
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
        if (POWERS >= 10) {
            basis += weight * volume_basis_at(c);
        }
        if (POWERS >= 6) {
            surface += weight * surface_basis_at(c);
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
    vec4 basis = vec4(0.0);
    vec4 surface = vec4(0.0);
    uint nodes = pc.params.sizes.z;
    if (kink < r) {
        accumulate(lambda, u, -r, kink, nodes, num, basis, surface, den);
        accumulate(lambda, u, kink, r, nodes, num, basis, surface, den);
    } else {
        accumulate(lambda, u, -r, r, nodes, num, basis, surface, den);
    }
    float inv = 1.0 / den;
    imageStore(table, ivec3(id, 0), vec4(num[0], num[1], num[2], num[3]) * inv);
    imageStore(table, ivec3(id, 1), vec4(num[4], num[5], num[6], num[7]) * inv);
    imageStore(table, ivec3(id, 2), vec4(num[8] * inv, num[9] * inv, 0.0, 0.0));
    imageStore(table, ivec3(id, 3), basis * inv);
    imageStore(table, ivec3(id, 4), surface * inv);
}
