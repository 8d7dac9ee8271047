/* Shading of the visibility buffer and per-point lighting (the resolve is in outputs.cl).
 *
 * Build options: those of features.h (shading, lit sides, specular, lights, or
 * UBERSHADER); TEXTURED (with TEX_FILTER as in texture.h, VERTEX_UV when some
 * material interpolates per-vertex coordinates, PIXEL_MAPPING when some material
 * maps per pixel); VERTEX_COLORS when some mesh has vertex colours (they scale the
 * base colour: per lit point in flat and Gouraud shading, per pixel in Phong);
 * POLYGON_WEIGHTS (POLY_SCANLINE or POLY_MEAN_VALUE) to interpolate over the whole
 * polygon a triangle came from (polygon.h; the scalar kernel, untextured). */
#include "lighting.h"
#include "interpolate.h"
#ifdef POLYGON_WEIGHTS
#include "polygon.h"
#endif
#ifdef TEXTURED
#include "texture.h"
#include "mapping.h"
#endif

/* Per-point lighting results: with a texture the two terms stay apart, so the
 * texture can scale the diffuse one (colour = albedo * diffuse + specular). */
#ifdef TEXTURED
#define LIT_FLOATS LIT_FLOATS_TEXTURED
#else
#define LIT_FLOATS LIT_FLOATS_PLAIN
#endif
#define SIDES_STORED (LIT_SIDES_NOW == 3 ? 2 : 1)


INLINE void store_lit(const Lit lit, const float3 base, const int i, __global float *out)
{
#ifdef TEXTURED
    vstore3(base * lit.diffuse, 2 * i, out);
    vstore3(lit.specular, 2 * i + 1, out);
#else
    vstore3(base * lit.diffuse + lit.specular, i, out);
#endif
}

/* Colour of a stored lighting record (interpolated or not) under an albedo factor. */
INLINE float3 lit_color(__global const float *lit, const int i, const float3 albedo_scale)
{
#ifdef TEXTURED
    return albedo_scale * load3(lit, 2 * i) + load3(lit, 2 * i + 1);
#else
    return load3(lit, i);
#endif
}

/* Lights K points: (positions, unit normals, material index) -> a record of
 * LIT_FLOATS at out[i * stride + offset]. Gouraud lights vertices (normal times
 * `sign`: +1 for the front record, -1 for the back one), flat shading lights face
 * centroids with face normals turned towards the eye (orient != 0). */
__kernel void light_points(__global const float *positions, __global const float *normals,
                           __global const int *material_index,
                           __global const float *colors,
                           __global const float8 *materials, __global const float4 *lights,
                           const float4 eye, const int count, const int stride,
                           const int offset, const float sign, const int orient,
                           const int8 features, __global float *out)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const float8 m = materials[material_index[i]];
#ifdef VERTEX_COLORS
    const float3 base = m.MAT_BASE * load3(colors, i);
#else
    const float3 base = m.MAT_BASE;
#endif
    const float3 p = load3(positions, i);
    float3 n = sign * load3(normals, i);
    if (orient && dot(n, eye.xyz - p) < 0.0f)
        n = -n;
    store_lit(light_point(p, n, eye.xyz, m, lights, N_POINT_NOW, N_DIR_NOW, SPECULAR_NOW),
              base, i * stride + offset, out);
}

#if HAS_SIDES(3)
/* Whether the triangle faces away from the eye (as seen through point p on it). */
INLINE bool back_facing(const float3 p0, const float3 p1, const float3 p2, const float3 p,
                        const float3 eye)
{
    return dot(cross(p1 - p0, p2 - p0), eye - p) < 0.0f;
}
#endif

#ifdef TEXTURED
/* Screen-space derivatives of the perspective-correct weights b of the triangle with
 * clip-space vertices c0, c1, c2 at NDC point ndc (2D homogeneous: the rows r_i of
 * adj(V) give b_i ~ r_i . (x, y, 1)); valid for vertices behind the eye too. */
INLINE void weight_derivatives(const float4 c0, const float4 c1, const float4 c2,
                               const float2 ndc, const float2 ndc_per_pixel,
                               const float3 b, float3 *db_dx, float3 *db_dy)
{
    const float3 v0 = c0.xyw, v1 = c1.xyw, v2 = c2.xyw;
    const float3 r0 = cross(v1, v2), r1 = cross(v2, v0), r2 = cross(v0, v1);
    const float3 pt = (float3)(ndc, 1.0f);
    const float sum = dot(r0, pt) + dot(r1, pt) + dot(r2, pt);
    const float3 rx = (float3)(r0.x, r1.x, r2.x), ry = (float3)(r0.y, r1.y, r2.y);
    const float inv = sum != 0.0f ? 1.0f / sum : 0.0f;
    *db_dx = (rx - b * (rx.x + rx.y + rx.z)) * (inv * ndc_per_pixel.x);
    *db_dy = (ry - b * (ry.x + ry.y + ry.z)) * (inv * ndc_per_pixel.y);
}

/* Screen-space derivatives of screen-space (affine) weights: constant over a triangle,
 * from its vertices' NDC positions. False where a vertex is behind the eye (no affine
 * screen weights) or the triangle has no area on screen. */
INLINE bool screen_weight_derivatives(const float4 c0, const float4 c1, const float4 c2,
                                      const float2 ndc_per_pixel, float3 *db_dx,
                                      float3 *db_dy)
{
    if (c0.w <= 0.0f || c1.w <= 0.0f || c2.w <= 0.0f)
        return false;
    const float2 p0 = c0.xy / c0.w, e1 = c1.xy / c1.w - p0, e2 = c2.xy / c2.w - p0;
    const float det = e1.x * e2.y - e1.y * e2.x;
    if (det == 0.0f)
        return false;
    /* (b1, b2) = [e1 e2]^-1 (p - p0) */
    const float kx = ndc_per_pixel.x / det, ky = ndc_per_pixel.y / det;
    const float b1x = e2.y * kx, b2x = -e1.y * kx, b1y = -e2.x * ky, b2y = e1.x * ky;
    *db_dx = (float3)(-(b1x + b2x), b1x, b2x);
    *db_dy = (float3)(-(b1y + b2y), b1y, b2y);
    return true;
}

/* The texture factor of pixel p on triangle t (1 where its material has no texture):
 * texture coordinates interpolated or mapped per pixel, their screen derivatives from
 * the 2D-homogeneous weights, a filtered lookup. */
INLINE float3 albedo_scale_at(const int p, const int t, const int3 f, const float3 w,
                              const int mat, const int width, const float2 ndc_per_pixel,
                              __global const float4 *texels, __global const int4 *tex_levels,
                              __global const int4 *textures, __global const int4 *mat_texture,
                              __global const float4 *mat_sampling,
                              __global const float2 *uvs, __global const float *obj_positions,
                              __global const float *obj_normals, __global const float4 *clip,
                              __global const float4 *mappings,
                              __global const int4 *mapping_kinds, const bool screen)
{
    const int4 mt = mat_texture[mat];
    if (mt.x < 0)
        return (float3)(1.0f);
    const float2 ndc = (float2)(((float)(p % width) + 0.5f) * ndc_per_pixel.x - 1.0f,
                                1.0f + ((float)(p / width) + 0.5f) * ndc_per_pixel.y);
    float3 db_dx, db_dy;
    /* the derivatives of the weights the visibility buffer holds */
    if (!screen || !screen_weight_derivatives(clip[f.x], clip[f.y], clip[f.z], ndc_per_pixel,
                                              &db_dx, &db_dy))
        weight_derivatives(clip[f.x], clip[f.y], clip[f.z], ndc, ndc_per_pixel, w, &db_dx,
                           &db_dy);
    float2 st, dst_dx, dst_dy;
#if defined(PIXEL_MAPPING) && defined(VERTEX_UV)
    if (mt.z >= 0) {
#endif
#ifdef PIXEL_MAPPING
        dvec3 pos, nrm;
        pos.v = interp3(obj_positions, f, w);
        pos.dx = interp3(obj_positions, f, db_dx);
        pos.dy = interp3(obj_positions, f, db_dy);
        nrm.v = interp3(obj_normals, f, w);
        nrm.dx = interp3(obj_normals, f, db_dx);
        nrm.dy = interp3(obj_normals, f, db_dy);
        st = map_pixel(mappings + MAPPING_ROWS * mt.z, mapping_kinds[mt.z].xy, pos, dv_normalize(nrm),
                       &dst_dx, &dst_dy);
#endif
#if defined(PIXEL_MAPPING) && defined(VERTEX_UV)
    } else {
#endif
#ifdef VERTEX_UV
        st = interp2(uvs, f, w);
        dst_dx = interp2(uvs, f, db_dx);
        dst_dy = interp2(uvs, f, db_dy);
#endif
#if defined(PIXEL_MAPPING) && defined(VERTEX_UV)
    }
#endif
#ifdef TEX_FILTER
    const int filter = TEX_FILTER;
#else
    const int filter = mt.y;
#endif
    const float4 ms = mat_sampling[mat];
    return sample_texture(texels, tex_levels, textures[mt.x], st, dst_dx, dst_dy, filter, ms.x,
                          ms.y).xyz;
}
#endif

#ifdef POLYGON_WEIGHTS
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
#endif

__kernel void shade_pixels(__global const int *tri_id, __global const float2 *bary,
                           __global const int *faces,
                           __global const float *positions,
                           __global const float *normals,
                           __global const float *lit,
                           __global const int *face_material, __global const float *colors,
                           __global const float8 *materials, __global const float4 *lights,
                           const float4 eye, const float4 background, const int width,
                           const int n_pixels,
                           /* texturing; 1-element placeholders when unused */
                           __global const float4 *texels, __global const int4 *tex_levels,
                           __global const int4 *textures, __global const int4 *mat_texture,
                           __global const float4 *mat_sampling, __global const float2 *uvs,
                           __global const float *obj_positions,
                           __global const float *obj_normals,
                           __global const float4 *clip, __global const float4 *mappings,
                           __global const int4 *mapping_kinds, const float2 ndc_per_pixel,
                           const int8 features,
                           /* polygon interpolation; placeholders when unused */
                           __global const int *face_polygon,
                           __global const int *polygon_offsets,
                           __global const int *polygon_corners, __global float4 *out)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    const int t = tri_id[p];
    if (t < 0) {
        out[p] = background;
        return;
    }
    const int3 f = vload3(t, faces);
    const float2 b12 = bary[p];
    const float3 w = (float3)(1.0f - b12.x - b12.y, b12.x, b12.y);
    const int mat = face_material[t];

#ifdef TEXTURED
    const float3 albedo_scale = albedo_scale_at(
        p, t, f, w, mat, width, ndc_per_pixel, texels, tex_levels, textures, mat_texture,
        mat_sampling, uvs, obj_positions, obj_normals, clip, mappings, mapping_kinds,
        SCREEN_NOW);
#else
    const float3 albedo_scale = (float3)(1.0f);
#endif

    float3 c = (float3)(0.0f);
#if HAS_SHADING(SHADE_FLAT)
    if (SHADING_NOW == SHADE_FLAT)
        c = lit_color(lit, t, albedo_scale);
#endif
#if HAS_SHADING(SHADE_GOURAUD) || HAS_SHADING(SHADE_PHONG)
    if (SHADING_NOW != SHADE_FLAT) {
        const float3 p0 = load3(positions, f.x), p1 = load3(positions, f.y),
                     p2 = load3(positions, f.z);
        const float3 pos = w.x * p0 + w.y * p1 + w.z * p2;
        bool back = LIT_SIDES_NOW == 2;
#if HAS_SIDES(3)
        if (LIT_SIDES_NOW == 3)
            back = back_facing(p0, p1, p2, pos, eye.xyz);
#endif
#ifdef POLYGON_WEIGHTS
        int corner_v[MAX_POLYGON_CORNERS];
        float corner_w[MAX_POLYGON_CORNERS];
        const int n_corners = polygon_corners_at(p, t, f, w, width, ndc_per_pixel,
                                                 face_polygon, polygon_offsets,
                                                 polygon_corners, clip, corner_v, corner_w);
#endif
#if HAS_SHADING(SHADE_GOURAUD)
        if (SHADING_NOW == SHADE_GOURAUD) {
            /* records: per vertex the front one, then (both sides lit) the back one */
            const int side = LIT_SIDES_NOW == 3 && back ? 1 : 0;
#ifdef POLYGON_WEIGHTS
            for (int k = 0; k < n_corners; ++k)
                c += corner_w[k] * lit_color(lit, SIDES_STORED * corner_v[k] + side,
                                             albedo_scale);
#else
            c = w.x * lit_color(lit, SIDES_STORED * f.x + side, albedo_scale)
              + w.y * lit_color(lit, SIDES_STORED * f.y + side, albedo_scale)
              + w.z * lit_color(lit, SIDES_STORED * f.z + side, albedo_scale);
#endif
        }
#endif
#if HAS_SHADING(SHADE_PHONG)
        if (SHADING_NOW == SHADE_PHONG) {
            /* interpolate the normal, light the pixel */
#ifdef POLYGON_WEIGHTS
            float3 n = (float3)(0.0f), at = (float3)(0.0f);
            for (int k = 0; k < n_corners; ++k) {
                n += corner_w[k] * load3(normals, corner_v[k]);
                at += corner_w[k] * load3(positions, corner_v[k]);
            }
            const float3 pos_lit = at;
#else
            float3 n = w.x * load3(normals, f.x) + w.y * load3(normals, f.y)
                     + w.z * load3(normals, f.z);
            const float3 pos_lit = pos;
#endif
            const float len = length(n);
            /* Opposite vertex normals can cancel; the face normal is the fallback. */
            n = len > 1e-12f ? n / len : normalize(cross(p1 - p0, p2 - p0));
            if (back)
                n = -n;
            const float8 m = materials[mat];
            const Lit l = light_point(pos_lit, n, eye.xyz, m, lights, N_POINT_NOW, N_DIR_NOW,
                                      SPECULAR_NOW);
#if defined(VERTEX_COLORS) && defined(POLYGON_WEIGHTS)
            float3 vc = (float3)(0.0f);
            for (int k = 0; k < n_corners; ++k)
                vc += corner_w[k] * load3(colors, corner_v[k]);
            c = albedo_scale * vc * m.MAT_BASE * l.diffuse + l.specular;
#elif defined(VERTEX_COLORS)
            c = albedo_scale * interp3(colors, f, w) * m.MAT_BASE * l.diffuse + l.specular;
#else
            c = albedo_scale * m.MAT_BASE * l.diffuse + l.specular;
#endif
        }
#endif
    }
#endif
    out[p] = (float4)(c, 1.0f);
}

#if defined(VW) && VW > 1 && !UBERSHADER
/* The same shading, VW pixels per work-item in structure-of-arrays vectors (floatV is
 * floatVW, VW the device's preferred float width): PoCL runs one work-item's vector
 * code on SIMD lanes, but does not vectorize across work-items. Each lane gathers its
 * own triangle's vertices (lanes may lie on different triangles and materials);
 * empty lanes are masked and take the background. Textured variants come here only
 * with per-vertex coordinates and one filter (VariantKey decides). */
#if defined(TEXTURED) && (defined(PIXEL_MAPPING) || !defined(TEX_FILTER))
#error "the vector shading kernel samples per-vertex coordinates with one filter"
#endif
#include "vector.h"

#define GATHER_LANE(k) base[index.s##k]
INLINE floatV gather(__global const float *base, const intV index)
{
    return (floatV)(LANES(GATHER_LANE));
}
INLINE intV gather_int(__global const int *base, const intV index)
{
    return (intV)(LANES(GATHER_LANE));
}

/* Records per lane (lane k reads base[index.sk]), split into their components: one
 * vector load a lane, a third or half of the loads of gathering each component
 * (the textured spot's shade stage at 1920x1080: 12.7 -> 11.8 ms, the grazing
 * plane's 84 -> 66 ms, for the texels alone). */
typedef struct { floatV x, y, z, w; } vec4V;
typedef struct { floatV x, y; } vec2V;
#define RECORD_LANE(k) const t_record r##k = base[index.s##k];
#define RECORD_X(k) r##k.x
#define RECORD_Y(k) r##k.y
#define RECORD_Z(k) r##k.z
#define RECORD_W(k) r##k.w
INLINE vec4V gather4(__global const float4 *base, const intV index)
{
    typedef float4 t_record;
    EACH_LANE(RECORD_LANE)
    vec4V v = {(floatV)(LANES(RECORD_X)), (floatV)(LANES(RECORD_Y)), (floatV)(LANES(RECORD_Z)),
               (floatV)(LANES(RECORD_W))};
    return v;
}
INLINE vec2V gather2(__global const float2 *base, const intV index)
{
    typedef float2 t_record;
    EACH_LANE(RECORD_LANE)
    vec2V v = {(floatV)(LANES(RECORD_X)), (floatV)(LANES(RECORD_Y))};
    return v;
}

/* Three components of a vertex array (x, y, z at 3 i + 0, 1, 2) for every lane. */
typedef struct { floatV x, y, z; } vec3V;
INLINE vec3V xyz(const vec4V v)
{
    vec3V r = {v.x, v.y, v.z};
    return r;
}
INLINE vec3V gather3(__global const float *a, const intV i)
{
    vec3V v = {gather(a, 3 * i), gather(a, 3 * i + 1), gather(a, 3 * i + 2)};
    return v;
}
INLINE vec3V interp3v(const vec3V a, const vec3V b, const vec3V c, const floatV w0,
                      const floatV w1, const floatV w2)
{
    vec3V v = {w0 * a.x + w1 * b.x + w2 * c.x, w0 * a.y + w1 * b.y + w2 * c.y,
               w0 * a.z + w1 * b.z + w2 * c.z};
    return v;
}

/* spec_pow (lighting.h) on every lane: the transcendental pair only runs when some
 * lane can reach 5e-8. */
INLINE floatV spec_pow_v(const floatV x, const floatV y)
{
    const floatV zero = (floatV)(0.0f);
    const intV cut = y * (1.0f - x) > 17.0f;
    if (all_lanes(cut))
        return zero;
    const floatV at_zero = SELECT(zero, (floatV)(1.0f), y == 0.0f);
    return SELECT(SELECT(at_zero, exp2(y * log2(x)), x > 0.0f), zero, cut);
}


/* A material field per lane, one load where every lane has the same material. */
#define MATERIAL_V(FIELD_NAME) (same_material ? (floatV)(materials[mat.s0].FIELD_NAME) \
    : (floatV)(LANES(MAT_LANE_##FIELD_NAME)))

/* The largest lane. */
INLINE int hmax(const intV v)
{
#if VW == 16
    const int8 a = MAX_OF(v.lo, v.hi);
#elif VW == 8
    const int8 a = v;
#endif
#if VW >= 8
    const int4 b = MAX_OF(a.lo, a.hi);
#else
    const int4 b = v;
#endif
    const int2 c = MAX_OF(b.lo, b.hi);
    return MAX_OF(c.x, c.y);
}

#ifdef TEXTURED
/* texture.h's wrapping and folding on every lane. */
DEFINE_REDUCE_COORD(reduce_coord_v, floatV, floor_v)
DEFINE_WRAP_TEXEL(wrap_texel_v, intV)

/* The RGB of texel `index` (into the atlas) of every lane. */
INLINE vec3V texel_v(__global const float *texels, const intV index)
{
    return xyz(gather4((__global const float4 *)texels, index));
}

INLINE vec3V mix3v(const vec3V a, const vec3V b, const floatV t)
{
    vec3V v = {MIX(a.x, b.x, t), MIX(a.y, b.y, t), MIX(a.z, b.z, t)};
    return v;
}

/* One level (atlas row `row` of every lane) at folded coordinates: texture.h's
 * bilinear_folded, or its nearest texel. */
INLINE vec3V level_lookup_v(__global const float *texels, __global const int *levels,
                            const intV row, const int4 tex, const floatV fs, const floatV ft,
                            const bool bilinear)
{
    const intV first = gather_int(levels, 4 * row), w = gather_int(levels, 4 * row + 1),
               h = gather_int(levels, 4 * row + 2);
    if (!bilinear) {
        const intV x = convert_intV(floor_v(fs * convert_floatV(w)));
        const intV y = convert_intV(floor_v(ft * convert_floatV(h)));
        return texel_v(texels, first + wrap_texel_v(y, h, tex.w) * w
                               + wrap_texel_v(x, w, tex.z));
    }
    const floatV x = fs * convert_floatV(w) - 0.5f, y = ft * convert_floatV(h) - 0.5f;
    const floatV fx0 = floor_v(x), fy0 = floor_v(y);
    const intV x0 = convert_intV(fx0), y0 = convert_intV(fy0);
    const floatV ax = x - fx0, ay = y - fy0;
    const intV c0 = wrap_texel_v(x0, w, tex.z), c1 = wrap_texel_v(x0 + 1, w, tex.z);
    const intV r0 = first + wrap_texel_v(y0, h, tex.w) * w;
    const intV r1 = first + wrap_texel_v(y0 + 1, h, tex.w) * w;
    return mix3v(mix3v(texel_v(texels, r0 + c0), texel_v(texels, r0 + c1), ax),
                 mix3v(texel_v(texels, r1 + c0), texel_v(texels, r1 + c1), ax), ay);
}

/* texture.h's sample_texture for TEX_FILTER on every lane, all lanes in texture `tex`
 * (an atlas row) with level-of-detail bias `bias`. */
INLINE vec3V sample_v(__global const float4 *texels4, __global const int4 *levels4,
                      const int4 tex, const floatV s, const floatV t, const floatV dsx,
                      const floatV dtx, const floatV dsy, const floatV dty, const float bias,
                      const float max_aniso)
{
    __global const float *texels = (__global const float *)texels4;
    __global const int *levels = (__global const int *)levels4;
    const int4 base = levels4[tex.x];
    const floatV fs = reduce_coord_v(s, tex.z), ft = reduce_coord_v(t, tex.w);
    const intV base_row = (intV)(tex.x);
#if TEX_FILTER == FILTER_NEAREST || TEX_FILTER == FILTER_BILINEAR
    return level_lookup_v(texels, levels, base_row, tex, fs, ft,
                          TEX_FILTER == FILTER_BILINEAR);
#else
    const floatV ux = dsx * (float)base.y, vx = dtx * (float)base.z;
    const floatV uy = dsy * (float)base.y, vy = dty * (float)base.z;
    const floatV lx = sqrt(ux * ux + vx * vx), ly = sqrt(uy * uy + vy * vy);
    const floatV top = (floatV)((float)(tex.y - 1));
#if TEX_FILTER == FILTER_ANISO
    /* texture.h's anisotropic filter on every lane: probes along the footprint's major
     * axis, each trilinear at the level of its width across it; lanes that need fewer
     * probes than the vector's most are masked on the extra ones */
    const floatV major = MAX_OF(lx, ly), minor = MIN_OF(lx, ly);
    const intV finite = IS_FINITE(lx) & IS_FINITE(ly);
    const floatV ratio = SELECT((floatV)(max_aniso), major / minor, minor > 0.0f);
    const intV probes = SELECT((intV)(1), convert_intV(CLAMP_TO(ceil(ratio), 1.0f, max_aniso)),
                               finite);
    const floatV fprobes = convert_floatV(probes);
    const floatV raw = log2(SELECT((floatV)(INFINITY), major / fprobes, finite)) + bias;
    const floatV lod = SELECT(CLAMP_TO(raw, 0.0f, (float)(tex.y - 1)), top, IS_NAN(raw));
    const intV l0 = MIN_OF(convert_intV(lod), tex.y - 1), l1 = MIN_OF(l0 + 1, tex.y - 1);
    const floatV blend = lod - convert_floatV(l0);
    const intV along_x = lx >= ly;
    const floatV as = SELECT(SELECT(dsy, dsx, along_x), (floatV)(0.0f), !finite);
    const floatV at = SELECT(SELECT(dty, dtx, along_x), (floatV)(0.0f), !finite);
    vec3V sum = {(floatV)(0.0f), (floatV)(0.0f), (floatV)(0.0f)};
    const int most = hmax(probes);
    for (int i = 0; i < most; ++i) {
        const intV on = i < probes;
        const floatV offset = ((float)i + 0.5f) / fprobes - 0.5f;
        const floatV ps = reduce_coord_v(s + offset * as, tex.z);
        const floatV pt = reduce_coord_v(t + offset * at, tex.w);
        const vec3V c = mix3v(level_lookup_v(texels, levels, base_row + l0, tex, ps, pt, true),
                              level_lookup_v(texels, levels, base_row + l1, tex, ps, pt, true),
                              SELECT(blend, (floatV)(0.0f), l1 == l0));
        sum.x += SELECT((floatV)(0.0f), c.x, on);
        sum.y += SELECT((floatV)(0.0f), c.y, on);
        sum.z += SELECT((floatV)(0.0f), c.z, on);
    }
    sum.x /= fprobes;
    sum.y /= fprobes;
    sum.z /= fprobes;
    return sum;
#else
    const floatV rho = sqrt(0.5f * (lx * lx + ly * ly));
    const floatV raw = log2(rho) + bias;
    const floatV lod = SELECT(CLAMP_TO(raw, 0.0f, (float)(tex.y - 1)), top, IS_NAN(raw));
#endif
#if TEX_FILTER == FILTER_TRILINEAR
    const intV l0 = MIN_OF(convert_intV(lod), tex.y - 1), l1 = MIN_OF(l0 + 1, tex.y - 1);
    const floatV blend = lod - convert_floatV(l0);
    return mix3v(level_lookup_v(texels, levels, base_row + l0, tex, fs, ft, true),
                 level_lookup_v(texels, levels, base_row + l1, tex, fs, ft, true), blend);
#elif TEX_FILTER != FILTER_ANISO
    return level_lookup_v(texels, levels, base_row + convert_intV(lod + 0.5f), tex, fs, ft,
                          TEX_FILTER == FILTER_BILINEAR_MIP);
#endif
#endif
}
#endif

/* A lighting record's colour on every lane (lit_color): with a texture,
 * albedo * diffuse + specular, else the stored colour. */
#ifdef TEXTURED
INLINE vec3V lit_record_v(__global const float *lit, const intV i, const vec3V albedo)
{
    const vec3V d = gather3(lit, 2 * i), s = gather3(lit, 2 * i + 1);
    vec3V c = {albedo.x * d.x + s.x, albedo.y * d.y + s.y, albedo.z * d.z + s.z};
    return c;
}
#else
INLINE vec3V lit_record_v(__global const float *lit, const intV i, const vec3V albedo)
{
    return gather3(lit, i);
}
#endif

#ifdef TEXTURED
/* albedo_scale_at for every lane of a one-material vector: texture coordinates and
 * their screen derivatives (the 2D-homogeneous weights of shade.cl's
 * weight_derivatives), then the filter. */
INLINE vec3V texture_lanes(const int p0, const int width, const float2 ndc_per_pixel,
                           const floatV w0, const floatV w1, const floatV w2, const intV f0,
                           const intV f1, const intV f2, __global const float4 *texels,
                           __global const int4 *tex_levels, const int4 tex, const float bias,
                           const float max_aniso, __global const float2 *uvs,
                           __global const float4 *clip)
{
    /* each lane's pixel column and row */
    intV col = p0 % width + LANE_IDS, row = (intV)(p0 / width);
    while (any_lane(col >= width)) {
        const intV wrap = col >= width;
        col = SELECT(col, col - width, wrap);
        row = SELECT(row, row + 1, wrap);
    }
    const floatV nx = (convert_floatV(col) + 0.5f) * ndc_per_pixel.x - 1.0f;
    const floatV ny = 1.0f + (convert_floatV(row) + 0.5f) * ndc_per_pixel.y;
    const vec4V ca = gather4(clip, f0), cb = gather4(clip, f1), cc = gather4(clip, f2);
    const floatV ax = ca.x, ay = ca.y, aw = ca.w, bx = cb.x, by = cb.y, bw = cb.w;
    const floatV cx = cc.x, cy = cc.y, cw = cc.w;
    /* rows of adj(V): r0 = v1 x v2, r1 = v2 x v0, r2 = v0 x v1 over (x, y, w) */
    const floatV r0x = by * cw - bw * cy, r0y = bw * cx - bx * cw, r0z = bx * cy - by * cx;
    const floatV r1x = cy * aw - cw * ay, r1y = cw * ax - cx * aw, r1z = cx * ay - cy * ax;
    const floatV r2x = ay * bw - aw * by, r2y = aw * bx - ax * bw, r2z = ax * by - ay * bx;
    const floatV sum = (r0x * nx + r0y * ny + r0z) + (r1x * nx + r1y * ny + r1z)
                     + (r2x * nx + r2y * ny + r2z);
    const floatV inv = SELECT((floatV)(0.0f), 1.0f / sum, sum != 0.0f);
    const floatV sx = r0x + r1x + r2x, sy = r0y + r1y + r2y;
    const floatV kx = inv * ndc_per_pixel.x, ky = inv * ndc_per_pixel.y;
    floatV d0x = (r0x - w0 * sx) * kx, d1x = (r1x - w1 * sx) * kx, d2x = (r2x - w2 * sx) * kx;
    floatV d0y = (r0y - w0 * sy) * ky, d1y = (r1y - w1 * sy) * ky, d2y = (r2y - w2 * sy) * ky;
#ifdef SCREEN_WEIGHTS
    {   /* screen-space weights: their affine derivatives (screen_weight_derivatives) */
        const floatV px0 = ax / aw, py0 = ay / aw;
        const floatV e1x = bx / bw - px0, e1y = by / bw - py0;
        const floatV e2x = cx / cw - px0, e2y = cy / cw - py0;
        const floatV det = e1x * e2y - e1y * e2x;
        const intV ok = (aw > 0.0f) & (bw > 0.0f) & (cw > 0.0f) & (det != 0.0f);
        const floatV sxk = ndc_per_pixel.x / det, syk = ndc_per_pixel.y / det;
        const floatV b1x = e2y * sxk, b2x = -e1y * sxk, b1y = -e2x * syk, b2y = e1x * syk;
        d0x = SELECT(d0x, -(b1x + b2x), ok);
        d1x = SELECT(d1x, b1x, ok);
        d2x = SELECT(d2x, b2x, ok);
        d0y = SELECT(d0y, -(b1y + b2y), ok);
        d1y = SELECT(d1y, b1y, ok);
        d2y = SELECT(d2y, b2y, ok);
    }
#endif
    const vec2V t0 = gather2(uvs, f0), t1 = gather2(uvs, f1), t2 = gather2(uvs, f2);
    const floatV u0 = t0.x, v0 = t0.y, u1 = t1.x, v1 = t1.y, u2 = t2.x, v2 = t2.y;
    return sample_v(texels, tex_levels, tex, w0 * u0 + w1 * u1 + w2 * u2,
                    w0 * v0 + w1 * v1 + w2 * v2, d0x * u0 + d1x * u1 + d2x * u2,
                    d0x * v0 + d1x * v1 + d2x * v2, d0y * u0 + d1y * u1 + d2y * u2,
                    d0y * v0 + d1y * v1 + d2y * v2, bias, max_aniso);
}
#endif

#define MAT_LANE_MAT_AMBIENT(k) materials[mat.s##k].MAT_AMBIENT
#define MAT_LANE_MAT_DIFFUSE(k) materials[mat.s##k].MAT_DIFFUSE
#define MAT_LANE_MAT_SPECULAR(k) materials[mat.s##k].MAT_SPECULAR
#define MAT_LANE_MAT_SHININESS(k) materials[mat.s##k].MAT_SHININESS
#define MAT_LANE_BASE_R(k) materials[mat.s##k].s0
#define MAT_LANE_BASE_G(k) materials[mat.s##k].s1
#define MAT_LANE_BASE_B(k) materials[mat.s##k].s2
#define BASE_R s0
#define BASE_G s1
#define BASE_B s2

#define STORE_LANE(k) if (p0 + 0x##k < n_pixels) \
    out[p0 + 0x##k] = covered.s##k ? (float4)(r.s##k, g.s##k, b.s##k, 1.0f) : background;

__kernel void shade_pixels_vec(__global const int *tri_id, __global const float2 *bary,
                               __global const int *faces,
                               __global const float4 *positions,
                               __global const float4 *normals,
                               __global const float *lit,
                               __global const int *face_material,
                               __global const float *colors,
                               __global const float8 *materials,
                               __global const float4 *lights,
                               const float4 eye, const float4 background, const int width,
                               const int n_pixels,
                               /* texturing; 1-element placeholders when unused */
                               __global const float4 *texels, __global const int4 *tex_levels,
                               __global const int4 *textures,
                               __global const int4 *mat_texture,
                               __global const float4 *mat_sampling,
                               __global const float2 *uvs,
                               __global const float *obj_positions,
                               __global const float *obj_normals,
                               __global const float4 *clip, __global const float4 *mappings,
                               __global const int4 *mapping_kinds,
                               const float2 ndc_per_pixel, const int8 features,
                               __global const int *face_polygon,
                               __global const int *polygon_offsets,
                               __global const int *polygon_corners,
                               __global float4 *out)
{
    const int p0 = get_global_id(0) * VW;
    if (p0 >= n_pixels)
        return;
    const intV pix = p0 + LANE_IDS;
    const intV inside = pix < n_pixels;
    const intV safe_pix = MIN_OF(pix, n_pixels - 1);
    const intV t_raw = p0 + VW <= n_pixels ? LOADV(0, tri_id + p0)
                                           : SELECT((intV)(-1), gather_int(tri_id, safe_pix), inside);
    const intV covered = t_raw >= 0;
    floatV r = (floatV)(0.0f), g = r, b = r;
    if (any_lane(covered)) {
        /* Empty lanes take a covered lane's triangle (then are masked): every lane reads
         * valid data, and a one-material vector stays one material. */
        const intV t = SELECT((intV)(hmax(t_raw)), t_raw, covered);
        const intV mat = gather_int(face_material, t);
        const bool same_material = all_lanes(mat == mat.s0);
#if SHADING != SHADE_FLAT || defined(TEXTURED)
        __global const float *bary_f = (__global const float *)bary;
        const floatV w1 = gather(bary_f, 2 * safe_pix), w2 = gather(bary_f, 2 * safe_pix + 1);
        const floatV w0 = 1.0f - w1 - w2;
        const intV f0 = gather_int(faces, 3 * t), f1 = gather_int(faces, 3 * t + 1),
                   f2 = gather_int(faces, 3 * t + 2);
#endif
        vec3V albedo = {(floatV)(1.0f), (floatV)(1.0f), (floatV)(1.0f)};
#ifdef TEXTURED
        if (same_material && mat_texture[mat.s0].x >= 0) {
            albedo = texture_lanes(p0, width, ndc_per_pixel, w0, w1, w2, f0, f1, f2,
                                   texels, tex_levels, textures[mat_texture[mat.s0].x],
                                   mat_sampling[mat.s0].y, mat_sampling[mat.s0].x, uvs,
                                   clip);
        } else if (!same_material) {
            /* lanes on several materials: the scalar sampler, lane by lane */
            float ar[VW], ag[VW], ab[VW];
            int ts[VW];
            STOREV(t, 0, ts);
            for (int k = 0; k < VW; ++k) {
                const int q = MIN_OF(p0 + k, n_pixels - 1);
                const int tk = ts[k];
                const int3 f = vload3(tk, faces);
                const float2 bk = bary[q];
                const float3 a = albedo_scale_at(
                    q, tk, f, (float3)(1.0f - bk.x - bk.y, bk.x, bk.y), face_material[tk],
                    width, ndc_per_pixel, texels, tex_levels, textures, mat_texture,
                    mat_sampling, uvs, obj_positions, obj_normals, clip, mappings,
                    mapping_kinds, SCREEN_NOW);
                ar[k] = a.x;
                ag[k] = a.y;
                ab[k] = a.z;
            }
            albedo.x = LOADV(0, ar);
            albedo.y = LOADV(0, ag);
            albedo.z = LOADV(0, ab);
        }
#endif
#if SHADING == SHADE_FLAT
        const vec3V c = lit_record_v(lit, t, albedo);
        r = c.x;
        g = c.y;
        b = c.z;
#else
        const vec3V q0 = xyz(gather4(positions, f0)), q1 = xyz(gather4(positions, f1)),
                    q2 = xyz(gather4(positions, f2));
        const vec3V pos = interp3v(q0, q1, q2, w0, w1, w2);
        /* the geometric normal: the back-facing test and the fallback normal */
        const floatV ex = q1.x - q0.x, ey = q1.y - q0.y, ez = q1.z - q0.z;
        const floatV fx = q2.x - q0.x, fy = q2.y - q0.y, fz = q2.z - q0.z;
        const floatV gx = ey * fz - ez * fy, gy = ez * fx - ex * fz, gz = ex * fy - ey * fx;
#if LIT_SIDES == 3
        const intV back = gx * (eye.x - pos.x) + gy * (eye.y - pos.y) + gz * (eye.z - pos.z)
                          < 0.0f;
#else
        const intV back = (intV)(LIT_SIDES == 2 ? -1 : 0);
#endif
#if SHADING == SHADE_GOURAUD
        /* records: per vertex the front one, then (both sides lit) the back one */
        const intV side = LIT_SIDES == 3 ? SELECT((intV)(0), (intV)(1), back) : (intV)(0);
        const vec3V c0 = lit_record_v(lit, SIDES_STORED * f0 + side, albedo),
                    c1 = lit_record_v(lit, SIDES_STORED * f1 + side, albedo),
                    c2 = lit_record_v(lit, SIDES_STORED * f2 + side, albedo);
        const vec3V c = interp3v(c0, c1, c2, w0, w1, w2);
        r = c.x;
        g = c.y;
        b = c.z;
#else
        vec3V n = interp3v(xyz(gather4(normals, f0)), xyz(gather4(normals, f1)),
                           xyz(gather4(normals, f2)),
                           w0, w1, w2);
        const floatV len = sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
        /* Opposite vertex normals can cancel; the face normal is the fallback. */
        const floatV ig = rsqrt(gx * gx + gy * gy + gz * gz);
        const intV cancelled = len <= 1e-12f;
        const floatV sign = SELECT((floatV)(1.0f), (floatV)(-1.0f), back);
        n.x = sign * SELECT(n.x / len, gx * ig, cancelled);
        n.y = sign * SELECT(n.y / len, gy * ig, cancelled);
        n.z = sign * SELECT(n.z / len, gz * ig, cancelled);
        const floatV kd = MATERIAL_V(MAT_DIFFUSE);
        floatV dr = MATERIAL_V(MAT_AMBIENT), dg = dr, db = dr;
        floatV sr = (floatV)(0.0f), sg = sr, sb = sr;
#if SPECULAR != SPEC_NONE
        const floatV ks = MATERIAL_V(MAT_SPECULAR), kn = MATERIAL_V(MAT_SHININESS);
        floatV vx = eye.x - pos.x, vy = eye.y - pos.y, vz = eye.z - pos.z;
        const floatV iv = rsqrt(vx * vx + vy * vy + vz * vz);
        vx *= iv;
        vy *= iv;
        vz *= iv;
#endif
        for (int i = 0; i < N_POINT_LIGHTS + N_DIR_LIGHTS; ++i) {
            const float4 lv = lights[2 * i];
            floatV lx = (floatV)(lv.x), ly = (floatV)(lv.y), lz = (floatV)(lv.z);
            if (i < N_POINT_LIGHTS) {
                lx -= pos.x;
                ly -= pos.y;
                lz -= pos.z;
                const floatV il = rsqrt(lx * lx + ly * ly + lz * lz);
                lx *= il;
                ly *= il;
                lz *= il;
            }
            const floatV ndl = n.x * lx + n.y * ly + n.z * lz;
            const floatV on = SELECT((floatV)(0.0f), (floatV)(1.0f), ndl > 0.0f);
            const float3 radiance = lights[2 * i + 1].xyz;
            const floatV d = on * kd * ndl;
            dr += radiance.x * d;
            dg += radiance.y * d;
            db += radiance.z * d;
#if SPECULAR == SPEC_PHONG
            const floatV two_ndl = 2.0f * ndl;
            const floatV x = (two_ndl * n.x - lx) * vx + (two_ndl * n.y - ly) * vy
                           + (two_ndl * n.z - lz) * vz;
#elif SPECULAR == SPEC_BLINN
            const floatV hx = lx + vx, hy = ly + vy, hz = lz + vz;
            const floatV x = (n.x * hx + n.y * hy + n.z * hz) * rsqrt(hx * hx + hy * hy + hz * hz);
#endif
#if SPECULAR != SPEC_NONE
            const floatV s = on * ks * spec_pow_v(MAX_OF(x, 0.0f), kn);
            sr += radiance.x * s;
            sg += radiance.y * s;
            sb += radiance.z * s;
#endif
        }
#ifdef VERTEX_COLORS
        const vec3V vc = interp3v(gather3(colors, f0), gather3(colors, f1), gather3(colors, f2),
                                  w0, w1, w2);
        albedo.x *= vc.x;
        albedo.y *= vc.y;
        albedo.z *= vc.z;
#endif
#if defined(TEXTURED) || defined(VERTEX_COLORS)
        r = albedo.x * MATERIAL_V(BASE_R) * dr + sr;
        g = albedo.y * MATERIAL_V(BASE_G) * dg + sg;
        b = albedo.z * MATERIAL_V(BASE_B) * db + sb;
#else
        r = MATERIAL_V(BASE_R) * dr + sr;
        g = MATERIAL_V(BASE_G) * dg + sg;
        b = MATERIAL_V(BASE_B) * db + sb;
#endif
#endif
#endif
    }
    EACH_LANE(STORE_LANE)
}
#endif
