/* Triangle setup, a face a lane (setup_faces below): edge functions in exact integer
 * arithmetic, the area sign decided after snapping (zero area: culled), culling,
 * the top-left fill rule folded into the edges' constants, the depth terms and 1/w, the
 * pixel bounds, the count of triangles in each tile and the slots of single-tile
 * faces (bin.cl then lists them). frame/clip.py explains the fixed
 * point and why int64 never overflows.
 *
 * Faces [0, n_input) are the input faces (skip[i] drops one: wholly outside a
 * plane, or replaced by its clipped pieces); faces [n_input, count) are clipped
 * pieces, piece k of input face piece_orig[k]. */
#include "raster_common.h"
#ifndef VW
#define VW 1  /* faces a work-item sets up: the device's vector width (frame/setup.py) */
#endif
#define LW VW
#include "lane_ops.h"

/* Each lane's vertex `index` of `vertices` (ScreenVertex, modes.SCREEN_VERTEX_DTYPE):
 * one 32-byte load a lane, its fields in the record's order (x, y, depth_hi,
 * depth_lo, inv_w; tests/test_modes.py checks the layout), then split into lanes. */
#define VERTEX_LANE(k) \
    const int8 v##k = vload8(LANEL(index, k), (__global const int *)vertices);
#define VERTEX_X(k) v##k.s0
#define VERTEX_Y(k) v##k.s1
#define VERTEX_HI(k) v##k.s2
#define VERTEX_LO(k) v##k.s3
#define VERTEX_INV_W(k) v##k.s4
INLINE void FN(gather_vertex)(__global const ScreenVertex *vertices, const intL index,
                              intL *x, intL *y, floatL *hi, floatL *lo, floatL *inv_w)
{
    EACH_LANEL(VERTEX_LANE)
    *x = (intL)(LANESL(VERTEX_X));
    *y = (intL)(LANESL(VERTEX_Y));
    *hi = as_floatL((intL)(LANESL(VERTEX_HI)));
    *lo = as_floatL((intL)(LANESL(VERTEX_LO)));
    *inv_w = as_floatL((intL)(LANESL(VERTEX_INV_W)));
}

/* Edge e of r, a px + b py + d in fixed point with d its value at pixel (0, 0): stores
 * a, b and the fill rule's k (fill_rule_steps); returns the 9 bits of r->frac for edge
 * e (d - 256 k, what FIXED_EDGE adds back). */
INLINE int store_edge(__global RasterTri *r, const int e, const long a, const long b,
                      const long d)
{
    r->a[e] = (int)a;
    r->b[e] = (int)b;
    const long k = fill_rule_steps(a, b, d);
    r->k[e] = k;
    return EDGE_FRAC((int), d, k, e);
}

/* Faces i0 to i0 + LW - 1 (those below count), one a lane (LW = VW faces a work-item on
 * CPUs, whose OpenCL does not vectorize across work-items: the scalar form had spent
 * some 600 cycles a face; 1 on GPUs, the same source): each kept face's RasterTri
 * written field by field into out[i] (built in private memory and copied, its 4-byte
 * stores were read back by the copy's 32-byte loads, which the CPU cannot forward),
 * and every face's tile range into tile_span[i]. A dropped face gets EMPTY_SPAN and
 * leaves out[i] unwritten: nothing reads it, and a partial write of its 112 bytes cost
 * a cache line's read and write per face (most of a dense mesh's faces at a low
 * resolution). The arithmetic runs on the lanes; the loads gather per lane, and the
 * stores go lane by lane. */
INLINE void setup_faces(const int i0, const int count, __global const int *faces,
                        __global const ScreenVertex *vertices, __global const uchar *skip,
                        const int has_skip, __global const int *piece_orig, const int n_input,
                        const int width, const int height, const int cull,
                        __global const uchar *face_cull, const int has_face_cull,
                        const int tile_shift, const int sample_dx, const int sample_dy,
                        const int sample_margin, __global RasterTri *out,
                        __global short4 *tile_span)
{
    const intL face = i0 + LANE_IDSL;
    const intL in_range = face < count;
    const intL at = MIN_OF(face, (intL)(count - 1));  /* lanes past the end load face count-1 */
    const intL piece = MAX_OF(at - n_input, (intL)0);
    /* the input face of each lane (a clipped piece names its source) */
    const intL orig = SELECT(at, FN(gather_int)(piece_orig, piece), at >= n_input);
    const intL f0 = FN(gather_int)(faces, 3 * at), f1 = FN(gather_int)(faces, 3 * at + 1),
               f2 = FN(gather_int)(faces, 3 * at + 2);
    intL sx0, sx1, sx2, sy0, sy1, sy2;
    floatL h0, h1, h2, l0, l1, l2, w0, w1, w2;
    FN(gather_vertex)(vertices, f0, &sx0, &sy0, &h0, &l0, &w0);
    FN(gather_vertex)(vertices, f1, &sx1, &sy1, &h1, &l1, &w1);
    FN(gather_vertex)(vertices, f2, &sx2, &sy2, &h2, &l2, &w2);
    /* moved by minus the sample's offset from the pixel centre: the pixel centres of
     * the moved triangle are that sample's points of the frame (multisampling) */
    const longL x0 = convert_longL(sx0 - sample_dx), x1 = convert_longL(sx1 - sample_dx),
                x2 = convert_longL(sx2 - sample_dx);
    const longL y0 = convert_longL(sy0 - sample_dy), y1 = convert_longL(sy1 - sample_dy),
                y2 = convert_longL(sy2 - sample_dy);
    /* Screen y points down, so a counter-clockwise (front) triangle has area2 < 0. */
    const longL area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
    const intL back = convert_intL(area2 < 0), front = convert_intL(area2 > 0);
    intL keep = in_range & (cull == CULL_BACK ? back : cull == CULL_FRONT ? front
                            : back | front);
    if (has_skip)  /* wholly outside a plane, or replaced by its clipped pieces */
        keep &= !(FN(gather_uchar)(skip, MAX_OF(MIN_OF(at, (intL)(n_input - 1)), (intL)0))
                  != 0 & at < n_input);
    if (has_face_cull) {  /* a mesh's own cull mode (single-sided glTF materials) too */
        const intL own = FN(gather_uchar)(face_cull, orig);
        keep &= own != FACE_DROPPED  /* not in this pass (transparency's layers) */
                & SELECT(SELECT((intL)(-1), front, own == CULL_FRONT), back,
                         own == CULL_BACK) != 0;
    }
    /* the bounds grown by sample_margin: every sample that far from a pixel centre
     * (multisampling, set up once for all samples; 0 otherwise); pixel centres
     * p * 256 + 128 within [lo, hi], >> being floor division here */
    const longL lo_x = MIN_OF(MIN_OF(x0, x1), x2) - sample_margin;
    const longL hi_x = MAX_OF(MAX_OF(x0, x1), x2) + sample_margin;
    const longL lo_y = MIN_OF(MIN_OF(y0, y1), y2) - sample_margin;
    const longL hi_y = MAX_OF(MAX_OF(y0, y1), y2) + sample_margin;
    const intL px0 = MAX_OF(convert_intL(-((HALF_PIXEL - lo_x) >> 8)), (intL)0);
    const intL py0 = MAX_OF(convert_intL(-((HALF_PIXEL - lo_y) >> 8)), (intL)0);
    const intL px1 = convert_intL(MIN_OF((hi_x - HALF_PIXEL) >> 8, (longL)(width - 1)));
    const intL py1 = convert_intL(MIN_OF((hi_y - HALF_PIXEL) >> 8, (longL)(height - 1)));
    keep &= px0 <= px1 & py0 <= py1;
    /* The edges, counter-clockwise whatever the winding: edge e opposite vertex e. */
    const longL flip = SELECT((longL)1, (longL)(-1), convert_longL(back));  /* area2 < 0 */
    const longL a0 = (y1 - y2) * flip, b0 = (x2 - x1) * flip, c0 = (x1 * y2 - x2 * y1) * flip;
    const longL a1 = (y2 - y0) * flip, b1 = (x0 - x2) * flip, c1 = (x2 * y0 - x0 * y2) * flip;
    const longL a2 = (y0 - y1) * flip, b2 = (x1 - x0) * flip, c2 = (x0 * y1 - x1 * y0) * flip;
    const longL d0 = HALF_PIXEL * (a0 + b0) + c0, d1 = HALF_PIXEL * (a1 + b1) + c1,
                d2 = HALF_PIXEL * (a2 + b2) + c2;
    const floatL inv_area = 1.0f / convert_floatL(area2 < 0 ? -area2 : area2);
    /* Depth as raster.cl evaluates it: from the vertex of least depth, each other
     * vertex's depth above it times its weight (edge value * inv_area). After
     * near-plane clipping every depth is >= 0, so inside the triangle each term is
     * >= 0 and nothing cancels, however far off-screen a vertex lies (a plane through
     * one vertex lost all accuracy there: issue 21's triangle). Vertex depths are at
     * most DEPTH_CAP (the clip stage), so no term overflows. */
    const floatL z0 = h0 + l0, z1 = h1 + l1, z2 = h2 + l2;
    const intL least1 = (z1 < z0) & !(z2 < z1), least2 = z1 < z0 ? z2 < z1 : z2 < z0;
    const intL least0 = !least1 & !least2;
    const floatL hb = SELECT(SELECT(h0, h1, least1), h2, least2);
    const floatL lb = SELECT(SELECT(l0, l1, least1), l2, least2);
    const floatL zb = SELECT(SELECT(z0, z1, least1), z2, least2);
    const floatL dz0 = SELECT(((h0 - hb) + (l0 - lb)) * inv_area, (floatL)0.0f, least0);
    const floatL dz1 = SELECT(((h1 - hb) + (l1 - lb)) * inv_area, (floatL)0.0f, least1);
    const floatL dz2 = SELECT(((h2 - hb) + (l2 - lb)) * inv_area, (floatL)0.0f, least2);
    const floatL scale = 1.0f / MAX_OF(MAX_OF(w0, w1), w2);
    /* The fill rule folded into each edge on the lanes at once (as store_edge does one):
     * the lane by lane stores below only store. */
    const longL k0 = FILL_RULE_STEPS(longL, a0, b0, d0), k1 = FILL_RULE_STEPS(longL, a1, b1, d1),
                k2 = FILL_RULE_STEPS(longL, a2, b2, d2);
    const intL frac = EDGE_FRAC(convert_intL, d0, k0, 0) | EDGE_FRAC(convert_intL, d1, k1, 1)
                      | EDGE_FRAC(convert_intL, d2, k2, 2);
    const intL ia0 = convert_intL(a0), ia1 = convert_intL(a1), ia2 = convert_intL(a2);
    const intL ib0 = convert_intL(b0), ib1 = convert_intL(b1), ib2 = convert_intL(b2);
    const floatL iw0 = w0 * scale, iw1 = w1 * scale, iw2 = w2 * scale;
    const intL tx0 = px0 >> tile_shift, ty0 = py0 >> tile_shift, tx1 = px1 >> tile_shift,
               ty1 = py1 >> tile_shift;
    const intL clip_index = SELECT(face - n_input, (intL)(-1), face < n_input);
#define STORE_FACE(L) \
    if (LANEL(in_range, L)) { \
        const int i = i0 + 0x##L; \
        if (!LANEL(keep, L)) { \
            tile_span[i] = EMPTY_SPAN; \
        } else { \
            __global RasterTri *r = &out[i]; \
            r->a[0] = LANEL(ia0, L); \
            r->a[1] = LANEL(ia1, L); \
            r->a[2] = LANEL(ia2, L); \
            r->b[0] = LANEL(ib0, L); \
            r->b[1] = LANEL(ib1, L); \
            r->b[2] = LANEL(ib2, L); \
            r->k[0] = LANEL(k0, L); \
            r->k[1] = LANEL(k1, L); \
            r->k[2] = LANEL(k2, L); \
            r->frac = LANEL(frac, L); \
            r->bbox[0] = LANEL(px0, L); \
            r->bbox[1] = LANEL(py0, L); \
            r->bbox[2] = LANEL(px1, L); \
            r->bbox[3] = LANEL(py1, L); \
            r->inv_area = LANEL(inv_area, L); \
            r->zb = LANEL(zb, L); \
            r->dz[0] = LANEL(dz0, L); \
            r->dz[1] = LANEL(dz1, L); \
            r->dz[2] = LANEL(dz2, L); \
            r->inv_w[0] = LANEL(iw0, L); \
            r->inv_w[1] = LANEL(iw1, L); \
            r->inv_w[2] = LANEL(iw2, L); \
            r->orig_id = LANEL(orig, L); \
            r->clip_index = LANEL(clip_index, L); \
            tile_span[i] = (short4)(LANEL(tx0, L), LANEL(ty0, L), LANEL(tx1, L), LANEL(ty1, L)); \
        } \
    }
    EACH_LANEL(STORE_FACE)
#undef STORE_FACE
}

/* Face i's part of the counts (setup_triangles): a single-tile face's slot among its
 * tile's (with use_local the group's, in local memory), else a count in each tile it
 * may touch. `plain`: the local counts by plain increments, for a work-item that
 * counts its whole group alone. */
INLINE void count_face(const int i, __global const short4 *tile_span,
                       __global const RasterTri *out, const int tiles_x, const int tile_shift,
                       const int width, const int height, const int sample_margin,
                       const int use_local, volatile __local int *local_counts,
                       volatile __global int *tile_counts, volatile __global int *single_counts,
                       __global int *tile_slot, const bool plain)
{
    const short4 t = tile_span[i];
    if (t.x == t.z && t.y == t.w) {  /* a single tile (never a dropped face's span) */
        const int tile = t.y * tiles_x + t.x;
        if (use_local) {  /* the slot among the group's, until its run is known */
            if (plain)
                tile_slot[i] = local_counts[tile]++;
            else
                tile_slot[i] = ATOMIC_INC(&local_counts[tile]);
        } else {
            tile_slot[i] = ATOMIC_INC(&single_counts[tile]);
            ATOMIC_INC(&tile_counts[tile]);
        }
    } else {
        for (int ty = t.y; ty <= t.w; ++ty)
            for (int tx = t.x; tx <= t.z; ++tx)
                if (tile_may_hold(&out[i], tx, ty, tile_shift, width, height, sample_margin))
                    ATOMIC_INC(&tile_counts[ty * tiles_x + tx]);
    }
}

/* Count each kept face in every tile it may touch (bin.cl then fills the lists), and
 * give each face that lies in a single tile (most of a dense mesh's) its slot among
 * that tile's single-tile faces, so the lists fill without an atomic for them: a
 * tile's list holds its single-tile faces first (tile_slot), then the others
 * (single_counts says where those begin). With use_local, a work-group counts its
 * single-tile faces in local memory and reserves each tile's run of slots with one
 * global atomic; the few faces spanning several tiles count globally. */
__kernel void setup_triangles(__global const int *faces,
                              __global const ScreenVertex *vertices,
                              __global const uchar *skip, const int has_skip,
                              __global const int *piece_orig, const int n_input,
                              const int count, const int width, const int height,
                              const int cull, __global const uchar *face_cull,
                              const int has_face_cull, const int tile_shift, const int tiles_x,
                              const int n_tiles, const int use_local,
                              const int sample_dx, const int sample_dy,
                              const int sample_margin, __global RasterTri *out, __global short4 *tile_span,
                              volatile __global int *counts, __global int *tile_slot,
                              volatile __local int *local_counts)
{
    /* one buffer, so the frame fills and reads both with one command each */
    volatile __global int *tile_counts = counts, *single_counts = counts + n_tiles;
    const int i0 = get_global_id(0) * LW, end = MIN_OF(i0 + LW, count);
    const int lid = get_local_id(0), lsize = get_local_size(0);
    /* The barriers are unconditional, and nothing private is kept across them (the
     * faces' tile ranges and slots go through global memory): PoCL mishandles a
     * work-item's values kept across a barrier inside a branch (the slots came out as
     * garbage), uniform or not. */
    if (use_local)
        for (int b = lid; b < n_tiles; b += lsize)
            local_counts[b] = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    if (i0 < count)
        setup_faces(i0, count, faces, vertices, skip, has_skip,
                    piece_orig, n_input, width, height, cull, face_cull, has_face_cull,
                    tile_shift, sample_dx, sample_dy, sample_margin, out, tile_span);
#ifdef GROUP_COUNTED_IN_ORDER
    /* CPUs (frame/setup.py): the group's first work-item counts all its faces, in
     * order, its local counts by plain increments (PoCL runs a group's work-items one
     * after another on one thread anyway): each locked add was a full fence behind the
     * records' stores. */
    barrier(CLK_GLOBAL_MEM_FENCE);
    if (lid == 0) {
        const int first = get_group_id(0) * lsize * LW;
        const int last = MIN_OF(first + lsize * LW, count);
        for (int i = first; i < last; ++i)
            count_face(i, tile_span, out, tiles_x, tile_shift, width, height, sample_margin,
                       use_local, local_counts, tile_counts, single_counts, tile_slot, true);
    }
#else
    for (int i = i0; i < end; ++i)
        count_face(i, tile_span, out, tiles_x, tile_shift, width, height, sample_margin,
                   use_local, local_counts, tile_counts, single_counts, tile_slot, false);
#endif
    barrier(CLK_LOCAL_MEM_FENCE);
    /* each tile's run of this group's single-tile faces: its first slot replaces the
     * count */
    if (use_local)
        for (int b = lid; b < n_tiles; b += lsize) {
            const int c = local_counts[b];
            if (c) {
                ATOMIC_ADD(&tile_counts[b], c);
                local_counts[b] = ATOMIC_ADD(&single_counts[b], c);
            }
        }
    barrier(CLK_LOCAL_MEM_FENCE);
    if (use_local)
        for (int i = i0; i < end; ++i) {
            const short4 t = tile_span[i];
            if (t.x == t.z && t.y == t.w)
                tile_slot[i] += local_counts[t.y * tiles_x + t.x];
        }
}

/* Multisampling with one setup for every sample: RasterTri i as seen from the sample
 * (dx, dy) from each pixel centre (fixed point): its edges' values there, exactly what
 * setup_faces makes of the triangle moved by (-dx, -dy) (each edge value gains a dx + b
 * dy, then the fill rule is folded in again), the rest as it is (the bounds were
 * grown by setup's sample_margin). A dropped face stays unwritten, as setup leaves it. */
__kernel void offset_tris(__global const RasterTri *tris, __global const short4 *tile_span,
                          const int count, const int sample_dx, const int sample_dy,
                          __global RasterTri *out)
{
    KEPT_FACE(i, t, count, tile_span)
    __global const RasterTri *r = &tris[i];
    __global RasterTri *o = &out[i];
    int frac = 0;
    for (int e = 0; e < 3; ++e) {
        const long a = r->a[e], b = r->b[e];
        frac |= store_edge(o, e, a, b, FIXED_EDGE(r, e, (long)r->k[e]) + a * sample_dx
                                       + b * sample_dy);
    }
    for (int c = 0; c < 4; ++c)
        o->bbox[c] = r->bbox[c];
    o->zb = r->zb;
    for (int e = 0; e < 3; ++e) {
        o->dz[e] = r->dz[e];
        o->inv_w[e] = r->inv_w[e];
    }
    o->inv_area = r->inv_area;
    o->orig_id = r->orig_id;
    o->clip_index = r->clip_index;
    o->frac = frac;
}
