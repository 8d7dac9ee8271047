/* Shading of the visibility buffer and per-point lighting (the resolve is in outputs.cl).
 *
 * One shading body (shade_lanes.h) written over a lane type and compiled at two widths:
 * shade_pixels, a pixel per work-item (GPUs), and shade_pixels_vec, VW pixels per
 * work-item in vectors (CPUs: VW the device's preferred float width). The lighting
 * (lighting.h) and the texture filters (texture.h) are lane templates too, so the two
 * kernels run the same arithmetic and cannot drift apart.
 *
 * Build options: those of features.h (shading, lit sides, specular, lights, or
 * UBERSHADER); TEXTURED (with TEX_FILTER as in texture.h, VERTEX_UV when some
 * material interpolates per-vertex coordinates, PIXEL_MAPPING when some material
 * maps per pixel); VERTEX_COLORS when some mesh has vertex colours (they scale the
 * base colour: per lit point in flat and Gouraud shading, per pixel in Phong);
 * NORMAL_MAP (with TEXTURED, Phong only) when some material bends its normals by a
 * tangent-space normal map; EMISSION when some material gives off light, EMISSIVE_MAP
 * (with TEXTURED) when an emitting material has an emissive texture;
 * POLYGON_WEIGHTS (POLY_SCANLINE or POLY_MEAN_VALUE) to interpolate over the whole
 * polygon a triangle came from (polygon.h; the one-pixel kernel only); VW for the
 * vector kernel; SHADED_ONLY to write the covered samples alone (transparency's
 * layers) and PIXEL_LIST to shade only the listed pixels, LW a work-item whichever
 * they are (multisampling's later planes); CENTROID_OF (the sample count) to shade a
 * multisampled plane at the centroid of the samples its triangle covers, weighted by
 * their share of the pixel's samples (the raster's flags of mixed pixels saying where
 * plane 0 reads the later planes, and its lists which pixels those shade). */
#include "features.h"  /* first: an UBERSHADER build defines TEXTURED and the rest */
#include "lanes.h"
#include "interpolate.h"
#ifdef POLYGON_WEIGHTS
#include "polygon.h"
#endif
#ifdef TEXTURED
#include "mapping.h"
#endif

/* Per-point lighting results: with a texture the two terms stay apart, so the
 * texture can scale the diffuse one (colour = albedo * diffuse + specular). */
#ifdef TEXTURED
#define LIT_FLOATS LIT_FLOATS_TEXTURED
#else
#define LIT_FLOATS LIT_FLOATS_PLAIN
#endif
#define SIDES_STORED (LIT_SIDES_NOW == 3 ? 2 : 1)

/* The shading kernels' parameters (both forms take the same). */
#define SHADE_PARAMS \
    __global const int *tri_id, __global const float2 *bary, __global const int *faces, \
    __global const float4 *positions, __global const float4 *normals, \
    __global const float *lit, __global const int *face_material, \
    __global const float *colors, __global const float8 *materials, \
    __global const float4 *lights, const float4 eye, const float4 background, \
    const int width, const int n_pixels, const int first_pixel, \
    /* texturing; 1-element placeholders when unused */ \
    __global const TEXEL *texels, __global const int4 *tex_levels, \
    __global const int4 *textures, __global const int4 *mat_texture, \
    __global const float4 *mat_sampling, __global const float2 *uvs, \
    __global const float *obj_positions, __global const float *obj_normals, \
    __global const float4 *clip, __global const float4 *mappings, \
    __global const int4 *mapping_kinds, const float2 ndc_per_pixel, const int8 features, \
    /* normal maps and emission; placeholders when unused */ \
    __global const float4 *tangents, __global const int4 *mat_maps, \
    __global const float4 *mat_emission, \
    /* polygon interpolation; placeholders when unused */ \
    __global const int *face_polygon, __global const int *polygon_offsets, \
    __global const int *polygon_corners, \
    /* PIXEL_LIST: the pixels to shade, and how many */ \
    __global const int *pixel_list, const int n_listed, \
    /* CENTROID_OF: multisampling's planes' ids, elements between planes, which plane \
     * this is, and (plane 0) the flags of mixed pixels; placeholders otherwise */ \
    __global const int *plane_ids, const int plane_stride, const int plane_sample, \
    __global const uchar *mixed_flags, \
    __global float4 *out

#define LW 1
#include "lane_ops.h"
#include "lighting.h"
#ifdef TEXTURED
#include "texture.h"
#endif
#define SHADE_KERNEL shade_pixels
#include "shade_lanes.h"
#undef SHADE_KERNEL

/* Lights K points: (positions, unit normals, material index) -> a record of
 * LIT_FLOATS at out[i * stride + offset]. Gouraud lights vertices (normal times
 * `normal_sign`: +1 for the front record, -1 for the back one), flat shading lights face
 * centroids with face normals turned towards the eye (orient != 0). */
__kernel void light_points(__global const float *positions, __global const float *normals,
                           __global const int *material_index,
                           __global const float *colors,
                           __global const float8 *materials, __global const float4 *lights,
                           const float4 eye, const int count, const int stride,
                           const int offset, const float normal_sign, const int orient,
                           const int8 features, __global float *out)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    Material_1 m = load_material_1(materials, material_index[i], true);
#ifdef VERTEX_COLORS
    m.base = splat3_1(float3_of(m.base) * load3(colors, i));
#endif
    const float3 p = load3(positions, i);
    float3 n = normal_sign * load3(normals, i);
    if (orient && dot(n, eye.xyz - p) < 0.0f)
        n = -n;
    const Lit_1 l = light_1(splat3_1(p), splat3_1(n), eye.xyz, m, lights, N_POINT_NOW,
                            N_DIR_NOW, SPECULAR_NOW);
    const float3 base = float3_of(m.base), diffuse = float3_of(l.diffuse);
    const float3 specular = float3_of(l.specular);
    const int at = i * stride + offset;
#ifdef TEXTURED
    vstore3(base * diffuse, 2 * at, out);
    vstore3(specular, 2 * at + 1, out);
#else
    vstore3(base * diffuse + specular, at, out);
#endif
}
#undef LW

#if defined(VW) && VW > 1 && !defined(POLYGON_WEIGHTS)
#define LW VW
#include "lane_ops.h"
#include "lighting.h"
#ifdef TEXTURED
#include "texture.h"
#endif
#define SHADE_KERNEL shade_pixels_vec
#include "shade_lanes.h"
#undef SHADE_KERNEL
#undef LW
#endif
