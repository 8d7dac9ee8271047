/* The shading body over lanes of width LW (a template, shade.cl includes it once per
 * width after lane_ops.h, lighting.h and texture.h): kernel SHADE_KERNEL shades LW
 * consecutive pixels of the visibility buffer per work-item. Each lane gathers its own
 * triangle's vertices (lanes may lie on different triangles and materials); empty
 * lanes are masked and take the background. Interpolation over polygons and the
 * per-pixel mappings run a pixel at a time (the width-1 functions): a vector whose
 * lanes need them, or lie on several materials, textures lane by lane. */

/* A lighting record's colour on every lane: with a texture albedo * diffuse +
 * specular, else the stored colour. */
INLINE vec3L FN(lit_record)(__global const float *lit, const intL i, const vec3L albedo)
{
#ifdef TEXTURED
    const vec3L d = FN(gather3)(lit, 2 * i), s = FN(gather3)(lit, 2 * i + 1);
    vec3L c = {albedo.x * d.x + s.x, albedo.y * d.y + s.y, albedo.z * d.z + s.z};
    return c;
#else
    return FN(gather3)(lit, i);
#endif
}

#ifdef PIXEL_LIST
/* The NDC point of each lane's pixel centre (the lanes' listed pixels pix). */
INLINE vec2L FN(pixel_ndc)(const intL pix, const int width, const float2 ndc_per_pixel)
{
    intL row, col;
    FN(rows_cols_of)(pix, width, &row, &col);
    vec2L ndc = {(convert_floatL(col) + 0.5f) * ndc_per_pixel.x - 1.0f,
                 1.0f + (convert_floatL(row) + 0.5f) * ndc_per_pixel.y};
    return ndc;
}
#else
/* The NDC point of each lane's pixel centre (LW consecutive pixels from p0). */
INLINE vec2L FN(pixel_ndc)(const int p0, const int width, const float2 ndc_per_pixel)
{
    intL col = p0 % width + LANE_IDSL, row = (intL)(p0 / width);
    while (FN(any_lane)(col >= width)) {
        const intL wrap = col >= width;
        col = SELECT(col, col - width, wrap);
        row = SELECT(row, row + 1, wrap);
    }
    vec2L ndc = {(convert_floatL(col) + 0.5f) * ndc_per_pixel.x - 1.0f,
                 1.0f + (convert_floatL(row) + 0.5f) * ndc_per_pixel.y};
    return ndc;
}
#endif

#if defined(TEXTURED) || defined(CENTROID_OF)
/* Screen-space derivatives of the weights (w0, w1, w2) the visibility buffer holds,
 * for triangles with clip-space vertices a, b, c at NDC point ndc: d/dx into *ddx,
 * d/dy into *ddy. Perspective-correct weights are 2D-homogeneous (the rows r_i of
 * adj(V) give b_i ~ r_i . (x, y, 1)), valid for vertices behind the eye too;
 * screen-space weights (`screen`) are affine, constant over a triangle, where every
 * vertex lies in front of the eye and the triangle has area on screen. */
INLINE void FN(weight_derivatives)(const vec4L a, const vec4L b, const vec4L c,
                                   const vec2L ndc, const float2 ndc_per_pixel,
                                   const floatL w0, const floatL w1, const floatL w2,
                                   const bool screen, vec3L *ddx, vec3L *ddy)
{
    /* rows of adj(V): r0 = v1 x v2, r1 = v2 x v0, r2 = v0 x v1 over (x, y, w) */
    const floatL r0x = b.y * c.w - b.w * c.y, r0y = b.w * c.x - b.x * c.w,
                 r0z = b.x * c.y - b.y * c.x;
    const floatL r1x = c.y * a.w - c.w * a.y, r1y = c.w * a.x - c.x * a.w,
                 r1z = c.x * a.y - c.y * a.x;
    const floatL r2x = a.y * b.w - a.w * b.y, r2y = a.w * b.x - a.x * b.w,
                 r2z = a.x * b.y - a.y * b.x;
    const floatL sum = (r0x * ndc.x + r0y * ndc.y + r0z) + (r1x * ndc.x + r1y * ndc.y + r1z)
                     + (r2x * ndc.x + r2y * ndc.y + r2z);
    const floatL inv = SELECT((floatL)(0.0f), 1.0f / sum, sum != 0.0f);
    const floatL sx = r0x + r1x + r2x, sy = r0y + r1y + r2y;
    const floatL kx = inv * ndc_per_pixel.x, ky = inv * ndc_per_pixel.y;
    vec3L dx = {(r0x - w0 * sx) * kx, (r1x - w1 * sx) * kx, (r2x - w2 * sx) * kx};
    vec3L dy = {(r0y - w0 * sy) * ky, (r1y - w1 * sy) * ky, (r2y - w2 * sy) * ky};
    if (screen) {
        const floatL px0 = a.x / a.w, py0 = a.y / a.w;
        const floatL e1x = b.x / b.w - px0, e1y = b.y / b.w - py0;
        const floatL e2x = c.x / c.w - px0, e2y = c.y / c.w - py0;
        const floatL det = e1x * e2y - e1y * e2x;
        const intL affine = (a.w > 0.0f) & (b.w > 0.0f) & (c.w > 0.0f) & (det != 0.0f);
        /* (b1, b2) = [e1 e2]^-1 (p - p0) */
        const floatL qx = ndc_per_pixel.x / det, qy = ndc_per_pixel.y / det;
        const floatL b1x = e2y * qx, b2x = -e1y * qx, b1y = -e2x * qy, b2y = e1x * qy;
        const vec3L sdx = {-(b1x + b2x), b1x, b2x}, sdy = {-(b1y + b2y), b1y, b2y};
        dx = FN(select3)(dx, sdx, affine);
        dy = FN(select3)(dy, sdy, affine);
    }
    *ddx = dx;
    *ddy = dy;
}
#endif

#ifdef CENTROID_OF
/* Multisampling (frame/msaa.py): where a plane's pixel is shaded for the lane's
 * triangle t, from the pixel centre in pixels (x, y down): the centre where all
 * CENTROID_OF samples see t, else the centroid of those that do. Both lie inside t's
 * footprint on screen (convex, clipped or not), so nothing is extrapolated past an
 * edge as shading at the centre would be; and a pixel inside one triangle is shaded
 * where a frame without multisampling shades it (at the plane's own sample instead,
 * the whole image moved by sample 0's offset, 0.4 pixel at msaa 4). */
INLINE void FN(centroid_offset)(const intL *sample_ids, const intL t, floatL *ox, floatL *oy)
{
    const int sample_dx[CENTROID_OF] = {SAMPLE_TABLE(DX, CENTROID_OF)};
    const int sample_dy[CENTROID_OF] = {SAMPLE_TABLE(DY, CENTROID_OF)};
    const floatL zero = (floatL)(0.0f);
    floatL sum_x = zero, sum_y = zero, seen = zero;
    for (int s = 0; s < CENTROID_OF; ++s) {
        const intL sees = sample_ids[s] == t;
        sum_x += SELECT(zero, (floatL)((float)sample_dx[s]), sees);
        sum_y += SELECT(zero, (floatL)((float)sample_dy[s]), sees);
        seen += SELECT(zero, (floatL)(1.0f), sees);
    }
    const intL every = seen == (float)CENTROID_OF;
    const floatL scale = 1.0f / (SUBPIXEL * MAX_OF(seen, (floatL)(1.0f)));
    *ox = SELECT(sum_x * scale, zero, every);
    *oy = SELECT(sum_y * scale, zero, every);
}

/* The share of each lane's pixel's samples that see t (in `seen`) and that see
 * nothing (in `empty`): the weights the pixel's colour takes for t's and for the
 * background (multisampling's resolve, done as the planes are shaded). */
INLINE void FN(sample_shares)(const intL *sample_ids, const intL t, floatL *seen,
                              floatL *empty)
{
    const floatL zero = (floatL)(0.0f), share = (floatL)(1.0f / CENTROID_OF);
    *seen = zero;
    *empty = zero;
    for (int s = 0; s < CENTROID_OF; ++s) {
        *seen += SELECT(zero, share, sample_ids[s] == t);
        *empty += SELECT(zero, share, sample_ids[s] < 0);
    }
}

#ifdef CENTROID_SOLVED
/* The perspective-correct weights (w1, w2) of the lane's triangle (clip-space vertices
 * a, b, c) at its centroid (centroid_offset) from the pixel centre at NDC point ndc:
 * b_i ~ r_i . (x, y, 1) with the rows r_i of adj(V), as weight_derivatives (valid for
 * vertices behind the eye too): for the planes whose weights the raster did not write
 * (RasterKey.sample_weights). */
INLINE void FN(solve_at_centroid)(const intL *sample_ids, const intL t, const vec4L a,
                                  const vec4L b, const vec4L c, const vec2L ndc,
                                  const float2 ndc_per_pixel, floatL *w1, floatL *w2)
{
    floatL ox, oy;
    FN(centroid_offset)(sample_ids, t, &ox, &oy);
    const floatL x = ndc.x + ox * ndc_per_pixel.x, y = ndc.y + oy * ndc_per_pixel.y;
    const floatL e0 = (b.y * c.w - b.w * c.y) * x + (b.w * c.x - b.x * c.w) * y
                      + (b.x * c.y - b.y * c.x);
    const floatL e1 = (c.y * a.w - c.w * a.y) * x + (c.w * a.x - c.x * a.w) * y
                      + (c.x * a.y - c.y * a.x);
    const floatL e2 = (a.y * b.w - a.w * b.y) * x + (a.w * b.x - a.x * b.w) * y
                      + (a.x * b.y - a.y * b.x);
    const floatL sum = e0 + e1 + e2;
    const floatL inv = SELECT((floatL)(0.0f), 1.0f / sum, sum != 0.0f);
    *w1 = e1 * inv;
    *w2 = e2 * inv;
}
#else
/* The weights (w1, w2) a plane stores at its own sample (plane_sample) moved to the
 * lane's centroid (centroid_offset) along their derivatives: exact for screen-space
 * weights, and for perspective-correct ones to second order in a move under a pixel. */
INLINE void FN(move_to_centroid)(const intL *sample_ids, const int plane_sample,
                                 const intL t, const vec4L a, const vec4L b, const vec4L c,
                                 const vec2L ndc, const float2 ndc_per_pixel,
                                 const bool screen, floatL *w1, floatL *w2)
{
    const int sample_dx[CENTROID_OF] = {SAMPLE_TABLE(DX, CENTROID_OF)};
    const int sample_dy[CENTROID_OF] = {SAMPLE_TABLE(DY, CENTROID_OF)};
    floatL ox, oy;
    FN(centroid_offset)(sample_ids, t, &ox, &oy);
    ox -= (float)sample_dx[plane_sample] * (1.0f / SUBPIXEL);
    oy -= (float)sample_dy[plane_sample] * (1.0f / SUBPIXEL);
    vec3L ddx, ddy;
    FN(weight_derivatives)(a, b, c, ndc, ndc_per_pixel, 1.0f - *w1 - *w2, *w1, *w2, screen,
                           &ddx, &ddy);
    *w1 += ddx.y * ox + ddy.y * oy;
    *w2 += ddx.z * ox + ddy.z * oy;
}
#endif
#endif

#ifdef TEXTURED
/* The texture factor of lanes on one textured material with per-vertex coordinates:
 * coordinates and their derivatives interpolated, then the material's filter. */
INLINE vec3L FN(vertex_uv_texture)(__global const TEXEL *texels,
                                   __global const int4 *tex_levels, const int4 tex,
                                   const int filter, const float4 sampling,
                                   const vec2L t0, const vec2L t1, const vec2L t2,
                                   const floatL w0, const floatL w1, const floatL w2,
                                   const vec3L dw_dx, const vec3L dw_dy)
{
    const vec4L c = FN(sample_texture)(
        texels, tex_levels, tex, w0 * t0.x + w1 * t1.x + w2 * t2.x,
        w0 * t0.y + w1 * t1.y + w2 * t2.y,
        dw_dx.x * t0.x + dw_dx.y * t1.x + dw_dx.z * t2.x,
        dw_dx.x * t0.y + dw_dx.y * t1.y + dw_dx.z * t2.y,
        dw_dy.x * t0.x + dw_dy.y * t1.x + dw_dy.z * t2.x,
        dw_dy.x * t0.y + dw_dy.y * t1.y + dw_dy.z * t2.y, filter, sampling.x, sampling.y);
    return FN(xyz)(c);
}

#ifndef TEXTURE_FILTER_OF
/* The filter of a material's texture row: the build's one filter where it has one. */
#ifdef TEX_FILTER
#define TEXTURE_FILTER_OF(mt) TEX_FILTER
#else
#define TEXTURE_FILTER_OF(mt) ((mt).y)
#endif
#endif

/* A tangent-space normal from a normal map's texel: 2 c - 1, x and y times `scale`
 * (glTF's normalTexture.scale); the frame normalizes it. */
INLINE vec3L FN(map_normal)(const vec3L texel, const floatL scale)
{
    vec3L n = {(2.0f * texel.x - 1.0f) * scale, (2.0f * texel.y - 1.0f) * scale,
               2.0f * texel.z - 1.0f};
    return n;
}

#if LW == 1
/* What the textures give pixel p on triangle t of material mat, at weights (b1, b2) of
 * its vertices 1 and 2 (the lane's, as the vector's other terms use): the return value is the
 * albedo factor (1 where the material has no base texture), coordinates interpolated or
 * mapped per pixel, their derivatives from the weights', a filtered lookup. With
 * SURFACE_MAPS also the tangent-space normal of a normal map (*normal_mapped set where
 * there is one) and the emissive texture's factor (left as they are where none). */
INLINE vec3_1 texture_at_pixel(const int p, const int t, const int mat, const int width,
                               const float2 ndc_per_pixel, __global const int *faces,
                               const float b1, const float b2, __global const TEXEL *texels,
                               __global const int4 *tex_levels,
                               __global const int4 *textures, __global const int4 *mat_texture,
                               __global const float4 *mat_sampling,
                               __global const float2 *uvs, __global const float *obj_positions,
                               __global const float *obj_normals, __global const float4 *clip,
                               __global const float4 *mappings,
                               __global const int4 *mapping_kinds, const bool screen,
                               __global const int4 *mat_maps,
                               __global const float4 *mat_emission, vec3_1 *tangent_normal,
                               vec3_1 *emitted, int *normal_mapped)
{
    const int4 mt = mat_texture[mat];
#ifdef SURFACE_MAPS
    const int4 mm = mat_maps[mat];
    if (mt.x < 0 && mm.x < 0 && mm.y < 0)
        return splat3_1((float3)(1.0f));
#else
    if (mt.x < 0)
        return splat3_1((float3)(1.0f));
#endif
    const int3 f = vload3(t, faces);
    const float3 w = (float3)(1.0f - b1 - b2, b1, b2);
    vec3_1 dw_dx, dw_dy;
    weight_derivatives_1(gather4_1(clip, f.x), gather4_1(clip, f.y), gather4_1(clip, f.z),
                         pixel_ndc_1(p, width, ndc_per_pixel), ndc_per_pixel, w.x, w.y, w.z,
                         screen, &dw_dx, &dw_dy);
    const float4 ms = mat_sampling[mat];
#ifdef PIXEL_MAPPING
    if (mt.z >= 0) {  /* a mapped material has no other maps (Material checks) */
        const float3 wx = (float3)(dw_dx.x, dw_dx.y, dw_dx.z);
        const float3 wy = (float3)(dw_dy.x, dw_dy.y, dw_dy.z);
        dvec3 pos, nrm;
        pos.v = interp3(obj_positions, f, w);
        pos.dx = interp3(obj_positions, f, wx);
        pos.dy = interp3(obj_positions, f, wy);
        nrm.v = interp3(obj_normals, f, w);
        nrm.dx = interp3(obj_normals, f, wx);
        nrm.dy = interp3(obj_normals, f, wy);
        float2 dst_dx, dst_dy;
        const float2 st = map_pixel(mappings + MAPPING_ROWS * mt.z, mapping_kinds[mt.z].xy,
                                    pos, dv_normalize(nrm), &dst_dx, &dst_dy);
        return xyz_1(sample_texture_1(texels, tex_levels, textures[mt.x], st.x, st.y,
                                      dst_dx.x, dst_dx.y, dst_dy.x, dst_dy.y,
                                      TEXTURE_FILTER_OF(mt), ms.x, ms.y));
    }
#endif
#ifdef VERTEX_UV
    const vec2_1 uv0 = gather2_1(uvs, f.x), uv1 = gather2_1(uvs, f.y), uv2 = gather2_1(uvs, f.z);
#ifdef NORMAL_MAP
    if (mm.x >= 0) {
        *tangent_normal = map_normal_1(vertex_uv_texture_1(
            texels, tex_levels, textures[mm.x], TEXTURE_FILTER_OF(mt), ms, uv0, uv1, uv2,
            w.x, w.y, w.z, dw_dx, dw_dy), mat_emission[mat].w);
        *normal_mapped = -1;
    }
#endif
#ifdef EMISSIVE_MAP
    if (mm.y >= 0)
        *emitted = vertex_uv_texture_1(texels, tex_levels, textures[mm.y], TEXTURE_FILTER_OF(mt),
                                       ms, uv0, uv1, uv2, w.x, w.y, w.z, dw_dx, dw_dy);
#endif
    if (mt.x >= 0)
        return vertex_uv_texture_1(texels, tex_levels, textures[mt.x], TEXTURE_FILTER_OF(mt),
                                   ms, uv0, uv1, uv2, w.x, w.y, w.z, dw_dx, dw_dy);
#endif
    return splat3_1((float3)(1.0f));
}
#endif
#endif

#if LW == 1 && defined(POLYGON_WEIGHTS)
/* The corners (vertices) of the polygon triangle t belongs to and their weights at
 * pixel p; its own three with weights w where a corner lies behind the eye. */
INLINE int polygon_corners_at(const int p, const int t, const int3 f, const float3 w,
                              const int width, const float2 ndc_per_pixel,
                              __global const int *face_polygon,
                              __global const int *polygon_offsets,
                              __global const int *polygon_corners,
                              __global const float4 *clip, int *vertex, float *weight)
{
    const int poly = face_polygon[t];
    const int first = polygon_offsets[poly];
    const int n = min(polygon_offsets[poly + 1] - first, MAX_POLYGON_CORNERS);
    float2 screen[MAX_POLYGON_CORNERS];
    bool ok = true;
    for (int k = 0; k < n; ++k) {
        vertex[k] = polygon_corners[first + k];
        const float4 c = clip[vertex[k]];
        ok = ok && c.w > 0.0f;
        /* pixel units (x right, y down): distances the same along both axes */
        screen[k] = (float2)((c.x / c.w + 1.0f) / ndc_per_pixel.x,
                             (c.y / c.w - 1.0f) / ndc_per_pixel.y);
    }
    if (!ok) {
        vertex[0] = f.x; vertex[1] = f.y; vertex[2] = f.z;
        weight[0] = w.x; weight[1] = w.y; weight[2] = w.z;
        return 3;
    }
    const float2 q = (float2)((float)(p % width) + 0.5f, (float)(p / width) + 0.5f);
#if POLYGON_WEIGHTS == POLY_SCANLINE
    scanline_weights(screen, n, q, weight);
#else
    mean_value_weights(screen, n, q, weight);
#endif
    return n;
}

/* Sum over the polygon's corners of weight times a float4 vertex array's xyz. */
INLINE vec3_1 corner_sum4(__global const float4 *a, const int n, const int *vertex,
                          const float *weight)
{
    float3 s = (float3)(0.0f);
    for (int k = 0; k < n; ++k)
        s += weight[k] * a[vertex[k]].xyz;
    return splat3_1(s);
}
#endif

#ifdef CENTROID_OF
/* Multisampling resolves as its planes are shaded (frame/msaa.py): a colour counts
 * for the share of the pixel's samples its triangle covers (`share`), the background
 * for the empty ones' (`empty_share`). Plane 0 writes every pixel, the later planes
 * add their listed ones (the queue runs the planes one after another). */
#define SHADED_LANE(k) ((float4)(LANEL(c.x, k), LANEL(c.y, k), LANEL(c.z, k), 1.0f) \
                        * LANEL(share, k))
#define EMPTY_LANE(k) (background * LANEL(empty_share, k))
#else
#define SHADED_LANE(k) ((float4)(LANEL(c.x, k), LANEL(c.y, k), LANEL(c.z, k), 1.0f))
#define EMPTY_LANE(k) background
#endif
#ifdef PIXEL_LIST
/* Multisampling's later planes: the listed samples alone, each lane its own pixel. */
#define STORE_LANE(k) if (LANEL(covered, k)) out[LANEL(pix, k)] += SHADED_LANE(k);
#elif defined(SHADED_ONLY)
/* Only the covered samples are ever read (transparency's layers), so the others are
 * left unwritten. */
#define STORE_LANE(k) if (p0 + 0x##k < n_pixels && LANEL(covered, k)) \
    out[p0 + 0x##k] = SHADED_LANE(k);
#elif defined(CENTROID_OF)
#define STORE_LANE(k) if (p0 + 0x##k < n_pixels) \
    out[p0 + 0x##k] = LANEL(covered, k) ? SHADED_LANE(k) + EMPTY_LANE(k) : EMPTY_LANE(k);
#else
#define STORE_LANE(k) if (p0 + 0x##k < n_pixels) \
    out[p0 + 0x##k] = LANEL(covered, k) ? SHADED_LANE(k) : EMPTY_LANE(k);
#endif

__kernel void SHADE_KERNEL(SHADE_PARAMS)
{
#ifdef PIXEL_LIST
    /* only the listed pixels, LW a work-item (multisampling's later planes: the few
     * samples that are the first of their pixel to see their triangle, all covered) */
    const int first = get_global_id(0) * LW;
    if (first >= n_listed)
        return;
    const intL entry = first + LANE_IDSL;
    const intL inside = entry < n_listed;
    const intL pix = FN(gather_int)(pixel_list, MIN_OF(entry, n_listed - 1));
    const intL safe_pix = pix;
    const intL t_raw = SELECT((intL)(-1), FN(gather_int)(tri_id, pix), inside);
#define PIXEL_NDC FN(pixel_ndc)(pix, width, ndc_per_pixel)
#else
    /* from first_pixel (a multiple of LW), not a global offset: PoCL builds a kernel
     * again for launches with and without one */
    const int p0 = first_pixel + get_global_id(0) * LW;
    if (p0 >= n_pixels)
        return;
    const intL pix = p0 + LANE_IDSL;
    const intL inside = pix < n_pixels;
    const intL safe_pix = MIN_OF(pix, n_pixels - 1);
    const intL t_raw = p0 + LW <= n_pixels
        ? FN(load_int_aligned)(tri_id + p0)
        : SELECT((intL)(-1), FN(gather_int)(tri_id, safe_pix), inside);
#define PIXEL_NDC FN(pixel_ndc)(p0, width, ndc_per_pixel)
#endif
    const intL covered = t_raw >= 0;
#ifdef CENTROID_OF
    /* every plane's triangle at the lanes' pixels: a vector load each where they are
     * consecutive (plane 0, the frame in order), else gathered */
    intL sample_ids[CENTROID_OF];
#ifdef PIXEL_LIST
    /* a later plane's listed pixels: mixed, every plane's id written */
    for (int s = 0; s < CENTROID_OF; ++s)
        sample_ids[s] = FN(gather_int)(plane_ids, s * plane_stride + pix);
    const bool edge = true;
#else
    /* The later planes hold ids at the mixed pixels alone, by the raster's flags (padded,
     * so the last vector's load is whole too; aligned: frame/msaa.py's plane_stride, p0
     * a multiple of LW); every sample elsewhere is plane 0's. Most vectors' pixels see
     * one triangle (or nothing) in every sample: no plane read. */
    const intL mixed = FN(load_uchar_aligned)(mixed_flags + p0) != 0;
    const bool edge = FN(any_lane)(mixed);
    sample_ids[0] = t_raw;
    for (int s = 1; s < CENTROID_OF; ++s)
        sample_ids[s] = !edge ? t_raw : SELECT(t_raw, p0 + LW <= n_pixels
            ? FN(load_int_aligned)(plane_ids + s * plane_stride + p0)
            : FN(gather_int)(plane_ids, s * plane_stride + safe_pix), mixed);
#endif
    floatL share = (floatL)(1.0f), empty_share = SELECT((floatL)(1.0f), (floatL)(0.0f), covered);
    if (edge)
        FN(sample_shares)(sample_ids, t_raw, &share, &empty_share);
#endif
    const floatL zero = (floatL)(0.0f), one = (floatL)(1.0f);
    vec3L c = {zero, zero, zero};
    if (FN(any_lane)(covered)) {
        /* Empty lanes take a covered lane's triangle (then are masked): every lane reads
         * valid data, and a one-material vector stays one material. */
        const intL t = SELECT((intL)(FN(hmax)(t_raw)), t_raw, covered);
        FN(Corners) tri;
        FN(corners_of)(t, faces, &tri);
        const intL mat = FN(face_int)(face_material, &tri);
        const bool same_material = FN(all_lanes)(mat == LANEL(mat, 0));
        const intL f0 = FN(corner_vertex)(&tri, 0),
                   f1 = FN(corner_vertex)(&tri, 1),
                   f2 = FN(corner_vertex)(&tri, 2);
#ifdef CENTROID_OF  /* the clip-space corners: every plane's weights need them */
        const vec4L k0 = FN(corner4)(clip, &tri, 0), k1 = FN(corner4)(clip, &tri, 1),
                    k2 = FN(corner4)(clip, &tri, 2);
#endif
        /* An empty pixel's weights are undefined (the frame does not clear them): its
         * lane takes vertex 0's, so it still reads valid data. */
#ifdef CENTROID_SOLVED
        floatL w1, w2;
        FN(solve_at_centroid)(sample_ids, t, k0, k1, k2, PIXEL_NDC, ndc_per_pixel, &w1, &w2);
        w1 = SELECT(zero, w1, covered);
        w2 = SELECT(zero, w2, covered);
#else
#ifdef PIXEL_LIST
        const vec2L w = FN(gather2)(bary, safe_pix);
#else
        const vec2L w = p0 + LW <= n_pixels ? FN(load2_aligned)(bary + p0)
                                            : FN(gather2)(bary, safe_pix);
#endif
        floatL w1 = SELECT(zero, w.x, covered), w2 = SELECT(zero, w.y, covered);
#ifdef CENTROID_OF
        FN(move_to_centroid)(sample_ids, plane_sample, t, k0, k1, k2, PIXEL_NDC,
                             ndc_per_pixel, SCREEN_NOW, &w1, &w2);
#endif
#endif
        const floatL w0 = 1.0f - w1 - w2;
        vec3L albedo = {one, one, one};
#ifdef SURFACE_MAPS
        vec3L tangent_normal = {zero, zero, one}, emitted = {one, one, one};
        intL normal_mapped = (intL)(0);
#endif
#ifdef TEXTURED
        const int4 mt = mat_texture[LANEL(mat, 0)];
#ifdef SURFACE_MAPS
        const int4 mm = mat_maps[LANEL(mat, 0)];
        const bool maps = mt.x >= 0 || mm.x >= 0 || mm.y >= 0;
#else
        const bool maps = mt.x >= 0;
#endif
        if (same_material && maps && mt.z < 0) {
#ifdef VERTEX_UV
#ifndef CENTROID_OF  /* else read above */
            const vec4L k0 = FN(corner4)(clip, &tri, 0), k1 = FN(corner4)(clip, &tri, 1),
                        k2 = FN(corner4)(clip, &tri, 2);
#endif
            vec3L dw_dx, dw_dy;
            FN(weight_derivatives)(k0, k1, k2, PIXEL_NDC, ndc_per_pixel, w0, w1, w2,
                                   SCREEN_NOW, &dw_dx, &dw_dy);
            const vec2L uv0 = FN(corner2)(uvs, &tri, 0), uv1 = FN(corner2)(uvs, &tri, 1),
                        uv2 = FN(corner2)(uvs, &tri, 2);
            const float4 ms = mat_sampling[LANEL(mat, 0)];
            if (mt.x >= 0)
                albedo = FN(vertex_uv_texture)(texels, tex_levels, textures[mt.x],
                                               TEXTURE_FILTER_OF(mt), ms, uv0, uv1, uv2, w0,
                                               w1, w2, dw_dx, dw_dy);
#ifdef NORMAL_MAP
            if (mm.x >= 0) {
                tangent_normal = FN(map_normal)(FN(vertex_uv_texture)(
                    texels, tex_levels, textures[mm.x], TEXTURE_FILTER_OF(mt), ms, uv0, uv1,
                    uv2, w0, w1, w2, dw_dx, dw_dy), (floatL)(mat_emission[LANEL(mat, 0)].w));
                normal_mapped = (intL)(-1);
            }
#endif
#ifdef EMISSIVE_MAP
            if (mm.y >= 0)
                emitted = FN(vertex_uv_texture)(texels, tex_levels, textures[mm.y],
                                                TEXTURE_FILTER_OF(mt), ms, uv0, uv1, uv2, w0,
                                                w1, w2, dw_dx, dw_dy);
#endif
#endif
        } else if (!same_material || maps) {
            /* mapped per pixel, or lanes on several materials: pixel by pixel */
            float ar[LW], ag[LW], ab[LW];
#ifdef SURFACE_MAPS
            float nx[LW], ny[LW], nz[LW], ex[LW], ey[LW], ez[LW];
            int nm[LW];
#endif
            int ts[LW], raw[LW], pixels[LW];
            float b1s[LW], b2s[LW];
            STOREL(t, 0, ts);
            STOREL(t_raw, 0, raw);
            STOREL(safe_pix, 0, pixels);
            STOREL(w1, 0, b1s);
            STOREL(w2, 0, b2s);
            for (int k = 0; k < LW; ++k) {
                const int q = pixels[k];
                vec3_1 tn = splat3_1((float3)(0.0f, 0.0f, 1.0f)), em = splat3_1((float3)(1.0f));
                int bent = 0;
                /* an empty lane's weights are undefined (not cleared): not read */
                const vec3_1 a = raw[k] < 0 ? splat3_1((float3)(1.0f)) : texture_at_pixel(
                    q, ts[k], face_material[ts[k]], width, ndc_per_pixel, faces, b1s[k], b2s[k],
                    texels,
                    tex_levels, textures, mat_texture, mat_sampling, uvs, obj_positions,
                    obj_normals, clip, mappings, mapping_kinds, SCREEN_NOW, mat_maps,
                    mat_emission, &tn, &em, &bent);
                ar[k] = a.x;
                ag[k] = a.y;
                ab[k] = a.z;
#ifdef SURFACE_MAPS
                nx[k] = tn.x;
                ny[k] = tn.y;
                nz[k] = tn.z;
                ex[k] = em.x;
                ey[k] = em.y;
                ez[k] = em.z;
                nm[k] = bent;
#endif
            }
            albedo.x = LOADL(0, ar);
            albedo.y = LOADL(0, ag);
            albedo.z = LOADL(0, ab);
#ifdef SURFACE_MAPS
            tangent_normal.x = LOADL(0, nx);
            tangent_normal.y = LOADL(0, ny);
            tangent_normal.z = LOADL(0, nz);
            emitted.x = LOADL(0, ex);
            emitted.y = LOADL(0, ey);
            emitted.z = LOADL(0, ez);
            normal_mapped = LOADL(0, nm);
#endif
        }
#endif
#if HAS_SHADING(SHADE_FLAT)
        if (SHADING_NOW == SHADE_FLAT)
            c = FN(lit_record)(lit, t, albedo);
#endif
#if HAS_SHADING(SHADE_GOURAUD) || HAS_SHADING(SHADE_PHONG)
        if (SHADING_NOW != SHADE_FLAT) {
            const vec3L q0 = FN(xyz)(FN(corner4)(positions, &tri, 0)),
                        q1 = FN(xyz)(FN(corner4)(positions, &tri, 1)),
                        q2 = FN(xyz)(FN(corner4)(positions, &tri, 2));
            const vec3L pos = FN(interp3)(q0, q1, q2, w0, w1, w2);
            /* the geometric normal: the back-facing test and the fallback normal */
            const vec3L g = FN(cross3)(FN(sub3)(q1, q0), FN(sub3)(q2, q0));
            intL back = (intL)(LIT_SIDES_NOW == 2 ? -1 : 0);
#if HAS_SIDES(3)
            if (LIT_SIDES_NOW == 3)
                back = FN(dot3)(g, FN(sub3)(FN(splat3)(eye.xyz), pos)) < 0.0f;
#endif
#if LW == 1 && defined(POLYGON_WEIGHTS)
            int corner_v[MAX_POLYGON_CORNERS];
            float corner_w[MAX_POLYGON_CORNERS];
            const int n_corners = polygon_corners_at(
                pix, t, (int3)(f0, f1, f2), (float3)(w0, w1, w2), width, ndc_per_pixel,
                face_polygon, polygon_offsets, polygon_corners, clip, corner_v, corner_w);
#endif
#if HAS_SHADING(SHADE_GOURAUD)
            if (SHADING_NOW == SHADE_GOURAUD) {
                /* records: per vertex the front one, then (both sides lit) the back one */
                const intL side = LIT_SIDES_NOW == 3 ? SELECT((intL)(0), (intL)(1), back)
                                                     : (intL)(0);
#if LW == 1 && defined(POLYGON_WEIGHTS)
                float3 sum = (float3)(0.0f);
                for (int k = 0; k < n_corners; ++k)
                    sum += corner_w[k] * float3_of(
                        lit_record_1(lit, SIDES_STORED * corner_v[k] + side, albedo));
                c = splat3_1(sum);
#else
                c = FN(interp3)(FN(lit_record)(lit, SIDES_STORED * f0 + side, albedo),
                                FN(lit_record)(lit, SIDES_STORED * f1 + side, albedo),
                                FN(lit_record)(lit, SIDES_STORED * f2 + side, albedo),
                                w0, w1, w2);
#endif
            }
#endif
#if HAS_SHADING(SHADE_PHONG)
            if (SHADING_NOW == SHADE_PHONG) {
                /* interpolate the normal, light the pixel */
#if LW == 1 && defined(POLYGON_WEIGHTS)
                vec3L n = corner_sum4(normals, n_corners, corner_v, corner_w);
                const vec3L at = corner_sum4(positions, n_corners, corner_v, corner_w);
#else
                vec3L n = FN(interp3)(FN(xyz)(FN(corner4)(normals, &tri, 0)),
                                      FN(xyz)(FN(corner4)(normals, &tri, 1)),
                                      FN(xyz)(FN(corner4)(normals, &tri, 2)), w0, w1, w2);
                const vec3L at = pos;
#endif
                const floatL len = FN(sqrt_of)(FN(dot3)(n, n));
                /* Opposite vertex normals can cancel; the face normal is the fallback. */
                const vec3L unit = {n.x / len, n.y / len, n.z / len};
                n = FN(select3)(unit, FN(normalize3)(g), !(len > 1e-12f));
#ifdef NORMAL_MAP
                if (FN(any_lane)(normal_mapped)) {
                    /* the tangent frame: the interpolated tangent made orthogonal to n,
                     * the bitangent w n x t; the map's normal in it. Before the turn to
                     * the back side, which turns the whole bent normal. */
                    const vec4L a0 = FN(corner4)(tangents, &tri, 0),
                                a1 = FN(corner4)(tangents, &tri, 1),
                                a2 = FN(corner4)(tangents, &tri, 2);
                    vec3L tg = FN(interp3)(FN(xyz)(a0), FN(xyz)(a1), FN(xyz)(a2), w0, w1, w2);
                    tg = FN(sub3)(tg, FN(scale3)(FN(dot3)(n, tg), n));
                    const intL framed = normal_mapped & (FN(dot3)(tg, tg) > 1e-20f);
                    tg = FN(normalize3)(tg);
                    const floatL hand = SELECT((floatL)(1.0f), (floatL)(-1.0f),
                                               w0 * a0.w + w1 * a1.w + w2 * a2.w < 0.0f);
                    const vec3L bt = FN(scale3)(hand, FN(cross3)(n, tg));
                    const vec3L bent = FN(normalize3)(FN(add3)(
                        FN(add3)(FN(scale3)(tangent_normal.x, tg),
                                 FN(scale3)(tangent_normal.y, bt)),
                        FN(scale3)(tangent_normal.z, n)));
                    n = FN(select3)(n, bent, framed);
                }
#endif
                n = FN(select3)(n, FN(scale3)(-1.0f, n), back);
                const FN(Material) m = FN(load_material)(materials, mat, same_material);
                const FN(Lit) l = FN(light)(at, n, eye.xyz, m, lights, N_POINT_NOW, N_DIR_NOW,
                                            SPECULAR_NOW);
#ifdef VERTEX_COLORS
#if LW == 1 && defined(POLYGON_WEIGHTS)
                float3 vc = (float3)(0.0f);
                for (int k = 0; k < n_corners; ++k)
                    vc += corner_w[k] * load3(colors, corner_v[k]);
                const vec3L vcl = splat3_1(vc);
#else
                const vec3L vcl = FN(interp3)(FN(corner3)(colors, &tri, 0),
                                              FN(corner3)(colors, &tri, 1),
                                              FN(corner3)(colors, &tri, 2), w0, w1, w2);
#endif
                albedo.x *= vcl.x;
                albedo.y *= vcl.y;
                albedo.z *= vcl.z;
#endif
                c.x = albedo.x * m.base.x * l.diffuse.x + l.specular.x;
                c.y = albedo.y * m.base.y * l.diffuse.y + l.specular.y;
                c.z = albedo.z * m.base.z * l.diffuse.z + l.specular.z;
            }
#endif
        }
#endif
#ifdef EMISSION
        /* light given off, in every shading mode: the factor, times its texture */
        vec3L e = same_material ? FN(splat3)(mat_emission[LANEL(mat, 0)].xyz)
                                : FN(xyz)(FN(gather4)(mat_emission, mat));
#ifdef EMISSIVE_MAP
        e.x *= emitted.x;
        e.y *= emitted.y;
        e.z *= emitted.z;
#endif
        c = FN(add3)(c, e);
#endif
    }
    EACH_LANEL(STORE_LANE)
}
#undef STORE_LANE
#undef SHADED_LANE
#undef EMPTY_LANE
#undef PIXEL_NDC
