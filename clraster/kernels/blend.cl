/* Transparency (frame/blend.py): a pixel's transparent layers, nearest first in planes
 * of `plane_stride` (layer k's triangle, weights and shaded colour at k * stride + p),
 * laid over its opaque colour from the farthest to the nearest: colour = alpha
 * shaded + (1 - alpha) colour, premultiplied, with alpha the material's opacity times
 * its texture's alpha there (level 0, bilinear, as the cut-outs' alpha test) times
 * the vertex alpha interpolated there (with the weights the shading used).
 * Build options: TEXTURED when some blended material has a texture, VERTEX_ALPHA when
 * some blended mesh has vertex alpha. */
#include "modes.h"
#include "inline_ops.h"
#ifdef TEXTURED
#define LW 1
#include "lane_ops.h"
#include "texture.h"
#undef LW
#endif

__kernel void blend_layers(__global const int *ids, __global const float2 *bary,
                           __global const float4 *colors, const int plane_stride,
                           const int n_pixels, const int layers,
                           __global const int *face_material, __global const float *opacity,
                           /* a texture's alpha (placeholders without TEXTURED) */
                           __global const int *faces, __global const int4 *mat_texture,
                           __global const float2 *uvs, __global const TEXEL *texels,
                           __global const int4 *tex_levels, __global const int4 *textures,
                           /* (N,) each vertex's alpha (a placeholder without VERTEX_ALPHA) */
                           __global const float *vertex_alpha, __global float4 *color)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    float4 c = color[p];
    for (int k = layers - 1; k >= 0; --k) {
        const int at = k * plane_stride + p;
        const int t = ids[at];
        if (t < 0)
            continue;
        const int mat = face_material[t];
        float alpha = opacity[mat];
#ifdef TEXTURED
        const int4 mt = mat_texture[mat];
        if (mt.x >= 0) {
            const float2 b = bary[at];
            const int f0 = faces[3 * t], f1 = faces[3 * t + 1], f2 = faces[3 * t + 2];
            const float2 st = (1.0f - b.x - b.y) * uvs[f0] + b.x * uvs[f1] + b.y * uvs[f2];
            const int4 tex = textures[mt.x];
            alpha *= level_lookup_1(texels, tex_levels, tex.x, tex, reduce_coord_1(st.x, tex.z),
                                    reduce_coord_1(st.y, tex.w), true).w;
        }
#endif
#ifdef VERTEX_ALPHA
        {
            const float2 b = bary[at];
            alpha *= (1.0f - b.x - b.y) * vertex_alpha[faces[3 * t]]
                     + b.x * vertex_alpha[faces[3 * t + 1]] + b.y * vertex_alpha[faces[3 * t + 2]];
        }
#endif
        const float4 shaded = colors[at];
        c = alpha * (float4)(shaded.x, shaded.y, shaded.z, 1.0f) + (1.0f - alpha) * c;
    }
    color[p] = c;
}
