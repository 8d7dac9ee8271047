/* Tile rasterizer: one work-group per (non-empty tile, GROUP x GROUP block of it),
 * one work-item per pixel. Each pixel walks its tile's triangle list, keeps the nearest
 * depth (ties keep the triangle submitted first, whatever the list's order) and writes
 * a visibility buffer: triangle id, barycentric weights, depth.
 *
 * Build options: TILE_SIZE (power of two); SCREEN_WEIGHTS to write screen-space
 * instead of perspective-correct weights (docs/shading-methods.md, section 5); with
 * UBERSHADER=1 the `features` argument's s5 chooses that at run time instead;
 * CUTOUTS when some material cuts its texture out (alpha_mode "mask"): a candidate
 * of such a material wins a pixel only where its texture's alpha reaches the cutoff. */
#include "raster_common.h"
#ifdef CUTOUTS
#include "texture.h"
#endif

#ifndef UBERSHADER
#define UBERSHADER 0
#endif

#ifndef TILE_SIZE
#error "TILE_SIZE must be defined"
#endif

/* What the alpha test reads (1-element placeholders without CUTOUTS). */
#define MASK_PARAMS __global const int *faces, __global const int *face_material, \
    __global const int4 *mat_texture, __global const float8 *materials, \
    __global const float2 *uvs, __global const float4 *texels, \
    __global const int4 *tex_levels, __global const int4 *textures
#define MASK_VALUES faces, face_material, mat_texture, materials, uvs, texels, tex_levels, \
    textures
#define GROUP (TILE_SIZE < 16 ? TILE_SIZE : 16)
#define GROUPS_PER_SIDE (TILE_SIZE / GROUP)

/* The weights of the input triangle behind RasterTri r at pixel (px, py), as the
 * visibility buffer stores them (clipped pieces mapped back to their input face). */
inline float2 fragment_weights(__global const RasterTri *r, __global const float *clip_weights,
                               const int px, const int py, const int8 features)
{
    const long fx = (long)px * SUBPIXEL + HALF_PIXEL;
    const long fy = (long)py * SUBPIXEL + HALF_PIXEL;
    float w0 = (float)(r->a[0] * fx + r->b[0] * fy + r->c[0]) * r->inv_area;
    float w1 = (float)(r->a[1] * fx + r->b[1] * fy + r->c[1]) * r->inv_area;
    float w2 = (float)(r->a[2] * fx + r->b[2] * fy + r->c[2]) * r->inv_area;
#if UBERSHADER
    if (!features.s5) {
#endif
#if UBERSHADER || !defined(SCREEN_WEIGHTS)
        w0 *= r->inv_w[0];
        w1 *= r->inv_w[1];
        w2 *= r->inv_w[2];
        const float norm = 1.0f / (w0 + w1 + w2);
        w0 *= norm;
        w1 *= norm;
        w2 *= norm;
#endif
#if UBERSHADER
    }
#endif
    float2 bary = (float2)(w1, w2);
    if (r->clip_index >= 0) {
        /* Weights of the clipped piece's vertices -> weights of the input triangle. */
        __global const float *m = clip_weights + 9 * r->clip_index;
        bary = (float2)(w0 * m[1] + w1 * m[4] + w2 * m[7], w0 * m[2] + w1 * m[5] + w2 * m[8]);
    }
    return bary;
}

/* The winning triangle's outputs at pixel (px, py). */
inline void write_fragment(__global const RasterTri *tris, __global const float *clip_weights,
                           const int best, const float best_z, const int px, const int py,
                           const int width, const int8 features, __global int *out_id,
                           __global float *out_depth, __global float2 *out_bary)
{
    __global const RasterTri *r = &tris[best];
    const int p = py * width + px;
    out_id[p] = r->orig_id;
    out_depth[p] = fmax(best_z, 0.0f);
    out_bary[p] = fragment_weights(r, clip_weights, px, py, features);
}

#ifdef CUTOUTS
/* Whether RasterTri r is seen at pixel (px, py): not a cut-out there. A masked
 * material's texture alpha (level 0, bilinear, at the interpolated coordinates) must
 * reach its cutoff; every other material is opaque. */
inline bool opaque_at(__global const RasterTri *r, __global const float *clip_weights,
                      const int px, const int py, const int8 features, MASK_PARAMS)
{
    const int mat = face_material[r->orig_id];
    const int4 mt = mat_texture[mat];
    if (mt.x < 0 || mt.w != ALPHA_MASK)
        return true;
    const float2 b = fragment_weights(r, clip_weights, px, py, features);
    const int3 f = vload3(r->orig_id, faces);
    const float2 st = (1.0f - b.x - b.y) * uvs[f.x] + b.x * uvs[f.y] + b.y * uvs[f.z];
    const int4 tex = textures[mt.x];
    return sample_bilinear(texels, tex_levels[tex.x], tex, st).w >= materials[mat].MAT_ALPHA_CUTOFF;
}
#define SEEN(r, px, py) opaque_at(r, clip_weights, px, py, features, MASK_VALUES)
#else
#define SEEN(r, px, py) true
#endif


/* The depth of triangle r at a pixel whose edge values are e1, e2 (as in both kernels,
 * so they agree bit for bit). */
inline float tri_depth(__global const RasterTri *r, const long e1, const long e2)
{
    return r->z0 + (float)e1 * r->inv_area * r->dz1 + (float)e2 * r->inv_area * r->dz2;
}

__kernel __attribute__((reqd_work_group_size(GROUP, GROUP, 1)))
void raster_tiles(__global const int *tiles,
                  __global const int *tile_offsets,
                  __global const int *tile_tris,
                  __global const RasterTri *tris,
                  __global const float *clip_weights,
                  const int tiles_x, const int width, const int height, const int8 features,
                  __global int *out_id, __global float *out_depth, __global float2 *out_bary,
                  /* the alpha test (MASK_PARAMS) */
                  __global const int *faces, __global const int *face_material,
                  __global const int4 *mat_texture, __global const float8 *materials,
                  __global const float2 *uvs, __global const float4 *texels,
                  __global const int4 *tex_levels, __global const int4 *textures)
{
    const int group = get_group_id(0);
    const int tile = tiles[group / (GROUPS_PER_SIDE * GROUPS_PER_SIDE)];
    const int sub = group % (GROUPS_PER_SIDE * GROUPS_PER_SIDE);
    const int px = (tile % tiles_x) * TILE_SIZE + (sub % GROUPS_PER_SIDE) * GROUP
                   + (int)get_local_id(0);
    const int py = (tile / tiles_x) * TILE_SIZE + (sub / GROUPS_PER_SIDE) * GROUP
                   + (int)get_local_id(1);
    if (px >= width || py >= height)
        return;
    const long fx = (long)px * SUBPIXEL + HALF_PIXEL;
    const long fy = (long)py * SUBPIXEL + HALF_PIXEL;

    float best_z = INFINITY;
    int best = -1;
    const int end = tile_offsets[tile + 1];
    for (int i = tile_offsets[tile]; i < end; ++i) {
        const int t = tile_tris[i];
        __global const RasterTri *r = &tris[t];
        if (px < r->bbox[0] || px > r->bbox[2] || py < r->bbox[1] || py > r->bbox[3])
            continue;
        const int tl = r->top_left;
        const long e0 = r->a[0] * fx + r->b[0] * fy + r->c[0];
        const long e1 = r->a[1] * fx + r->b[1] * fy + r->c[1];
        const long e2 = r->a[2] * fx + r->b[2] * fy + r->c[2];
        /* Inside: e > 0, or e == 0 on an edge that owns its pixels (top-left rule). */
        if (e0 + (tl & 1) <= 0 || e1 + ((tl >> 1) & 1) <= 0 || e2 + ((tl >> 2) & 1) <= 0)
            continue;
        const float z = tri_depth(r, e1, e2);
        if (z <= 1.0f && NEARER(z, r->orig_id, best_z, best, tris) && SEEN(r, px, py)) {
            best_z = z;
            best = t;
        }
    }
    if (best < 0)
        return;  /* the frame was cleared before the launch */

    write_fragment(tris, clip_weights, best, best_z, px, py, width, features, out_id, out_depth,
                   out_bary);
}

/* The same visibility, one work-item per tile walking each triangle's pixels inside
 * the tile (its bounding box clipped to the tile): on a CPU this visits a small
 * triangle's few pixels instead of testing it at all 256, and the inner loop over a
 * row is plain, vectorizable code. It runs over every tile and writes every pixel,
 * empty ones too, so the frame needs no clearing first. Results are identical to
 * raster_tiles: every pixel sees the same triangles in the same order. */
__kernel void raster_tiles_serial(__global const int *tiles,
                                  __global const int *tile_offsets,
                                  __global const int *tile_tris,
                                  __global const RasterTri *tris,
                                  __global const float *clip_weights,
                                  const int tiles_x, const int width, const int height,
                                  const int8 features, __global int *out_id,
                                  __global float *out_depth, __global float2 *out_bary,
                                  /* the alpha test (MASK_PARAMS) */
                                  __global const int *faces, __global const int *face_material,
                                  __global const int4 *mat_texture, __global const float8 *materials,
                                  __global const float2 *uvs, __global const float4 *texels,
                                  __global const int4 *tex_levels, __global const int4 *textures)
{
    const int tile = tiles[get_global_id(0)];
    const int x0 = (tile % tiles_x) * TILE_SIZE, y0 = (tile / tiles_x) * TILE_SIZE;
    float depth[TILE_SIZE * TILE_SIZE];
    int winner[TILE_SIZE * TILE_SIZE];
    for (int i = 0; i < TILE_SIZE * TILE_SIZE; ++i) {
        depth[i] = INFINITY;
        winner[i] = -1;
    }
    const int end = tile_offsets[tile + 1];
    for (int k = tile_offsets[tile]; k < end; ++k) {
        const int t = tile_tris[k];
        __global const RasterTri *r = &tris[t];
        const int bx0 = max(r->bbox[0], x0), bx1 = min(r->bbox[2], x0 + TILE_SIZE - 1);
        const int by0 = max(r->bbox[1], y0), by1 = min(r->bbox[3], y0 + TILE_SIZE - 1);
        const long a0 = r->a[0], a1 = r->a[1], a2 = r->a[2];
        const int tl = r->top_left;
        const long t0 = -(long)(tl & 1), t1 = -(long)((tl >> 1) & 1), t2 = -(long)((tl >> 2) & 1);
        const long s0 = a0 * SUBPIXEL, s1 = a1 * SUBPIXEL, s2 = a2 * SUBPIXEL;
        for (int py = by0; py <= by1; ++py) {
            const long fy = (long)py * SUBPIXEL + HALF_PIXEL;
            const long fx0 = (long)bx0 * SUBPIXEL + HALF_PIXEL;
            long e0 = a0 * fx0 + r->b[0] * fy + r->c[0];
            long e1 = a1 * fx0 + r->b[1] * fy + r->c[1];
            long e2 = a2 * fx0 + r->b[2] * fy + r->c[2];
            const int row = (py - y0) * TILE_SIZE - x0;
            /* one pixel to the right adds a * 256 to each edge function: exact */
            for (int px = bx0; px <= bx1; ++px, e0 += s0, e1 += s1, e2 += s2) {
                /* inside: e > 0, or e == 0 on an owning edge (e > -bit) */
                if (e0 > t0 && e1 > t1 && e2 > t2) {
                    const float z = tri_depth(r, e1, e2);
                    if (z <= 1.0f && NEARER(z, r->orig_id, depth[row + px], winner[row + px],
                                            tris) && SEEN(r, px, py)) {
                        depth[row + px] = z;
                        winner[row + px] = t;
                    }
                }
            }
        }
    }
    for (int j = 0; j < TILE_SIZE; ++j) {
        const int py = y0 + j;
        for (int i = 0; i < TILE_SIZE; ++i) {
            const int px = x0 + i;
            const int best = winner[j * TILE_SIZE + i];
            if (px >= width || py >= height)
                continue;
            if (best >= 0) {
                write_fragment(tris, clip_weights, best, depth[j * TILE_SIZE + i], px, py, width,
                               features, out_id, out_depth, out_bary);
            } else {
                const int p = py * width + px;
                out_id[p] = -1;
                out_depth[p] = INFINITY;
                out_bary[p] = (float2)(0.0f);
            }
        }
    }
}
