// G-buffer pass for built-in shapes seen by a perspective camera: world-space normal,
// thread tangent, and the unit direction toward the viewer per pixel.
//   sphere: unit sphere at the origin, tangent along the meridians (d p / d theta).
//   drape:  a hanging cloth z = h(x, y) on [-1.2, 1.2] x [-1, 1] with vertical folds, the
//           warp (tangent) across the folds, along d p / d x. (Threads along the fold axis
//           would not show the folds: the model depends on the tangent, not the normal.)
// Background pixels get coverage 0 and view = -ray, so the shade pass can show the map;
// covered pixels carry their depth (the distance from the eye) in view.w, background 0.
// UVs (for the object's textures, surface_texture.glsl): sphere u = phi / 2 pi (phi =
// atan2(z, x)), v = 1 - theta / pi (theta from +Y); drape u = (x + 1.2) / 2.4, v = (y + 1) / 2.
// Their change over a pixel: the UVs where the rays through the pixel's edges (half a pixel
// either side) meet the surface's tangent plane at the hit.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "surface_texture.glsl"
#include "camera_ray.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(push_constant) uniform Push { GBufferParams params; } pc;
layout(set = 0, binding = 0) writeonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
// The object's albedo and rotation textures (1 x 1 placeholders when pc.params.texture says
// it has none).
layout(set = 0, binding = 1) uniform sampler2D albedo_texture;
layout(set = 0, binding = 2) uniform sampler2D rotation_texture;

const float DRAPE_X = 1.2;
const float DRAPE_Y = 1.0;

// Height of the drape and its gradient (dh/dx, dh/dy).
vec3 drape_height(vec2 p) {
    float fold = 0.5 + 0.5 * (1.0 - p.y);          // folds deepen toward the hem
    float phase = 5.0 * p.x + 0.6 * sin(2.0 * p.y);
    float h = 0.15 * fold * sin(phase) - 0.1 * p.y * p.y;
    float dh_dx = 0.15 * fold * 5.0 * cos(phase);
    float dh_dy = -0.075 * sin(phase) + 0.15 * fold * cos(phase) * 1.2 * cos(2.0 * p.y)
                - 0.2 * p.y;
    return vec3(h, dh_dx, dh_dy);
}

bool hit_sphere(vec3 o, vec3 d, out vec3 n, out vec3 t, out float dist) {
    float b = dot(o, d);
    float c = dot(o, o) - 1.0;
    float disc = b * b - c;
    if (disc < 0.0) {
        return false;
    }
    float s = -b - sqrt(disc);
    if (s < 0.0) {
        return false;
    }
    dist = s;
    vec3 p = o + s * d;
    n = normalize(p);
    float theta = acos(clamp(n.y, -1.0, 1.0));
    float phi = atan(n.z, n.x);
    t = vec3(cos(theta) * cos(phi), -sin(theta), cos(theta) * sin(phi));
    return true;
}

float drape_gap(vec3 p) {
    return p.z - drape_height(p.xy).x;
}

bool inside_drape(vec3 p) {
    return abs(p.x) <= DRAPE_X && abs(p.y) <= DRAPE_Y;
}

bool hit_drape(vec3 o, vec3 d, out vec3 n, out vec3 t, out float dist) {
    // The surface lies in the slab z in [-0.4, 0.3]; march through it, then bisect.
    const float z_hi = 0.3;
    const float z_lo = -0.4;
    if (abs(d.z) < 1e-6) {
        return false;
    }
    float s0 = (z_hi - o.z) / d.z;
    float s1 = (z_lo - o.z) / d.z;
    if (s0 > s1) {
        float tmp = s0;
        s0 = s1;
        s1 = tmp;
    }
    s0 = max(s0, 0.0);
    // The segment's footprint in x, y lies between its end points: skip rays that miss the
    // cloth's rectangle entirely.
    vec2 p0 = (o + s0 * d).xy;
    vec2 p1 = (o + s1 * d).xy;
    if (max(p0.x, p1.x) < -DRAPE_X || min(p0.x, p1.x) > DRAPE_X
        || max(p0.y, p1.y) < -DRAPE_Y || min(p0.y, p1.y) > DRAPE_Y) {
        return false;
    }
    // The slab is crossed in under 1 unit; 24 steps resolve the folds (wavelength 1.26).
    const int STEPS = 24;
    float ds = (s1 - s0) / float(STEPS);
    float prev_s = s0;
    float prev_g = drape_gap(o + s0 * d);
    for (int k = 1; k <= STEPS; ++k) {
        float s = s0 + float(k) * ds;
        float g = drape_gap(o + s * d);
        if (sign(g) != sign(prev_g)) {
            float a = prev_s;
            float b = s;
            float ga = prev_g;
            for (int it = 0; it < 16; ++it) {
                float m = 0.5 * (a + b);
                float gm = drape_gap(o + m * d);
                if (sign(gm) == sign(ga)) {
                    a = m;
                    ga = gm;
                } else {
                    b = m;
                }
            }
            dist = 0.5 * (a + b);
            vec3 p = o + dist * d;
            if (inside_drape(p)) {
                vec3 hg = drape_height(p.xy);
                n = normalize(vec3(-hg.y, -hg.z, 1.0));
                t = normalize(vec3(1.0, 0.0, hg.y));
                return true;
            }
        }
        prev_s = s;
        prev_g = g;
    }
    return false;
}

// The UV of a point p of the shape (the sphere's: p's direction from the centre).
vec2 shape_uv(vec3 p) {
    if (pc.params.dims.z == GBUFFER_SHAPE_SPHERE) {
        vec3 n = normalize(p);
        float phi = atan(n.z, n.x);
        return vec2(fract(phi / (2.0 * PI)), 1.0 - acos(clamp(n.y, -1.0, 1.0)) / PI);
    }
    return vec2((p.x + DRAPE_X) / (2.0 * DRAPE_X), (p.y + DRAPE_Y) / (2.0 * DRAPE_Y));
}

// The change of the UV between the rays through pixel points a and b, both met on the
// plane through p of normal n; u's wrap on the sphere taken the short way.
vec2 uv_change(vec3 o, vec3 p, vec3 n, vec2 a, vec2 b) {
    vec3 da = camera_ray(pc.params, a);
    vec3 db = camera_ray(pc.params, b);
    float ca = dot(da, n);
    float cb = dot(db, n);
    if (abs(ca) < 1e-6 || abs(cb) < 1e-6) {
        return UNKNOWN_UV_DERIVATIVE;
    }
    float h = dot(p - o, n);
    vec2 d = shape_uv(o + db * (h / cb)) - shape_uv(o + da * (h / ca));
    d.x -= round(d.x);
    return d;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    uint height = pc.params.dims.y;
    if (px.x >= width || px.y >= height) {
        return;
    }
    // Pixel centre, +y down (row 0 is the top row).
    vec2 centre = vec2(px) + 0.5;
    vec3 d = camera_ray(pc.params, centre);
    vec3 o = pc.params.eye_tan.xyz;
    vec3 n = vec3(0.0);
    vec3 t = vec3(0.0);
    float dist = 0.0;
    bool hit = pc.params.dims.z == GBUFFER_SHAPE_SPHERE ? hit_sphere(o, d, n, t, dist)
                                                         : hit_drape(o, d, n, t, dist);
    GpuGBufferTexel g;
    g.view = vec4(-d, hit ? dist : 0.0);
    g.albedo = vec4(0.0);
    if (hit) {
        n = faceforward(n, d, n);
        g.normal_coverage = vec4(n, 1.0);
        g.tangent = vec4(t, 0.0);
        vec4 textures = pc.params.texture;
        if (textures.z > 0.5 || textures.w > 0.5) {
            vec3 p = o + dist * d;
            vec2 dx = uv_change(o, p, n, centre - vec2(0.5, 0.0), centre + vec2(0.5, 0.0));
            vec2 dy = uv_change(o, p, n, centre - vec2(0.0, 0.5), centre + vec2(0.0, 0.5));
            apply_surface_textures(g, shape_uv(p), dx, dy, textures, albedo_texture,
                                   rotation_texture);
        }
    } else {
        g.normal_coverage = vec4(0.0);
        g.tangent = vec4(0.0);
    }
    gbuffer[px.y * width + px.x] = g;
}
