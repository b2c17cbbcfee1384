// The parts of the model (docs/method.md §2) and the fibre frame they are measured in (§1):
// TERM_* is the index of every per-part value a shader forms. Twin: Term, PerTerm and
// FibreFrame in src/reference/model.rs (a test there checks that the indices agree). No
// bindings here.
#ifndef SGCLOTH_TERMS_GLSL
#define SGCLOTH_TERMS_GLSL

#define TERM_SURFACE 0          // surface reflection f_rs (grey)
#define TERM_VOLUME_GAUSSIAN 1  // volume scattering, (1 - k_d) g(gamma_v, theta_h) part (x A)
#define TERM_VOLUME_ISOTROPIC 2 // volume scattering, isotropic k_d part (x A)
#define TERM_COUNT 3

// The orthonormal fibre frame of one shaded point (docs/method.md §1): unit tangent t, unit
// normal n orthogonal to it (phi = 0), b = t x n (phi = pi / 2).
struct FibreFrame {
    vec3 t;
    vec3 n;
    vec3 b;
};

// The parts (float terms[TERM_COUNT]) summed into f_s (docs/method.md §2): the surface as it
// is, the volume parts times the albedo A (vec3), in this order in every pass. A macro, not a
// function: glslang propagates `precise` (the compensated sums of the reference and Monte
// Carlo passes) only within a function, so inline code keeps these operations uncontracted
// where the caller's result is precise, as they were before this sum had a name.
#define SUM_TERMS(terms, albedo) \
    ((terms)[TERM_SURFACE] \
     + (albedo) * ((terms)[TERM_VOLUME_GAUSSIAN] + (terms)[TERM_VOLUME_ISOTROPIC]))

#endif
