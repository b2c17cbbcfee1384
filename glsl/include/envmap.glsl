// Lat-long convention of docs/method.md §7: phi = 2 pi u, theta = pi v (polar angle from +Y),
// d = (sin theta cos phi, cos theta, sin theta sin phi).
#ifndef SGCLOTH_ENVMAP_GLSL
#define SGCLOTH_ENVMAP_GLSL

#include "common.glsl"

vec2 latlong_uv(vec3 d) {
    float theta = acos(clamp(d.y, -1.0, 1.0));
    float phi = atan(d.z, d.x);
    if (phi < 0.0) {
        phi += TWO_PI;
    }
    return vec2(phi / TWO_PI, theta / PI);
}

vec3 latlong_direction(vec2 uv) {
    float phi = TWO_PI * uv.x;
    float theta = PI * uv.y;
    return vec3(sin(theta) * cos(phi), cos(theta), sin(theta) * sin(phi));
}

#endif
