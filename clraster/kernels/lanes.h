/* Lane types by width W (1, 4, 8 or 16), for code written once over a lane type and
 * instantiated at several widths (lane_ops.h; as llvmpipe's lp_rast_tri_tmp.h is one
 * body included per width). Width 1 is plain scalars, so the one-pixel form of a
 * kernel is the same source as its VW-lane form, not a second hand-written body.
 *
 * Masks are what comparisons give: 0 / 1 for scalars, 0 / -1 per vector lane; SELECT
 * (inline_ops.h) and & | ! treat both alike. */
#ifndef CLRASTER_LANES_H
#define CLRASTER_LANES_H

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)

#define FLOAT_1 float
#define FLOAT_4 float4
#define FLOAT_8 float8
#define FLOAT_16 float16
#define INT_1 int
#define INT_4 int4
#define INT_8 int8
#define INT_16 int16
#define LONG_1 long
#define LONG_4 long4
#define LONG_8 long8
#define LONG_16 long16
#define CONVERT_FLOAT_1 convert_float
#define CONVERT_FLOAT_4 convert_float4
#define CONVERT_FLOAT_8 convert_float8
#define CONVERT_FLOAT_16 convert_float16
#define CONVERT_INT_1 convert_int
#define CONVERT_INT_4 convert_int4
#define CONVERT_INT_8 convert_int8
#define CONVERT_INT_16 convert_int16
#define AS_FLOAT_1 as_float
#define AS_FLOAT_4 as_float4
#define AS_FLOAT_8 as_float8
#define AS_FLOAT_16 as_float16
#define AS_INT_1 as_int
#define AS_INT_4 as_int4
#define AS_INT_8 as_int8
#define AS_INT_16 as_int16
#define UCHAR_1 uchar
#define UCHAR_4 uchar4
#define UCHAR_8 uchar8
#define UCHAR_16 uchar16
#define CONVERT_LONG_1 convert_long
#define CONVERT_LONG_4 convert_long4
#define CONVERT_LONG_8 convert_long8
#define CONVERT_LONG_16 convert_long16

/* W consecutive values at p + i W (vloadW; one value at width 1) and their store. */
#define LOAD_1(i, p) ((p)[i])
#define LOAD_4 vload4
#define LOAD_8 vload8
#define LOAD_16 vload16
#define STORE_1(v, i, p) ((p)[i] = (v))
#define STORE_4 vstore4
#define STORE_8 vstore8
#define STORE_16 vstore16

/* Lane k of v (k a component suffix: 0-9, a-f). */
#define LANE_1(v, k) (v)
#define LANE_4(v, k) (v).s##k
#define LANE_8(v, k) (v).s##k
#define LANE_16(v, k) (v).s##k

/* LANES_W(F): F of each lane's suffix, comma-separated; EACH_LANE_W(F): not. */
#define LANES_1(F) F(0)
#define LANES_4(F) F(0), F(1), F(2), F(3)
#define LANES_8(F) F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7)
#define LANES_16(F) F(0), F(1), F(2), F(3), F(4), F(5), F(6), F(7), F(8), F(9), F(a), F(b), \
                    F(c), F(d), F(e), F(f)
#define EACH_LANE_1(F) F(0)
#define EACH_LANE_4(F) F(0) F(1) F(2) F(3)
#define EACH_LANE_8(F) F(0) F(1) F(2) F(3) F(4) F(5) F(6) F(7)
#define EACH_LANE_16(F) F(0) F(1) F(2) F(3) F(4) F(5) F(6) F(7) F(8) F(9) F(a) F(b) F(c) \
                        F(d) F(e) F(f)
#define LANE_IDS_1 0
#define LANE_IDS_4 ((int4)(0, 1, 2, 3))
#define LANE_IDS_8 ((int8)(0, 1, 2, 3, 4, 5, 6, 7))
#define LANE_IDS_16 ((int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))

/* The same at the width LW of the instantiation being compiled (LW is defined
 * around each inclusion of a lane template; these expand where they are used). */
#define floatL CAT(FLOAT_, LW)
#define intL CAT(INT_, LW)
#define longL CAT(LONG_, LW)
#define ucharL CAT(UCHAR_, LW)
#define convert_floatL CAT(CONVERT_FLOAT_, LW)
#define convert_intL CAT(CONVERT_INT_, LW)
#define convert_longL CAT(CONVERT_LONG_, LW)
#define as_floatL CAT(AS_FLOAT_, LW)
#define as_intL CAT(AS_INT_, LW)
#define LOADL CAT(LOAD_, LW)
#define STOREL CAT(STORE_, LW)
#define LANEL(v, k) CAT(LANE_, LW)(v, k)
#define LANESL(F) CAT(LANES_, LW)(F)
#define EACH_LANEL(F) CAT(EACH_LANE_, LW)(F)
#define LANE_IDSL CAT(LANE_IDS_, LW)
/* A function or type of this width: FN(gather) is gather_1, gather_8, ... */
#define FN(name) CAT(name, CAT(_, LW))
#define vec2L FN(vec2)
#define vec3L FN(vec3)
#define vec4L FN(vec4)

#endif
