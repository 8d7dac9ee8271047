/* The output channels over lanes of width LW (a template, outputs.cl includes it once
 * per width after lane_ops.h): kernel OUTPUTS_KERNEL writes LW consecutive output
 * pixels a work-item, each from the visibility-buffer sample nearest its centre. Each
 * lane gathers its own triangle's vertices; the arithmetic runs on every lane at once,
 * and the gathers of all lanes are in flight together (the one-pixel form waits on a
 * chain of three dependent loads, id -> face -> vertex, a pixel at a time). */

/* Channel stores: one vector store where all LW pixels are in the frame, else lane by
 * lane; the 2- and 3-component channels lane by lane (interleaved per pixel). */
#define STORE_LANE(k) if (p0 + 0x##k < n) out[p0 + 0x##k] = LANEL(v, k);
#define ONE_COMPONENT_STORE(name, type, type_lanes) \
    INLINE void FN(name)(__global type *out, const int p0, const int n, const type_lanes v) \
    { \
        if (p0 + LW <= n) \
            STOREL(v, 0, out + p0); \
        else { \
            EACH_LANEL(STORE_LANE) \
        } \
    }
ONE_COMPONENT_STORE(store_int, int, intL)
ONE_COMPONENT_STORE(store_float, float, floatL)
#undef ONE_COMPONENT_STORE
#undef STORE_LANE

INLINE void FN(store2)(__global float2 *out, const int p0, const int n, const vec2L v)
{
#define STORE_LANE(k) if (p0 + 0x##k < n) out[p0 + 0x##k] = (float2)(LANEL(v.x, k), LANEL(v.y, k));
    EACH_LANEL(STORE_LANE)
#undef STORE_LANE
}

INLINE void FN(store3)(__global float *out, const int p0, const int n, const vec3L v)
{
/* three scalar stores: PoCL's vstore3 is a call */
#define STORE_LANE(k) if (p0 + 0x##k < n) { \
    __global float *at = out + 3 * (p0 + 0x##k); \
    at[0] = LANEL(v.x, k); \
    at[1] = LANEL(v.y, k); \
    at[2] = LANEL(v.z, k); \
}
    EACH_LANEL(STORE_LANE)
#undef STORE_LANE
}

__kernel void OUTPUTS_KERNEL(OUTPUTS_PARAMS)
{
    const int p0 = get_global_id(0) * LW;
    if (p0 >= n_pixels)
        return;
    const bool whole = p0 + LW <= n_pixels;
    /* lanes past the frame's end read its last pixel and are never stored */
    const intL pix = MIN_OF(p0 + LANE_IDSL, n_pixels - 1);
    intL sample = pix;
    if (factor > 1) {  /* the centre sample of each pixel's factor x factor */
        intL row, col;
        FN(rows_cols_of)(pix, width, &row, &col);
        sample = (row * factor + factor / 2) * (width * factor) + col * factor + factor / 2;
    }
    const bool in_order = factor == 1 && whole;  /* the samples are the pixels, in order */
    const intL t_raw = in_order ? FN(load_int_aligned)(tri_id + p0) : FN(gather_int)(tri_id, sample);
    const intL covered = t_raw >= 0;
    const floatL zero = (floatL)(0.0f);
    const vec2L zero2 = {zero, zero};
    const vec3L zero3 = {zero, zero, zero};
#ifdef OUT_TRI_ID
    FN(store_int)(tri_id_out, p0, n_pixels, t_raw);
#endif
#ifdef OUT_DEPTH
    FN(store_float)(depth_out, p0, n_pixels,
                    in_order ? FN(load_aligned)(depth + p0) : FN(gather)(depth, sample));
#endif
    if (!FN(any_lane)(covered)) {  /* the background's values */
#ifdef OUT_MESH_ID
        FN(store_int)(mesh_id_out, p0, n_pixels, (intL)(-1));
#endif
#ifdef OUT_NORMAL
        FN(store3)(normal_out, p0, n_pixels, zero3);
#endif
#ifdef OUT_POSITION
        FN(store3)(position_out, p0, n_pixels, zero3);
#endif
#ifdef OUT_UV
        FN(store2)(uv_out, p0, n_pixels, zero2);
#endif
#ifdef OUT_BARY
        FN(store2)(bary_out, p0, n_pixels, zero2);
#endif
#ifdef OUT_VIEW_DEPTH
        FN(store_float)(view_depth_out, p0, n_pixels, (floatL)(INFINITY));
#endif
        return;
    }
    /* Empty lanes take a covered lane's triangle and vertex 0's weights (an empty
     * sample's weights are undefined: the frame does not clear them), so that every
     * lane reads valid data; their channels get the background's values. */
    const intL t = SELECT((intL)(FN(hmax)(t_raw)), t_raw, covered);
    FN(Corners) tri;
    FN(corners_of)(t, faces, &tri);
    const vec2L w = in_order ? FN(load2_aligned)(bary + p0) : FN(gather2)(bary, sample);
    const floatL w1 = SELECT(zero, w.x, covered), w2 = SELECT(zero, w.y, covered);
    const floatL w0 = 1.0f - w1 - w2;
#ifdef OUT_MESH_ID
    FN(store_int)(mesh_id_out, p0, n_pixels,
                  SELECT((intL)(-1), FN(face_int)(face_mesh, &tri), covered));
#endif
#if defined(OUT_NORMAL) || defined(OUT_POSITION)
    const vec3L q0 = FN(xyz)(FN(corner4)(positions, &tri, 0)),
                q1 = FN(xyz)(FN(corner4)(positions, &tri, 1)),
                q2 = FN(xyz)(FN(corner4)(positions, &tri, 2));
    const vec3L pos = FN(interp3)(q0, q1, q2, w0, w1, w2);
#endif
#ifdef OUT_POSITION
    FN(store3)(position_out, p0, n_pixels, FN(select3)(zero3, pos, covered));
#endif
#ifdef OUT_NORMAL
    /* the geometric normal: the side the camera sees, and the fallback normal */
    const vec3L g = FN(cross3)(FN(sub3)(q1, q0), FN(sub3)(q2, q0));
#ifdef SMOOTH_NORMALS
    vec3L n = FN(interp3)(FN(xyz)(FN(corner4)(normals, &tri, 0)),
                          FN(xyz)(FN(corner4)(normals, &tri, 1)),
                          FN(xyz)(FN(corner4)(normals, &tri, 2)), w0, w1, w2);
    const floatL len = FN(sqrt_of)(FN(dot3)(n, n));
    /* opposite vertex normals can cancel: the face normal then, as the shading does */
    const vec3L unit = {n.x / len, n.y / len, n.z / len};
    n = FN(select3)(unit, FN(normalize3)(g), !(len > 1e-12f));
#else
    vec3L n = FN(normalize3)(g);
#endif
    /* the side the camera sees, as lighting takes it */
    n = FN(select3)(n, FN(scale3)(-1.0f, n),
                    FN(dot3)(g, FN(sub3)(FN(splat3)(eye.xyz), pos)) < 0.0f);
    FN(store3)(normal_out, p0, n_pixels, FN(select3)(zero3, n, covered));
#endif
#ifdef OUT_UV
    const vec2L a0 = FN(corner2)(uvs, &tri, 0), a1 = FN(corner2)(uvs, &tri, 1),
                a2 = FN(corner2)(uvs, &tri, 2);
    vec2L st = {w0 * a0.x + w1 * a1.x + w2 * a2.x, w0 * a0.y + w1 * a1.y + w2 * a2.y};
#ifdef PIXEL_MAPPING
    /* a per-pixel mapping's coordinates, lane by lane (the one-pixel mapping code) */
    const intL f0 = FN(corner_vertex)(&tri, 0), f1 = FN(corner_vertex)(&tri, 1),
               f2 = FN(corner_vertex)(&tri, 2);
#define MAP_LANE(k) if (LANEL(covered, k)) { \
        const float2 mapped = mapped_uv( \
            (int3)(LANEL(f0, k), LANEL(f1, k), LANEL(f2, k)), \
            (float3)(LANEL(w0, k), LANEL(w1, k), LANEL(w2, k)), \
            mat_texture[face_mesh[LANEL(t, k)]].z, \
            (float2)(LANEL(st.x, k), LANEL(st.y, k)), obj_positions, obj_normals, mappings, \
            mapping_kinds); \
        LANEL(st.x, k) = mapped.x; \
        LANEL(st.y, k) = mapped.y; }
    EACH_LANEL(MAP_LANE)
#undef MAP_LANE
#endif
    st.x = SELECT(zero, st.x, covered);
    st.y = SELECT(zero, st.y, covered);
    FN(store2)(uv_out, p0, n_pixels, st);
#endif
#ifdef OUT_BARY
    const vec2L b12 = {w1, w2};  /* empty lanes' are 0 already */
    FN(store2)(bary_out, p0, n_pixels, b12);
#endif
#ifdef OUT_VIEW_DEPTH
    const floatL vd = w0 * FN(corner1)(vertex_view_depth, &tri, 0)
                      + w1 * FN(corner1)(vertex_view_depth, &tri, 1)
                      + w2 * FN(corner1)(vertex_view_depth, &tri, 2);
    FN(store_float)(view_depth_out, p0, n_pixels, SELECT((floatL)(INFINITY), vd, covered));
#endif
}
