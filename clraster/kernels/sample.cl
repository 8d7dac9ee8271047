/* clraster.sample(): the kernels' own sampler (the shading kernels' one-pixel width)
 * on K points. */
#define LW 1
#include "lane_ops.h"
#include "texture.h"

__kernel void sample_points(__global const TEXEL *texels, __global const int4 *levels,
                            const int4 tex, __global const float2 *st,
                            __global const float2 *dst_dx, __global const float2 *dst_dy,
                            const int count, const float max_aniso, const float lod_bias,
                            __global float4 *out)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const float2 s = st[i], dx = dst_dx[i], dy = dst_dy[i];
    const vec4_1 c = sample_texture_1(texels, levels, tex, s.x, s.y, dx.x, dx.y, dy.x, dy.y,
                                      TEX_FILTER, max_aniso, lod_bias);
    out[i] = (float4)(c.x, c.y, c.z, c.w);
}

#include "mapping.h"

/* clraster.mapping.map_on_device(): the per-pixel mapping on K points, with the
 * derivatives of position and normal along two screen axes given. */
__kernel void map_points(__global const float4 *mapping, const int4 kind,
                         __global const float *p, __global const float *dp_dx,
                         __global const float *dp_dy, __global const float *n,
                         __global const float *dn_dx, __global const float *dn_dy,
                         const int count, __global float2 *st, __global float2 *dst_dx,
                         __global float2 *dst_dy)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    dvec3 pos, nrm;
    pos.v = vload3(i, p);
    pos.dx = vload3(i, dp_dx);
    pos.dy = vload3(i, dp_dy);
    nrm.v = vload3(i, n);
    nrm.dx = vload3(i, dn_dx);
    nrm.dy = vload3(i, dn_dy);
    float2 dx, dy;
    st[i] = map_pixel(mapping, kind.xy, pos, nrm, &dx, &dy);
    dst_dx[i] = dx;
    dst_dy[i] = dy;
}
