/* One triangle after setup: RasterTri, generated into modes.h from modes.RASTER_TRI_DTYPE.
 * Edge i is opposite vertex i; in fixed point (8 fractional bits, y down) the edge
 * function a[i] x + b[i] y + c[i] is positive inside and, divided by the sum of
 * all three, is the screen-space barycentric weight of vertex i. */
#ifndef CLRASTER_RASTER_COMMON_H
#define CLRASTER_RASTER_COMMON_H

#include "modes.h"  /* RasterTri (modes.RASTER_TRI_DTYPE), SUBPIXEL, HALF_PIXEL */

/* A tile's triangles, binned (bin.cl): the tile range of triangle bounds as short4
 * (tx0, ty0, tx1, ty1); EMPTY_SPAN where setup dropped the face. */
#define EMPTY_SPAN ((short4)(1, 1, 0, 0))

/* Whether the tile (tx, ty) of side 1 << shift may hold a pixel centre triangle r
 * covers: no edge rejects every pixel centre of the tile, each edge tested at the
 * tile's pixel centre where it is largest. frame/bin.py's numpy reference path makes
 * the same test, so both bin the same (triangle, tile) pairs. */
inline bool tile_may_hold(const RasterTri *r, const int tx, const int ty, const int shift,
                          const int width, const int height)
{
    const int x0 = tx << shift, y0 = ty << shift;
    const int x1 = min(x0 + (1 << shift) - 1, width - 1);
    const int y1 = min(y0 + (1 << shift) - 1, height - 1);
    for (int e = 0; e < 3; ++e) {
        const long a = r->a[e], b = r->b[e];
        const long px = (long)(a > 0 ? x1 : x0) * SUBPIXEL + HALF_PIXEL;
        const long py = (long)(b > 0 ? y1 : y0) * SUBPIXEL + HALF_PIXEL;
        if (a * px + b * py + r->c[e] + ((r->top_left >> e) & 1) <= 0)
            return false;
    }
    return true;
}

/* The visibility order: the nearest depth wins, and of equal depths the triangle
 * submitted first (a clipped piece has its input face's place). Comparing (depth,
 * input index) makes the result independent of the order of a tile's list. A macro,
 * so the winner's index is read only on a tie (then best_z is finite and best >= 0). */
#define NEARER(z, orig, best_z, best, tris) \
    ((z) < (best_z) || ((z) == (best_z) && (orig) < (tris)[best].orig_id))

#endif
