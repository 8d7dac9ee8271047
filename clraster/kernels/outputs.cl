/* Output channels beside colour (render(..., outputs=...)), each from the
 * visibility-buffer sample nearest the pixel centre (the sample the resolve takes id
 * and depth from): one body (outputs_lanes.h) compiled at two widths, write_outputs a
 * pixel per work-item (GPUs) and write_outputs_vec VW pixels per work-item (CPUs).
 *
 * Build options: OUT_TRI_ID, OUT_DEPTH (supersampled frames: the centre sample's),
 * OUT_MESH_ID, OUT_NORMAL, OUT_POSITION, OUT_UV, OUT_BARY, OUT_VIEW_DEPTH for the
 * channels asked; SMOOTH_NORMALS when the shading interpolates
 * vertex normals (Gouraud, Phong; flat shading's normal is the face's);
 * PIXEL_MAPPING when some textured material maps its coordinates per pixel; VW for
 * the vector kernel. */
#include "lanes.h"
#include "interpolate.h"
#ifdef PIXEL_MAPPING
#include "mapping.h"
#endif
/* Supersampled colour box-filtered to pixels. */
__kernel void resolve_color(__global const float4 *color_in, const int factor, const int width,
                            const int height, __global float4 *color_out)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    const int wide = width * factor;
    float4 sum = (float4)(0.0f);
    for (int j = 0; j < factor; ++j)
        for (int i = 0; i < factor; ++i)
            sum += color_in[(y * factor + j) * wide + x * factor + i];
    color_out[y * width + x] = sum / (float)(factor * factor);
}

#ifdef PIXEL_MAPPING
/* A pixel's texture coordinates where its material maps them per pixel (mapping
 * `map`, or -1: the interpolated `st` as they are): faces f, weights w. */
INLINE float2 mapped_uv(const int3 f, const float3 w, const int map, const float2 st,
                        __global const float *obj_positions, __global const float *obj_normals,
                        __global const float4 *mappings, __global const int4 *mapping_kinds)
{
    if (map < 0)
        return st;
    dvec3 op, on;
    op.v = interp3(obj_positions, f, w);
    on.v = interp3(obj_normals, f, w);
    op.dx = op.dy = on.dx = on.dy = (float3)(0.0f);  /* no derivatives needed */
    float2 unused_dx, unused_dy;
    return map_pixel(mappings + MAPPING_ROWS * map, mapping_kinds[map].xy, op, dv_normalize(on),
                     &unused_dx, &unused_dy);
}
#endif

/* Both forms' parameters. */
#define OUTPUTS_PARAMS \
    __global const int *tri_id, __global const float2 *bary, __global const float *depth, \
    const int factor, const int width, const int n_pixels, \
    __global const int *faces, __global const int *face_mesh, \
    __global const float4 *positions, __global const float4 *normals, const float4 eye, \
    __global const float2 *uvs, __global const int4 *mat_texture, \
    __global const float *obj_positions, __global const float *obj_normals, \
    __global const float4 *mappings, __global const int4 *mapping_kinds, \
    __global const float *vertex_view_depth, \
    __global int *tri_id_out, __global float *depth_out, __global int *mesh_id_out, \
    __global float *normal_out, __global float *position_out, __global float2 *uv_out, \
    __global float2 *bary_out, __global float *view_depth_out

#define LW 1
#include "lane_ops.h"
#define OUTPUTS_KERNEL write_outputs
#include "outputs_lanes.h"
#undef OUTPUTS_KERNEL
#undef LW

#if defined(VW) && VW > 1
#define LW VW
#include "lane_ops.h"
#define OUTPUTS_KERNEL write_outputs_vec
#include "outputs_lanes.h"
#undef OUTPUTS_KERNEL
#undef LW
#endif

/* clraster.interpolate: C floats per vertex, perspective-correct at every pixel of a
 * visibility buffer (its weights are), 0 where no triangle covers the pixel. */
__kernel void interpolate_attributes(__global const int *tri_id, __global const float2 *bary,
                                     __global const int *faces,
                                     __global const float *attributes, const int channels,
                                     const int n_pixels, __global float *out)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    const int t = tri_id[p];
    if (t < 0) {
        for (int c = 0; c < channels; ++c)
            out[p * channels + c] = 0.0f;
        return;
    }
    const int3 f = vload3(t, faces);
    const float2 b12 = bary[p];
    const float3 w = (float3)(1.0f - b12.x - b12.y, b12.x, b12.y);
    for (int c = 0; c < channels; ++c)
        out[p * channels + c] = w.x * attributes[f.x * channels + c]
                              + w.y * attributes[f.y * channels + c]
                              + w.z * attributes[f.z * channels + c];
}
