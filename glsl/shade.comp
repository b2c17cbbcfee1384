// Shade pass: SG-integrated cloth radiance for every G-buffer texel with the paper's
// one-thread model (docs/method.md §3), the fabric in the push constants.
// L_o = sum_j mu_j (S_j + A (V_j + I_j)), each term integrated in closed form in phi (the
// azimuthal table) and by piecewise Gaussian quadrature in theta_i (a parabola through each
// pair of intervals by default, QUADRATIC_PIECES; linear pieces otherwise). The full model
// (two threads, tangent curves, masking) is shade_full.comp.
#version 460
#include "shade_lobe.glsl"

void main() {
    uint index;
    GpuGBufferTexel g;
    FibreFrame f;
    vec3 wo;
    if (!shade_texel(index, g, f, wo)) {
        return;
    }
    vec3 ang_o = fibre_angles(f, wo);
    ThreadParams p;
    p.f0 = pc.params.fabric.x;
    p.gamma_s = pc.params.fabric.y;
    p.gamma_v = pc.params.fabric.z;
    p.albedo = pc.params.albedo_kd.rgb * texel_albedo(g);
    p.kd = pc.params.albedo_kd.w;
    vec3 sum = vec3(0.0);
    uint count = shade_lobe_count();
    uint spots = min(shade_first_spot(), count);
    for (uint j = 0u; j < spots; ++j) {
        GpuLobe lobe = lobes[j];
        // Unused lobes come last (the fit's pursuit, sg::gpu_lobes): every lane reads the
        // same lobe, so all leave the loop together and the rest cost nothing.
        if (lobe.amplitude.w == 0.0) {
            break;
        }
        sum += lobe_radiance(f, ang_o, lobe, p);
    }
    // The map's sources as spot lights (docs/method.md §5.1).
    for (uint j = spots; j < count; ++j) {
        GpuLobe lobe = lobes[j];
        if (lobe.amplitude.w == 0.0) {
            break;
        }
        sum += spot_radiance(f, wo, lobe, p, pc.params.fabric.w);
    }
    shade_store(index, g, sum);
}
