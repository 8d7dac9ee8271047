/* Lane primitives at width LW (lanes.h): a template, included once per width with LW
 * defined, its names suffixed by the width (FN). Records are structures of lanes
 * (x, y, z of every lane apart): PoCL runs one work-item's vector code on SIMD lanes
 * but does not vectorize across work-items, so the CPU kernels take VW pixels per
 * work-item in these. */
#include "lanes.h"
#include "inline_ops.h"

typedef struct { floatL x, y; } vec2L;
typedef struct { floatL x, y, z; } vec3L;
typedef struct { floatL x, y, z, w; } vec4L;

/* Whether some or every lane of a mask is set (clang's reductions where the compiler
 * has them, inline_ops.h's LANE_REDUCTIONS, else operators). */
INLINE bool FN(any_lane)(const intL m)
{
#if LW == 1
    return m != 0;
#elif defined(LANE_REDUCTIONS)
    return __builtin_reduce_or(m < 0) != 0;
#else
#if LW == 16
    const int8 a = m.lo | m.hi;
    const int4 b = a.lo | a.hi;
#elif LW == 8
    const int4 b = m.lo | m.hi;
#else
    const int4 b = m;
#endif
    const int2 c = b.lo | b.hi;
    return (c.x | c.y) < 0;
#endif
}

INLINE bool FN(all_lanes)(const intL m)
{
#if LW == 1
    return m != 0;
#elif defined(LANE_REDUCTIONS)
    return __builtin_reduce_and(m < 0) != 0;
#else
#if LW == 16
    const int8 a = m.lo & m.hi;
    const int4 b = a.lo & a.hi;
#elif LW == 8
    const int4 b = m.lo & m.hi;
#else
    const int4 b = m;
#endif
    const int2 c = b.lo & b.hi;
    return (c.x & c.y) < 0;
#endif
}

/* The largest lane. */
INLINE int FN(hmax)(const intL v)
{
#if LW == 1
    return v;
#elif defined(LANE_REDUCTIONS)
    return __builtin_reduce_max(v);
#else
#if LW == 16
    const int8 a = MAX_OF(v.lo, v.hi);
    const int4 b = MAX_OF(a.lo, a.hi);
#elif LW == 8
    const int4 b = MAX_OF(v.lo, v.hi);
#else
    const int4 b = v;
#endif
    const int2 c = MAX_OF(b.lo, b.hi);
    return MAX_OF(c.x, c.y);
#endif
}

/* The sum of the lanes. */
INLINE int FN(hsum)(const intL v)
{
#if LW == 1
    return v;
#elif defined(LANE_REDUCTIONS)
    return __builtin_reduce_add(v);
#else
#if LW == 16
    const int8 a = v.lo + v.hi;
    const int4 b = a.lo + a.hi;
#elif LW == 8
    const int4 b = v.lo + v.hi;
#else
    const int4 b = v;
#endif
    const int2 c = b.lo + b.hi;
    return c.x + c.y;
#endif
}

/* The smallest lane (of lanes above INT_MIN: the largest of their negations). */
INLINE int FN(hmin)(const intL v)
{
    return -FN(hmax)(-v);
}

/* The row and column of each lane's pixel `pix` (any pixels) in a frame `width` wide:
 * the float quotient's truncation, within one row of the exact one (its relative error
 * is under 2^-22) for frames of fewer than 4 million rows, corrected once each way:
 * exact, without the division a lane that an integer vector's quotient is (x86 has
 * none: the supersampled frame's output channels at 1920x1080 took 8 ms on them). */
INLINE void FN(rows_cols_of)(const intL pix, const int width, intL *row, intL *col)
{
    intL r = convert_intL(convert_floatL(pix) * (1.0f / (float)width));
    intL c = pix - r * width;
    const intL under = c < 0;
    r = SELECT(r, r - 1, under);
    c = SELECT(c, c + width, under);
    const intL over = c >= width;
    *row = SELECT(r, r + 1, over);
    *col = SELECT(c, c - width, over);
}

/* floor without a library call: the truncation, less one where it rounded up; values
 * of magnitude 2^23 and above are whole already. */
INLINE floatL FN(floor)(const floatL x)
{
    const floatL t = convert_floatL(convert_intL(x));
    const floatL f = SELECT(t, t - 1.0f, t > x);
    return SELECT(f, x, x >= 8388608.0f || x <= -8388608.0f);
}

/* Square roots and base-2 logarithms and powers without a library call. PoCL 3.0's
 * library is built for another CPU than the one it compiles for, so LLVM inlines none
 * of its functions: each sqrt, rsqrt, log2 and exp2 was a call with the live vector
 * registers spilled around it, a sixth of the textured spot's shading (perf, its
 * disassembly in PoCL's cache). A square root is the compiler's own lane by lane,
 * which it makes one vector instruction; 1 / sqrt is within OpenCL's 2 ulp for rsqrt.
 * On CPUs log2 and exp2 are polynomials (Cephes' logf and exp2f), within OpenCL's 3
 * ulp for them over float32's normal range (2.1 and 0.9 measured,
 * tests/test_kernel_math.py); elsewhere (GPUs, with instructions for them) the
 * builtins. */
#ifdef __clang__
#define SQRT_LANE(k) __builtin_sqrtf(LANEL(x, k))
INLINE floatL FN(sqrt_of)(const floatL x)
{
    return (floatL)(LANESL(SQRT_LANE));
}
#undef SQRT_LANE
#else
INLINE floatL FN(sqrt_of)(const floatL x)
{
    return sqrt(x);
}
#endif

INLINE floatL FN(rsqrt_of)(const floatL x)
{
    return 1.0f / FN(sqrt_of)(x);
}

#if defined(__clang__) && (defined(__x86_64__) || defined(__aarch64__))
/* log2 x for x > 0 (x = m 2^e, m in [sqrt 1/2, sqrt 2), log(m) = f - f^2 / 2 + f^3 P(f)
 * with f = m - 1); -inf at 0, NaN below 0 and for NaN, inf at inf. A subnormal x reads
 * as 2^-127 or so: the level of detail and the specular power clamp far above. */
INLINE floatL FN(log2_of)(const floatL x)
{
    const intL bits = as_intL(x);
    const intL big = (bits & 0x007fffff) > 0x3504f3;  /* m > sqrt 2 */
    const floatL m = as_floatL((bits & 0x007fffff) | SELECT((intL)(0x3f800000), (intL)(0x3f000000),
                                                           big));
    const floatL e = convert_floatL(((bits >> 23) & 0xff) - SELECT((intL)(127), (intL)(126), big));
    const floatL f = m - 1.0f, z = f * f;
    floatL p = 7.0376836292e-2f * f - 1.1514610310e-1f;
    p = p * f + 1.1676998740e-1f;
    p = p * f - 1.2420140846e-1f;
    p = p * f + 1.4249322787e-1f;
    p = p * f - 1.6668057665e-1f;
    p = p * f + 2.0000714765e-1f;
    p = p * f - 2.4999993993e-1f;
    p = p * f + 3.3333331174e-1f;
    const floatL ln_m = f - 0.5f * z + p * f * z;
    const floatL r = e + ln_m * 1.44269504088896341f;
    return SELECT(SELECT(SELECT(r, (floatL)(INFINITY), x == INFINITY), (floatL)(-INFINITY),
                         x == 0.0f), (floatL)(NAN), !(x >= 0.0f));
}

/* 2^x (x = n + f, n whole, |f| <= 1/2: 2^f a polynomial, times 2^n built as a float's
 * exponent); 0 below -126.5 (no subnormals), inf from 127.5, NaN for NaN. */
INLINE floatL FN(exp2_of)(const floatL x)
{
    const floatL c = CLAMP_TO(x, -127.0f, 128.0f);
    const floatL n = FN(floor)(c + 0.5f), f = c - n;
    floatL p = 1.535336188319500e-4f * f + 1.339887440266574e-3f;
    p = p * f + 9.618437357674640e-3f;
    p = p * f + 5.550332471162809e-2f;
    p = p * f + 2.402264791363012e-1f;
    p = p * f + 6.931472028550421e-1f;
    p = p * f + 1.0f;
    const intL k = convert_intL(n);
    const floatL r = p * as_floatL((CLAMP_TO(k, -126, 127) + 127) << 23);
    return SELECT(SELECT(SELECT(r, (floatL)(0.0f), k < -126), (floatL)(INFINITY), k > 127),
                  x, IS_NAN(x));
}
#else
INLINE floatL FN(log2_of)(const floatL x)
{
    return log2(x);
}

INLINE floatL FN(exp2_of)(const floatL x)
{
    return exp2(x);
}
#endif

/* |x| as a bit operation (fabs is a library call on PoCL, as above). */
INLINE floatL FN(abs_of)(const floatL x)
{
    return as_floatL(as_intL(x) & 0x7fffffff);
}

/* LW consecutive elements from p, which must lie at a multiple of LW elements from an
 * aligned buffer's start (a frame's pixels from a vector's first, a plane's start):
 * a plain vector load, where PoCL's vload is a call. */
INLINE intL FN(load_int_aligned)(__global const int *p)
{
    return *(__global const intL *)p;
}

/* LW bytes from p (aligned to their size) as ints. */
INLINE intL FN(load_uchar_aligned)(__global const uchar *p)
{
    return convert_intL(*(__global const ucharL *)p);
}

INLINE floatL FN(load_aligned)(__global const float *p)
{
    return *(__global const floatL *)p;
}

/* The two components of LW consecutive float2 records from p (aligned as above): two
 * vector loads split into their even and odd elements, where a gather is a load and
 * an insert a lane. */
INLINE vec2L FN(load2_aligned)(__global const float2 *p)
{
#if LW == 1
    const float2 r = *p;
    vec2L v = {r.x, r.y};
#else
    __global const floatL *q = (__global const floatL *)p;
    const floatL a = q[0], b = q[1];
    vec2L v = {(floatL)(a.even, b.even), (floatL)(a.odd, b.odd)};
#endif
    return v;
}

/* Per-lane loads: lane k reads base[index of lane k]. */
#define GATHER_LANE(k) base[LANEL(index, k)]
INLINE floatL FN(gather)(__global const float *base, const intL index)
{
    return (floatL)(LANESL(GATHER_LANE));
}
INLINE intL FN(gather_int)(__global const int *base, const intL index)
{
    return (intL)(LANESL(GATHER_LANE));
}
#undef GATHER_LANE
#define GATHER_LANE_INT(k) (int)base[LANEL(index, k)]
INLINE intL FN(gather_uchar)(__global const uchar *base, const intL index)
{
    return (intL)(LANESL(GATHER_LANE_INT));
}
#undef GATHER_LANE_INT

/* Records per lane split into their components: one vector load a lane, a third or
 * half of the loads of gathering each component (the textured spot's shade stage at
 * 1920x1080: 12.7 -> 11.8 ms, the grazing plane's 84 -> 66 ms, for the texels alone). */
#define RECORD_LANE(k) const t_record r##k = base[LANEL(index, k)];
#define RECORD_X(k) r##k.x
#define RECORD_Y(k) r##k.y
#define RECORD_Z(k) r##k.z
#define RECORD_W(k) r##k.w
INLINE vec4L FN(gather4)(__global const float4 *base, const intL index)
{
    typedef float4 t_record;
    EACH_LANEL(RECORD_LANE)
    vec4L v = {(floatL)(LANESL(RECORD_X)), (floatL)(LANESL(RECORD_Y)),
               (floatL)(LANESL(RECORD_Z)), (floatL)(LANESL(RECORD_W))};
    return v;
}
INLINE vec2L FN(gather2)(__global const float2 *base, const intL index)
{
    typedef float2 t_record;
    EACH_LANEL(RECORD_LANE)
    vec2L v = {(floatL)(LANESL(RECORD_X)), (floatL)(LANESL(RECORD_Y))};
    return v;
}
#undef RECORD_LANE
#undef RECORD_X
#undef RECORD_Y
#undef RECORD_Z
#undef RECORD_W

/* Three components of a vertex array (x, y, z at 3 i + 0, 1, 2) for every lane. */
INLINE vec3L FN(gather3)(__global const float *a, const intL i)
{
    vec3L v = {FN(gather)(a, 3 * i), FN(gather)(a, 3 * i + 1), FN(gather)(a, 3 * i + 2)};
    return v;
}

/* The triangles of a vector's lanes for reads of their vertices' data: where the lanes
 * change triangle fewer than RUNS_MAX times (consecutive pixels of large triangles),
 * each distinct triangle's data is read once and blended into its lanes, a load and a
 * blend a triangle where a gather is a load and an insert a lane; elsewhere (a dense
 * mesh's small triangles) the lanes gather, as finding each one would cost more than
 * it saves. The textured spot's shading, 16 lanes, frames alternating: 1920x1080
 * 11.8 -> 9.8 ms, 480x270 1.56 -> 1.44; the bunny at 512x512 1.53 -> 1.28. */
#define RUNS_MAX (LW / 4 > 1 ? LW / 4 : 1)
typedef struct {
    int n;                  /* distinct triangles, 1 to RUNS_MAX; 0: the lanes gather */
    int tri[RUNS_MAX];
    int vertex[3][RUNS_MAX];  /* faces[3 tri + c] */
    intL lanes[RUNS_MAX];   /* the mask of tri[j]'s lanes */
    intL t, f[3];           /* each lane's triangle and vertices, where n is 0 */
} FN(Corners);

/* How many lanes hold another triangle than the lane before: the distinct triangles
 * less one, or more (a triangle may come back). */
INLINE int FN(triangle_changes)(const intL t)
{
#if LW == 1
    return 0;
#else
#if LW == 16
    const intL before = (intL)(t.s0, t.s0, t.s12, t.s3456, t.s789a, t.sbcde);
#elif LW == 8
    const intL before = (intL)(t.s0, t.s0, t.s12, t.s3456);
#else
    const intL before = (intL)(t.s0, t.s0, t.s12);
#endif
    return -FN(hsum)(t != before);
#endif
}

/* The corners of the lanes' triangles t (all valid indices of faces). */
INLINE void FN(corners_of)(const intL t, __global const int *faces, FN(Corners) *k)
{
    if (FN(triangle_changes)(t) >= RUNS_MAX) {
        k->n = 0;
        k->t = t;
        for (int c = 0; c < 3; ++c)
            k->f[c] = FN(gather_int)(faces, 3 * t + c);
        return;
    }
    intL todo = (intL)(-1);
    int n = 0;
    do {
        const int u = FN(hmax)(SELECT((intL)(INT_MIN), t, todo));
        const intL lanes = t == u;
        k->tri[n] = u;
        for (int c = 0; c < 3; ++c)
            k->vertex[c][n] = faces[3 * u + c];
        k->lanes[n] = lanes;
        ++n;
        todo = todo & !lanes;
    } while (FN(any_lane)(todo));
    k->n = n;
}

/* Each lane's vertex at corner c (0, 1, 2) of its triangle. */
INLINE intL FN(corner_vertex)(const FN(Corners) *k, const int c)
{
    if (k->n == 0)
        return k->f[c];
    intL v = (intL)(k->vertex[c][0]);
    for (int j = 1; j < k->n; ++j)
        v = SELECT(v, (intL)(k->vertex[c][j]), k->lanes[j]);
    return v;
}

/* base[tri] of each lane's triangle (per-face data). */
INLINE intL FN(face_int)(__global const int *base, const FN(Corners) *k)
{
    if (k->n == 0)
        return FN(gather_int)(base, k->t);
    intL v = (intL)(base[k->tri[0]]);
    for (int j = 1; j < k->n; ++j)
        v = SELECT(v, (intL)(base[k->tri[j]]), k->lanes[j]);
    return v;
}

/* A vertex array's value at corner c (0, 1, 2) of each lane's triangle. */
INLINE floatL FN(corner1)(__global const float *base, const FN(Corners) *k, const int c)
{
    if (k->n == 0)
        return FN(gather)(base, k->f[c]);
    floatL v = (floatL)(base[k->vertex[c][0]]);
    for (int j = 1; j < k->n; ++j)
        v = SELECT(v, (floatL)(base[k->vertex[c][j]]), k->lanes[j]);
    return v;
}

/* The same for a vertex array of records. */
INLINE vec4L FN(corner4)(__global const float4 *base, const FN(Corners) *k, const int c)
{
    if (k->n == 0)
        return FN(gather4)(base, k->f[c]);
    const float4 r = base[k->vertex[c][0]];
    vec4L v = {(floatL)(r.x), (floatL)(r.y), (floatL)(r.z), (floatL)(r.w)};
    for (int j = 1; j < k->n; ++j) {
        const float4 s = base[k->vertex[c][j]];
        const intL m = k->lanes[j];
        v.x = SELECT(v.x, (floatL)(s.x), m);
        v.y = SELECT(v.y, (floatL)(s.y), m);
        v.z = SELECT(v.z, (floatL)(s.z), m);
        v.w = SELECT(v.w, (floatL)(s.w), m);
    }
    return v;
}

INLINE vec2L FN(corner2)(__global const float2 *base, const FN(Corners) *k, const int c)
{
    if (k->n == 0)
        return FN(gather2)(base, k->f[c]);
    const float2 r = base[k->vertex[c][0]];
    vec2L v = {(floatL)(r.x), (floatL)(r.y)};
    for (int j = 1; j < k->n; ++j) {
        const float2 s = base[k->vertex[c][j]];
        v.x = SELECT(v.x, (floatL)(s.x), k->lanes[j]);
        v.y = SELECT(v.y, (floatL)(s.y), k->lanes[j]);
    }
    return v;
}

/* corner4's for a vertex array of three floats (x, y, z at 3 i + 0, 1, 2). */
INLINE vec3L FN(corner3)(__global const float *base, const FN(Corners) *k, const int c)
{
    if (k->n == 0)
        return FN(gather3)(base, k->f[c]);
    __global const float *r = base + 3 * k->vertex[c][0];
    vec3L v = {(floatL)(r[0]), (floatL)(r[1]), (floatL)(r[2])};
    for (int j = 1; j < k->n; ++j) {
        __global const float *s = base + 3 * k->vertex[c][j];
        v.x = SELECT(v.x, (floatL)(s[0]), k->lanes[j]);
        v.y = SELECT(v.y, (floatL)(s[1]), k->lanes[j]);
        v.z = SELECT(v.z, (floatL)(s[2]), k->lanes[j]);
    }
    return v;
}

INLINE vec3L FN(xyz)(const vec4L v)
{
    vec3L r = {v.x, v.y, v.z};
    return r;
}

INLINE vec3L FN(splat3)(const float3 v)
{
    vec3L r = {(floatL)(v.x), (floatL)(v.y), (floatL)(v.z)};
    return r;
}

#if LW == 1
INLINE float3 float3_of(const vec3_1 v) { return (float3)(v.x, v.y, v.z); }
#endif

INLINE vec3L FN(add3)(const vec3L a, const vec3L b)
{
    vec3L r = {a.x + b.x, a.y + b.y, a.z + b.z};
    return r;
}

INLINE vec3L FN(sub3)(const vec3L a, const vec3L b)
{
    vec3L r = {a.x - b.x, a.y - b.y, a.z - b.z};
    return r;
}

INLINE vec3L FN(scale3)(const floatL s, const vec3L a)
{
    vec3L r = {s * a.x, s * a.y, s * a.z};
    return r;
}

INLINE floatL FN(dot3)(const vec3L a, const vec3L b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

INLINE vec3L FN(cross3)(const vec3L a, const vec3L b)
{
    vec3L r = {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
    return r;
}

/* a where the mask is clear, b where it is set. */
INLINE vec3L FN(select3)(const vec3L a, const vec3L b, const intL mask)
{
    vec3L r = {SELECT(a.x, b.x, mask), SELECT(a.y, b.y, mask), SELECT(a.z, b.z, mask)};
    return r;
}

/* The unit vector along v, 0 for 0. Lengths whose squares leave float32's normal
 * range (about 1e-19 to 1e19) are first scaled by their largest component, as
 * OpenCL's normalize does, so far lights and tiny faces still give unit vectors. */
INLINE vec3L FN(normalize3)(vec3L v)
{
    floatL d = FN(dot3)(v, v);
    const intL scale = !(d > 1e-36f && d < 1e36f);
    if (FN(any_lane)(scale)) {
        const floatL m = MAX_OF(MAX_OF(FN(abs_of)(v.x), FN(abs_of)(v.y)), FN(abs_of)(v.z));
        const floatL k = SELECT((floatL)(1.0f), 1.0f / m, scale && m > 0.0f && m < INFINITY);
        v = FN(scale3)(k, v);
        d = FN(dot3)(v, v);
    }
    return FN(scale3)(SELECT((floatL)(0.0f), FN(rsqrt_of)(d), d > 0.0f), v);
}

/* w0 a + w1 b + w2 c: an attribute at barycentric weights. */
INLINE vec3L FN(interp3)(const vec3L a, const vec3L b, const vec3L c, const floatL w0,
                         const floatL w1, const floatL w2)
{
    vec3L v = {w0 * a.x + w1 * b.x + w2 * c.x, w0 * a.y + w1 * b.y + w2 * c.y,
               w0 * a.z + w1 * b.z + w2 * c.z};
    return v;
}

INLINE vec4L FN(mix4)(const vec4L a, const vec4L b, const floatL t)
{
    vec4L v = {MIX(a.x, b.x, t), MIX(a.y, b.y, t), MIX(a.z, b.z, t), MIX(a.w, b.w, t)};
    return v;
}
