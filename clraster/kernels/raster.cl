/* Tile rasterizers writing a visibility buffer (triangle id, barycentric weights,
 * depth); each pixel keeps the nearest depth (ties keep the triangle submitted first,
 * whatever the list's order). Two forms with identical results:
 * raster_tiles, one work-group per (non-empty tile, GROUP x GROUP block of it) and one
 * work-item per pixel walking its tile's list (GPUs); raster_tiles_stamps, one
 * work-item per tile testing VW pixels at once, a stamp of the tile (CPUs, whose
 * OpenCL does not vectorize across work-items).
 *
 * Build options: TILE_SIZE (power of two); VW (4, 8 or 16: the stamp's pixels, for
 * raster_tiles_stamps); SCREEN_WEIGHTS to write screen-space instead of
 * perspective-correct weights (docs/shading-methods.md, section 5); with UBERSHADER=1
 * the `features` argument's s5 chooses that at run time instead; CUTOUTS when some
 * material may be cut out (alpha_mode "mask"): a candidate of such a material wins a
 * pixel only where its alpha reaches the cutoff (opaque_at; CUTOUT_TEXTURES and
 * CUTOUT_VERTEX_ALPHA for what that alpha multiplies); PEEL for a layer of
 * transparency (frame/blend.py): a candidate counts only behind the pixel's floor (the
 * layer before: of equal depths, a later input face) and in front of its ceiling (the
 * opaque surface), so each pass finds the next surface in the visibility order;
 * SAMPLES (raster_tiles_stamps only) for multisampling's samples in one pass, with
 * FIRST_PLANE_WEIGHTS only the first sample's weights and depths written (the others'
 * ids alone: multisampling's shading solves their weights where it needs them, and
 * reads no depth of theirs). */
#include "raster_common.h"  /* and inline_ops.h */

/* Products and sums rounded one by one, the same in every kernel and lane width. */
#pragma OPENCL FP_CONTRACT OFF
#ifdef CUTOUT_TEXTURES  /* the alpha test: one pixel's texture lookup */
#define LW 1
#include "lane_ops.h"
#include "texture.h"
#undef LW
#endif

#ifndef UBERSHADER
#define UBERSHADER 0
#endif

#ifndef TILE_SIZE
#error "TILE_SIZE must be defined"
#endif

/* Behind the floor (depth, input face) and in front of the ceiling: the visibility
 * order's next surface after the floor's (PEEL), for one pixel's values. */
#define BEYOND(z, orig, floor_z, floor_t, ceil_z) \
    ((z) < (ceil_z) && ((z) > (floor_z) || ((z) == (floor_z) && (orig) > (floor_t))))
#define PEEL_PARAMS __global const float *floor_depth, __global const int *floor_id, \
    __global const float *ceil_depth

/* What the alpha test reads (1-element placeholders where unused: without CUTOUTS;
 * the texture's tables without CUTOUT_TEXTURES, vertex_alpha without
 * CUTOUT_VERTEX_ALPHA). */
#define MASK_PARAMS __global const int *faces, __global const int *face_material, \
    __global const int4 *mat_texture, __global const float8 *materials, \
    __global const float2 *uvs, __global const TEXEL *texels, \
    __global const int4 *tex_levels, __global const int4 *textures, \
    __global const float *vertex_alpha
#define MASK_VALUES faces, face_material, mat_texture, materials, uvs, texels, tex_levels, \
    textures, vertex_alpha
/* The tile lists hold fewer pairs than the counts asked for (bin.cl): draw nothing. */
#define BINS_SHORT(summary, capacity) ((summary)[0] > (capacity))
#define GROUP (TILE_SIZE < 16 ? TILE_SIZE : 16)
#define GROUPS_PER_SIDE (TILE_SIZE / GROUP)

/* The weights of the input triangle behind RasterTri r at pixel (px, py), as the
 * visibility buffer stores them (clipped pieces mapped back to their input face), at
 * the point (dx, dy) from the pixel centre (fixed point: a sample of a pass over all of
 * a pixel's samples; 0 otherwise): each edge value gains a dx + b dy, exactly. */
INLINE float2 fragment_weights(__global const RasterTri *r, __global const float *clip_weights,
                               const int px, const int py, const int dx, const int dy,
                               const int8 features)
{
    float w0 = (float)(edge_value(r, 0, px, py) + (long)r->a[0] * dx + (long)r->b[0] * dy)
               * r->inv_area;
    float w1 = (float)(edge_value(r, 1, px, py) + (long)r->a[1] * dx + (long)r->b[1] * dy)
               * r->inv_area;
    float w2 = (float)(edge_value(r, 2, px, py) + (long)r->a[2] * dx + (long)r->b[2] * dy)
               * r->inv_area;
#if UBERSHADER
    if (!features.s5) {
#endif
#if UBERSHADER || !defined(SCREEN_WEIGHTS)
        w0 *= r->inv_w[0];
        w1 *= r->inv_w[1];
        w2 *= r->inv_w[2];
        const float norm = 1.0f / (w0 + w1 + w2);
        w0 *= norm;
        w1 *= norm;
        w2 *= norm;
#endif
#if UBERSHADER
    }
#endif
    float2 bary = (float2)(w1, w2);
    if (r->clip_index >= 0) {
        /* Weights of the clipped piece's vertices -> weights of the input triangle. */
        __global const float *m = clip_weights + 9 * r->clip_index;
        bary = (float2)(w0 * m[1] + w1 * m[4] + w2 * m[7], w0 * m[2] + w1 * m[5] + w2 * m[8]);
    }
    return bary;
}

/* The winning triangle's outputs at pixel (px, py) (at its point (dx, dy):
 * fragment_weights). */
INLINE void write_fragment(__global const RasterTri *tris, __global const float *clip_weights,
                           const int best, const float best_z, const int px, const int py,
                           const int dx, const int dy, const int width, const int8 features,
                           __global int *out_id, __global float *out_depth,
                           __global float2 *out_bary)
{
    __global const RasterTri *r = &tris[best];
    const int p = py * width + px;
    out_id[p] = r->orig_id;
    out_depth[p] = MAX_OF(best_z, 0.0f);
    out_bary[p] = fragment_weights(r, clip_weights, px, py, dx, dy, features);
}

#ifdef CUTOUTS
/* Whether RasterTri r is seen at pixel (px, py) (at its point (dx, dy):
 * fragment_weights): not a cut-out there. A masked material's alpha, its texture's
 * (level 0, bilinear, at the interpolated coordinates) times the interpolated vertex
 * alpha, must reach its cutoff over its opacity (frame/assemble.py's material_row: -1
 * for every other material, which is opaque). */
INLINE bool opaque_at(__global const RasterTri *r, __global const float *clip_weights,
                      const int px, const int py, const int dx, const int dy,
                      const int8 features, MASK_PARAMS)
{
    const int mat = face_material[r->orig_id];
    const float cutoff = materials[mat].MAT_ALPHA_CUTOFF;
    if (cutoff < 0.0f)
        return true;
    float alpha = 1.0f;
#if defined(CUTOUT_TEXTURES) || defined(CUTOUT_VERTEX_ALPHA)
    const float2 b = fragment_weights(r, clip_weights, px, py, dx, dy, features);
    const int3 f = vload3(r->orig_id, faces);
#endif
#ifdef CUTOUT_TEXTURES
    const int4 mt = mat_texture[mat];
    if (mt.x >= 0) {
        const float2 st = (1.0f - b.x - b.y) * uvs[f.x] + b.x * uvs[f.y] + b.y * uvs[f.z];
        const int4 tex = textures[mt.x];
        alpha = level_lookup_1(texels, tex_levels, tex.x, tex, reduce_coord_1(st.x, tex.z),
                               reduce_coord_1(st.y, tex.w), true).w;
    }
#endif
#ifdef CUTOUT_VERTEX_ALPHA
    alpha *= (1.0f - b.x - b.y) * vertex_alpha[f.x] + b.x * vertex_alpha[f.y]
             + b.y * vertex_alpha[f.z];
#endif
    return alpha >= cutoff;
}
#define SEEN(r, px, py, dx, dy) opaque_at(r, clip_weights, px, py, dx, dy, features, MASK_VALUES)
#else
#define SEEN(r, px, py, dx, dy) true
#endif


/* Depth of triangle r at a pixel centre, in the same arithmetic in every kernel and
 * lane width (nothing fused: FP_CONTRACT OFF above), so all forms agree bit for bit:
 * the frame is cut in 4x4 blocks; the depth at a block's first pixel comes from the
 * exact edge values there (depth_at_fixed, of values in fixed point; setup.cl: the
 * least depth plus non-negative terms, accurate however far the vertices lie), and the
 * change from there to pixel (i, j) of the block (0 <= i, j <= 3), OFFSET_DEPTH of
 * exact edge steps. */
INLINE float depth_at_fixed(__global const RasterTri *r, const long f0, const long f1,
                            const long f2)
{
    return r->zb + (((float)f0 * r->dz[0] + (float)f1 * r->dz[1]) + (float)f2 * r->dz[2]);
}

/* Edge e's step from a block's first pixel to its pixel (i, j), in pixel units. */
#define EDGE_STEP(r, e, i, j) ((r)->a[e] * (i) + (r)->b[e] * (j))
#define OFFSET_DEPTH(r, step0, step1, step2) \
    ((step0) * ((r)->dz[0] * SUBPIXEL) + (step1) * ((r)->dz[1] * SUBPIXEL) \
     + (step2) * ((r)->dz[2] * SUBPIXEL))

/* The depth at pixel (px, py), at the point where each edge's exact value is off0,
 * off1, off2 more than at the centre (a sample's a dx + b dy; 0 at the centre). */
INLINE float pixel_depth(__global const RasterTri *r, const int px, const int py,
                         const long off0, const long off1, const long off2)
{
    const int i = px & 3, j = py & 3;
    return depth_at_fixed(r, edge_value(r, 0, px - i, py - j) + off0,
                          edge_value(r, 1, px - i, py - j) + off1,
                          edge_value(r, 2, px - i, py - j) + off2)
           + OFFSET_DEPTH(r, (float)EDGE_STEP(r, 0, i, j), (float)EDGE_STEP(r, 1, i, j),
                          (float)EDGE_STEP(r, 2, i, j));
}

/* Whether sample s of a pixel, whose samples see faces FACE(0), FACE(1), ... (-1: none),
 * is the first of them to see its face, into `first`: multisampling's later plane s
 * shades the pixel for that face (frame/msaa.py). Scalars or lanes alike. */
#define FIRST_TO_SEE(first, FACE, s) do { \
        first = FACE(s) >= 0; \
        for (int r_ = 0; r_ < (s); ++r_) \
            first &= FACE(r_) != FACE(s); \
    } while (0)

/* Multisampling's planes rasterized a pass a sample (GPUs' kernel, large tiles), what
 * the stamp kernel's one pass writes beside them: each pixel's flag of mixed samples
 * (they do not all see one face) and the later planes' lists of the pixels they shade,
 * plane s's at (s - 1) * plane_stride, their lengths counted in later_counts (zeroed).
 * A work-item a pixel. */
__kernel void classify_samples(__global const int *plane_ids, const int plane_stride,
                               const int samples, const int n_pixels,
                               __global uchar *out_mixed, __global int *later_lists,
                               volatile __global int *later_counts)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    int face[SAMPLES_MOST];
    bool mixed = false;
    for (int s = 0; s < samples; ++s) {
        face[s] = plane_ids[s * plane_stride + p];
        mixed |= face[s] != face[0];
    }
    out_mixed[p] = mixed;
    if (mixed)
        for (int s = 1; s < samples; ++s) {
            bool first;
#define FACE_OF(r) face[r]
            FIRST_TO_SEE(first, FACE_OF, s);
#undef FACE_OF
            if (first)
                later_lists[(s - 1) * plane_stride + ATOMIC_INC(&later_counts[s - 1])] = p;
        }
}

/* The buffers a raster pass writes, cleared before it (frame/raster.py clear_planes):
 * ids -1 over n_ids elements, depths +inf over n_depth, multisampling's flags of mixed
 * pixels 0 over n_mixed words, CLEAR_CHUNK consecutive
 * elements a work-item: on a CPU (VW) a run of 16-byte stores, both threads at once,
 * where PoCL's fill runs on one (16 MB at 1920x1080: 1.05 -> 0.46 ms); elsewhere one
 * element, neighbouring work-items writing neighbouring words. A chunk starts at a
 * multiple of 64 elements from the buffer's start, which is 16-byte aligned. */
#ifdef VW
#define CLEAR_CHUNK 64
#else
#define CLEAR_CHUNK 1
#endif
/* Words [first, first + CLEAR_CHUNK) of p's first n set to `value`. */
INLINE void clear_run(__global int *p, const int n, const int first, const int value)
{
#if CLEAR_CHUNK > 1
    if (first + CLEAR_CHUNK <= n) {
        __global int4 *run = (__global int4 *)(p + first);
        for (int k = 0; k < CLEAR_CHUNK / 4; ++k)
            run[k] = (int4)(value);
        return;
    }
#endif
    for (int k = first; k < MIN_OF(first + CLEAR_CHUNK, n); ++k)
        p[k] = value;
}

__kernel void clear_planes(__global int *ids, __global float *depth, __global int *mixed,
                           const int n_ids, const int n_depth, const int n_mixed)
{
    const int first = get_global_id(0) * CLEAR_CHUNK;
    clear_run(ids, n_ids, first, -1);
    clear_run((__global int *)depth, n_depth, first, as_int(INFINITY));  /* +inf's bits */
    clear_run(mixed, n_mixed, first, 0);  /* multisampling's flags, four a word */
}

__kernel __attribute__((reqd_work_group_size(GROUP, GROUP, 1)))
void raster_tiles(__global const int *tiles,
                  __global const int *tile_offsets,
                  __global const int *tile_tris,
                  __global const int *bin_summary, const int capacity,
                  volatile __global int *next_tile,  /* the stamp kernel's; unused here */
                  __global const RasterTri *tris,
                  __global const float *clip_weights,
                  const int tiles_x, const int width, const int height, const int8 features,
                  __global int *out_id, __global float *out_depth, __global float2 *out_bary,
                  /* the stamp kernel's (SAMPLES); unused here */
                  const int plane_stride, __global uchar *out_mixed, __global int *later_lists,
                  volatile __global int *later_counts,
                  /* the alpha test (MASK_PARAMS) */
                  __global const int *faces, __global const int *face_material,
                  __global const int4 *mat_texture, __global const float8 *materials,
                  __global const float2 *uvs, __global const TEXEL *texels,
                  __global const int4 *tex_levels, __global const int4 *textures,
                  __global const float *vertex_alpha,
                  /* a layer of transparency (PEEL; placeholders otherwise) */
                  PEEL_PARAMS)
{
    const int group = get_group_id(0);
    /* Groups past the listed tiles (a launch sized before the count was known), and
     * every group where the lists were given too little room, draw nothing. */
    if (BINS_SHORT(bin_summary, capacity)
        || group / (GROUPS_PER_SIDE * GROUPS_PER_SIDE) >= bin_summary[1])
        return;
    const int tile = tiles[group / (GROUPS_PER_SIDE * GROUPS_PER_SIDE)];
    const int sub = group % (GROUPS_PER_SIDE * GROUPS_PER_SIDE);
    const int px = (tile % tiles_x) * TILE_SIZE + (sub % GROUPS_PER_SIDE) * GROUP
                   + (int)get_local_id(0);
    const int py = (tile / tiles_x) * TILE_SIZE + (sub / GROUPS_PER_SIDE) * GROUP
                   + (int)get_local_id(1);
    if (px >= width || py >= height)
        return;
#ifdef PEEL
    const int here = py * width + px;
    const float floor_z = floor_depth[here], ceil_z = ceil_depth[here];
    const int floor_t = floor_id[here];
#define PEELED(z, orig) BEYOND(z, orig, floor_z, floor_t, ceil_z)
#else
#define PEELED(z, orig) true
#endif
    float best_z = INFINITY;
    int best = -1;
    const int end = tile_offsets[tile + 1];
    for (int i = tile_offsets[tile]; i < end; ++i) {
        const int t = tile_tris[i];
        __global const RasterTri *r = &tris[t];
        if (px < r->bbox[0] || px > r->bbox[2] || py < r->bbox[1] || py > r->bbox[3])
            continue;
        if (!INSIDE(r, px, py))
            continue;
        const float z = pixel_depth(r, px, py, 0, 0, 0);
        if (z <= 1.0f && PEELED(z, r->orig_id) && NEARER(z, r->orig_id, best_z, best, tris)
            && SEEN(r, px, py, 0, 0)) {
            best_z = z;
            best = t;
        }
    }
#undef PEELED
    if (best < 0)
        return;  /* the frame was cleared before the launch */

    write_fragment(tris, clip_weights, best, best_z, px, py, 0, 0, width, features, out_id,
                   out_depth, out_bary);
}

#ifdef VW
#define LW VW
#include "lane_ops.h"
/* Records are fetched this many list entries ahead: a dense mesh's lie scattered over
 * megabytes, and a load that misses holds up the instructions behind it, where a
 * prefetch waits for nothing. Each of a record's cache lines (112 bytes: two or three). */
#define PREFETCH_AHEAD 8
#define PREFETCH_RECORD(r) do { \
    PREFETCH((__global const char *)(r)); \
    PREFETCH((__global const char *)(r) + 64); \
    PREFETCH((__global const char *)(r) + sizeof(RasterTri) - 1); } while (0)
/* A stamp: VW pixels of a tile tested at once, STAMP_W x STAMP_H (lane l at column
 * l % STAMP_W, row l / STAMP_W); the tile's depth and winner arrays hold stamp after
 * stamp, so each stamp is one vector load and store. */
#if VW == 16
#define STAMP_W 4
#define STAMP_H 4
#elif VW == 8
#define STAMP_W 4
#define STAMP_H 2
#else
#define STAMP_W 2
#define STAMP_H 2
#endif
#define STAMPS_X (TILE_SIZE / STAMP_W)
/* Stamps in a 4x4 block of the frame (depth is evaluated per block: pixel_depth). */
#define BLOCK_STAMPS (16 / VW)
/* Triangles reaching at most this many pixel centres of a tile are tested pixel by
 * pixel: cheaper than a stamp's vector set-up (the 1.3M-triangle icosphere's raster
 * at 1920x1080: 50 ms with every triangle in stamps, 39 with this; 6 or 9 measure the
 * same as 4). */
#define SCALAR_PIXELS 4
/* Where the tile's pixel (i, j) lies in those arrays. */
#define STAMP_AT(i, j) ((((j) / STAMP_H) * STAMPS_X + (i) / STAMP_W) * VW \
                        + ((j) % STAMP_H) * STAMP_W + (i) % STAMP_W)

/* An edge's value at a stamp's first pixel, clamped to +-2^30, keeps its sign at every
 * lane: a lane adds a i + b j with i, j <= 3 and |a|, |b| < 2^26 (the guard band,
 * frame/clip.py), at most 6 * 2^26 < 2^29, so the sum fits an int. */
#define EDGE_LIMIT (1L << 30)
#define EDGE_AT_STAMP(k) ((intL)((int)CLAMP_TO((k), -EDGE_LIMIT, EDGE_LIMIT)))

#define ORIG_LANE(k) tris[MAX_OF(best.s##k, 0)].orig_id
#ifdef CUTOUTS
#define SEEN_LANE(k) (!nearer.s##k || opaque_at(r, clip_weights, px + lane_x.s##k, \
    py + lane_y.s##k, sample_dx[s], sample_dy[s], features, MASK_VALUES) ? -1 : 0)
#endif

/* SAMPLES > 1: one pass over every sample of multisampling (frame/msaa.py), each at its
 * offset from the pixel centre (modes.SAMPLE_POSITIONS, fixed point), into plane s of
 * the outputs at s * plane_stride: the planes a pass a sample over the triangles moved
 * by minus its offset (setup.cl's offset_tris) would make, bit for bit, for the list
 * walk, the bounds and the depth offsets of a triangle paid once for all its samples.
 * Setup grew the bounds and the tile tests by the largest offset. */
#ifndef SAMPLES
#define SAMPLES 1
#endif
#if SAMPLES > 1 && defined(PEEL)
#error "a layer of transparency (PEEL) takes one sample a pass"
#endif
#define TILE_STAMPS (TILE_SIZE * TILE_SIZE / VW)

/* A work-item a non-empty tile at a time (the frame is cleared before the launch),
 * walking each triangle's stamps inside the tile (its bounding box clipped to the
 * tile). Every pixel sees the same triangles in the same
 * order with the same arithmetic as raster_tiles, so the results are identical. */
__kernel void raster_tiles_stamps(__global const int *tiles,
                                  __global const int *tile_offsets,
                                  __global const int *tile_tris,
                                  __global const int *bin_summary, const int capacity,
                                  volatile __global int *next_tile,
                                  __global const RasterTri *tris,
                                  __global const float *clip_weights,
                                  const int tiles_x, const int width, const int height,
                                  const int8 features, __global int *out_id,
                                  __global float *out_depth, __global float2 *out_bary,
                                  const int plane_stride, __global uchar *out_mixed,
                                  __global int *later_lists,
                                  volatile __global int *later_counts,
                                  /* the alpha test (MASK_PARAMS) */
                                  __global const int *faces, __global const int *face_material,
                                  __global const int4 *mat_texture, __global const float8 *materials,
                                  __global const float2 *uvs, __global const TEXEL *texels,
                                  __global const int4 *tex_levels, __global const int4 *textures,
                                  __global const float *vertex_alpha,
                                  /* a layer of transparency (PEEL; placeholders otherwise) */
                                  PEEL_PARAMS)
{
    const int sample_dx[SAMPLES] = {SAMPLE_TABLE(DX, SAMPLES)};
    const int sample_dy[SAMPLES] = {SAMPLE_TABLE(DY, SAMPLES)};
    if (BINS_SHORT(bin_summary, capacity))
        return;
    /* Each work-item takes the next listed tile until none is left: the launch need not
     * know how many there are (bin_layout counts them on the device), and a tile of
     * many triangles holds up only the work-item that drew it. */
    const int listed = bin_summary[1];
    for (int next = ATOMIC_INC(next_tile); next < listed; next = ATOMIC_INC(next_tile)) {
        const int tile = tiles[next];
        const int x0 = (tile % tiles_x) * TILE_SIZE, y0 = (tile / tiles_x) * TILE_SIZE;
        /* Vector arrays, sample after sample: each stamp aligned to its vector (a split one
         * costs twice). */
        floatL depth_v[SAMPLES * TILE_STAMPS];
        intL winner_v[SAMPLES * TILE_STAMPS];
        for (int s = 0; s < SAMPLES * TILE_STAMPS; ++s) {
            depth_v[s] = (floatL)(INFINITY);
            winner_v[s] = (intL)(-1);
        }
        float *depth = (float *)depth_v;
        int *winner = (int *)winner_v;
    #ifdef PEEL
        /* the tile's floors and ceilings, laid out as depth_v (a pixel past the frame's
         * edge takes none: its ceiling is -inf) */
        floatL floor_z_v[TILE_STAMPS], ceil_v[TILE_STAMPS];
        intL floor_t_v[TILE_STAMPS];
        float *floor_z = (float *)floor_z_v, *ceil_z = (float *)ceil_v;
        int *floor_t = (int *)floor_t_v;
        for (int j = 0; j < TILE_SIZE; ++j)
            for (int i = 0; i < TILE_SIZE; ++i) {
                const int at = STAMP_AT(i, j), px = x0 + i, py = y0 + j;
                const bool in_frame = px < width && py < height;
                const int here = in_frame ? py * width + px : 0;
                floor_z[at] = floor_depth[here];
                floor_t[at] = floor_id[here];
                ceil_z[at] = in_frame ? ceil_depth[here] : -INFINITY;
            }
    #define PEELED_AT(at, z, orig) BEYOND(z, orig, floor_z[at], floor_t[at], ceil_z[at])
    #define PEELED_STAMP(s, z, orig) (((z) < ceil_v[s]) & (((z) > floor_z_v[s]) \
        | (((z) == floor_z_v[s]) & ((intL)(orig) > floor_t_v[s]))))
    #else
    #define PEELED_AT(at, z, orig) true
    #define PEELED_STAMP(s, z, orig) ((intL)(-1))
    #endif
        const intL lane_x = LANE_IDSL % STAMP_W, lane_y = LANE_IDSL / STAMP_W;
        const int end = tile_offsets[tile + 1];
        /* The list's records prefetched PREFETCH_AHEAD triangles ahead, and the next
         * triangle's bounds loaded an iteration ahead: waiting for each record's cache
         * lines was the largest stall (the bunny's raster at 480x270: 1.28 -> 1.08 ms with
         * the load ahead, 3.3 -> 1.5 ms with the prefetch in a slower phase). */
        int k = tile_offsets[tile];
        int t_next = k < end ? tile_tris[k] : 0;
        /* the bounds lie at a multiple of 16 bytes in a record of a multiple of 16
         * (modes.RASTER_TRI_DTYPE, tests/test_modes.py): a plain load, where PoCL's
         * vload4 is a call */
        int4 bounds_next = k < end ? *(__global const int4 *)tris[t_next].bbox : (int4)(0);
        for (int j = k + 1; j < MIN_OF(k + PREFETCH_AHEAD, end); ++j)
            PREFETCH_RECORD(tris + tile_tris[j]);
        for (; k < end; ++k) {
            const int t = t_next;
            const int4 bounds = bounds_next;
            if (k + PREFETCH_AHEAD < end)
                PREFETCH_RECORD(tris + tile_tris[k + PREFETCH_AHEAD]);
            if (k + 1 < end) {
                t_next = tile_tris[k + 1];
                bounds_next = *(__global const int4 *)tris[t_next].bbox;
            }
            __global const RasterTri *r = &tris[t];
            const int bx0 = MAX_OF(bounds.x, x0), bx1 = MIN_OF(bounds.z, x0 + TILE_SIZE - 1);
            const int by0 = MAX_OF(bounds.y, y0), by1 = MIN_OF(bounds.w, y0 + TILE_SIZE - 1);
            if (bx0 > bx1 || by0 > by1)
                continue;
            /* Each sample's edges: its exact offset a dx + b dy (fixed point), and its
             * inside test's constant less the pixel centre's (pixel steps: the fill rule
             * folded in again, as offset_tris does). */
            long off[SAMPLES][3], dk[SAMPLES][3], dk_most[3] = {0, 0, 0};
            for (int s = 0; s < SAMPLES; ++s)
                for (int e = 0; e < 3; ++e) {
                    off[s][e] = (long)r->a[e] * sample_dx[s] + (long)r->b[e] * sample_dy[s];
                    dk[s][e] = SAMPLES == 1 ? 0 : fill_rule_steps(
                        r->a[e], r->b[e], FIXED_EDGE(r, e, r->k[e]) + off[s][e]) - r->k[e];
                    dk_most[e] = s == 0 ? dk[s][e] : MAX_OF(dk_most[e], dk[s][e]);
                }
            if ((bx1 - bx0 + 1) * (by1 - by0 + 1) <= SCALAR_PIXELS) {
                /* A few pixel centres in reach (most triangles of a dense mesh): cheaper one
                 * by one than as stamps, with the same arithmetic. */
                for (int py = by0; py <= by1; ++py)
                    for (int px = bx0; px <= bx1; ++px) {
                        const long s0 = EDGE_STEPS(r, 0, px, py), s1 = EDGE_STEPS(r, 1, px, py),
                                   s2 = EDGE_STEPS(r, 2, px, py);
                        /* No sample inside where none is at the one each edge favours
                         * most (the bounds grew by the samples' reach); one branch on
                         * the signs together, where three mispredicted apart. */
                        if (SAMPLES > 1
                            && ((s0 + dk_most[0]) | (s1 + dk_most[1]) | (s2 + dk_most[2])) < 0)
                            continue;
                        for (int s = 0; s < SAMPLES; ++s) {
                            const long e0 = s0 + dk[s][0], e1 = s1 + dk[s][1], e2 = s2 + dk[s][2];
                            if ((e0 | e1 | e2) < 0)
                                continue;
                            const int at = s * TILE_SIZE * TILE_SIZE + STAMP_AT(px - x0, py - y0);
                            const float z = pixel_depth(r, px, py, off[s][0], off[s][1],
                                                        off[s][2]);
                            if (z <= 1.0f && PEELED_AT(at, z, r->orig_id)
                                && NEARER(z, r->orig_id, depth[at], winner[at], tris)
                                && SEEN(r, px, py, sample_dx[s], sample_dy[s])) {
                                depth[at] = z;
                                winner[at] = t;
                            }
                        }
                    }
                continue;
            }
            const int sx0 = (bx0 - x0) / STAMP_W, sx1 = (bx1 - x0) / STAMP_W;
            const int sy0 = (by0 - y0) / STAMP_H, sy1 = (by1 - y0) / STAMP_H;
            /* The edge tests at the first stamp's first pixel, stepped by a stamp. */
            const int first_x = x0 + sx0 * STAMP_W, first_y = y0 + sy0 * STAMP_H;
            const long a0 = r->a[0], a1 = r->a[1], a2 = r->a[2];
            const long b0 = r->b[0], b1 = r->b[1], b2 = r->b[2];
            long row0 = a0 * first_x + b0 * first_y + r->k[0];
            long row1 = a1 * first_x + b1 * first_y + r->k[1];
            long row2 = a2 * first_x + b2 * first_y + r->k[2];
            const intL lane0 = r->a[0] * lane_x + r->b[0] * lane_y;
            const intL lane1 = r->a[1] * lane_x + r->b[1] * lane_y;
            const intL lane2 = r->a[2] * lane_x + r->b[2] * lane_y;
            /* Each stamp's depth offsets from its 4x4 block's first pixel (pixel_depth):
             * one vector for each place a stamp takes in a block. */
            floatL depth_offset[BLOCK_STAMPS];
            for (int q = 0; q < BLOCK_STAMPS; ++q) {
                const intL i = lane_x + (q % (4 / STAMP_W)) * STAMP_W;
                const intL j = lane_y + (q / (4 / STAMP_W)) * STAMP_H;
                depth_offset[q] = OFFSET_DEPTH(r, convert_floatL(EDGE_STEP(r, 0, i, j)),
                                               convert_floatL(EDGE_STEP(r, 1, i, j)),
                                               convert_floatL(EDGE_STEP(r, 2, i, j)));
            }
            /* A sample's edges at the stamp's lanes, in ints: the clamped values at the
             * centres plus its steps dk, which keeps every sign (a sample lies within
             * half a pixel, so |dk| <= (|a| + |b|) / 2 < 2^26, and with the lanes' steps
             * under 1.5 * 2^28 the sum stays under 2^31 and cannot cross zero where the
             * clamp cut 2^30): the clamp is paid once a stamp, not once a sample. */
            int step_of[SAMPLES][3], step_most[3];
            for (int e = 0; e < 3; ++e) {
                step_most[e] = (int)dk_most[e];
                for (int s = 0; s < SAMPLES; ++s)
                    step_of[s][e] = (int)dk[s][e];
            }
            for (int sy = sy0; sy <= sy1; ++sy) {
                long e0 = row0, e1 = row1, e2 = row2;
                for (int sx = sx0; sx <= sx1;
                     ++sx, e0 += a0 * STAMP_W, e1 += a1 * STAMP_W, e2 += a2 * STAMP_W) {
                    const intL q0 = EDGE_AT_STAMP(e0) + lane0, q1 = EDGE_AT_STAMP(e1) + lane1,
                               q2 = EDGE_AT_STAMP(e2) + lane2;
                    /* No lane inside every edge at the sample each edge favours most: no
                     * sample of the stamp is inside (one test, as without samples). */
                    if (SAMPLES > 1
                        && !FN(any_lane)(((q0 + step_most[0]) | (q1 + step_most[1])
                                          | (q2 + step_most[2])) >= 0))
                        continue;
                    const int px = x0 + sx * STAMP_W, py = y0 + sy * STAMP_H;
                    /* the stamp's place in its 4x4 block, and the edges' exact values at the
                     * block's first pixel (pixel_depth's, from the stepped ones) */
                    const int bi = px & 3, bj = py & 3;
                    const int q = (bi / STAMP_W) + (bj / STAMP_H) * (4 / STAMP_W);
                    const long f0 = FIXED_EDGE(r, 0, e0 - a0 * bi - b0 * bj);
                    const long f1 = FIXED_EDGE(r, 1, e1 - a1 * bi - b1 * bj);
                    const long f2 = FIXED_EDGE(r, 2, e2 - a2 * bi - b2 * bj);
                    for (int s = 0; s < SAMPLES; ++s) {
#if SAMPLES > 1
                        const intL inside = ((q0 + step_of[s][0]) | (q1 + step_of[s][1])
                                             | (q2 + step_of[s][2])) >= 0;
#else
                        const intL inside = (q0 | q1 | q2) >= 0;
#endif
                        if (!FN(any_lane)(inside))
                            continue;
                        const floatL z = depth_at_fixed(r, f0 + off[s][0], f1 + off[s][1],
                                                        f2 + off[s][2]) + depth_offset[q];
                        const int at = s * TILE_STAMPS + sy * STAMPS_X + sx;
                        const floatL best_z = depth_v[at];
                        const intL best = winner_v[at];
                        const intL candidate = inside & (z <= 1.0f)
                                               & PEELED_STAMP(at, z, r->orig_id);
                        intL nearer = candidate & (z < best_z);
                        const intL tie = candidate & (z == best_z);
                        if (FN(any_lane)(tie))  /* NEARER: of equal depths the earlier input face */
                            nearer |= tie & ((intL)(r->orig_id) < (intL)(LANESL(ORIG_LANE)));
    #ifdef CUTOUTS
                        if (FN(any_lane)(nearer))
                            nearer &= (intL)(LANESL(SEEN_LANE));
    #endif
                        if (FN(any_lane)(nearer)) {
                            depth_v[at] = SELECT(best_z, z, nearer);
                            winner_v[at] = SELECT(best, (intL)(t), nearer);
                        }
                    }
                }
                row0 += b0 * STAMP_H;
                row1 += b1 * STAMP_H;
                row2 += b2 * STAMP_H;
            }
        }
        for (int s = 0; s < SAMPLES; ++s) {
#ifdef FIRST_PLANE_WEIGHTS
            if (s > 0)  /* the later planes' ids at the mixed pixels alone, below */
                break;
#endif
            for (int j = 0; j < TILE_SIZE && y0 + j < height; ++j) {
                const int py = y0 + j;
                for (int i = 0; i < TILE_SIZE && x0 + i < width; ++i) {
                    const int px = x0 + i;
                    const int at = s * TILE_SIZE * TILE_SIZE + STAMP_AT(i, j);
                    const int best = winner[at];
                    if (best < 0)  /* the frame was cleared before the launch */
                        continue;
                    write_fragment(tris, clip_weights, best, depth[at], px, py, sample_dx[s],
                                   sample_dy[s], width, features, out_id + s * plane_stride,
                                   out_depth + s * plane_stride, out_bary + s * plane_stride);
                }
            }
        }
#if SAMPLES > 1
        /* The pixels whose samples see more than one input face (or one and nothing)
         * are flagged in out_mixed (cleared before the launch): the shading reads the
         * later planes' ids there alone, so where their weights are not written, nor
         * are their ids elsewhere. Then each later plane's list of the pixels it shades
         * (FIRST_TO_SEE), the tile's places taken at once. A stamp's samples are
         * classified on its lanes (most stamps' winners all agree: nothing to do), its
         * pixels written one by one. */
        __global const int *orig_id_of = &tris->orig_id;
        const int record_ints = (int)(sizeof(RasterTri) / sizeof(int));
        intL classes_v[TILE_STAMPS];  /* bit 0: mixed; bit s: sample s listed */
        int listed[SAMPLES];
        for (int s = 0; s < SAMPLES; ++s)
            listed[s] = 0;
        for (int st = 0; st < TILE_STAMPS; ++st) {
            intL differ = (intL)(0);
            for (int s = 1; s < SAMPLES; ++s)
                differ |= winner_v[s * TILE_STAMPS + st] != winner_v[st];
            classes_v[st] = (intL)(0);
            if (!FN(any_lane)(differ))
                continue;
            intL face[SAMPLES];
            for (int s = 0; s < SAMPLES; ++s) {
                const intL w = winner_v[s * TILE_STAMPS + st];
                face[s] = SELECT((intL)(-1), FN(gather_int)(orig_id_of, MAX_OF(w, (intL)(0))
                                                            * record_ints), w >= 0);
            }
            /* the stamp's pixels in the frame (a tile may reach past its edges), where
             * the samples see more than one face (pieces of a clipped one are one) */
            intL mixed = (x0 + (st % STAMPS_X) * STAMP_W + lane_x < width)
                         & (y0 + (st / STAMPS_X) * STAMP_H + lane_y < height);
            intL several = (intL)(0);
            for (int s = 1; s < SAMPLES; ++s)
                several |= face[s] != face[0];
            mixed &= several;
            intL classes = mixed & (intL)(1);
            for (int s = 1; s < SAMPLES; ++s) {
                intL first;
#define FACE_OF(r) face[r]
                FIRST_TO_SEE(first, FACE_OF, s);
#undef FACE_OF
                first &= mixed;
                classes |= first & (intL)(1 << s);
                listed[s] -= FN(hsum)(first);
            }
            classes_v[st] = classes;
        }
        const int *classes_at = (const int *)classes_v;
        int place[SAMPLES];
        for (int s = 1; s < SAMPLES; ++s)
            place[s] = listed[s] ? ATOMIC_ADD(&later_counts[s - 1], listed[s]) : 0;
        for (int j = 0; j < TILE_SIZE && y0 + j < height; ++j)
            for (int i = 0; i < TILE_SIZE && x0 + i < width; ++i) {
                const int at = STAMP_AT(i, j), classes = classes_at[at];
                if (!classes)
                    continue;
                const int p = (y0 + j) * width + x0 + i;
                out_mixed[p] = 1;
                for (int s = 1; s < SAMPLES; ++s) {
#ifdef FIRST_PLANE_WEIGHTS  /* the shade stage solves their weights */
                    const int best = winner[s * TILE_SIZE * TILE_SIZE + at];
                    out_id[s * plane_stride + p] = best < 0 ? -1 : tris[best].orig_id;
#endif
                    if (classes & (1 << s))
                        later_lists[(s - 1) * plane_stride + place[s]++] = p;
                }
            }
#endif
    }  /* the next tile */
#undef PEELED_AT
#undef PEELED_STAMP
}
#endif
