/* One triangle after setup: RasterTri, generated into modes.h from modes.RASTER_TRI_DTYPE.
 * Edge i is opposite vertex i; in fixed point (8 fractional bits, y down) the edge
 * function a[i] x + b[i] y + c[i] is positive inside and, divided by the sum of
 * all three, is the screen-space barycentric weight of vertex i. */
#ifndef CLRASTER_RASTER_COMMON_H
#define CLRASTER_RASTER_COMMON_H

#include "modes.h"  /* RasterTri (modes.RASTER_TRI_DTYPE), SUBPIXEL, HALF_PIXEL */

#endif
