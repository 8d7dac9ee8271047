/* The vertex stage and the clip stage's common case on the device, one work-item per
 * vertex: world to clip space and, where every vertex lies inside the clip planes,
 * the snap to fixed point (frame/clip.py's _project_inside). The arithmetic is
 * frame/vertex.py's and frame/clip.py's, operation for operation in float64 and
 * unfused, so the results are theirs bit for bit. `outside` counts the vertices
 * outside some clip plane (near, w > 0, the guard band): where it is not zero the
 * host clips instead and these outputs are unused. */
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#pragma OPENCL FP_CONTRACT OFF

#include "inline_ops.h"
#include "modes.h"  /* DEPTH_CAP, ScreenVertex */

/* frame/clip.py's MIN_W: points must lie strictly in front of the eye. */
#define MIN_W 1e-20

/* rint (numpy's rint: halves to even) by adding and taking away 2^52, exact for
 * |v| < 2^52 in the default rounding mode (here |v| < 2^26, the guard band), without
 * the library call PoCL leaves in place (inline_ops.h says why). */
INLINE double round_even(const double v)
{
    const double big = 4503599627370496.0;  /* 2^52 */
    return v >= 0.0 ? (v + big) - big : (v - big) + big;
}

__kernel void project_vertices(__global const double *positions, const double16 m,
                               const int count, const double guard_x, const double guard_y,
                               const double scale_x, const double scale_y,
                               __global float4 *clip, __global ScreenVertex *screen,
                               volatile __global int *outside)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const double px = positions[3 * i], py = positions[3 * i + 1], pz = positions[3 * i + 2];
    /* vertex.to_clip: row r of the view-projection matrix, summed left to right. */
    const double x = px * m.s0 + py * m.s1 + pz * m.s2 + m.s3;
    const double y = px * m.s4 + py * m.s5 + pz * m.s6 + m.s7;
    const double z = px * m.s8 + py * m.s9 + pz * m.sa + m.sb;
    const double w = px * m.sc + py * m.sd + pz * m.se + m.sf;
    clip[i] = (float4)((float)x, (float)y, (float)z, (float)w);
    /* clip._all_inside, one vertex (false for NaN) */
    if (!(w >= MIN_W && z + w >= 0.0 && (x < 0.0 ? -x : x) <= guard_x * w
          && (y < 0.0 ? -y : y) <= guard_y * w)) {
        ATOMIC_INC(outside);
        return;
    }
    /* clip._project_inside */
    const double rw = 1.0 / w;
    __global ScreenVertex *v = &screen[i];
    v->x = (int)round_even((x * rw + 1.0) * scale_x);
    v->y = (int)round_even((1.0 - y * rw) * scale_y);
    const double d = z * rw * 0.5 + 0.5;
    const double depth = d < DEPTH_CAP ? d : DEPTH_CAP;  /* clip.DEPTH_CAP */
    const float hi = (float)depth;
    v->depth_hi = hi;
    v->depth_lo = (float)(depth - hi);
    v->inv_w = (float)rw;
}
