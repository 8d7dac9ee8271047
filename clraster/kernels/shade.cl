/* Shading of the visibility buffer, per-point lighting, and the supersampling resolve.
 *
 * Build options: SHADING_FLAT, SHADING_GOURAUD or SHADING_PHONG; LIT_SIDES (1: only
 * front faces are visible, 2: only back faces, 3: both, the facing tested per
 * pixel); and the lighting options of lighting.h. */
#include "lighting.h"

inline float3 load3(__global const float *a, const int i) { return vload3(i, a); }

/* Lights K points: (positions, unit normals, material index) -> rgb. Gouraud uses it
 * per vertex, flat shading per face (at the centroid, with the face normal). */
__kernel void light_points(__global const float *positions, __global const float *normals,
                           __global const int *material_index,
                           __global const float8 *materials, __global const float4 *lights,
                           const float4 eye, const int count, __global float *out)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const float3 c = light_point(load3(positions, i), load3(normals, i), eye.xyz,
                                 materials[material_index[i]], lights);
    vstore3(c, i, out);
}

#if LIT_SIDES == 3
/* Whether the triangle faces away from the eye (as seen through point p on it). */
inline bool back_facing(const float3 p0, const float3 p1, const float3 p2, const float3 p,
                        const float3 eye)
{
    return dot(cross(p1 - p0, p2 - p0), eye - p) < 0.0f;
}
#endif

__kernel void shade_pixels(__global const int *tri_id, __global const float2 *bary,
                           __global const int *faces,
                           __global const float *positions,
                           __global const float *normals,
                           __global const float *colors,
                           __global const int *face_material,
                           __global const float8 *materials, __global const float4 *lights,
                           const float4 eye, const float4 background, const int n_pixels,
                           __global float4 *out)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    const int t = tri_id[p];
    if (t < 0) {
        out[p] = background;
        return;
    }
#if defined(SHADING_FLAT)
    out[p] = (float4)(load3(colors, t), 1.0f);
#else
    const int3 f = vload3(t, faces);
    const float2 b = bary[p];
    const float b0 = 1.0f - b.x - b.y;
#if defined(SHADING_PHONG) || LIT_SIDES == 3
    const float3 p0 = load3(positions, f.x), p1 = load3(positions, f.y),
                 p2 = load3(positions, f.z);
    const float3 pos = b0 * p0 + b.x * p1 + b.y * p2;
#endif
#if defined(SHADING_GOURAUD)
#if LIT_SIDES == 3
    /* colors holds front rgb then back rgb per vertex */
    const int side = back_facing(p0, p1, p2, pos, eye.xyz) ? 1 : 0;
    const float3 c = b0 * load3(colors, 2 * f.x + side) + b.x * load3(colors, 2 * f.y + side)
                   + b.y * load3(colors, 2 * f.z + side);
#else
    const float3 c = b0 * load3(colors, f.x) + b.x * load3(colors, f.y)
                   + b.y * load3(colors, f.z);
#endif
    out[p] = (float4)(c, 1.0f);
#else  /* Phong: interpolate the normal, light the pixel */
    float3 n = b0 * load3(normals, f.x) + b.x * load3(normals, f.y) + b.y * load3(normals, f.z);
    const float len = length(n);
    /* Opposite vertex normals can cancel; the face normal is the defined fallback. */
    n = len > 1e-12f ? n / len : normalize(cross(p1 - p0, p2 - p0));
#if LIT_SIDES == 3
    if (back_facing(p0, p1, p2, pos, eye.xyz))
        n = -n;
#elif LIT_SIDES == 2
    n = -n;
#endif
    out[p] = (float4)(light_point(pos, n, eye.xyz, materials[face_material[t]], lights), 1.0f);
#endif
#endif
}

/* Box filter of FACTOR x FACTOR samples per output pixel (colour, premultiplied alpha);
 * id and depth are taken from the sample nearest the pixel centre. */
__kernel void resolve(__global const float4 *color_in, __global const int *id_in,
                      __global const float *depth_in, const int factor, const int width,
                      const int height, __global float4 *color_out, __global int *id_out,
                      __global float *depth_out)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    const int wide = width * factor;
    float4 sum = (float4)(0.0f);
    for (int j = 0; j < factor; ++j)
        for (int i = 0; i < factor; ++i)
            sum += color_in[(y * factor + j) * wide + x * factor + i];
    const int centre = (y * factor + factor / 2) * wide + x * factor + factor / 2;
    const int p = y * width + x;
    color_out[p] = sum / (float)(factor * factor);
    id_out[p] = id_in[centre];
    depth_out[p] = depth_in[centre];
}
