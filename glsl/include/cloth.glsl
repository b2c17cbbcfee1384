// The SG-integrated Sadeghi cloth model (docs/method.md §2–3). Needs, before inclusion, the
// functions `vec4 table_fetch(float lambda_phi, float u, int layer)` (layers N_1..N_4,
// N_5..N_8, N_9 N_10), `bool beyond_table(float lambda_phi)` and `float[6]
// fresnel_coefficients()` (b_0 = 1, b_1 .. b_5 of F_r(x) = sum_k b_k x^k), and the boolean
// constants FRESNEL (Fresnel on, or F_r = F_t = 1), FRESNEL_POLYNOMIAL (F_r is the polynomial
// of fresnel_coefficients, else Schlick's with F0: the Schlick path is kept as written so
// that its images do not move by rounding), SHARP_LOBES (lobes may be sharper than the
// table's last column), TABLE_AT_NODES (every node reads the table, else a part reads it
// at three points; TableReads), QUADRATIC_PIECES (a parabola through each pair of
// intervals, else linear pieces) and SCHLICK_BASES (each part reads its basis layer's
// moments and weighs them, with `vec4 volume_basis_weights(float)`,
// `vec4 surface_basis_weights(float, float)`, `int VOLUME_BASIS_LAYER` and
// `int SURFACE_BASIS_LAYER`). The f64 twin is src/reference/sg_closed.rs (polynomial
// only).
#ifndef SGCLOTH_CLOTH_GLSL
#define SGCLOTH_CLOTH_GLSL

#include "common.glsl"
#include "terms.glsl"

// e^{-|x|} I0(x) as (c + |x|)^{-1/2} P(t), t = c / (c + |x|) in (0, 1], P of degree 8 fitted
// for relative error (< 5.1e-5 for every x; twin and bound:
// model::bessel::bessel_i0_scaled_fast, passes::BesselSpec): one inversesqrt, no exp
// and no branch, where Abramowitz & Stegun's two branches cost an exp and both polynomials
// on lavapipe (docs/method.md §3.4). I0 itself overflows fp32 near x = 90 and is never formed.
layout(constant_id = 96) const float BESSEL_SHIFT = 0.0;
layout(constant_id = 97) const float BESSEL_P0 = 0.0;
layout(constant_id = 98) const float BESSEL_P1 = 0.0;
layout(constant_id = 99) const float BESSEL_P2 = 0.0;
layout(constant_id = 100) const float BESSEL_P3 = 0.0;
layout(constant_id = 101) const float BESSEL_P4 = 0.0;
layout(constant_id = 102) const float BESSEL_P5 = 0.0;
layout(constant_id = 103) const float BESSEL_P6 = 0.0;
layout(constant_id = 104) const float BESSEL_P7 = 0.0;
layout(constant_id = 105) const float BESSEL_P8 = 0.0;

float bessel_i0_scaled(float x) {
    float r = inversesqrt(BESSEL_SHIFT + abs(x));
    float t = BESSEL_SHIFT * r * r;
    float p = BESSEL_P0 + t * (BESSEL_P1 + t * (BESSEL_P2 + t * (BESSEL_P3 + t * (BESSEL_P4
            + t * (BESSEL_P5 + t * (BESSEL_P6 + t * (BESSEL_P7 + t * BESSEL_P8)))))));
    return p * r;
}

// theta = asin(w . t) in [-pi/2, pi/2], phi = atan2(w . b, w . n), and the distance from
// the nearest pole psi = pi/2 - |theta|, each by atan2 of the projections so that all stay
// accurate when w is nearly parallel to t (cos(theta) = sin(psi) without cancellation).
vec3 fibre_angles(FibreFrame f, vec3 w) {
    float st = clamp(dot(w, f.t), -1.0, 1.0);
    float x = dot(w, f.n);
    float y = dot(w, f.b);
    float r = length(vec2(x, y));
    float theta = atan(st, r);
    float phi = (x == 0.0 && y == 0.0) ? 0.0 : atan(y, x);
    return vec3(theta, phi, atan(r, abs(st)));
}

// Smallest pole distance a quadrature node is evaluated at (radians): at the pole itself
// cos^2(theta_i) / cos^2(theta_d) is 0/0 when the view is on the axis too, and near it the
// ratio varies on the scale of the view's pole distance, which fp32 rounding of unit vectors
// perturbs by ~1e-8; at 1e-4 that noise moves a node's value by ~1e-4, and the node stays
// well inside the first graded piece (>= 1.5e-3 wide).
// Set from sg_closed::MIN_POLE_DISTANCE (passes::ClothSpec).
layout(constant_id = 106) const float MIN_POLE_DISTANCE = 1e-4;

// The smooth parts of f_s: the surface's, and the one the volume and isotropic parts share
// (they differ only in their Gaussian in theta_i, docs/method.md §3.5). Twin: SmoothPart.
const int SMOOTH_SURFACE = 0; // F_r cos(phi_d/2), against g(gamma_s, theta_h)
const int SMOOTH_VOLUME = 1;  // F_t^2 A / (cos theta_i + cos theta_o), against
                              // (1 - k_d) g(gamma_v, theta_h) and k_d

// Per-lobe quantities shared by the three terms.
struct LobeInFrame {
    float lambda;        // SG sharpness
    float theta_xi;      // longitudinal angle of the axis
    float cos_theta_xi;
    float u;             // |phi_xi - phi_o| wrapped, in [0, pi]
};

// sin and cos of h in [0, pi/4] by their Taylor polynomials (relative error < 2e-7 there):
// lavapipe's sin and cos reduce the argument first, which costs more than the polynomial.
float sin_quarter(float h) {
    float h2 = h * h;
    return h * (1.0 + h2 * (-1.0 / 6.0 + h2 * (1.0 / 120.0 + h2 * (-1.0 / 5040.0
                + h2 * (1.0 / 362880.0)))));
}

float cos_quarter(float h) {
    float h2 = h * h;
    return 1.0 + h2 * (-0.5 + h2 * (1.0 / 24.0 + h2 * (-1.0 / 720.0 + h2 * (1.0 / 40320.0))));
}

// cos(theta) = sin(psi) for the pole distance psi = pi/2 - |theta| in [0, pi/2], as
// 2 sin(psi/2) cos(psi/2): no argument reduction, and relative precision near the pole.
float cos_from_pole(float psi) {
    float h = 0.5 * psi;
    return 2.0 * sin_quarter(h) * cos_quarter(h);
}

// The view's fibre angles as the nodes use them: theta_o, its pole distance psi_o, cos(theta_o)
// and the sine and cosine of psi_o / 2 (smooth_part forms cos(theta_d) from half angles).
struct ViewInFrame {
    float theta;
    float psi;
    float cos_theta;
    float sin_half;
    float cos_half;
};

// ang_o: fibre_angles of the view.
ViewInFrame view_in_frame(vec3 ang_o) {
    ViewInFrame v;
    v.theta = ang_o.x;
    v.psi = ang_o.z;
    v.sin_half = sin_quarter(0.5 * ang_o.z);
    v.cos_half = cos_quarter(0.5 * ang_o.z);
    v.cos_theta = 2.0 * v.sin_half * v.cos_half;
    return v;
}

// cos d - 1 + d^2 / 2 (>= 0) for |d| <= pi: d^4 times the Taylor series of
// (cos d - 1 + d^2 / 2) / d^4 in d^2 to d^12 (relative error < 3e-7 on [0, pi]), so that the
// two terms that cancel are never formed and no cosine is taken.
float cos_excess(float d) {
    float y = d * d;
    float p = 1.0 / 24.0 + y * (-1.0 / 720.0 + y * (1.0 / 40320.0 + y * (-1.0 / 3628800.0
            + y * (1.0 / 479001600.0 + y * (-1.0 / 87178291200.0
            + y * (1.0 / 20922789888000.0))))));
    return y * y * p;
}

// Fresnel factor of a term at c = cos(phi_d / 2): F_r c (surface) or F_t^2 (volume).
float fresnel_factor(int part, float a, float f0, float c) {
    if (!FRESNEL) {
        return part == SMOOTH_SURFACE ? c : 1.0;
    }
    if (FRESNEL_POLYNOMIAL) {
        // F_r = 1 + tail, F_t = -tail, tail = sum_{k>=1} b_k x^k (no cancellation in F_t).
        float b[6] = fresnel_coefficients();
        float x = a * c;
        float tail = x * (b[1] + x * (b[2] + x * (b[3] + x * (b[4] + x * b[5]))));
        return part == SMOOTH_SURFACE ? (1.0 + tail) * c : tail * tail;
    }
    float q = 1.0 - a * c;
    float q2 = q * q;
    float q5 = q2 * q2 * q;
    if (part == SMOOTH_SURFACE) {
        return (f0 + (1.0 - f0) * q5) * c;
    }
    float ft = (1.0 - f0) * (1.0 - q5);
    return ft * ft;
}

// The table values one part's nodes use (docs/method.md §3.4, "Reads per part"): the
// table's layers read at three points spanning the part's range of lambda_phi, and
// interpolated quadratically at each node. Only the powers change with lambda_phi along a
// part (u is the lobe's), so this replaces 2 (surface) or 3 (volume) filtered reads per node
// by 6 or 9 per part (3 with SCHLICK_BASES: one basis layer): on lavapipe each read is a
// call that spills every live register. The points are equally spaced in the part's axis
// variable: ln(1 + lambda_phi) for the surface, whose nodes crowd towards a pole where
// lambda_phi runs over decades, lambda_phi itself for the volume and isotropic parts
// (measured: either part on the other's axis doubles the closed form's error on the studio
// map).
struct TableReads {
    vec4 a0, a1, a2; // layers 0-2 at the first point (SCHLICK_BASES: the moments in a0)
    vec4 b0, b1, b2; // at the middle one
    vec4 c0, c1, c2; // at the last one
    float v0;        // axis value of the first point
    float inv_span;  // 1 / (last - first), 0 when they coincide
};

float table_axis(int part, float lambda_phi) {
    return part == SMOOTH_SURFACE ? log(1.0 + lambda_phi) : lambda_phi;
}

// The reads of `part` for nodes in [lo, hi] (radians, within [-pi/2, pi/2]); lambda_phi
// there is scale cos(theta_i), scale = lambda cos(theta_xi), or scale cos(theta_xi) frozen.
TableReads table_reads(int part, float lo, float hi, float scale, float frozen_cos, bool frozen,
                       float u) {
    TableReads r;
    // cos is even and falls with |theta|: its largest value on [lo, hi] is 1 where the range
    // holds 0, else at the end nearer 0; its smallest at the other end. Both cosines from
    // the half angles, like the nodes' (cos_from_pole).
    float cos_lo = cos_from_pole(max(HALF_PI - abs(lo), 0.0));
    float cos_hi = cos_from_pole(max(HALF_PI - abs(hi), 0.0));
    float c_hi = frozen ? frozen_cos : ((lo <= 0.0 && hi >= 0.0) ? 1.0 : max(cos_lo, cos_hi));
    float c_lo = frozen ? frozen_cos : min(cos_lo, cos_hi);
    float l0 = scale * c_lo;
    float l1 = scale * c_hi;
    float v0 = table_axis(part, l0);
    float v1 = table_axis(part, l1);
    // The middle point: exp((v0 + v1) / 2) - 1 on the surface's axis, a geometric mean.
    float lm = part == SMOOTH_SURFACE ? sqrt((1.0 + l0) * (1.0 + l1)) - 1.0 : 0.5 * (l0 + l1);
    r.v0 = v0;
    r.inv_span = v1 > v0 ? 1.0 / (v1 - v0) : 0.0;
    int layers = !FRESNEL ? (part == SMOOTH_SURFACE ? 1 : 0) : (part == SMOOTH_SURFACE ? 2 : 3);
    r.a0 = r.a1 = r.a2 = r.b0 = r.b1 = r.b2 = r.c0 = r.c1 = r.c2 = vec4(0.0);
    if (SCHLICK_BASES) {
        // One layer per point, the part's basis's moments, in the place of layer 0.
        int layer = part == SMOOTH_SURFACE ? SURFACE_BASIS_LAYER : VOLUME_BASIS_LAYER;
        r.a0 = table_fetch(l0, u, layer);
        r.b0 = table_fetch(lm, u, layer);
        r.c0 = table_fetch(l1, u, layer);
        return r;
    }
    if (layers >= 1) {
        r.a0 = table_fetch(l0, u, 0);
        r.b0 = table_fetch(lm, u, 0);
        r.c0 = table_fetch(l1, u, 0);
    }
    if (layers >= 2) {
        r.a1 = table_fetch(l0, u, 1);
        r.b1 = table_fetch(lm, u, 1);
        r.c1 = table_fetch(l1, u, 1);
    }
    if (layers >= 3) {
        r.a2 = table_fetch(l0, u, 2);
        r.b2 = table_fetch(lm, u, 2);
        r.c2 = table_fetch(l1, u, 2);
    }
    return r;
}

// Layer `layer` at lambda_phi: the table itself with TABLE_AT_NODES, else the quadratic
// through the three reads (t clamped to the span: a node's pole distance is at least
// MIN_POLE_DISTANCE, so its cos(theta_i) may sit just inside the span's ends).
vec4 table_value(TableReads r, int part, float lambda_phi, float u, int layer) {
    if (TABLE_AT_NODES) {
        return table_fetch(lambda_phi, u, layer);
    }
    float t = clamp((table_axis(part, lambda_phi) - r.v0) * r.inv_span, 0.0, 1.0);
    float w0 = 2.0 * (t - 0.5) * (t - 1.0);
    float w1 = 4.0 * t * (1.0 - t);
    float w2 = t * (2.0 * t - 1.0);
    return layer == 0 ? w0 * r.a0 + w1 * r.b0 + w2 * r.c0
         : (layer == 1 ? w0 * r.a1 + w1 * r.b1 + w2 * r.c1 : w0 * r.a2 + w1 * r.b2 + w2 * r.c2);
}

// azimuthal_from_table for F_r(x) = sum_k b_k x^k, x = a c: F_r c = sum_k b_k a^k c^(k+1)
// (powers 1..6; c^1 has coefficient b_0 = 1) and F_t^2 = sum_p a^p e_p c^p with
// e_p = sum_{j+k=p} b_j b_k, j, k >= 1 (powers 2..10; c^0 and c^1 vanish as b_0 is not in F_t).
float azimuthal_polynomial(int part, float a, float lambda_phi, float u, TableReads r) {
    float b[6] = fresnel_coefficients();
    float p1 = a, p2 = a * a, p3 = p2 * a, p4 = p2 * p2, p5 = p4 * a;
    vec4 n1 = table_value(r, part, lambda_phi, u, 0);
    vec4 n2 = table_value(r, part, lambda_phi, u, 1);
    if (part == SMOOTH_SURFACE) {
        vec4 c1 = vec4(1.0, b[1] * p1, b[2] * p2, b[3] * p3);
        vec2 c2 = vec2(b[4] * p4, b[5] * p5);
        return dot(c1, n1) + dot(c2, n2.xy);
    }
    float p6 = p5 * a, p7 = p6 * a, p8 = p4 * p4, p9 = p8 * a, p10 = p5 * p5;
    vec4 n3 = table_value(r, part, lambda_phi, u, 2);
    float e2 = b[1] * b[1];
    float e3 = 2.0 * b[1] * b[2];
    float e4 = 2.0 * b[1] * b[3] + b[2] * b[2];
    float e5 = 2.0 * (b[1] * b[4] + b[2] * b[3]);
    float e6 = 2.0 * (b[1] * b[5] + b[2] * b[4]) + b[3] * b[3];
    float e7 = 2.0 * (b[2] * b[5] + b[3] * b[4]);
    float e8 = 2.0 * b[3] * b[5] + b[4] * b[4];
    float e9 = 2.0 * b[4] * b[5];
    float e10 = b[5] * b[5];
    vec4 c1 = vec4(0.0, e2 * p2, e3 * p3, e4 * p4);
    vec4 c2 = vec4(e5 * p5, e6 * p6, e7 * p7, e8 * p8);
    vec2 c3 = vec2(e9 * p9, e10 * p10);
    return dot(c1, n1) + dot(c2, n2) + dot(c3, n3.xy);
}

// The normalised azimuthal integral sum_p c_p N_p from the table: the Fresnel factor is a
// polynomial in c with coefficients polynomial in a = cos(theta_d) (docs/method.md §3).
float azimuthal_from_table(int part, float a, float f0, float lambda_phi, float u,
                           TableReads r) {
    if (!FRESNEL) {
        // F_r = 1: the surface needs N_1 only; F_t = 1: the volume's factor is N_0 = 1.
        return part == SMOOTH_SURFACE ? table_value(r, part, lambda_phi, u, 0).x : 1.0;
    }
    if (FRESNEL_POLYNOMIAL) {
        return azimuthal_polynomial(part, a, lambda_phi, u, r);
    }
    if (SCHLICK_BASES) {
        // F_r c ~ sum_k (F0 rho_k + (1 - F0) r_k(a)) w_k(c) and
        // F_t^2 = (1 - F0)^2 T(a c) ~ (1 - F0)^2 sum_k q_k(a) v_k(c), the moments
        // interpolated like the powers (the twin's contraction of the recovered powers is the
        // same sum: the projection is linear).
        vec4 moments = table_value(r, part, lambda_phi, u, 0);
        if (part == SMOOTH_SURFACE) {
            return dot(surface_basis_weights(a, f0), moments);
        }
        return (1.0 - f0) * (1.0 - f0) * dot(volume_basis_weights(a), moments);
    }
    float na = -a;
    // Powers (-a)^k, k = 1..10.
    float p1 = na, p2 = na * na, p3 = p2 * na, p4 = p2 * p2, p5 = p4 * na;
    vec4 n1 = table_value(r, part, lambda_phi, u, 0);
    vec4 n2 = table_value(r, part, lambda_phi, u, 1);
    if (part == SMOOTH_SURFACE) {
        // F_r c = F0 c + (1 - F0) sum_k C(5,k) (-a)^k c^(k+1): c^1 has coefficient 1.
        float g = 1.0 - f0;
        vec4 c1 = vec4(1.0, g * 5.0 * p1, g * 10.0 * p2, g * 10.0 * p3);
        vec2 c2 = vec2(g * 5.0 * p4, g * p5);
        return dot(c1, n1) + dot(c2, n2.xy);
    }
    // F_t^2 = (1 - F0)^2 (1 - 2 q^5 + q^10), q = 1 - a c: c^0 cancels.
    float g = (1.0 - f0) * (1.0 - f0);
    float p6 = p5 * na, p7 = p6 * na, p8 = p4 * p4, p9 = p8 * na, p10 = p5 * p5;
    vec4 n3 = table_value(r, part, lambda_phi, u, 2);
    vec4 c1 = g * vec4(0.0, 25.0 * p2, 100.0 * p3, 200.0 * p4);
    vec4 c2 = g * vec4(250.0 * p5, 210.0 * p6, 120.0 * p7, 45.0 * p8);
    vec2 c3 = g * vec2(10.0 * p9, p10);
    return dot(c1, n1) + dot(c2, n2) + dot(c3, n3.xy);
}

// Beyond the table (lambda_phi > lambda_max) the von Mises weight of width 1/sqrt(lambda_phi)
// is a normal one to O(1/lambda_phi), and E[P(|cos((u + y) / 2)|)] over y ~ N(0, 1/lambda_phi)
// is taken by 8-point Gauss-Hermite quadrature of the Fresnel factor itself. Clamping to the
// last table column instead overestimates the kink at u = pi by sqrt(lambda_phi/lambda_max).
const float GH_NODES[4] = float[4](0.539079811351375, 1.63651904243511, 2.80248586128754,
                                   4.14454718612589);
const float GH_WEIGHTS[4] = float[4](0.373012257679077, 0.117239907661759,
                                     0.00963522012078826, 0.000112614538375367);

float azimuthal_sharp(int part, float a, float f0, float lambda_phi, float u) {
    float width = inversesqrt(lambda_phi);
    float sum = 0.0;
    for (int k = 0; k < 4; ++k) {
        float y = GH_NODES[k] * width;
        sum += GH_WEIGHTS[k] * (fresnel_factor(part, a, f0, abs(cos(0.5 * (u + y))))
                              + fresnel_factor(part, a, f0, abs(cos(0.5 * (u - y)))));
    }
    return sum;
}

// The smooth part h(theta_i) of one term at one node: everything but the Gaussians that
// are integrated exactly. Includes cos^2(theta_i) (the fibre cosine and the measure),
// 1/cos^2(theta_d), the ratio of the exact circular Gaussian of the lobe to its 1D
// stand-in, and the azimuthal integral Z(lambda_phi) sum_p c_p(cos theta_d) N_p.
float smooth_part(int part, float theta_i, ViewInFrame v, LobeInFrame l, float f0,
                  bool frozen_lambda_phi, TableReads r) {
    float psi_i = max(HALF_PI - abs(theta_i), MIN_POLE_DISTANCE);
    // Everything from the half angles psi_i / 2, psi_o / 2 in [0, pi/4]: cos(theta_i) =
    // sin(psi_i) = 2 sin cos, and cos(theta_d) = cos((theta_i - theta_o) / 2) is
    // cos((psi_o - psi_i) / 2) in the same hemisphere and sin((psi_i + psi_o) / 2) in
    // opposite ones (there |theta_d| nears pi/2): either is a sum of two positive products,
    // without cancellation.
    float sh = sin_quarter(0.5 * psi_i);
    float ch = cos_quarter(0.5 * psi_i);
    float cos_i = 2.0 * sh * ch;
    float cos_theta_o = v.cos_theta;
    float cos_d = theta_i * v.theta < 0.0 ? sh * v.cos_half + ch * v.sin_half
                                          : ch * v.cos_half + sh * v.sin_half;
    cos_d = max(cos_d, 1e-7);
    // lambda (cos d - 1 + d^2/2) >= 0.
    float ratio = exp(l.lambda * cos_excess(theta_i - l.theta_xi));

    float lambda_phi = frozen_lambda_phi ? l.lambda * l.cos_theta_xi * l.cos_theta_xi
                                         : l.lambda * cos_i * l.cos_theta_xi;
    float z = TWO_PI * bessel_i0_scaled(lambda_phi);
    float a = cos_d;
    // cos^2(theta_i) / cos^2(theta_d), over (cos theta_i + cos theta_o) for the volume: one
    // division.
    float denominator = cos_d * cos_d;
    if (part != SMOOTH_SURFACE) {
        denominator *= max(cos_i + cos_theta_o, 1e-7);
    }
    float geometric = cos_i * cos_i / denominator;
    float azimuthal = (SHARP_LOBES && beyond_table(lambda_phi))
        ? azimuthal_sharp(part, a, f0, lambda_phi, l.u)
        : azimuthal_from_table(part, a, f0, lambda_phi, l.u, r);
    return max(geometric * ratio * z * azimuthal, 0.0);
}

// Smallest grading scale of the breakpoints, radians (twin: MIN_GRADE_SCALE).
layout(constant_id = 107) const float MIN_GRADE_SCALE = 1e-3;

// The breakpoints of K pieces on [lo, hi] (twin: reference::sg_closed::partition): equal
// pieces, except where the range reaches the pole opposite the view, where cos^2(theta_i) /
// cos^2(theta_d) rises from 0 to 4 within e = pi/2 - |theta_o| of the pole. There the
// breakpoints are graded geometrically from the pole, at distance d(t) = e (G^t - 1),
// G = 1 + L/e, t = k/K from the graded end. Breakpoints carries G^t from one breakpoint to
// the next as a running product: one exp per part instead of one per breakpoint.
// Branch-free: lavapipe evaluates both sides of every branch.
struct Breakpoints {
    float lo;
    float hi;
    int grade;    // -1: graded from lo, 1: from hi, 0: equal pieces
    float e;
    float power;  // G^t of breakpoint k: t = k/K from lo, 1 - k/K from hi
    float factor; // G^(1/K) from lo, G^(-1/K) from hi
    float step;   // L / K
};

Breakpoints breakpoints_start(float lo, float hi, int grade, float e, int count) {
    Breakpoints b;
    b.lo = lo;
    b.hi = hi;
    b.grade = grade;
    b.e = e;
    float growth = 1.0 + (hi - lo) / e;
    float log_factor = log(growth) / float(count);
    b.power = grade < 0 ? 1.0 : growth;
    b.factor = exp(grade < 0 ? log_factor : -log_factor);
    b.step = (hi - lo) / float(count);
    return b;
}

// Breakpoint k of count (k >= 1), called for k = 1, 2, ... in order.
float breakpoint_next(inout Breakpoints b, int k, int count) {
    b.power *= b.factor;
    float d = b.e * (b.power - 1.0);
    float x = b.grade < 0 ? b.lo + d : (b.grade > 0 ? b.hi - d : b.lo + float(k) * b.step);
    return k == count ? b.hi : x;
}

// The Gaussian in theta_i a term integrates its smooth part against (twin: TermGaussian):
// the product of the lobe's longitudinal Gaussian exp(-lambda (theta_i - theta_xi)^2 / 2)
// with the model's Gaussian in theta_i, centred at -theta_o with standard deviation 2 gamma
// (theta_h = (theta_i + theta_o) / 2), is a Gaussian of precision P = lambda + beta,
// beta = 1 / (4 gamma^2), mean m = (lambda theta_xi - beta theta_o) / P, scaled by
// exp(-kappa (theta_xi + theta_o)^2 / 2), kappa = lambda beta / P (stable as
// lambda -> infinity). The isotropic part has beta = 0. Its range is [m - 4 s, m + 4 s]
// clipped to [-pi/2, pi/2].
struct TermGaussian {
    float m;
    float s;
    float scale;
    float lo;
    float hi;
};

TermGaussian term_gaussian(bool isotropic, float gamma, float theta_o, LobeInFrame l) {
    float beta = isotropic ? 0.0 : 1.0 / (4.0 * gamma * gamma);
    float precision_ = l.lambda + beta;
    TermGaussian g;
    g.s = inversesqrt(precision_);
    float variance = g.s * g.s; // 1 / P without a division
    g.m = (l.lambda * l.theta_xi - beta * theta_o) * variance;
    float kappa = isotropic ? 0.0 : l.lambda * beta * variance;
    float dt = l.theta_xi + theta_o;
    g.scale = exp(-0.5 * kappa * dt * dt) * (isotropic ? 1.0 : INV_SQRT_TWO_PI / gamma);
    g.lo = max(g.m - 4.0 * g.s, -HALF_PI);
    g.hi = min(g.m + 4.0 * g.s, HALF_PI);
    return g;
}

// One Gaussian's running integral over a part's partition (twin: piecewise_linear,
// piecewise_quadratic; docs/method.md §3.5). On [x0, x1] with h linear (Xu et al. 2011),
//   Integral (h0 + k (x - x0)) G = h0 E + k (M - u0 E),
//   E = s sqrt(pi/2) [erf(u1 / (sqrt2 s)) - erf(u0 / (sqrt2 s))],
//   M = s^2 (g0 - g1),  g_k = exp(-u_k^2 / 2s^2),  u_k = x_k - m,  k = (h1 - h0) / (x1 - x0).
struct GaussianSum {
    float inv_s;
    GaussianTail t0;
    float sum;
};

GaussianSum gaussian_sum_start(TermGaussian g, float x0) {
    GaussianSum a;
    a.inv_s = 1.0 / (SQRT2 * g.s);
    a.t0 = gaussian_tail((x0 - g.m) * a.inv_s);
    a.sum = 0.0;
    return a;
}

void gaussian_sum_add(inout GaussianSum a, TermGaussian g, float x0, float x1, float h0,
                      float slope) {
    GaussianTail t1 = gaussian_tail((x1 - g.m) * a.inv_s);
    float e_k = g.s * SQRT_HALF_PI * erf_diff_tails(a.t0, t1);
    // exp(-a0^2) - exp(-a1^2) from the tails' own exponentials: both lie in [0, 1], so an
    // interval far out in this Gaussian's tail gives 0 and never 0 * inf, and the rounding
    // where a0 ~ a1 (~1e-7 of the larger) is that of erf_diff_tails in E.
    float mm = g.s * g.s * (a.t0.gauss - t1.gauss);
    a.sum += h0 * e_k + slope * (mm - (x0 - g.m) * e_k);
    a.t0 = t1;
}

// Where the Gaussian is this many times wider than a quadratic piece's half width, the
// piece's bubble moment is taken by a three-point rule (twin: WIDE_GAUSSIAN): the moment
// formula loses ~1e-7 (s / w)^3 of itself there in fp32.
layout(constant_id = 108) const float WIDE_GAUSSIAN = 8.0;

// One piece of the quadratic rule: the parabola through (x0, h0), (xm, hm), (x2, h2) on
// [x0, x2] (xm inside; the midpoint on equal pieces), the values and geometry shared by the
// Gaussians integrated on it. The parabola is the chord from h0 to h2 plus delta l(x),
//   l = (x - x0)(x2 - x) / ((xm - x0)(x2 - xm)) = w^2 (1 - v^2) / ((xm - x0)(x2 - xm)),
// v = (x - c) / w about the midpoint c, delta = hm minus the chord at xm.
struct QuadraticPiece {
    float x0, x2, c, w;
    float h0;
    float chord;        // (h2 - h0) / (x2 - x0)
    float bubble_scale; // delta w^2 / ((xm - x0)(x2 - xm))
    float inv_w2;       // 1 / w^2
};

QuadraticPiece quadratic_piece(float x0, float xm, float x2, float h0, float hm, float h2) {
    QuadraticPiece q;
    q.x0 = x0;
    q.x2 = x2;
    q.w = 0.5 * (x2 - x0);
    q.c = x0 + q.w;
    float inv_w = 1.0 / max(q.w, 1e-30);
    q.inv_w2 = inv_w * inv_w;
    q.h0 = h0;
    q.chord = 0.5 * (h2 - h0) * inv_w;
    float delta = hm - h0 - q.chord * (xm - x0);
    q.bubble_scale = delta * q.w * q.w / max((xm - x0) * (x2 - xm), 1e-30);
    return q;
}

// Adds Integral q G on the piece: h0 E + chord (M - u0 E) + bubble_scale B, with the bubble
// moment B = Integral (1 - v^2) G from the moments about c,
//   B = E - [(s^2 + uc^2) E + s^2 uc (g2 - g0) - s^2 w (g0 + g2)] / w^2,
// or, for s > WIDE_GAUSSIAN w, 4 E / 5 - 2 w (g0 + g2) / 15: the rule
// w (2 g0 + 16 gc + 2 g2) / 15 with gc from Simpson's E = w (g0 + 4 gc + g2) / 3, both exact
// for G cubic on the piece.
void gaussian_sum_add_quadratic(inout GaussianSum a, TermGaussian g, QuadraticPiece q) {
    GaussianTail t2 = gaussian_tail((q.x2 - g.m) * a.inv_s);
    float e = g.s * SQRT_HALF_PI * erf_diff_tails(a.t0, t2);
    float s2 = g.s * g.s;
    float u0 = q.x0 - g.m;
    float uc = q.c - g.m;
    float g0 = a.t0.gauss;
    float g2 = t2.gauss;
    float bubble_moment = e - q.inv_w2 * ((s2 + uc * uc) * e + s2 * uc * (g2 - g0)
                                          - s2 * q.w * (g0 + g2));
    float bubble_wide = 0.8 * e - (2.0 / 15.0) * q.w * (g0 + g2);
    float bubble = g.s > WIDE_GAUSSIAN * q.w ? bubble_wide : bubble_moment;
    a.sum += q.h0 * e + q.chord * (s2 * (g0 - g2) - u0 * e) + q.bubble_scale * bubble;
    a.t0 = t2;
}

// Integrals over theta_i of the smooth part h of `part` times the Gaussian `ga` and, when
// `pair`, times `gb` too, on one partition of the hull of the ranges (twin: part_intervals
// and piecewise_linear or piecewise_quadratic). The volume and isotropic parts share h exactly,
// so one set of nodes serves both (docs/method.md §3.5). With QUADRATIC_PIECES, h is the
// parabola through each pair of intervals: a partition of equal pieces has `intervals`
// rounded up to even, a graded one `graded_count`. Otherwise h is linear between the
// breakpoints of `intervals` pieces (the paper's rule).
vec2 longitudinal_integrals(int part, TermGaussian ga, TermGaussian gb, bool pair,
                            int intervals, int graded_count, ViewInFrame v,
                            LobeInFrame l, float f0, bool frozen) {
    float lo = pair ? min(ga.lo, gb.lo) : ga.lo;
    float hi = pair ? max(ga.hi, gb.hi) : ga.hi;
    if (!(hi > lo)) {
        return vec2(0.0);
    }
    int grade = (lo <= -HALF_PI + 1e-6 && v.theta > 0.0) ? -1
              : ((hi >= HALF_PI - 1e-6 && v.theta < 0.0) ? 1 : 0);
    int count = !QUADRATIC_PIECES ? intervals
              : (grade == 0 ? 2 * ((intervals + 1) / 2) : graded_count);
    Breakpoints bp = breakpoints_start(lo, hi, grade, max(v.psi, MIN_GRADE_SCALE), count);
    TableReads r;
    if (!TABLE_AT_NODES) {
        r = table_reads(part, lo, hi, l.lambda * l.cos_theta_xi, l.cos_theta_xi, frozen, l.u);
    }
    float x0 = lo;
    float h0 = smooth_part(part, x0, v, l, f0, frozen, r);
    GaussianSum sa = gaussian_sum_start(ga, x0);
    GaussianSum sb = sa;
    if (pair) {
        sb = gaussian_sum_start(gb, x0);
    }
    if (QUADRATIC_PIECES) {
        for (int k = 1; k < count; k += 2) {
            float xm = breakpoint_next(bp, k, count);
            float x2 = breakpoint_next(bp, k + 1, count);
            float hm = smooth_part(part, xm, v, l, f0, frozen, r);
            float h2 = smooth_part(part, x2, v, l, f0, frozen, r);
            QuadraticPiece q = quadratic_piece(x0, xm, x2, h0, hm, h2);
            gaussian_sum_add_quadratic(sa, ga, q);
            if (pair) {
                gaussian_sum_add_quadratic(sb, gb, q);
            }
            x0 = x2;
            h0 = h2;
        }
    } else {
        for (int k = 1; k <= count; ++k) {
            float x1 = breakpoint_next(bp, k, count);
            float h1 = smooth_part(part, x1, v, l, f0, frozen, r);
            float slope = (h1 - h0) / max(x1 - x0, 1e-30);
            gaussian_sum_add(sa, ga, x0, x1, h0, slope);
            if (pair) {
                gaussian_sum_add(sb, gb, x0, x1, h0, slope);
            }
            x0 = x1;
            h0 = h1;
        }
    }
    return vec2(ga.scale * max(sa.sum, 0.0), pair ? gb.scale * max(sb.sum, 0.0) : 0.0);
}

// Views within this angle of the thread axis (radians) take twice the intervals (twin:
// sg_closed::NEAR_AXIS, 30 degrees).
layout(constant_id = 113) const float NEAR_AXIS = 0.52359878;

// Views within 30 degrees of the thread axis get twice the intervals (twin:
// effective_intervals): there the integrand is large and varies fast.
int effective_intervals(int intervals, float theta_o) {
    return abs(theta_o) > HALF_PI - NEAR_AXIS ? 2 * intervals : intervals;
}

// The intervals of a graded partition with quadratic pieces (twin: graded_intervals): twice
// effective_intervals, and twice again within 30 degrees of the axis, where the grading spans
// decades and its widest pair half the range.
int graded_intervals(int intervals, float theta_o) {
    int k = 2 * effective_intervals(intervals, theta_o);
    return abs(theta_o) > HALF_PI - NEAR_AXIS ? 2 * k : k;
}

// The volume and isotropic parts' shared partition spans the hull of two ranges, so it gets
// two intervals more than a part's own (twin: SHARED_EXTRA_INTERVALS).
layout(constant_id = 109) const int SHARED_EXTRA_INTERVALS = 2;
// With quadratic pieces the shared partition gets 4 extra intervals for broad lobes and 2
// for sharp ones (twin: QUADRATIC_EXTRA_INTERVALS): two parabolas miss a broad lobe's volume
// and isotropic parts on silks by 1.5-2.1%, one a sharp lobe's on satins by 1.8-2.0%.
layout(constant_id = 110) const int QUADRATIC_EXTRA_INTERVALS = 4;
layout(constant_id = 111) const int QUADRATIC_SHARP_EXTRA_INTERVALS = 2;
// Lobes at least this many times sharper than beta_v = 1 / (4 gamma_v^2) need no extra
// intervals: their volume Gaussian is nearly their own, the hull barely wider than either
// range (twin: SHARP_VOLUME_RATIO). Every lane reads the same lobe, so all lanes run the
// same number of nodes and the saving is real on lavapipe.
layout(constant_id = 112) const float SHARP_VOLUME_RATIO = 30.0;

// The surface part of one lobe (without the amplitude).
float surface_integral(float gamma_s, ViewInFrame v, LobeInFrame l, float f0, int intervals,
                       bool frozen) {
    TermGaussian g = term_gaussian(false, gamma_s, v.theta, l);
    return longitudinal_integrals(SMOOTH_SURFACE, g, g, false,
                                  effective_intervals(intervals, v.theta),
                                  graded_intervals(intervals, v.theta), v, l, f0, frozen).x;
}

// The volume part (x, Gaussian in theta_h of width gamma_v) and the isotropic part (y) of
// one lobe, without amplitude, k_d and albedo, on their shared partition. Both are always
// formed (a part disabled by the effects is dropped by the caller), so that one part's value
// does not depend on whether the other is shown.
vec2 volume_isotropic_integrals(float gamma_v, ViewInFrame v, LobeInFrame l, float f0,
                                int intervals, bool frozen) {
    TermGaussian gv = term_gaussian(false, gamma_v, v.theta, l);
    TermGaussian gi = term_gaussian(true, 1.0, v.theta, l);
    bool sharp = l.lambda >= SHARP_VOLUME_RATIO / (4.0 * gamma_v * gamma_v);
    int extra = QUADRATIC_PIECES
        ? (sharp ? QUADRATIC_SHARP_EXTRA_INTERVALS : QUADRATIC_EXTRA_INTERVALS)
        : (sharp ? 0 : SHARED_EXTRA_INTERVALS);
    return longitudinal_integrals(SMOOTH_VOLUME, gv, gi, true,
                                  effective_intervals(intervals, v.theta) + extra,
                                  graded_intervals(intervals, v.theta) + extra, v, l, f0,
                                  frozen);
}

#endif
