/* Output channels beside colour (render(..., outputs=...)), one work-item per output
 * pixel, each from the visibility-buffer sample nearest the pixel centre (the sample
 * the resolve takes id and depth from).
 *
 * Build options: OUT_TRI_ID, OUT_DEPTH (supersampled frames: the centre sample's),
 * OUT_MESH_ID, OUT_NORMAL, OUT_POSITION, OUT_UV, OUT_BARY, OUT_VIEW_DEPTH for the
 * channels asked; SMOOTH_NORMALS when the shading interpolates
 * vertex normals (Gouraud, Phong; flat shading's normal is the face's);
 * PIXEL_MAPPING when some textured material maps its coordinates per pixel. */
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

__kernel void write_outputs(__global const int *tri_id, __global const float2 *bary,
                            __global const float *depth, const int factor, const int width, const int height,
                            __global const int *faces, __global const int *face_mesh,
                            __global const float *positions, __global const float *normals,
                            const float4 eye, __global const float2 *uvs,
                            __global const int4 *mat_texture,
                            __global const float *obj_positions,
                            __global const float *obj_normals,
                            __global const float4 *mappings,
                            __global const int4 *mapping_kinds,
                            __global const float *vertex_view_depth,
                            __global int *tri_id_out, __global float *depth_out,
                            __global int *mesh_id_out, __global float *normal_out,
                            __global float *position_out, __global float2 *uv_out,
                            __global float2 *bary_out, __global float *view_depth_out)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    const int p = y * width + x;
    const int sample = (y * factor + factor / 2) * (width * factor) + x * factor + factor / 2;
    const int t = tri_id[sample];
#ifdef OUT_TRI_ID
    tri_id_out[p] = t;
#endif
#ifdef OUT_DEPTH
    depth_out[p] = depth[sample];
#endif
    if (t < 0) {
#ifdef OUT_MESH_ID
        mesh_id_out[p] = -1;
#endif
#ifdef OUT_NORMAL
        vstore3((float3)(0.0f), p, normal_out);
#endif
#ifdef OUT_POSITION
        vstore3((float3)(0.0f), p, position_out);
#endif
#ifdef OUT_UV
        uv_out[p] = (float2)(0.0f);
#endif
#ifdef OUT_BARY
        bary_out[p] = (float2)(0.0f);
#endif
#ifdef OUT_VIEW_DEPTH
        view_depth_out[p] = INFINITY;
#endif
        return;
    }
    const int3 f = vload3(t, faces);
    const float2 b12 = bary[sample];
    const float3 w = (float3)(1.0f - b12.x - b12.y, b12.x, b12.y);
#ifdef OUT_MESH_ID
    mesh_id_out[p] = face_mesh[t];
#endif
#if defined(OUT_NORMAL) || defined(OUT_POSITION)
    const float3 p0 = load3(positions, f.x), p1 = load3(positions, f.y),
                 p2 = load3(positions, f.z);
    const float3 pos = w.x * p0 + w.y * p1 + w.z * p2;
#endif
#ifdef OUT_POSITION
    vstore3(pos, p, position_out);
#endif
#ifdef OUT_NORMAL
    const float3 face_n = normalize(cross(p1 - p0, p2 - p0));
#ifdef SMOOTH_NORMALS
    float3 n = interp3(normals, f, w);
    const float len = length(n);
    n = len > 1e-12f ? n / len : face_n;  /* cancelling vertex normals: as the shader does */
#else
    float3 n = face_n;
#endif
    /* the side the camera sees, as lighting takes it */
    vstore3(dot(face_n, eye.xyz - pos) < 0.0f ? -n : n, p, normal_out);
#endif
#ifdef OUT_UV
    float2 st = interp2(uvs, f, w);
#ifdef PIXEL_MAPPING
    const int map = mat_texture[face_mesh[t]].z;
    if (map >= 0) {
        dvec3 op, on;
        op.v = interp3(obj_positions, f, w);
        on.v = interp3(obj_normals, f, w);
        op.dx = op.dy = on.dx = on.dy = (float3)(0.0f);  /* no derivatives needed */
        float2 unused_dx, unused_dy;
        st = map_pixel(mappings + MAPPING_ROWS * map, mapping_kinds[map].xy, op, dv_normalize(on),
                       &unused_dx, &unused_dy);
    }
#endif
    uv_out[p] = st;
#endif
#ifdef OUT_BARY
    bary_out[p] = b12;
#endif
#ifdef OUT_VIEW_DEPTH
    view_depth_out[p] = interp1(vertex_view_depth, f, w);
#endif
}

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
