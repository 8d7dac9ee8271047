/* Mip-mapped texture sampling from an atlas buffer (frame/assemble.py TextureAtlas),
 * over lanes of width LW: a template (lane_ops.h), included once per width after
 * lane_ops.h. Every lane samples the same texture with its own coordinates.
 *
 * Texture coordinates as OpenImageIO: s along columns, t along rows, t = 0 at the
 * top row, texel centres at (i + 0.5) / size. `tex` is the texture's row of the atlas
 * (first level row, level count, wrap s, wrap t); `levels` rows are (first texel,
 * width, height, 0). Derivatives are d(s, t)/dx and d(s, t)/dy per screen pixel.
 *
 * Build option TEX_FILTER (one of the FILTER_* numbers) compiles a single filter;
 * without it every filter is compiled and the `filter` argument picks one. */
#include "modes.h"  /* FILTER_*, WRAP_* */

#ifndef FILTER_USED
#ifdef TEX_FILTER
#define FILTER_USED(f) (TEX_FILTER == (f))
#else
#define FILTER_USED(f) 1
#endif
#endif

/* Fold a coordinate (in [0, 1] units) into a range where texel indices cannot
 * overflow, without changing what it samples. */
INLINE floatL FN(reduce_coord)(const floatL s, const int mode)
{
    if (mode == WRAP_REPEAT)
        return s - FN(floor)(s);
    if (mode == WRAP_MIRROR)
        return s - 2.0f * FN(floor)(0.5f * s);
    return CLAMP_TO(s, -1.0f, 2.0f);
}

/* A texel index of a coordinate folded by reduce_coord (so i lies in [-n, 2n] for
 * repeat and in [-1, 2n] for mirror) brought into [0, n): no integer division. */
INLINE intL FN(wrap_texel)(const intL i, const intL n, const int mode)
{
    if (mode == WRAP_CLAMP)
        return CLAMP_TO(i, (intL)(0), n - 1);
    if (mode == WRAP_REPEAT)
        return SELECT(SELECT(i, i - n, i >= n), i + n, i < 0);
    const intL p = SELECT(SELECT(i, i - 2 * n, i >= 2 * n), i + 2 * n, i < 0);
    return SELECT(2 * n - 1 - p, p, p < n);
}

/* The texels at `index` of every lane (modes.h's TEXEL), the 16-bit form's channels
 * scaled to [0, 1]. */
INLINE vec4L FN(texel_gather)(__global const TEXEL *texels, const intL index)
{
#ifdef TEXELS_UNORM16
#define TEXEL_LANE(k) (long)texels[LANEL(index, k)]
    const longL v = (longL)(LANESL(TEXEL_LANE));
#undef TEXEL_LANE
    const floatL unit = (floatL)(1.0f / TEXEL_UNORM_MAX);
    vec4L c = {convert_floatL(convert_intL(v & TEXEL_UNORM_MAX)) * unit,
               convert_floatL(convert_intL((v >> 16) & TEXEL_UNORM_MAX)) * unit,
               convert_floatL(convert_intL((v >> 32) & TEXEL_UNORM_MAX)) * unit,
               convert_floatL(convert_intL((v >> 48) & TEXEL_UNORM_MAX)) * unit};
    return c;
#else
    return FN(gather4)(texels, index);
#endif
}

/* One level (atlas row `row` of each lane) at coordinates folded by reduce_coord: the
 * nearest texel, or bilinear (each of the two columns and rows wrapped once). */
INLINE vec4L FN(level_lookup)(__global const TEXEL *texels, __global const int4 *levels4,
                              const intL row, const int4 tex, const floatL fs,
                              const floatL ft, const bool bilinear)
{
    /* the level of each lane: the rows its lanes read lie close together (neighbouring
     * pixels share a level or the next), so each row of that range is loaded once and
     * selected into its lanes; the range is one row where every lane reads the same */
    const int lowest = FN(hmin)(row), highest = FN(hmax)(row);
    int4 level = levels4[lowest];
    intL first = (intL)(level.x), w = (intL)(level.y), h = (intL)(level.z);
    for (int r = lowest + 1; r <= highest; ++r) {
        level = levels4[r];
        const intL here = row == r;
        first = SELECT(first, (intL)(level.x), here);
        w = SELECT(w, (intL)(level.y), here);
        h = SELECT(h, (intL)(level.z), here);
    }
    if (!bilinear) {
        const intL x = convert_intL(FN(floor)(fs * convert_floatL(w)));
        const intL y = convert_intL(FN(floor)(ft * convert_floatL(h)));
        return FN(texel_gather)(texels, first + FN(wrap_texel)(y, h, tex.w) * w
                                        + FN(wrap_texel)(x, w, tex.z));
    }
    const floatL x = fs * convert_floatL(w) - 0.5f, y = ft * convert_floatL(h) - 0.5f;
    const floatL fx0 = FN(floor)(x), fy0 = FN(floor)(y);
    const intL x0 = convert_intL(fx0), y0 = convert_intL(fy0);
    const floatL ax = x - fx0, ay = y - fy0;
    const intL c0 = FN(wrap_texel)(x0, w, tex.z), c1 = FN(wrap_texel)(x0 + 1, w, tex.z);
    const intL r0 = first + FN(wrap_texel)(y0, h, tex.w) * w;
    const intL r1 = first + FN(wrap_texel)(y0 + 1, h, tex.w) * w;
    return FN(mix4)(
        FN(mix4)(FN(texel_gather)(texels, r0 + c0), FN(texel_gather)(texels, r0 + c1), ax),
        FN(mix4)(FN(texel_gather)(texels, r1 + c0), FN(texel_gather)(texels, r1 + c1), ax), ay);
}

/* Level of detail in [0, n_levels - 1] from log2 of a footprint in level-0 texels.
 * Zero, huge and non-finite footprints give a defined level. */
INLINE floatL FN(clamp_lod)(const floatL log2_rho, const float bias, const int n_levels)
{
    const floatL lod = log2_rho + bias;
    return SELECT(CLAMP_TO(lod, 0.0f, (float)(n_levels - 1)), (floatL)((float)(n_levels - 1)),
                  IS_NAN(lod));
}

/* Trilinear between the two levels around `lod` (in [0, levels - 1]); `probes`
 * lookups at (s, t) + ((i + 0.5) / probes - 1/2) (as, at), averaged (1 probe: plain
 * trilinear). Lanes that need fewer probes than the most are masked on the rest; the
 * finer level alone is read where no lane lies between two. */
INLINE vec4L FN(trilinear_probes)(__global const TEXEL *texels, __global const int4 *levels,
                                  const int4 tex, const floatL s, const floatL t,
                                  const floatL lod, const floatL as, const floatL at,
                                  const intL probes)
{
    const intL l0 = MIN_OF(convert_intL(lod), tex.y - 1), l1 = MIN_OF(l0 + 1, tex.y - 1);
    const intL two_levels = l1 != l0;
    const floatL blend = SELECT((floatL)(0.0f), lod - convert_floatL(l0), two_levels);
    const bool some_blend = FN(any_lane)(two_levels);
    const floatL fprobes = convert_floatL(probes);
    const floatL zero = (floatL)(0.0f);
    vec4L sum = {zero, zero, zero, zero};
    const int most = FN(hmax)(probes);
    for (int i = 0; i < most; ++i) {
        const intL on = i < probes;
        const floatL offset = ((float)i + 0.5f) / fprobes - 0.5f;
        const floatL ps = FN(reduce_coord)(s + offset * as, tex.z);
        const floatL pt = FN(reduce_coord)(t + offset * at, tex.w);
        vec4L c = FN(level_lookup)(texels, levels, tex.x + l0, tex, ps, pt, true);
        if (some_blend)
            c = FN(mix4)(c, FN(level_lookup)(texels, levels, tex.x + l1, tex, ps, pt, true),
                         blend);
        sum.x += SELECT(zero, c.x, on);
        sum.y += SELECT(zero, c.y, on);
        sum.z += SELECT(zero, c.z, on);
        sum.w += SELECT(zero, c.w, on);
    }
    sum.x /= fprobes;
    sum.y /= fprobes;
    sum.z /= fprobes;
    sum.w /= fprobes;
    return sum;
}

/* The filtered colour at st with screen derivatives (dsx, dtx) along x and (dsy,
 * dty) along y; `filter` (a FILTER_* number) is the same on every lane. */
INLINE vec4L FN(sample_texture)(__global const TEXEL *texels, __global const int4 *levels,
                                const int4 tex, const floatL s, const floatL t,
                                const floatL dsx, const floatL dtx, const floatL dsy,
                                const floatL dty, const int filter, const float max_aniso,
                                const float lod_bias)
{
    const floatL fs = FN(reduce_coord)(s, tex.z), ft = FN(reduce_coord)(t, tex.w);
#if FILTER_USED(FILTER_NEAREST) || FILTER_USED(FILTER_BILINEAR)
    if (filter == FILTER_NEAREST || filter == FILTER_BILINEAR)
        return FN(level_lookup)(texels, levels, (intL)(tex.x), tex, fs, ft,
                                filter == FILTER_BILINEAR);
#endif
    /* level-0 texels per pixel along x and y */
    const int4 base = levels[tex.x];
    const floatL ux = dsx * (float)base.y, vx = dtx * (float)base.z;
    const floatL uy = dsy * (float)base.y, vy = dty * (float)base.z;
    const floatL len2_x = ux * ux + vx * vx, len2_y = uy * uy + vy * vy;
#if FILTER_USED(FILTER_ANISO)
    if (filter == FILTER_ANISO) {
        const floatL len_x = FN(sqrt_of)(len2_x), len_y = FN(sqrt_of)(len2_y);
        /* Probes along the major axis of the footprint, each trilinear at the level
         * of the footprint's width across that axis (as EXT_texture_filter_anisotropic).
         * A non-finite footprint gets one probe at the coarsest level, no offsets. */
        const floatL major = MAX_OF(len_x, len_y), minor = MIN_OF(len_x, len_y);
        const intL finite = IS_FINITE(len_x) & IS_FINITE(len_y);
        const floatL ratio = SELECT((floatL)(max_aniso), major / minor, minor > 0.0f);
        const intL probes = SELECT((intL)(1),
                                   convert_intL(CLAMP_TO(-FN(floor)(-ratio), 1.0f, max_aniso)),
                                   finite);
        const floatL lod = FN(clamp_lod)(FN(log2_of)(
            SELECT((floatL)(INFINITY), major / convert_floatL(probes), finite)), lod_bias, tex.y);
        const intL along_x = len_x >= len_y;
        const floatL as = SELECT(SELECT(dsy, dsx, along_x), (floatL)(0.0f), !finite);
        const floatL at = SELECT(SELECT(dty, dtx, along_x), (floatL)(0.0f), !finite);
        return FN(trilinear_probes)(texels, levels, tex, s, t, lod, as, at, probes);
    }
#endif
    /* The isotropic filters' footprint: the RMS of the two axes. It equals OpenGL's
     * max(len_x, len_y) on round footprints and blurs a stretched one sqrt(2) less,
     * which measures closer to the pixel's true average (tests/test_frame_sample.py).
     * Its log2 is half its square's: no square root. */
    const floatL lod = FN(clamp_lod)(0.5f * FN(log2_of)(0.5f * (len2_x + len2_y)), lod_bias,
                                     tex.y);
#if FILTER_USED(FILTER_TRILINEAR)
    if (filter == FILTER_TRILINEAR)
        return FN(trilinear_probes)(texels, levels, tex, s, t, lod, (floatL)(0.0f),
                                    (floatL)(0.0f), (intL)(1));
#endif
    /* FILTER_NEAREST_MIP, FILTER_BILINEAR_MIP: the nearest level */
    return FN(level_lookup)(texels, levels, tex.x + convert_intL(lod + 0.5f), tex, fs, ft,
                            filter == FILTER_BILINEAR_MIP);
}
