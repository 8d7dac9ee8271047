/* Binning on the device: each face that setup kept writes its index into the list of
 * every tile setup counted it in. Lists are laid out by those counts (a prefix sum
 * over the tiles: the host's after reading them back, or bin_layout's on the device,
 * with no wait), so no list is ever short; where the lists were given less room than
 * the counts ask (`capacity`, bin_layout's speculative frames), nothing is written past
 * it, the raster kernels draw nothing, and the frame is made again (frame/bin.py). A face
 * in a single tile takes the slot setup gave it (tile_slot); a face spanning several
 * takes slots after the tile's single-tile faces by atomic increments, so the order
 * inside a list varies; the raster kernels break depth ties by input order
 * (raster_common.h NEARER), so the picture does not. */
#include "raster_common.h"

__kernel void bin_scatter(__global const RasterTri *tris, __global const short4 *tile_span,
                          __global const int *tile_slot, __global const int *tile_offsets,
                          const int count, const int tile_shift, const int tiles_x,
                          const int width, const int height, const int sample_margin,
                          const int capacity, volatile __global int *tile_cursor,
                          __global int *tile_tris)
{
    KEPT_FACE(i, t, count, tile_span)
    if (t.x == t.z && t.y == t.w) {
        /* unsigned: past 2^31 pairs the offsets wrap negative (bin_layout's summary then
         * says the lists are short, and they are not drawn) */
        const uint slot = tile_offsets[t.y * tiles_x + t.x] + tile_slot[i];
        if (slot < (uint)capacity)
            tile_tris[slot] = i;
        return;
    }
    for (int ty = t.y; ty <= t.w; ++ty)
        for (int tx = t.x; tx <= t.z; ++tx)
            if (tile_may_hold(&tris[i], tx, ty, tile_shift, width, height, sample_margin)) {
                const uint slot = ATOMIC_INC(&tile_cursor[ty * tiles_x + tx]);
                if (slot < (uint)capacity)
                    tile_tris[slot] = i;
            }
}

/* The lists' layout from setup's counts (tile counts, then single-tile counts), made on
 * the device so the frame needs no wait for the host: each tile's first slot
 * (tile_offsets, and n_tiles + 1 entries: the total last), the scatter's cursors (after
 * each tile's single-tile faces), the non-empty tiles in order, and `summary`: the
 * pairs listed (INT_MAX past what int32 lists address) and the non-empty tiles. One
 * work-group: each work-item sums a run of tiles, the first scans the runs' sums. */
__kernel void bin_layout(__global const int *counts, const int n_tiles,
                         __global int *tile_offsets, __global int *tile_cursor,
                         __global int *nonempty, __global int *summary)
{
    /* LAYOUT_GROUP (a build option): the most work-items a launch's group has. Sized
     * here, not by local-memory arguments, which cost pyopencl 4 us each to set. */
    __local long run_pairs[LAYOUT_GROUP];
    __local int run_listed[LAYOUT_GROUP];
    const int lid = get_local_id(0), lsize = get_local_size(0);
    const int run = (n_tiles + lsize - 1) / lsize;
    const int first = MIN_OF(lid * run, n_tiles), end = MIN_OF(first + run, n_tiles);
    long pairs = 0;
    int listed = 0;
    for (int t = first; t < end; ++t) {
        pairs += counts[t];
        listed += counts[t] != 0;
    }
    run_pairs[lid] = pairs;
    run_listed[lid] = listed;
    /* Barriers unconditional, values across them in local memory (setup.cl says why). */
    barrier(CLK_LOCAL_MEM_FENCE);
    if (lid == 0) {
        long slot = 0;
        int at = 0;
        for (int r = 0; r < lsize; ++r) {
            const long p = run_pairs[r];
            const int l = run_listed[r];
            run_pairs[r] = slot;
            run_listed[r] = at;
            slot += p;
            at += l;
        }
        summary[0] = slot > INT_MAX ? INT_MAX : (int)slot;
        summary[1] = at;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    long slot = run_pairs[lid];
    int at = run_listed[lid];
    for (int t = first; t < end; ++t) {
        tile_offsets[t] = (int)slot;
        tile_cursor[t] = (int)(slot + counts[n_tiles + t]);
        if (counts[t])
            nonempty[at++] = t;
        slot += counts[t];
    }
    if (lid == lsize - 1)
        tile_offsets[n_tiles] = (int)slot;
}
