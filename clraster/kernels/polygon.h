/* Interpolation over a whole polygon at a pixel, as weights of its corners
 * (docs/shading-methods.md, section 6), in screen space as the methods define it:
 *
 * POLY_SCANLINE: Gouraud's method: along the two edges the pixel's scanline crosses
 *   (by the scanline's height), then along the span between them (by x). On a
 *   triangle it equals the screen-space weights; on a quad it depends on how the quad
 *   lies on screen, so a point of a rotating quad changes shade.
 * POLY_MEAN_VALUE: mean value coordinates (Floater 2003): a smooth interpolation of
 *   any polygon, the same under the polygon's rotation on screen.
 *
 * Corners are given as screen points p[0..n) (any winding), the pixel as q. */
#ifndef CLRASTER_POLYGON_H
#define CLRASTER_POLYGON_H

#include "modes.h"
#include "inline_ops.h"

INLINE void scanline_weights(const float2 *p, const int n, const float2 q, float *w)
{
    for (int i = 0; i < n; ++i)
        w[i] = 0.0f;
    /* the leftmost and rightmost crossings of the scanline y = q.y */
    float xa = INFINITY, xb = -INFINITY, ua = 0.0f, ub = 0.0f;
    int ea = -1, eb = -1;
    for (int i = 0; i < n; ++i) {
        const float2 a = p[i], b = p[(i + 1) % n];
        if (a.y == b.y || q.y < fmin(a.y, b.y) || q.y > fmax(a.y, b.y))
            continue;
        const float u = (q.y - a.y) / (b.y - a.y);  /* Ia = [I1 (ys - y2) + I2 (y1 - ys)] / (y1 - y2) */
        const float x = a.x + u * (b.x - a.x);
        if (x < xa) { xa = x; ua = u; ea = i; }
        if (x > xb) { xb = x; ub = u; eb = i; }
    }
    if (ea < 0) {  /* a horizontal sliver: the nearest corner */
        int best = 0;
        for (int i = 1; i < n; ++i)
            if (distance(p[i], q) < distance(p[best], q))
                best = i;
        w[best] = 1.0f;
        return;
    }
    /* along the span: Is = [Ia (xb - xs) + Ib (xs - xa)] / (xb - xa) */
    const float s = xb > xa ? clamp((q.x - xa) / (xb - xa), 0.0f, 1.0f) : 0.0f;
    w[ea] += (1.0f - s) * (1.0f - ua);
    w[(ea + 1) % n] += (1.0f - s) * ua;
    w[eb] += s * (1.0f - ub);
    w[(eb + 1) % n] += s * ub;
}

INLINE void mean_value_weights(const float2 *p, const int n, const float2 q, float *w)
{
    float2 d[MAX_POLYGON_CORNERS];
    float r[MAX_POLYGON_CORNERS];
    for (int i = 0; i < n; ++i) {
        d[i] = p[i] - q;
        r[i] = length(d[i]);
        w[i] = 0.0f;
    }
    float area = 0.0f;  /* the winding: mean value weights need it counter-clockwise */
    for (int i = 0; i < n; ++i)
        area += p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y;
    const float orient = area < 0.0f ? -1.0f : 1.0f;
    const float eps = 1e-6f * (fabs(area) + 1e-30f);
    for (int i = 0; i < n; ++i) {
        const int j = (i + 1) % n;
        if (r[i] * r[i] <= eps) {  /* on a corner */
            for (int k = 0; k < n; ++k)
                w[k] = k == i ? 1.0f : 0.0f;
            return;
        }
        const float cross = orient * (d[i].x * d[j].y - d[i].y * d[j].x);
        if (fabs(cross) <= eps && dot(d[i], d[j]) < 0.0f) {  /* on an edge: linear */
            for (int k = 0; k < n; ++k)
                w[k] = 0.0f;
            w[i] = r[j] / (r[i] + r[j]);
            w[j] = r[i] / (r[i] + r[j]);
            return;
        }
    }
    float sum = 0.0f;
    for (int i = 0; i < n; ++i) {
        const int prev = (i + n - 1) % n, next = (i + 1) % n;
        /* tan(angle / 2) = (|a||b| - a.b) / (a x b) for the angles either side of d[i] */
        const float t0 = (r[prev] * r[i] - dot(d[prev], d[i]))
                         / (orient * (d[prev].x * d[i].y - d[prev].y * d[i].x));
        const float t1 = (r[i] * r[next] - dot(d[i], d[next]))
                         / (orient * (d[i].x * d[next].y - d[i].y * d[next].x));
        w[i] = (t0 + t1) / r[i];
        sum += w[i];
    }
    for (int i = 0; i < n; ++i)
        w[i] /= sum;
}

#endif
