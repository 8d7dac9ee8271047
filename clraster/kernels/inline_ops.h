/* Inlining forced, and min, max, clamp and select as plain operators, for hot loops. PoCL 3.0 (LLVM 14)
 * keeps its builtin library's functions out of line when the host CPU's target
 * features differ from the library build's (a skylake-avx512 library on an Ice Lake
 * host: every min, any or select was a call, vector registers spilled around it);
 * operators compile to the instructions themselves on every OpenCL. */
#ifndef CLRASTER_INLINE_OPS_H
#define CLRASTER_INLINE_OPS_H

/* Functions the compiler must inline (PoCL left small helpers as calls, too). */
#define INLINE inline __attribute__((always_inline))

#define MIN_OF(a, b) ((a) < (b) ? (a) : (b))
#define MAX_OF(a, b) ((a) > (b) ? (a) : (b))
#define CLAMP_TO(x, lo, hi) MIN_OF(MAX_OF(x, lo), hi)
/* select(a, b, mask): b where the mask holds (for vectors: the lane's sign bit). */
#define SELECT(a, b, mask) ((mask) ? (b) : (a))
/* mix as the OpenCL specification defines it. */
#define MIX(a, b, t) ((a) + ((b) - (a)) * (t))
/* OpenCL 1.2's atomic_add and atomic_inc (relaxed: atomic, in no order) as the
 * compiler's own builtin where it is clang: PoCL calls its library's out of line on a
 * CPU whose features differ from the library build's (Zen 1 against its Haswell
 * build), the vector registers saved around each lock-prefixed add. */
/* PREFETCH(p): a hint to bring the cache line at p in (clang's prefetch, which waits
 * for nothing and cannot fault); nothing on other compilers. */
#ifdef __clang__
#define ATOMIC_ADD(p, v) __atomic_fetch_add((p), (v), __ATOMIC_RELAXED)
#define PREFETCH(p) __builtin_prefetch(p)
#else
#define ATOMIC_ADD(p, v) atomic_add((p), (v))
#define PREFETCH(p) ((void)0)
#endif
#define ATOMIC_INC(p) ATOMIC_ADD(p, 1)
/* LANE_REDUCTIONS where the compiler has clang's vector reductions: a mask's "any" and
 * "all", a vector's sum and largest lane as one each (lane_ops.h; a mask's "any" had
 * been a halving tree of extracts and shuffles: the bunny's raster at 1920x1080,
 * msaa 4, 10% faster with the builtin, twelve layers of overdraw 11%). */
#if defined(__has_builtin) && !defined(LANE_OPERATORS)  /* the operators forced: tests */
#if __has_builtin(__builtin_reduce_or) && __has_builtin(__builtin_reduce_and) \
    && __has_builtin(__builtin_reduce_add) && __has_builtin(__builtin_reduce_max)
#define LANE_REDUCTIONS
#endif
#endif
/* isnan and isfinite as masks (-1 true in vector lanes). */
#define IS_NAN(x) ((x) != (x))
#define IS_FINITE(x) ((x) - (x) == 0.0f)

#endif
