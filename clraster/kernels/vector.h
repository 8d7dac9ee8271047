/* VW-wide structure-of-arrays types (VW the device's preferred float width: 4, 8 or
 * 16): PoCL runs one work-item's vector code on SIMD lanes but does not vectorize
 * across work-items, so the CPU kernels take VW pixels per work-item in these. */
#ifndef CLRASTER_VECTOR_H
#define CLRASTER_VECTOR_H

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define floatV CAT(float, VW)
#define intV CAT(int, VW)
#define LOADV CAT(vload, VW)
#define STOREV CAT(vstore, VW)
#define convert_floatV CAT(convert_float, VW)
#define convert_intV CAT(convert_int, VW)
/* LANES(F): F of each lane's component suffix, comma-separated; EACH_LANE: not. */
#if VW == 16
#define LANES(F) F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7), F(8), F(9), F(a), F(b), \
                 F(c), F(d), F(e), F(f)
#define EACH_LANE(F) F(0) F(1) F(2) F(3) F(4) F(5) F(6) F(7) F(8) F(9) F(a) F(b) F(c) F(d) \
                     F(e) F(f)
#define LANE_IDS ((intV)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))
#elif VW == 8
#define LANES(F) F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7)
#define EACH_LANE(F) F(0) F(1) F(2) F(3) F(4) F(5) F(6) F(7)
#define LANE_IDS ((intV)(0, 1, 2, 3, 4, 5, 6, 7))
#elif VW == 4
#define LANES(F) F(0), F(1), F(2), F(3)
#define EACH_LANE(F) F(0) F(1) F(2) F(3)
#define LANE_IDS ((intV)(0, 1, 2, 3))
#else
#error "VW must be 4, 8 or 16"
#endif

#include "inline_ops.h"

/* Whether some or every lane of a mask (lanes 0 or -1) is set, with operators only. */
#if VW == 16
#define FOLD_LANES(m, OP) const int8 a = (m).lo OP (m).hi; const int4 b = a.lo OP a.hi
#elif VW == 8
#define FOLD_LANES(m, OP) const int4 b = (m).lo OP (m).hi
#else
#define FOLD_LANES(m, OP) const int4 b = (m)
#endif
INLINE bool any_lane(const intV m)
{
    FOLD_LANES(m, |);
    const int2 c = b.lo | b.hi;
    return (c.x | c.y) < 0;
}
INLINE bool all_lanes(const intV m)
{
    FOLD_LANES(m, &);
    const int2 c = b.lo & b.hi;
    return (c.x & c.y) < 0;
}

/* floor of every lane without a library call: the truncation, less one where it
 * rounded up; lanes of magnitude 2^23 and above are whole already. */
INLINE floatV floor_v(const floatV x)
{
    const floatV t = convert_floatV(convert_intV(x));
    const floatV f = SELECT(t, t - 1.0f, t > x);
    return SELECT(f, x, x >= 8388608.0f || x <= -8388608.0f);
}

#endif
