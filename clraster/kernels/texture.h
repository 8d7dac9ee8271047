/* Mip-mapped texture sampling from an atlas buffer (frame/assemble.py TextureAtlas).
 *
 * Texture coordinates as OpenImageIO: s along columns, t along rows, t = 0 at the
 * top row, texel centres at (i + 0.5) / size. `tex` is the texture's row of the atlas
 * (first level row, level count, wrap s, wrap t); `levels` rows are (first texel,
 * width, height, 0). Derivatives are d(s, t)/dx and d(s, t)/dy per screen pixel.
 *
 * Build option TEX_FILTER (one of the FILTER_* numbers) compiles a single filter;
 * without it every filter is compiled and the `filter` argument picks one. */
#ifndef CLRASTER_TEXTURE_H
#define CLRASTER_TEXTURE_H

#include "modes.h"  /* FILTER_*, WRAP_* */
#include "inline_ops.h"

#ifdef TEX_FILTER
#define FILTER_USED(f) (TEX_FILTER == (f))
#else
#define FILTER_USED(f) 1
#endif

/* Fold a coordinate (in [0, 1] units) into a range where texel indices cannot
 * overflow, without changing what it samples. A macro defines it for a float type T
 * and its FLOOR, so the vector shading kernel's lanes fold exactly as one pixel does. */
#define DEFINE_REDUCE_COORD(NAME, T, FLOOR) \
    INLINE T NAME(const T s, const int mode) \
    { \
        if (mode == WRAP_REPEAT) \
            return s - FLOOR(s); \
        if (mode == WRAP_MIRROR) \
            return s - 2.0f * FLOOR(0.5f * s); \
        return CLAMP_TO(s, -1.0f, 2.0f); \
    }

/* A texel index of a coordinate folded by reduce_coord (so i lies in [-n, 2n] for
 * repeat and in [-1, 2n] for mirror) brought into [0, n): no integer division. For
 * an int or an int vector T_I. */
#define DEFINE_WRAP_TEXEL(NAME, T_I) \
    INLINE T_I NAME(const T_I i, const T_I n, const int mode) \
    { \
        if (mode == WRAP_CLAMP) \
            return CLAMP_TO(i, (T_I)(0), n - 1); \
        if (mode == WRAP_REPEAT) \
            return SELECT(SELECT(i, i - n, i >= n), i + n, i < 0); \
        const T_I p = SELECT(SELECT(i, i - 2 * n, i >= 2 * n), i + 2 * n, i < 0); \
        return SELECT(2 * n - 1 - p, p, p < n); \
    }

DEFINE_REDUCE_COORD(reduce_coord, float, floor)
DEFINE_WRAP_TEXEL(wrap_texel, int)

INLINE float4 fetch_texel(__global const float4 *texels, const int4 level, const int4 tex,
                          const int x, const int y)
{
    return texels[level.x + wrap_texel(y, level.z, tex.w) * level.y
                  + wrap_texel(x, level.y, tex.z)];
}

INLINE float4 sample_nearest(__global const float4 *texels, const int4 level, const int4 tex,
                             const float2 st)
{
    const float x = reduce_coord(st.x, tex.z) * level.y;
    const float y = reduce_coord(st.y, tex.w) * level.z;
    return fetch_texel(texels, level, tex, (int)floor(x), (int)floor(y));
}

INLINE float2 reduce_st(const float2 st, const int4 tex)
{
    return (float2)(reduce_coord(st.x, tex.z), reduce_coord(st.y, tex.w));
}

/* Bilinear in one level at coordinates already folded by reduce_st. Each of the two
 * columns and two rows is wrapped once, not once per tap. */
INLINE float4 bilinear_folded(__global const float4 *texels, const int4 level, const int4 tex,
                              const float2 folded)
{
    const float x = folded.x * (float)level.y - 0.5f;
    const float y = folded.y * (float)level.z - 0.5f;
    const float fx0 = floor(x), fy0 = floor(y);
    const int x0 = (int)fx0, y0 = (int)fy0;
    const float ax = x - fx0, ay = y - fy0;
    const int c0 = wrap_texel(x0, level.y, tex.z), c1 = wrap_texel(x0 + 1, level.y, tex.z);
    __global const float4 *r0 = texels + level.x + wrap_texel(y0, level.z, tex.w) * level.y;
    __global const float4 *r1 = texels + level.x + wrap_texel(y0 + 1, level.z, tex.w) * level.y;
    return mix(mix(r0[c0], r0[c1], ax), mix(r1[c0], r1[c1], ax), ay);
}

INLINE float4 sample_bilinear(__global const float4 *texels, const int4 level, const int4 tex,
                              const float2 st)
{
    return bilinear_folded(texels, level, tex, reduce_st(st, tex));
}

/* Level of detail in [0, n_levels - 1] from a footprint `rho` in level-0 texels.
 * Zero, huge and non-finite footprints give a defined level. */
INLINE float clamp_lod(const float rho, const float bias, const int n_levels)
{
    const float lod = log2(rho) + bias;
    if (isnan(lod))
        return (float)(n_levels - 1);
    return clamp(lod, 0.0f, (float)(n_levels - 1));
}

/* Trilinear between the two levels around `lod` (in [0, levels - 1]); `probes`
 * lookups at st + ((i + 0.5) / probes - 1/2) axis, averaged (1 probe: plain
 * trilinear). The levels are found once for all probes. */
INLINE float4 sample_trilinear_probes(__global const float4 *texels,
                                      __global const int4 *levels, const int4 tex,
                                      const float2 st, const float lod, const float2 axis,
                                      const int probes)
{
    const int l0 = min((int)lod, tex.y - 1);
    const int l1 = min(l0 + 1, tex.y - 1);
    const float blend = lod - (float)l0;
    const int4 a = levels[tex.x + l0], b = levels[tex.x + l1];
    float4 sum = (float4)(0.0f);
    for (int i = 0; i < probes; ++i) {
        const float offset = ((float)i + 0.5f) / (float)probes - 0.5f;
        const float2 folded = reduce_st(st + offset * axis, tex);
        float4 c = bilinear_folded(texels, a, tex, folded);
        if (l1 != l0)
            c = mix(c, bilinear_folded(texels, b, tex, folded), blend);
        sum += c;
    }
    return sum / (float)probes;
}

INLINE float4 sample_texture(__global const float4 *texels, __global const int4 *levels,
                             const int4 tex, const float2 st, const float2 dst_dx,
                             const float2 dst_dy, const int filter, const float max_aniso,
                             const float lod_bias)
{
    const int4 base = levels[tex.x];
    const float2 size = (float2)((float)base.y, (float)base.z);
    const float2 dx = dst_dx * size, dy = dst_dy * size;   /* level-0 texels per pixel */
    const float len_x = length(dx), len_y = length(dy);
    /* The isotropic filters' footprint: the RMS of the two axes. It equals OpenGL's
     * max(len_x, len_y) on round footprints and blurs a stretched one sqrt(2) less,
     * which measures closer to the pixel's true average (tests/test_frame_sample.py). */
    const float rho = sqrt(0.5f * (len_x * len_x + len_y * len_y));
#if FILTER_USED(FILTER_NEAREST)
    if (filter == FILTER_NEAREST)
        return sample_nearest(texels, base, tex, st);
#endif
#if FILTER_USED(FILTER_BILINEAR)
    if (filter == FILTER_BILINEAR)
        return sample_bilinear(texels, base, tex, st);
#endif
#if FILTER_USED(FILTER_NEAREST_MIP) || FILTER_USED(FILTER_BILINEAR_MIP)
    if (filter == FILTER_NEAREST_MIP || filter == FILTER_BILINEAR_MIP) {
        const float lod = clamp_lod(rho, lod_bias, tex.y);
        const int4 level = levels[tex.x + (int)(lod + 0.5f)];
        return filter == FILTER_NEAREST_MIP ? sample_nearest(texels, level, tex, st)
                                            : sample_bilinear(texels, level, tex, st);
    }
#endif
#if FILTER_USED(FILTER_TRILINEAR)
    if (filter == FILTER_TRILINEAR)
        return sample_trilinear_probes(texels, levels, tex, st, clamp_lod(rho, lod_bias, tex.y),
                                       (float2)(0.0f), 1);
#endif
#if FILTER_USED(FILTER_ANISO)
    if (filter == FILTER_ANISO) {
        /* Probes along the major axis of the footprint, each trilinear at the level
         * of the footprint's width across that axis (as EXT_texture_filter_anisotropic). */
        const float major = fmax(len_x, len_y), minor = fmin(len_x, len_y);
        /* A non-finite footprint gets one probe at the coarsest level, no offsets. */
        const bool finite = isfinite(len_x) && isfinite(len_y);
        const float ratio = minor > 0.0f ? major / minor : max_aniso;
        const int probes = finite ? (int)clamp(ceil(ratio), 1.0f, max_aniso) : 1;
        const float lod = clamp_lod(finite ? major / (float)probes : INFINITY, lod_bias, tex.y);
        const float2 axis = !finite ? (float2)(0.0f) : len_x >= len_y ? dst_dx : dst_dy;
        return sample_trilinear_probes(texels, levels, tex, st, lod, axis, probes);
    }
#endif
    return (float4)(0.0f);
}

#endif
