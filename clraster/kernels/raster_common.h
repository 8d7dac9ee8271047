/* One triangle after setup: RasterTri, generated into modes.h from modes.RASTER_TRI_DTYPE.
 * Edge i is opposite vertex i; in fixed point (8 fractional bits, y down) the edge
 * function is positive inside and, divided by the sum of all three, is the
 * screen-space barycentric weight of vertex i. setup.cl stores it in pixel steps
 * (RasterTri.k, a, b), the fill rule folded in, so inside tests need no fixed point. */
#ifndef CLRASTER_RASTER_COMMON_H
#define CLRASTER_RASTER_COMMON_H

#include "modes.h"  /* RasterTri (modes.RASTER_TRI_DTYPE), SUBPIXEL, HALF_PIXEL */
#include "inline_ops.h"

/* A tile's triangles, binned (bin.cl): the tile range of triangle bounds as short4
 * (tx0, ty0, tx1, ty1); EMPTY_SPAN where setup dropped the face. */
#define EMPTY_SPAN ((short4)(1, 1, 0, 0))

/* A kernel's work-item per face: its index i and tile span t, returning where the
 * range runs past the faces or setup dropped the face (its RasterTri unwritten). */
#define KEPT_FACE(i, t, count, tile_span) \
    const int i = get_global_id(0); \
    if (i >= (count)) \
        return; \
    const short4 t = (tile_span)[i]; \
    if (t.x > t.z) \
        return;

/* Edge e of RasterTri r at pixel (px, py) in pixel steps (a px + b py + k); whether
 * the pixel is inside edge e (the fill rule included), and inside all three (macros:
 * r may point to any address space). */
#define EDGE_STEPS(r, e, px, py) ((long)(r)->a[e] * (px) + (long)(r)->b[e] * (py) + (r)->k[e])
#define INSIDE_EDGE(r, e, px, py) (EDGE_STEPS(r, e, px, py) >= 0)
#define INSIDE(r, px, py) (INSIDE_EDGE(r, 0, px, py) && INSIDE_EDGE(r, 1, px, py) \
                           && INSIDE_EDGE(r, 2, px, py))

/* Edge e's exact value in fixed point at a pixel centre where it is `steps` in pixel
 * steps (a px + b py + k). */
#define FIXED_EDGE(r, e, steps) ((steps) * SUBPIXEL + (((r)->frac >> (9 * (e))) & 511))
/* Edge e's bits of RasterTri.frac for an edge value d with fill-rule steps k: what
 * FIXED_EDGE adds back, d - 256 k (9 bits), converted to int by CONVERT (a cast, or a
 * vector conversion over setup's lanes). */
#define EDGE_FRAC(CONVERT, d, k, e) (CONVERT((d) - ((k) << SUBPIXEL_BITS)) << (9 * (e)))

/* The top-left fill rule folded into an edge a px + b py + d (fixed point, d its value
 * at pixel (0, 0)): that is 256 (a px + b py + q) + rem with 0 <= rem < 256, and inside
 * means > 0, or == 0 on a top or left edge (which owns its pixels); so a px + b py + q -
 * thr >= 0, an integer test in pixel steps, with thr = 1 exactly where rem + owns is 0.
 * Returns k = q - thr (RasterTri.k); d - 256 k is what FIXED_EDGE adds back.
 * FILL_RULE_STEPS is the same over values of type T, a long or a vector of longs (setup
 * folds its lanes' edges at once), with rem + owns > 0 read as rem > 0 or owns. */
#define FILL_RULE_STEPS(T, a, b, d) \
    (((d) >> SUBPIXEL_BITS) \
     - ((((d) & (SUBPIXEL - 1)) > 0 | (a) > 0 | ((a) == 0 & (b) > 0)) ? (T)(0) : (T)(1)))
INLINE long fill_rule_steps(const long a, const long b, const long d)
{
    return FILL_RULE_STEPS(long, a, b, d);
}

/* Edge e's exact value at the centre of pixel (px, py), in fixed point. */
INLINE long edge_value(__global const RasterTri *r, const int e, const int px, const int py)
{
    return FIXED_EDGE(r, e, EDGE_STEPS(r, e, px, py));
}

/* Whether the tile (tx, ty) of side 1 << shift may hold a pixel centre triangle r
 * covers: no edge rejects every pixel centre of the tile, each edge tested at the
 * tile's pixel centre where it is largest. frame/bin.py's numpy reference path makes
 * the same test, so both bin the same (triangle, tile) pairs. `margin` (fixed point):
 * or a point that far from a pixel centre along each axis (multisampling's samples,
 * binned once for all): the edge is let off by what it can change over that far,
 * (|a| + |b|) margin, in pixel steps rounded up, and two steps for the fraction a
 * pixel step leaves (FIXED_EDGE's 9 bits). */
INLINE bool tile_may_hold(__global const RasterTri *r, const int tx, const int ty, const int shift,
                          const int width, const int height, const int margin)
{
    const int x0 = tx << shift, y0 = ty << shift;
    const int x1 = MIN_OF(x0 + (1 << shift) - 1, width - 1);
    const int y1 = MIN_OF(y0 + (1 << shift) - 1, height - 1);
    for (int e = 0; e < 3; ++e) {
        const long spread = (long)(r->a[e] < 0 ? -r->a[e] : r->a[e])
                            + (r->b[e] < 0 ? -r->b[e] : r->b[e]);
        const long slack = margin ? ((spread * margin + SUBPIXEL - 1) >> SUBPIXEL_BITS) + 2 : 0;
        if (EDGE_STEPS(r, e, r->a[e] > 0 ? x1 : x0, r->b[e] > 0 ? y1 : y0) + slack < 0)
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
