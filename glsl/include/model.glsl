// The microcylinder scattering function itself (docs/method.md §2; Sadeghi et al. 2013), fp32,
// for the brute-force reference pass. Twin: src/reference/model.rs and the brute force of
// src/reference/integrate.rs.
#ifndef SGCLOTH_MODEL_GLSL
#define SGCLOTH_MODEL_GLSL

#include "common.glsl"
#include "layouts.glsl"
#include "terms.glsl"

// A direction in the fibre frame: theta, its cosine (the length of the projection on the
// normal plane, exact for unit w), the pole distance psi, and the unit projection.
struct FibreDir {
    float theta;
    float cos_theta;
    float psi;
    vec2 perp;
};

FibreDir fibre_dir(FibreFrame f, vec3 w) {
    float wt = dot(w, f.t);
    vec2 p = vec2(dot(w, f.n), dot(w, f.b));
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

// (F_r, F_t) at incidence cosine x: (1, 1) when eta_exact < 0 (no Fresnel: the shade pass's
// spot lights with the fresnel effect off), Schlick's with normal-incidence reflectance f0
// when eta_exact is 0, else the exact unpolarised dielectric Fresnel from air into eta_exact
// (twin: fresnel_r_exact and fresnel_t_exact of src/reference/model.rs, whose forms keep
// F_r's relative precision as eta -> 1 and F_t's as x -> 0).
vec2 fresnel_terms(float x, float f0, float eta_exact) {
    if (eta_exact < 0.0) {
        return vec2(1.0);
    }
    if (eta_exact > 0.0) {
        x = clamp(x, 0.0, 1.0);
        float e2m1 = (eta_exact - 1.0) * (eta_exact + 1.0);
        float e2 = eta_exact * eta_exact;
        float s = sqrt(e2m1 + x * x); // eta cos(theta_t), Snell's law
        float ds = x + s;
        float dp = e2 * x + s;
        float rs = e2m1 / (ds * ds);
        float rp = e2m1 * ((e2 + 1.0) * x * x - 1.0) / (dp * dp);
        return vec2(0.5 * (rs * rs + rp * rp), 2.0 * x * s * (1.0 / (ds * ds) + e2 / (dp * dp)));
    }
    float q = 1.0 - x;
    float q2 = q * q;
    float q5 = q2 * q2 * q;
    return vec2(f0 + (1.0 - f0) * q5, (1.0 - f0) * (1.0 - q5));
}

// f_s cos(theta_i) split into its parts (docs/method.md §2, indexed by TERM_*), the volume
// parts without the albedo (SUM_TERMS applies it). cos(phi_d / 2) = |p_i + p_o| / 2 (no
// azimuth formed). eta_exact: as in fresnel_terms.
float[TERM_COUNT] scattering_terms(FibreDir i, FibreDir o, float f0, float eta_exact,
                                   float gamma_s, float gamma_v, float kd) {
    float c = 0.5 * length(i.perp + o.perp);
    float theta_h = 0.5 * (i.theta + o.theta);
    float cos_d = i.theta * o.theta < 0.0 ? sin(0.5 * (i.psi + o.psi))
                                          : cos(0.5 * (i.theta - o.theta));
    vec2 fresnel = fresnel_terms(cos_d * c, f0, eta_exact);
    float fr = fresnel.x;
    float ft = fresnel.y;
    float inv_cos2_d = 1.0 / max(cos_d * cos_d, 1e-30);
    float inv_sum = 1.0 / max(i.cos_theta + o.cos_theta, 1e-30);
    float w = i.cos_theta * inv_cos2_d;
    float terms[TERM_COUNT];
    terms[TERM_SURFACE] = w * (fr * c * unit_gaussian(gamma_s, theta_h));
    terms[TERM_VOLUME_GAUSSIAN] =
        w * (ft * ft * (1.0 - kd) * unit_gaussian(gamma_v, theta_h) * inv_sum);
    terms[TERM_VOLUME_ISOTROPIC] = w * (ft * ft * kd * inv_sum);
    return terms;
}

#endif
