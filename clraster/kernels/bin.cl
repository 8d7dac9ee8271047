/* Binning on the device: each face that setup kept writes its index into the list of
 * every tile setup counted it in. Lists are sized exactly by those counts (the host's
 * prefix sum gives each tile its first slot), so no triangle is ever dropped. A face
 * in a single tile takes the slot setup gave it (tile_slot); a face spanning several
 * takes slots after the tile's single-tile faces by atomic increments, so the order
 * inside a list varies; the raster kernels break depth ties by input order
 * (raster_common.h NEARER), so the picture does not. */
#include "raster_common.h"

__kernel void bin_scatter(__global const RasterTri *tris, __global const short4 *tile_span,
                          __global const int *tile_slot, __global const int *tile_offsets,
                          const int count, const int tile_shift, const int tiles_x,
                          const int width, const int height, const int sample_margin,
                          volatile __global int *tile_cursor, __global int *tile_tris)
{
    KEPT_FACE(i, t, count, tile_span)
    if (t.x == t.z && t.y == t.w) {
        tile_tris[tile_offsets[t.y * tiles_x + t.x] + tile_slot[i]] = i;
        return;
    }
    for (int ty = t.y; ty <= t.w; ++ty)
        for (int tx = t.x; tx <= t.z; ++tx)
            if (tile_may_hold(&tris[i], tx, ty, tile_shift, width, height, sample_margin))
                tile_tris[atomic_inc(&tile_cursor[ty * tiles_x + tx])] = i;
}
