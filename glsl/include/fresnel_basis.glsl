// Schlick's Fresnel factors in four functions of c each (docs/method.md §3.4, "Fresnel
// bases"; src/model/fresnel_basis.rs): the volume's T(a c) ~ sum_k q_k(a) v_k(c) and the
// surface's c (1 - a c)^5 ~ sum_k r_k(a) w_k(c). The table's layers VOLUME_BASIS_LAYER and
// SURFACE_BASIS_LAYER hold the moments E[v_k(c)] and E[w_k(c)], so a part's azimuthal
// integral is the dot product of its weights with its moments. The weights' coefficients
// are specialization constants (host: passes::basis_weights): Q(j, k), the coefficient of
// a^j in q_k, is 32 + 4 (j - 2) + k (j = 2..10); R(j, k), that of a^j in r_k, is
// 68 + 4 j + k (j = 0..5); and rho_k = <c, w_k> (the surface's F0 c) is 92 + k. No bindings
// here.
#ifndef SGCLOTH_FRESNEL_BASIS_GLSL
#define SGCLOTH_FRESNEL_BASIS_GLSL

// The table's layers of the bases' moments (passes::azimuthal_table::VOLUME_BASIS_LAYER,
// SURFACE_BASIS_LAYER).
layout(constant_id = 116) const int VOLUME_BASIS_LAYER = 3;
layout(constant_id = 117) const int SURFACE_BASIS_LAYER = 4;

#define BASIS_CONSTANT(id) layout(constant_id = id) const float BASIS_W##id = 0.0;
BASIS_CONSTANT(32) BASIS_CONSTANT(33) BASIS_CONSTANT(34) BASIS_CONSTANT(35)
BASIS_CONSTANT(36) BASIS_CONSTANT(37) BASIS_CONSTANT(38) BASIS_CONSTANT(39)
BASIS_CONSTANT(40) BASIS_CONSTANT(41) BASIS_CONSTANT(42) BASIS_CONSTANT(43)
BASIS_CONSTANT(44) BASIS_CONSTANT(45) BASIS_CONSTANT(46) BASIS_CONSTANT(47)
BASIS_CONSTANT(48) BASIS_CONSTANT(49) BASIS_CONSTANT(50) BASIS_CONSTANT(51)
BASIS_CONSTANT(52) BASIS_CONSTANT(53) BASIS_CONSTANT(54) BASIS_CONSTANT(55)
BASIS_CONSTANT(56) BASIS_CONSTANT(57) BASIS_CONSTANT(58) BASIS_CONSTANT(59)
BASIS_CONSTANT(60) BASIS_CONSTANT(61) BASIS_CONSTANT(62) BASIS_CONSTANT(63)
BASIS_CONSTANT(64) BASIS_CONSTANT(65) BASIS_CONSTANT(66) BASIS_CONSTANT(67)
BASIS_CONSTANT(68) BASIS_CONSTANT(69) BASIS_CONSTANT(70) BASIS_CONSTANT(71)
BASIS_CONSTANT(72) BASIS_CONSTANT(73) BASIS_CONSTANT(74) BASIS_CONSTANT(75)
BASIS_CONSTANT(76) BASIS_CONSTANT(77) BASIS_CONSTANT(78) BASIS_CONSTANT(79)
BASIS_CONSTANT(80) BASIS_CONSTANT(81) BASIS_CONSTANT(82) BASIS_CONSTANT(83)
BASIS_CONSTANT(84) BASIS_CONSTANT(85) BASIS_CONSTANT(86) BASIS_CONSTANT(87)
BASIS_CONSTANT(88) BASIS_CONSTANT(89) BASIS_CONSTANT(90) BASIS_CONSTANT(91)
BASIS_CONSTANT(92) BASIS_CONSTANT(93) BASIS_CONSTANT(94) BASIS_CONSTANT(95)

// Four constants as a vec4 (a row of Q or R, or rho).
#define BASIS_ROW(a, b, c, d) vec4(BASIS_W##a, BASIS_W##b, BASIS_W##c, BASIS_W##d)

// (q_0(a), .., q_3(a)) by Horner's rule: a^2 times a polynomial of degree 8. Its
// coefficients reach 250 in magnitude with alternating signs, as T's do: the rounding is that
// of contracting the ten powers with T's coefficients.
vec4 volume_basis_weights(float a) {
    vec4 q = BASIS_ROW(64, 65, 66, 67);
    q = q * a + BASIS_ROW(60, 61, 62, 63);
    q = q * a + BASIS_ROW(56, 57, 58, 59);
    q = q * a + BASIS_ROW(52, 53, 54, 55);
    q = q * a + BASIS_ROW(48, 49, 50, 51);
    q = q * a + BASIS_ROW(44, 45, 46, 47);
    q = q * a + BASIS_ROW(40, 41, 42, 43);
    q = q * a + BASIS_ROW(36, 37, 38, 39);
    q = q * a + BASIS_ROW(32, 33, 34, 35);
    return (a * a) * q;
}

// F0 (rho_0, .., rho_3) + (1 - F0) (r_0(a), .., r_3(a)): the weights of the surface's
// moments for F_r c = F0 c + (1 - F0) c (1 - a c)^5 (r_k by Horner's rule, degree 5).
vec4 surface_basis_weights(float a, float f0) {
    vec4 r = BASIS_ROW(88, 89, 90, 91);
    r = r * a + BASIS_ROW(84, 85, 86, 87);
    r = r * a + BASIS_ROW(80, 81, 82, 83);
    r = r * a + BASIS_ROW(76, 77, 78, 79);
    r = r * a + BASIS_ROW(72, 73, 74, 75);
    r = r * a + BASIS_ROW(68, 69, 70, 71);
    return f0 * BASIS_ROW(92, 93, 94, 95) + (1.0 - f0) * r;
}

#endif
