/* One triangle after setup, as binning.py's RASTER_TRI_DTYPE lays it out.
 * Edge i is opposite vertex i; in fixed point (8 fractional bits, y down) the edge
 * function a[i] x + b[i] y + c[i] is positive inside and, divided by the sum of
 * all three, is the screen-space barycentric weight of vertex i. */
#ifndef CLRASTER_RASTER_COMMON_H
#define CLRASTER_RASTER_COMMON_H

typedef struct {
    long c[3];
    int a[3];
    int b[3];
    int bbox[4];      /* inclusive pixel bounds x0, y0, x1, y1 */
    float z0, dz1, dz2;
    float inv_area;
    float inv_w[3];   /* scaled so the largest is 1 */
    int orig_id;
    int clip_index;   /* -1, or the row of clip_weights (3 x 3 floats) */
    int top_left;     /* bit i: edge i owns pixel centres exactly on it */
} RasterTri;

#define SUBPIXEL 256
#define HALF_PIXEL 128

#endif
