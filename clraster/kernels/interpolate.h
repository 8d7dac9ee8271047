/* Per-vertex attributes read and interpolated at a point of a triangle (faces f,
 * weights w), shared by the shading and the output-channel kernels. */
#ifndef CLRASTER_INTERPOLATE_H
#define CLRASTER_INTERPOLATE_H
#include "inline_ops.h"

INLINE float3 load3(__global const float *a, const int i) { return vload3(i, a); }

INLINE float3 interp3(__global const float *a, const int3 f, const float3 w)
{
    return w.x * load3(a, f.x) + w.y * load3(a, f.y) + w.z * load3(a, f.z);
}

INLINE float2 interp2(__global const float2 *a, const int3 f, const float3 w)
{
    return w.x * a[f.x] + w.y * a[f.y] + w.z * a[f.z];
}

INLINE float interp1(__global const float *a, const int3 f, const float3 w)
{
    return w.x * a[f.x] + w.y * a[f.y] + w.z * a[f.z];
}

#endif
