// The volume's Schlick Fresnel factor in four functions of c (docs/method.md §3.4, "Volume
// basis"; src/reference/volume_basis.rs). The table's layer VOLUME_BASIS_LAYER holds the
// moments M_k = E[v_k(c)], and a point's powers are recovered as N_p ~ sum_k P(p, k) M_k,
// P(p, k) the specialization constant 32 + 4 (p - 1) + k (p = 1..10, k = 0..3; host:
// passes::volume_basis_projection). No bindings here.
#ifndef SGCLOTH_VOLUME_BASIS_GLSL
#define SGCLOTH_VOLUME_BASIS_GLSL

const int VOLUME_BASIS_LAYER = 3;

#define VOLUME_BASIS_P(id) layout(constant_id = id) const float VOLUME_BASIS_P##id = 0.0;
VOLUME_BASIS_P(32) VOLUME_BASIS_P(33) VOLUME_BASIS_P(34) VOLUME_BASIS_P(35)
VOLUME_BASIS_P(36) VOLUME_BASIS_P(37) VOLUME_BASIS_P(38) VOLUME_BASIS_P(39)
VOLUME_BASIS_P(40) VOLUME_BASIS_P(41) VOLUME_BASIS_P(42) VOLUME_BASIS_P(43)
VOLUME_BASIS_P(44) VOLUME_BASIS_P(45) VOLUME_BASIS_P(46) VOLUME_BASIS_P(47)
VOLUME_BASIS_P(48) VOLUME_BASIS_P(49) VOLUME_BASIS_P(50) VOLUME_BASIS_P(51)
VOLUME_BASIS_P(52) VOLUME_BASIS_P(53) VOLUME_BASIS_P(54) VOLUME_BASIS_P(55)
VOLUME_BASIS_P(56) VOLUME_BASIS_P(57) VOLUME_BASIS_P(58) VOLUME_BASIS_P(59)
VOLUME_BASIS_P(60) VOLUME_BASIS_P(61) VOLUME_BASIS_P(62) VOLUME_BASIS_P(63)
VOLUME_BASIS_P(64) VOLUME_BASIS_P(65) VOLUME_BASIS_P(66) VOLUME_BASIS_P(67)
VOLUME_BASIS_P(68) VOLUME_BASIS_P(69) VOLUME_BASIS_P(70) VOLUME_BASIS_P(71)

// Row p of P: the constants 32 + 4 (p - 1) .. 35 + 4 (p - 1).
#define VOLUME_BASIS_ROW(a, b, c, d) \
    vec4(VOLUME_BASIS_P##a, VOLUME_BASIS_P##b, VOLUME_BASIS_P##c, VOLUME_BASIS_P##d)

// N_1..N_4 (low), N_5..N_8 (mid) and N_9, N_10, 0, 0 (high) at one point from its moments m,
// laid out as the table's layers 0-2.
void volume_basis_powers(vec4 m, out vec4 low, out vec4 mid, out vec4 high) {
    low = vec4(dot(VOLUME_BASIS_ROW(32, 33, 34, 35), m),
               dot(VOLUME_BASIS_ROW(36, 37, 38, 39), m),
               dot(VOLUME_BASIS_ROW(40, 41, 42, 43), m),
               dot(VOLUME_BASIS_ROW(44, 45, 46, 47), m));
    mid = vec4(dot(VOLUME_BASIS_ROW(48, 49, 50, 51), m),
               dot(VOLUME_BASIS_ROW(52, 53, 54, 55), m),
               dot(VOLUME_BASIS_ROW(56, 57, 58, 59), m),
               dot(VOLUME_BASIS_ROW(60, 61, 62, 63), m));
    high = vec4(dot(VOLUME_BASIS_ROW(64, 65, 66, 67), m),
                dot(VOLUME_BASIS_ROW(68, 69, 70, 71), m), 0.0, 0.0);
}

#endif
