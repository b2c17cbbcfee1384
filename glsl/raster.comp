// Raster pass: a triangle mesh seen by a perspective camera, into the G-buffer, by ray
// casting in compute (no draw calls: lavapipe's timestamps break after one). The host bins
// the small triangles into the pixels whose centres their projected boxes hold, the others
// into the screen tiles their boxes touch (one tile per workgroup; passes/raster.rs); each
// invocation tests its pixel's ray against its pixel's and its tile's triangles
// (Moller-Trumbore, both faces), keeps the nearest hit and interpolates the vertex normals
// and tangents barycentrically, the tangent made orthogonal to the normal (Gram-Schmidt).
// Same conventions as gbuffer.comp: row 0 at the top, view = unit direction toward the eye,
// the normal faces the viewer, background pixels get coverage 0 and view = -ray, covered
// pixels carry their depth (the distance from the eye) in view.w, background 0.
// The UV (for the object's textures, surface_texture.glsl) is interpolated like the normal;
// its change over a pixel is that between the rays through the pixel's edges (half a pixel
// either side) on the hit triangle's plane.
#version 460
#include "common.glsl"
#include "layouts.glsl"
#include "surface_texture.glsl"
#include "camera_ray.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1) in;
// dims: width, height, triangle count, tiles per row.
layout(push_constant) uniform Push { GBufferParams params; } pc;
layout(set = 0, binding = 0) writeonly buffer GBufferBuf { GpuGBufferTexel gbuffer[]; };
layout(set = 0, binding = 1) readonly buffer TriangleBuf { GpuTriangle triangles[]; };
layout(set = 0, binding = 2) readonly buffer ShadingBuf { GpuTriangleShading shading[]; };
// Tile t's triangles are tile_list[tile_start[t] .. tile_start[t + 1]], pixel p's
// pixel_list[pixel_start[p] .. pixel_start[p + 1]].
layout(set = 0, binding = 3) readonly buffer TileStartBuf { uint tile_start[]; };
layout(set = 0, binding = 4) readonly buffer TileListBuf { uint tile_list[]; };
layout(set = 0, binding = 5) readonly buffer PixelStartBuf { uint pixel_start[]; };
layout(set = 0, binding = 6) readonly buffer PixelListBuf { uint pixel_list[]; };
// The object's albedo and rotation textures (1 x 1 placeholders when pc.params.texture says
// it has none).
layout(set = 0, binding = 7) uniform sampler2D albedo_texture;
layout(set = 0, binding = 8) uniform sampler2D rotation_texture;

// Barycentric slack so that rays through a shared edge never fall between its triangles.
const float EDGE_EPS = 1e-6;

// The UV where the ray (o, d) meets the plane of triangle tri (barycentric, unbounded);
// false when it runs along the plane.
bool plane_uv(GpuTriangle tri, GpuTriangleShading sh, vec3 o, vec3 d, out vec2 uv) {
    vec3 pvec = cross(d, tri.e2.xyz);
    float det = dot(tri.e1.xyz, pvec);
    uv = vec2(0.0);
    if (abs(det) < 1e-30) {
        return false;
    }
    vec3 tvec = o - tri.p0.xyz;
    float u = dot(tvec, pvec) / det;
    float v = dot(d, cross(tvec, tri.e1.xyz)) / det;
    vec3 w = vec3(1.0 - u - v, u, v);
    uv = w.x * vec2(sh.n0.w, sh.t0.w) + w.y * vec2(sh.n1.w, sh.t1.w)
       + w.z * vec2(sh.n2.w, sh.t2.w);
    return all_finite(vec3(uv, 0.0));
}

// The change of the UV between the rays through pixel points a and b on tri's plane.
vec2 uv_change(GpuTriangle tri, GpuTriangleShading sh, vec3 o, vec2 a, vec2 b) {
    vec2 ua;
    vec2 ub;
    if (!plane_uv(tri, sh, o, camera_ray(pc.params, a), ua)
        || !plane_uv(tri, sh, o, camera_ray(pc.params, b), ub)) {
        return UNKNOWN_UV_DERIVATIVE;
    }
    return ub - ua;
}

void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    uint width = pc.params.dims.x;
    uint height = pc.params.dims.y;
    if (px.x >= width || px.y >= height) {
        return;
    }
    vec2 centre = vec2(px) + 0.5;
    vec3 d = camera_ray(pc.params, centre);
    vec3 o = pc.params.eye_tan.xyz;

    uint tile = gl_WorkGroupID.y * pc.params.dims.w + gl_WorkGroupID.x;
    uint pixel = px.y * width + px.x;
    // The pixel's list, then the tile's, as one range: k < split reads the pixel's.
    uint pixel_begin = pixel_start[pixel];
    uint split = pixel_start[pixel + 1] - pixel_begin;
    uint tile_begin = tile_start[tile];
    uint count = split + (tile_start[tile + 1] - tile_begin);
    float best = 1.0 / 0.0;
    uint best_tri = 0xffffffffu;
    vec2 best_uv = vec2(0.0);
    for (uint k = 0u; k < count; ++k) {
        uint i = k < split ? pixel_list[pixel_begin + k] : tile_list[tile_begin + k - split];
        GpuTriangle tri = triangles[i];
        vec3 e1 = tri.e1.xyz;
        vec3 e2 = tri.e2.xyz;
        vec3 pvec = cross(d, e2);
        float det = dot(e1, pvec);
        if (det == 0.0) {
            continue;
        }
        float inv = 1.0 / det;
        vec3 tvec = o - tri.p0.xyz;
        float u = dot(tvec, pvec) * inv;
        if (u < -EDGE_EPS || u > 1.0 + EDGE_EPS) {
            continue;
        }
        vec3 qvec = cross(tvec, e1);
        float v = dot(d, qvec) * inv;
        if (v < -EDGE_EPS || u + v > 1.0 + EDGE_EPS) {
            continue;
        }
        float s = dot(e2, qvec) * inv;
        if (s > 0.0 && s < best) {
            best = s;
            best_tri = i;
            best_uv = vec2(u, v);
        }
    }

    GpuGBufferTexel g;
    g.view = vec4(-d, best_tri != 0xffffffffu ? best : 0.0);
    g.albedo = vec4(0.0);
    if (best_tri != 0xffffffffu) {
        GpuTriangle tri = triangles[best_tri];
        GpuTriangleShading sh = shading[best_tri];
        vec3 w = vec3(1.0 - best_uv.x - best_uv.y, best_uv.x, best_uv.y);
        vec3 ng = cross(tri.e1.xyz, tri.e2.xyz);
        vec3 n = scaled_direction(w.x * sh.n0.xyz + w.y * sh.n1.xyz + w.z * sh.n2.xyz);
        if (n == vec3(0.0)) {
            n = scaled_direction(ng);
        }
        n = faceforward(n, d, ng);
        vec3 t = w.x * sh.t0.xyz + w.y * sh.t1.xyz + w.z * sh.t2.xyz;
        t = scaled_direction(t - dot(t, n) * n);
        g.normal_coverage = vec4(n, 1.0);
        g.tangent = vec4(t, 0.0);
        vec4 textures = pc.params.texture;
        if ((textures.z > 0.5 || textures.w > 0.5) && t != vec3(0.0)) {
            vec2 uv = w.x * vec2(sh.n0.w, sh.t0.w) + w.y * vec2(sh.n1.w, sh.t1.w)
                    + w.z * vec2(sh.n2.w, sh.t2.w);
            vec2 dx = uv_change(tri, sh, o, centre - vec2(0.5, 0.0), centre + vec2(0.5, 0.0));
            vec2 dy = uv_change(tri, sh, o, centre - vec2(0.0, 0.5), centre + vec2(0.0, 0.5));
            apply_surface_textures(g, uv, dx, dy, textures, albedo_texture, rotation_texture);
        }
    } else {
        g.normal_coverage = vec4(0.0);
        g.tangent = vec4(0.0);
    }
    gbuffer[px.y * width + px.x] = g;
}
