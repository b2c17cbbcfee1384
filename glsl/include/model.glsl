// The microcylinder scattering function itself (docs/method.md §2; Sadeghi et al. 2013), fp32,
// for the brute-force reference pass. Twin: src/reference/model.rs and the brute force of
// src/reference/integrate.rs.
#ifndef SGCLOTH_MODEL_GLSL
#define SGCLOTH_MODEL_GLSL

#include "common.glsl"
#include "layouts.glsl"

// A direction in the fibre frame: theta, its cosine (the length of the projection on the
// normal plane, exact for unit w), the pole distance psi, and the unit projection.
struct FibreDir {
    float theta;
    float cos_theta;
    float psi;
    vec2 perp;
};

FibreDir fibre_dir(vec3 t, vec3 n, vec3 b, vec3 w) {
    float wt = dot(w, t);
    vec2 p = vec2(dot(w, n), dot(w, b));
    float r = length(p);
    FibreDir d;
    d.theta = atan(wt, r);
    d.cos_theta = r;
    d.psi = atan(r, abs(wt));
    d.perp = r > 0.0 ? p / r : vec2(1.0, 0.0); // phi = atan2(0, 0) = 0 on the axis
    return d;
}

// Unit-area Gaussian g(gamma, a).
float unit_gaussian(float gamma, float a) {
    return INV_SQRT_TWO_PI / gamma * exp(-0.5 * a * a / (gamma * gamma));
}

// f_s cos(theta_i) split into (surface, volume Gaussian part, isotropic part), the volume
// parts without the albedo. cos(phi_d / 2) = |p_i + p_o| / 2 (no azimuth formed).
vec3 scattering_terms(FibreDir i, FibreDir o, float f0, float gamma_s, float gamma_v,
                      float kd) {
    float c = 0.5 * length(i.perp + o.perp);
    float theta_h = 0.5 * (i.theta + o.theta);
    float cos_d = i.theta * o.theta < 0.0 ? sin(0.5 * (i.psi + o.psi))
                                          : cos(0.5 * (i.theta - o.theta));
    float x = cos_d * c;
    float q = 1.0 - x;
    float q2 = q * q;
    float q5 = q2 * q2 * q;
    float fr = f0 + (1.0 - f0) * q5;
    float ft = (1.0 - f0) * (1.0 - q5);
    float inv_cos2_d = 1.0 / max(cos_d * cos_d, 1e-30);
    float inv_sum = 1.0 / max(i.cos_theta + o.cos_theta, 1e-30);
    float w = i.cos_theta * inv_cos2_d;
    return w * vec3(fr * c * unit_gaussian(gamma_s, theta_h),
                    ft * ft * (1.0 - kd) * unit_gaussian(gamma_v, theta_h) * inv_sum,
                    ft * ft * kd * inv_sum);
}

// The orthonormal fibre frame (t, n, b) and view of a G-buffer texel; false for background
// and degenerate texels (zero, NaN or Inf tangent or view). When the normal is parallel to
// the tangent, missing or not finite, any perpendicular serves: f_s depends on phi only
// through phi_d.
bool texel_frame(GpuGBufferTexel g, out vec3 t, out vec3 n, out vec3 b, out vec3 view) {
    t = scaled_direction(g.tangent.xyz);
    view = scaled_direction(g.view.xyz);
    n = vec3(0.0);
    b = vec3(0.0);
    if (!(clamp(g.normal_coverage.w, 0.0, 1.0) > 0.0) || t == vec3(0.0) || view == vec3(0.0)) {
        return false;
    }
    n = scaled_direction(g.normal_coverage.xyz);
    n = n - dot(n, t) * t;
    if (length(n) < 1e-6) {
        vec3 helper = abs(t.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
        n = helper - dot(helper, t) * t;
    }
    n = normalize(n);
    b = cross(t, n);
    return true;
}

#endif
