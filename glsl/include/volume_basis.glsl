// The volume's Schlick Fresnel factor in four functions of c (docs/method.md §3.4, "Volume
// basis"; src/reference/volume_basis.rs): T(a c) ~ sum_k q_k(a) v_k(c). The table's layer
// VOLUME_BASIS_LAYER holds the moments M_k = E[v_k(c)], so the volume's azimuthal integral of
// T is sum_k q_k(a) M_k, q_k(a) = sum_p Q(p, k) a^p with Q(p, k) the specialization constant
// 32 + 4 (p - 2) + k (p = 2..10, k = 0..3; host: passes::volume_basis_weights). No bindings
// here.
#ifndef SGCLOTH_VOLUME_BASIS_GLSL
#define SGCLOTH_VOLUME_BASIS_GLSL

const int VOLUME_BASIS_LAYER = 3;

#define VOLUME_BASIS_Q(id) layout(constant_id = id) const float VOLUME_BASIS_Q##id = 0.0;
VOLUME_BASIS_Q(32) VOLUME_BASIS_Q(33) VOLUME_BASIS_Q(34) VOLUME_BASIS_Q(35)
VOLUME_BASIS_Q(36) VOLUME_BASIS_Q(37) VOLUME_BASIS_Q(38) VOLUME_BASIS_Q(39)
VOLUME_BASIS_Q(40) VOLUME_BASIS_Q(41) VOLUME_BASIS_Q(42) VOLUME_BASIS_Q(43)
VOLUME_BASIS_Q(44) VOLUME_BASIS_Q(45) VOLUME_BASIS_Q(46) VOLUME_BASIS_Q(47)
VOLUME_BASIS_Q(48) VOLUME_BASIS_Q(49) VOLUME_BASIS_Q(50) VOLUME_BASIS_Q(51)
VOLUME_BASIS_Q(52) VOLUME_BASIS_Q(53) VOLUME_BASIS_Q(54) VOLUME_BASIS_Q(55)
VOLUME_BASIS_Q(56) VOLUME_BASIS_Q(57) VOLUME_BASIS_Q(58) VOLUME_BASIS_Q(59)
VOLUME_BASIS_Q(60) VOLUME_BASIS_Q(61) VOLUME_BASIS_Q(62) VOLUME_BASIS_Q(63)
VOLUME_BASIS_Q(64) VOLUME_BASIS_Q(65) VOLUME_BASIS_Q(66) VOLUME_BASIS_Q(67)

// Row p of Q, the coefficients of a^p in q_0..q_3: the constants 32 + 4 (p - 2) .. 35 + 4 (p - 2).
#define VOLUME_BASIS_ROW(a, b, c, d) \
    vec4(VOLUME_BASIS_Q##a, VOLUME_BASIS_Q##b, VOLUME_BASIS_Q##c, VOLUME_BASIS_Q##d)

// (q_0(a), .., q_3(a)) by Horner's rule: a^2 times a polynomial of degree 8. Its
// coefficients reach 250 in magnitude with alternating signs, as T's do: the rounding is that
// of contracting the ten powers with T's coefficients.
vec4 volume_basis_weights(float a) {
    vec4 q = VOLUME_BASIS_ROW(64, 65, 66, 67);
    q = q * a + VOLUME_BASIS_ROW(60, 61, 62, 63);
    q = q * a + VOLUME_BASIS_ROW(56, 57, 58, 59);
    q = q * a + VOLUME_BASIS_ROW(52, 53, 54, 55);
    q = q * a + VOLUME_BASIS_ROW(48, 49, 50, 51);
    q = q * a + VOLUME_BASIS_ROW(44, 45, 46, 47);
    q = q * a + VOLUME_BASIS_ROW(40, 41, 42, 43);
    q = q * a + VOLUME_BASIS_ROW(36, 37, 38, 39);
    q = q * a + VOLUME_BASIS_ROW(32, 33, 34, 35);
    return (a * a) * q;
}

#endif
