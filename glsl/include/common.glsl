// Shared math for every sgcloth shader. No bindings here.
#ifndef SGCLOTH_COMMON_GLSL
#define SGCLOTH_COMMON_GLSL

const float PI = 3.14159265358979;
const float TWO_PI = 6.28318530717959;
const float HALF_PI = 1.57079632679490;
const float SQRT_HALF_PI = 1.25331413731550;   // sqrt(pi / 2)
const float INV_SQRT_TWO_PI = 0.398942280401433;
const float SQRT2 = 1.41421356237310;

// exp(x) - 1 without cancellation for small |x|.
float expm1_safe(float x) {
    if (abs(x) < 1e-2) {
        return x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x * (1.0 / 24.0))));
    }
    return exp(x) - 1.0;
}

// One breakpoint a of a Gaussian integral: a, exp(-a^2) and erfc(|a|) (Abramowitz & Stegun
// 7.1.26, absolute error < 1.5e-7), formed once and shared by the two intervals that meet
// at it.
struct GaussianTail {
    float a;
    float gauss;
    float erfc_abs;
};

GaussianTail gaussian_tail(float a) {
    float x = abs(a);
    float t = 1.0 / (1.0 + 0.3275911 * x);
    float poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741
               + t * (-1.453152027 + t * 1.061405429))));
    GaussianTail g;
    g.a = a;
    g.gauss = exp(-x * x);
    g.erfc_abs = poly * g.gauss;
    return g;
}

// erf(b) - erf(a) for a <= b from the tails when both lie on one side (no cancellation).
// Branch-free: lavapipe evaluates both sides of every branch.
float erf_diff_tails(GaussianTail a, GaussianTail b) {
    float both_positive = a.erfc_abs - b.erfc_abs;
    float both_negative = b.erfc_abs - a.erfc_abs;
    float straddle = (1.0 - a.erfc_abs) + (1.0 - b.erfc_abs);
    return a.a >= 0.0 ? both_positive : (b.a <= 0.0 ? both_negative : straddle);
}

// Wraps an angle into [-pi, pi].
float wrap_angle(float x) {
    return x - TWO_PI * floor((x + PI) / TWO_PI);
}

// True when every component is finite.
bool all_finite(vec3 v) {
    return !any(isnan(v)) && !any(isinf(v));
}

// Unit vector along v, or 0 when v is zero or not finite. Scales by the largest component
// before normalising, so that any finite fp32 vector works.
vec3 scaled_direction(vec3 v) {
    if (!all_finite(v)) {
        return vec3(0.0);
    }
    float m = max(abs(v.x), max(abs(v.y), abs(v.z)));
    if (m == 0.0) {
        return vec3(0.0);
    }
    return normalize(v / m);
}

// A unit vector perpendicular to the unit vector a: the part of x (of y, near the x axis)
// perpendicular to it (twin: reference::model::perpendicular_frame).
vec3 any_perpendicular(vec3 a) {
    vec3 helper = abs(a.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
    return normalize(helper - dot(helper, a) * a);
}

#endif
