/* Triangle setup, one work-item per face: edge functions in exact integer
 * arithmetic, the area sign decided after snapping (zero area: culled), culling,
 * the top-left fill rule folded into the edges' constants, depth and 1/w planes, the
 * pixel bounds, the count of triangles in each tile and the slots of single-tile
 * faces (bin.cl then lists them). frame/clip.py explains the fixed
 * point and why int64 never overflows.
 *
 * Faces [0, n_input) are the input faces (skip[i] drops one: wholly outside a
 * plane, or replaced by its clipped pieces); faces [n_input, count) are clipped
 * pieces, piece k of input face piece_orig[k]. */
#include "raster_common.h"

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
    return (int)(d - (k << SUBPIXEL_BITS)) << (9 * e);
}

/* Face i's RasterTri, written field by field into out[i] (built in private memory and
 * copied, its 4-byte stores were read back by the copy's 32-byte loads, which the CPU
 * cannot forward: the largest stall of the kernel), and its tile range. A dropped face
 * returns EMPTY_SPAN and leaves out[i] unwritten: nothing reads it, and a partial write
 * of its 112 bytes cost a cache line's read and write per face (most of a dense mesh's
 * faces at a low resolution). */
INLINE short4 setup_face(const int i, __global const int *faces, __global const int *vx,
                         __global const int *vy, __global const float *depth_hi,
                         __global const float *depth_lo, __global const float *inv_w,
                         __global const uchar *skip, const int has_skip,
                         __global const int *piece_orig, const int n_input, const int width,
                         const int height, const int cull, __global const uchar *face_cull,
                         const int has_face_cull, const int tile_shift,
                         const int sample_dx, const int sample_dy, const int sample_margin,
                         __global RasterTri *out)
{
    if (has_skip && i < n_input && skip[i])
        return EMPTY_SPAN;
    const int f0 = faces[3 * i], f1 = faces[3 * i + 1], f2 = faces[3 * i + 2];
    /* moved by minus the sample's offset from the pixel centre: the pixel centres of
     * the moved triangle are that sample's points of the frame (multisampling) */
    const long x[3] = {vx[f0] - sample_dx, vx[f1] - sample_dx, vx[f2] - sample_dx};
    const long y[3] = {vy[f0] - sample_dy, vy[f1] - sample_dy, vy[f2] - sample_dy};
    /* Screen y points down, so a counter-clockwise (front) triangle has area2 < 0. */
    const long area2 = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    bool keep = cull == CULL_BACK ? area2 < 0 : cull == CULL_FRONT ? area2 > 0 : area2 != 0;
    if (has_face_cull) {  /* a mesh's own cull mode (single-sided glTF materials) too */
        const int own = face_cull[i < n_input ? i : piece_orig[i - n_input]];
        keep = keep && own != FACE_DROPPED  /* not in this pass (transparency's layers) */
               && (own == CULL_BACK ? area2 < 0 : own == CULL_FRONT ? area2 > 0 : true);
    }
    /* the bounds grown by sample_margin: every sample that far from a pixel centre
     * (multisampling, set up once for all samples; 0 otherwise) */
    const long lo_x = MIN_OF(MIN_OF(x[0], x[1]), x[2]) - sample_margin;
    const long hi_x = MAX_OF(MAX_OF(x[0], x[1]), x[2]) + sample_margin;
    const long lo_y = MIN_OF(MIN_OF(y[0], y[1]), y[2]) - sample_margin;
    const long hi_y = MAX_OF(MAX_OF(y[0], y[1]), y[2]) + sample_margin;
    /* Pixel centres p * 256 + 128 within [lo, hi]; >> is floor division here. */
    const int px0 = (int)MAX_OF(-((HALF_PIXEL - lo_x) >> 8), 0L);
    const int py0 = (int)MAX_OF(-((HALF_PIXEL - lo_y) >> 8), 0L);
    const int px1 = (int)MIN_OF((hi_x - HALF_PIXEL) >> 8, (long)(width - 1));
    const int py1 = (int)MIN_OF((hi_y - HALF_PIXEL) >> 8, (long)(height - 1));
    keep = keep && px0 <= px1 && py0 <= py1;
    if (!keep)
        return EMPTY_SPAN;
    const long sign = area2 < 0 ? -1 : 1;
    __global RasterTri *r = &out[i];
    int frac = 0;
    for (int e = 0; e < 3; ++e) {
        const int j = (e + 1) % 3, k = (e + 2) % 3;
        const long a = (y[j] - y[k]) * sign, b = (x[k] - x[j]) * sign;
        const long c = (x[j] * y[k] - x[k] * y[j]) * sign;
        frac |= store_edge(r, e, a, b, HALF_PIXEL * (a + b) + c);
    }
    r->bbox[0] = px0;
    r->bbox[1] = py0;
    r->bbox[2] = px1;
    r->bbox[3] = py1;
    const float inv_area = 1.0f / (float)(area2 < 0 ? -area2 : area2);
    r->inv_area = inv_area;
    /* Depth as raster.cl evaluates it: from the vertex of least depth, each other
     * vertex's depth above it times its weight (edge value * inv_area). After
     * near-plane clipping every depth is >= 0, so inside the triangle each term is
     * >= 0 and nothing cancels, however far off-screen a vertex lies (a plane through
     * one vertex lost all accuracy there: issue 21's triangle). Vertex depths are at
     * most DEPTH_CAP (the clip stage), so no term overflows. Straight-line code: a
     * private array indexed by the least vertex would live in memory. */
    const float h0 = depth_hi[f0], h1 = depth_hi[f1], h2 = depth_hi[f2];
    const float l0 = depth_lo[f0], l1 = depth_lo[f1], l2 = depth_lo[f2];
    const float z0 = h0 + l0, z1 = h1 + l1, z2 = h2 + l2;
    const int least = z1 < z0 ? (z2 < z1 ? 2 : 1) : (z2 < z0 ? 2 : 0);
    const float hb = least == 0 ? h0 : least == 1 ? h1 : h2;
    const float lb = least == 0 ? l0 : least == 1 ? l1 : l2;
    r->zb = least == 0 ? z0 : least == 1 ? z1 : z2;
    r->dz[0] = least == 0 ? 0.0f : ((h0 - hb) + (l0 - lb)) * inv_area;
    r->dz[1] = least == 1 ? 0.0f : ((h1 - hb) + (l1 - lb)) * inv_area;
    r->dz[2] = least == 2 ? 0.0f : ((h2 - hb) + (l2 - lb)) * inv_area;
    const float w0 = inv_w[f0], w1 = inv_w[f1], w2 = inv_w[f2];
    const float scale = 1.0f / MAX_OF(MAX_OF(w0, w1), w2);
    r->inv_w[0] = w0 * scale;
    r->inv_w[1] = w1 * scale;
    r->inv_w[2] = w2 * scale;
    r->orig_id = i < n_input ? i : piece_orig[i - n_input];
    r->clip_index = i < n_input ? -1 : i - n_input;
    r->frac = frac;
    return (short4)(px0 >> tile_shift, py0 >> tile_shift, px1 >> tile_shift, py1 >> tile_shift);
}

/* Count each kept face in every tile it may touch (bin.cl then fills the lists), and
 * give each face that lies in a single tile (most of a dense mesh's) its slot among
 * that tile's single-tile faces, so the lists fill without an atomic for them: a
 * tile's list holds its single-tile faces first (tile_slot), then the others
 * (single_counts says where those begin). With use_local, a work-group counts its
 * single-tile faces in local memory and reserves each tile's run of slots with one
 * global atomic; the few faces spanning several tiles count globally. */
__kernel void setup_triangles(__global const int *faces, __global const int *vx,
                              __global const int *vy, __global const float *depth_hi,
                              __global const float *depth_lo, __global const float *inv_w,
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
    const int i = get_global_id(0);
    const int lid = get_local_id(0), lsize = get_local_size(0);
    /* The barriers are unconditional: PoCL mishandles a work-item's values kept across
     * a barrier inside a branch (the slots came out as garbage), uniform or not. */
    if (use_local)
        for (int b = lid; b < n_tiles; b += lsize)
            local_counts[b] = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    int single_tile = -1, slot = 0;
    if (i < count) {
        const short4 t = setup_face(i, faces, vx, vy, depth_hi, depth_lo, inv_w, skip, has_skip,
                                    piece_orig, n_input, width, height, cull, face_cull,
                                    has_face_cull, tile_shift, sample_dx, sample_dy,
                                    sample_margin, out);
        tile_span[i] = t;
        if (t.x == t.z && t.y == t.w) {
            single_tile = t.y * tiles_x + t.x;
            if (use_local) {
                slot = atomic_inc(&local_counts[single_tile]);
            } else {
                slot = atomic_inc(&single_counts[single_tile]);
                atomic_inc(&tile_counts[single_tile]);
            }
        } else {
            for (int ty = t.y; ty <= t.w; ++ty)
                for (int tx = t.x; tx <= t.z; ++tx)
                    if (tile_may_hold(&out[i], tx, ty, tile_shift, width, height,
                                      sample_margin))
                        atomic_inc(&tile_counts[ty * tiles_x + tx]);
        }
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    /* each tile's run of this group's single-tile faces: its first slot replaces the
     * count */
    if (use_local)
        for (int b = lid; b < n_tiles; b += lsize) {
            const int c = local_counts[b];
            if (c) {
                atomic_add(&tile_counts[b], c);
                local_counts[b] = atomic_add(&single_counts[b], c);
            }
        }
    barrier(CLK_LOCAL_MEM_FENCE);
    if (single_tile >= 0)
        tile_slot[i] = use_local ? slot + local_counts[single_tile] : slot;
}

/* Multisampling with one setup for every sample: RasterTri i as seen from the sample
 * (dx, dy) from each pixel centre (fixed point): its edges' values there, exactly what
 * setup_face makes of the triangle moved by (-dx, -dy) (each edge value gains a dx + b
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
