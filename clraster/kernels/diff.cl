/* The per-pixel passes of clraster.torch's differentiable operations, forward and
 * backward: the barycentrics of rasterize, and interpolate (nvdiffrast's semantics,
 * clraster/torch.py). REAL is float, or double with REAL_IS_DOUBLE (the gradient
 * checks run in double). A work-item takes one covered pixel: covered[i], a flat index
 * b H W + y W + x with rows bottom-up, and ids[i] its triangle. Gradients that many
 * pixels add into one vertex are written per pixel and summed on the host (one
 * bincount), so no kernel needs floating-point atomics. Records of four are read and
 * written element by element: numpy's arrays, lent to the device, are aligned to their
 * elements, not to a double4. */
#ifdef REAL_IS_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double REAL;
typedef double3 REAL3;
typedef double4 REAL4;
#else
typedef float REAL;
typedef float3 REAL3;
typedef float4 REAL4;
#endif

#include "inline_ops.h"  /* INLINE, CLAMP_TO: PoCL's builtins are calls (see there) */
#include "modes.h"  /* AA_SPAN */

/* Records of four, element by element (vload4 / vstore4 are calls in PoCL too). */
#define LOAD4(i, p) ((REAL4)((p)[4 * (i)], (p)[4 * (i) + 1], (p)[4 * (i) + 2], (p)[4 * (i) + 3]))
#define STORE4(v, i, p) do { const REAL4 v_ = (v); __global REAL *q_ = (p) + 4 * (i); \
    q_[0] = v_.x; q_[1] = v_.y; q_[2] = v_.z; q_[3] = v_.w; } while (0)
#define ABS(x) ((x) < 0 ? -(x) : (x))

#define CROSS(a, b) ((REAL3)((a).y * (b).z - (a).z * (b).y, (a).z * (b).x - (a).x * (b).z, \
                             (a).x * (b).y - (a).y * (b).x))

/* A triangle seen at a pixel centre: its corners' (x, y, w) and z, the rows r_i of
 * adj([v0 v1 v2]) (r_i = v_{i+1} x v_{i+2}), the homogeneous weights s_i = r_i . q at
 * q = (X, Y, 1) in NDC, their sum S and the perspective-correct weights b_i = s_i / S. */
typedef struct {
    REAL3 v[3], r[3];
    REAL z[3], b[3], sum, X, Y;
} Seen;

INLINE Seen seen_at(__global const REAL *clip, __global const int *faces, const int t,
             const int p, const int width, const int height)
{
    Seen q;
    for (int k = 0; k < 3; ++k) {
        const REAL4 c = LOAD4(faces[3 * t + k], clip);
        q.v[k] = (REAL3)(c.x, c.y, c.w);
        q.z[k] = c.z;
    }
    q.X = ((REAL)(p % width) + (REAL)0.5) * ((REAL)2.0 / width) - (REAL)1.0;
    q.Y = ((REAL)(p / width % height) + (REAL)0.5) * ((REAL)2.0 / height) - (REAL)1.0;
    REAL s[3];
    q.sum = 0;
    for (int i = 0; i < 3; ++i) {
        q.r[i] = CROSS(q.v[(i + 1) % 3], q.v[(i + 2) % 3]);
        s[i] = q.r[i].x * q.X + q.r[i].y * q.Y + q.r[i].z;
        q.sum += s[i];
    }
    const REAL inv_sum = (REAL)1.0 / q.sum;
    for (int i = 0; i < 3; ++i)
        q.b[i] = s[i] * inv_sum;
    return q;
}

/* rast = (u, v, z/w, id + 1) and db = (du/dX, du/dY, dv/dX, dv/dY) per pixel (X, Y in
 * pixels): d b_i / d NDC x = (r_ix - b_i sum_j r_jx) / S, times 2 / W. */
__kernel void bary_forward(__global const REAL *clip, __global const int *faces,
                           __global const int *covered, __global const int *ids,
                           const int count, const int width, const int height,
                           const int id_offset, __global REAL *rast, __global REAL *db)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const int p = covered[i], t = ids[i];
    const Seen q = seen_at(clip, faces, t, p, width, height);
    const REAL pz = q.b[0] * q.z[0] + q.b[1] * q.z[1] + q.b[2] * q.z[2];
    const REAL pw = q.b[0] * q.v[0].z + q.b[1] * q.v[1].z + q.b[2] * q.v[2].z;
    STORE4((REAL4)(q.b[0], q.b[1], pz / pw, (REAL)(t + 1 + id_offset)), p, rast);
    const REAL sx = q.r[0].x + q.r[1].x + q.r[2].x, sy = q.r[0].y + q.r[1].y + q.r[2].y;
    const REAL cx = (REAL)2.0 / width, cy = (REAL)2.0 / height;
    STORE4((REAL4)((q.r[0].x - q.b[0] * sx) / q.sum * cx, (q.r[0].y - q.b[0] * sy) / q.sum * cy,
                    (q.r[1].x - q.b[1] * sx) / q.sum * cx, (q.r[1].y - q.b[1] * sy) / q.sum * cy),
            p, db);
}

/* The gradient of bary_forward's outputs at a pixel with respect to its triangle's
 * three clip-space corners: grad[12 i + 4 k + c], corner k, coordinate c (x, y, z, w). */
__kernel void bary_backward(__global const REAL *clip, __global const int *faces,
                            __global const int *covered, __global const int *ids,
                            const int count, const int width, const int height,
                            __global const REAL *g_rast, __global const REAL *g_db,
                            __global REAL *grad)
{
    const int i = get_global_id(0);
    if (i >= count)
        return;
    const int p = covered[i];
    const Seen q = seen_at(clip, faces, ids[i], p, width, height);
    const REAL pz = q.b[0] * q.z[0] + q.b[1] * q.z[1] + q.b[2] * q.z[2];
    const REAL pw = q.b[0] * q.v[0].z + q.b[1] * q.v[1].z + q.b[2] * q.v[2].z;
    const REAL zw = pz / pw;
    const REAL sx = q.r[0].x + q.r[1].x + q.r[2].x, sy = q.r[0].y + q.r[1].y + q.r[2].y;
    const REAL cx = (REAL)2.0 / width, cy = (REAL)2.0 / height;
    const REAL4 gr = LOAD4(p, g_rast), gd = LOAD4(p, g_db);
    const REAL gdx[3] = {gd.x, gd.z, 0}, gdy[3] = {gd.y, gd.w, 0};
    /* through the weights: u, v, z/w's mix of the corners, the derivatives' b_i */
    REAL gb[3], gbb = 0, gxb = 0, gyb = 0, g_sum = 0;
    for (int k = 0; k < 3; ++k) {
        gb[k] = (k == 0 ? gr.x : k == 1 ? gr.y : 0) + gr.z * (q.z[k] - zw * q.v[k].z) / pw
                - (gdx[k] * sx * cx + gdy[k] * sy * cy) / q.sum;
        gbb += gb[k] * q.b[k];
        gxb += gdx[k] * q.b[k];
        gyb += gdy[k] * q.b[k];
        g_sum -= (gdx[k] * (q.r[k].x - q.b[k] * sx) * cx + gdy[k] * (q.r[k].y - q.b[k] * sy) * cy)
                 / (q.sum * q.sum);
    }
    REAL3 gv[3] = {(REAL3)(0), (REAL3)(0), (REAL3)(0)};
    for (int m = 0; m < 3; ++m) {
        /* b_i = s_i / S, S = sum s; the derivatives' r_mx, r_my directly */
        const REAL gs = (gb[m] - gbb) / q.sum + g_sum;
        const REAL3 g_r = (REAL3)(gs * q.X + (gdx[m] - gxb) * cx / q.sum,
                                  gs * q.Y + (gdy[m] - gyb) * cy / q.sum, gs);
        /* r_m = v_j x v_k */
        const int j = (m + 1) % 3, k = (m + 2) % 3;
        gv[j] += CROSS(q.v[k], g_r);
        gv[k] += CROSS(g_r, q.v[j]);
    }
    for (int k = 0; k < 3; ++k) {
        __global REAL *out = grad + 12 * i + 4 * k;
        out[0] = gv[k].x;
        out[1] = gv[k].y;
        out[2] = gr.z * q.b[k] / pw;
        out[3] = gv[k].z - gr.z * zw * q.b[k] / pw;
    }
}

/* Attributes at each covered pixel: out[p A + c] = u a0 + v a1 + (1 - u - v) a2 of the
 * triangle's corners' rows in attr (the view's first row: b V); with n_diff > 0, the
 * screen derivatives of the channels `diff` at out_da[p 2 D + 2 d + (0: d/dX, 1: d/dY)]. */
/* What both interpolate passes take first, and the covered pixel's corners' rows. */
#define INTERPOLATE_PARAMS __global const REAL *attr, __global const int *faces, \
    __global const int *covered, __global const int *ids, const int count, \
    const int pixels_per_view, const int n_vertices, const int n_attr, \
    __global const REAL *rast, __global const REAL *db, __global const int *diff, \
    const int n_diff
#define INTERPOLATE_PIXEL \
    const int i = get_global_id(0); \
    if (i >= count) \
        return; \
    const int p = covered[i], t = ids[i]; \
    const int base = p / pixels_per_view * n_vertices; \
    __global const REAL *a0 = attr + (base + faces[3 * t]) * n_attr; \
    __global const REAL *a1 = attr + (base + faces[3 * t + 1]) * n_attr; \
    __global const REAL *a2 = attr + (base + faces[3 * t + 2]) * n_attr; \
    const REAL4 r = LOAD4(p, rast);

__kernel void interpolate_forward(INTERPOLATE_PARAMS, __global REAL *out, __global REAL *out_da)
{
    INTERPOLATE_PIXEL
    for (int c = 0; c < n_attr; ++c)
        out[p * n_attr + c] = r.x * a0[c] + r.y * a1[c] + (1 - r.x - r.y) * a2[c];
    if (n_diff) {
        const REAL4 d = LOAD4(p, db);
        for (int k = 0; k < n_diff; ++k) {
            const int c = diff[k];
            const REAL d0 = a0[c] - a2[c], d1 = a1[c] - a2[c];
            out_da[(p * n_diff + k) * 2] = d0 * d.x + d1 * d.z;
            out_da[(p * n_diff + k) * 2 + 1] = d0 * d.y + d1 * d.w;
        }
    }
}

/* interpolate_forward's gradient: to rast (u, v) and db at each covered pixel, and to
 * its triangle's corners' attributes, per pixel: g_attr[(3 i + k) A + c]. */
__kernel void interpolate_backward(INTERPOLATE_PARAMS, __global const REAL *g_out,
                                   __global const REAL *g_da, __global REAL *g_rast,
                                   __global REAL *g_db, __global REAL *g_attr)
{
    INTERPOLATE_PIXEL
    __global REAL *g0 = g_attr + 3 * i * n_attr, *g1 = g0 + n_attr, *g2 = g1 + n_attr;
    REAL gu = 0, gv = 0;
    for (int c = 0; c < n_attr; ++c) {
        const REAL g = g_out[p * n_attr + c];
        gu += g * (a0[c] - a2[c]);
        gv += g * (a1[c] - a2[c]);
        g0[c] = r.x * g;
        g1[c] = r.y * g;
        g2[c] = (1 - r.x - r.y) * g;
    }
    STORE4((REAL4)(gu, gv, 0, 0), p, g_rast);
    REAL4 gd = (REAL4)(0);
    if (n_diff) {
        const REAL4 d = LOAD4(p, db);
        for (int k = 0; k < n_diff; ++k) {
            const int c = diff[k];
            const REAL gx = g_da[(p * n_diff + k) * 2], gy = g_da[(p * n_diff + k) * 2 + 1];
            const REAL d0 = a0[c] - a2[c], d1 = a1[c] - a2[c];
            gd += (REAL4)(gx * d0, gy * d0, gx * d1, gy * d1);
            const REAL g_d0 = gx * d.x + gy * d.y, g_d1 = gx * d.z + gy * d.w;
            g0[c] += g_d0;
            g1[c] += g_d1;
            g2[c] -= g_d0 + g_d1;
        }
    }
    STORE4(gd, p, g_db);
}

/* Analytic antialiasing (Laine et al. 2020, section 4; clraster/torch.py's antialias
 * documents the method): the pair of neighbouring pixels a, b (b right of a, or above
 * it in these bottom-up rows where `down`) that see different triangles, where the
 * front one's silhouette edge crosses the segment between their centres. Pixel (x, y)
 * of a view is flat index y W + x, its centre at NDC ((x + 0.5) 2 / W - 1, y_sign
 * ((y + 0.5) 2 / H - 1)). */
/* Which edges of each face are silhouettes in its view: bit k for edge k (the one
 * opposite vertex k) where the wing, the face with its vertex k swapped for the one
 * across that edge (or none: a boundary), winds as the face does in the screen, so the
 * neighbour folds away. 0 where a corner or a vertex across lies behind the eye. A
 * work-item per (face, view). */
__kernel void silhouette_edges(__global const REAL *pos, const int vertices_per_view,
                               __global const int *faces, __global const int *opposite,
                               const int n_faces, __global uchar *silhouettes)
{
    const int t = get_global_id(0), view = get_global_id(1);
    if (t >= n_faces)
        return;
    const int base = view * vertices_per_view;
    REAL px[3], py[3], qx[3], qy[3];
    uchar edges = 0;
    for (int k = 0; k < 3; ++k) {
        const int corner = base + faces[3 * t + k], across = opposite[3 * t + k];
        const REAL4 v = LOAD4(corner, pos);
        const REAL4 o = LOAD4(across >= 0 ? base + across : corner, pos);
        if (!(v.w > 0) || !(o.w > 0)) {
            silhouettes[view * n_faces + t] = 0;
            return;
        }
        px[k] = v.x / v.w;
        py[k] = v.y / v.w;
        qx[k] = o.x / o.w;
        qy[k] = o.y / o.w;
    }
    const REAL area = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
    for (int k = 0; k < 3; ++k) {
        const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
        const REAL wing = (px[k1] - qx[k]) * (py[k2] - qy[k]) - (px[k2] - qx[k]) * (py[k1] - qy[k]);
        if ((wing > 0) == (area > 0))
            edges |= (uchar)(1 << k);
    }
    silhouettes[view * n_faces + t] = edges;
}

typedef struct {
    bool valid;
    int target;               /* the pixel that takes the change */
    REAL alpha, ds;           /* change = alpha (colour b - colour a) */
    bool inside;              /* the crossing within [0, 1] (else clamped: no gradient) */
    int vertex[2];            /* the edge's ends, rows of pos */
    REAL4 end[2];             /* their clip coordinates */
    REAL p[2][2];             /* their screen positions (swapped where down), from the
                               * front pixel's centre */
} Pair;

INLINE Pair pair_at(const int a, const int down, const int width, const int height,
             const int pixels_per_view, __global const int *ids,
             __global const REAL *depth, __global const REAL *pos,
             const int vertices_per_view, __global const int *faces,
             __global const uchar *silhouettes, const int n_faces, const REAL y_sign)
{
    Pair pr;
    pr.valid = false;
    const int b = down ? a + width : a + 1;
    const int t0 = ids[a], t1 = ids[b];
    if (t0 == t1)
        return pr;
    const bool first = t1 < 0 || (t0 >= 0 && depth[a] < depth[b]);
    const int front = first ? t0 : t1, at_pixel = first ? a : b;
    const int view = at_pixel / pixels_per_view;
    /* most pairs are two faces of one surface: the front one has no silhouette edge */
    const int edges = silhouettes[view * n_faces + front];
    if (!edges)
        return pr;
    pr.ds = first ? 1 : -1;
    const int in_view = at_pixel % pixels_per_view;
    const REAL fx = (REAL)(in_view % width) + (REAL)0.5 - (REAL)0.5 * width;
    const REAL fy = (REAL)(in_view / width) + (REAL)0.5 - (REAL)0.5 * height;
    const int base = view * vertices_per_view;
    REAL px[3], py[3];
    int corner[3];
    for (int k = 0; k < 3; ++k) {
        corner[k] = base + faces[3 * front + k];
        const REAL4 v = LOAD4(corner[k], pos);
        px[k] = v.x / v.w * ((REAL)0.5 * width) - fx;
        py[k] = y_sign * v.y / v.w * ((REAL)0.5 * height) - fy;
    }
    REAL best = -INFINITY;
    int kb = -1;
    for (int k = 0; k < 3; ++k) {
        const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
        /* where down, the segment runs along y: the axes swapped */
        const REAL x1 = down ? py[k1] : px[k1], y1 = down ? px[k1] : py[k1];
        const REAL x2 = down ? py[k2] : px[k2], y2 = down ? px[k2] : py[k2];
        if ((y1 > 0) == (y2 > 0))
            continue;
        const REAL at = pr.ds * (x1 * (y2 - y1) - y1 * (x2 - x1)) / (y2 - y1);
        if (at > best) {  /* the first of equals, as torch.argmax */
            best = at;
            kb = k;
        }
    }
    if (kb < 0)
        return pr;
    const int k1 = (kb + 1) % 3, k2 = (kb + 2) % 3;
    const REAL ex = down ? py[k2] - py[k1] : px[k2] - px[k1];
    const REAL ey = down ? px[k2] - px[k1] : py[k2] - py[k1];
    const REAL eps = (REAL)1.0 / 16;  /* no more than 1/16 pixel of error expected */
    if (!((edges >> kb) & 1) || ABS(ey) < ABS(ex) || !(best > -eps) || !(best < 1 + eps))
        return pr;
    pr.valid = true;
    pr.inside = best >= 0 && best <= 1;
    const REAL crossing = CLAMP_TO(best, (REAL)0, (REAL)1);
    pr.alpha = pr.ds * ((REAL)0.5 - crossing);
    pr.target = pr.alpha > 0 ? a : b;
    const int ends[2] = {k1, k2};
    for (int e = 0; e < 2; ++e) {
        pr.vertex[e] = corner[ends[e]];
        pr.end[e] = LOAD4(corner[ends[e]], pos);
        pr.p[e][0] = down ? py[ends[e]] : px[ends[e]];
        pr.p[e][1] = down ? px[ends[e]] : py[ends[e]];
    }
    return pr;
}

/* The pairs a pixel belongs to that see two triangles (or one and the background): as
 * a, with its right and upper neighbours; as b, with its left and lower ones. Tested
 * here, not in pair_at, and the four in a loop around one body: most pixels have no
 * such pair, and four inlined copies of pair_at made each work-item's loop spill
 * (the frame's pass had cost more than its shading). */
#define EACH_PAIR_OF(p, BODY) { \
    const int t_ = ids[p]; \
    const bool right_ = x + 1 < width && ids[(p) + 1] != t_; \
    const bool up_ = y + 1 < height && ids[(p) + width] != t_; \
    const bool left_ = x > 0 && ids[(p) - 1] != t_; \
    const bool below_ = y > 0 && ids[(p) - width] != t_; \
    if (right_ || up_ || left_ || below_) \
        for (int n_ = 0; n_ < 4; ++n_) { \
            if (!(n_ == 0 ? right_ : n_ == 1 ? up_ : n_ == 2 ? left_ : below_)) \
                continue; \
            const int down_ = n_ & 1; \
            const int a_ = n_ < 2 ? (p) : down_ ? (p) - width : (p) - 1; \
            BODY \
        } }

#define PAIR_ARGS width, height, width * height, ids, depth, pos, vertices_per_view, faces, \
    silhouettes, n_faces, y_sign

/* BODY for each pair of EACH_PAIR_OF that blends into pixel p (its target), with the
 * pair pr and its two pixels a_ and b_: the forward passes' one rule. */
#define EACH_BLEND_INTO(p, BODY) EACH_PAIR_OF(p, { \
        const Pair pr = pair_at(a_, down_, PAIR_ARGS); \
        if (pr.valid && pr.target == (p)) { \
            const int b_ = down_ ? a_ + width : a_ + 1; \
            BODY \
        } })

/* A work-item per pixel (x, y) of view b, the range (W, H, B) (an integer division a
 * pixel, to find x and y from a flat index, had cost more than the rest). */
#define AA_PIXEL \
    const int x = get_global_id(0), y = get_global_id(1); \
    if (x >= width) \
        return; \
    const int p = ((int)get_global_id(2) * height + y) * width + x;

/* What both antialias passes take first. y_sign: 1 where rows run up (NDC y up, as
 * nvdiffrast's images), -1 where they run down (clraster's frames). */
#define AA_PARAMS __global const REAL *color, const int channels, __global const int *ids, \
    __global const REAL *depth, __global const REAL *pos, const int vertices_per_view, \
    __global const int *faces, __global const uchar *silhouettes, const int n_faces, \
    const int width, const int height, const REAL y_sign
#define AA_ARGS color, channels, ids, depth, pos, vertices_per_view, faces, silhouettes, \
    n_faces, width, height, y_sign

__kernel void antialias_forward(AA_PARAMS, __global REAL *out)
{
    AA_PIXEL
    for (int c = 0; c < channels; ++c)
        out[p * channels + c] = color[p * channels + c];
    EACH_BLEND_INTO(p, {
        for (int c = 0; c < channels; ++c)
            out[p * channels + c] += pr.alpha * (color[b_ * channels + c]
                                                 - color[a_ * channels + c]);
    })
}

/* The render path's antialias (frame/antialias.py), in place: antialias_changes lists
 * each pixel a pair changes with antialias_forward's value there (the same arithmetic,
 * in the same order), and antialias_write puts the values over `color` once all are
 * known (the pairs read their pixels unchanged). The rest of the frame, most of it, is
 * neither copied nor, past its ids, read. A work-item takes AA_SPAN pixels of a row
 * (range (ceil(W / AA_SPAN), H, B)): away from the frame's border a branch-free pass
 * over their ids finds the few with another id beside them, where a work-item a pixel
 * had spent some 25 cycles a pixel in the tests of EACH_PAIR_OF. At most four channels
 * (clraster's frames: RGBA). */
INLINE void antialias_change(const int p, const int x, const int y, AA_PARAMS,
                             volatile __global int *count, __global int *changed,
                             __global REAL *new_values)
{
    REAL value[4];
    bool blended = false;
    EACH_BLEND_INTO(p, {
        for (int c = 0; c < channels; ++c) {
            if (!blended)
                value[c] = color[p * channels + c];
            value[c] += pr.alpha * (color[b_ * channels + c] - color[a_ * channels + c]);
        }
        blended = true;
    })
    if (blended) {
        const int k = ATOMIC_INC(count);
        changed[k] = p;
        for (int c = 0; c < channels; ++c)
            new_values[k * channels + c] = value[c];
    }
}

__kernel void antialias_changes(AA_PARAMS, volatile __global int *count,
                                __global int *changed, __global REAL *new_values)
{
    const int x0 = get_global_id(0) * AA_SPAN, y = get_global_id(1);
    if (x0 >= width)
        return;
    const int row = ((int)get_global_id(2) * height + y) * width;
    if (x0 > 0 && x0 + AA_SPAN < width && y > 0 && y + 1 < height) {
        /* inside the border: every neighbour exists */
        __global const int *at = ids + row + x0;
        uint beside = 0;  /* bit i: pixel x0 + i has another id beside it */
        for (int i = 0; i < AA_SPAN; ++i)
            beside |= (uint)((at[i] != at[i + 1]) | (at[i] != at[i - 1])
                             | (at[i] != at[i + width]) | (at[i] != at[i - width])) << i;
        for (int i = 0; beside; ++i, beside >>= 1) {  /* no ctz: OpenCL 1.2 has none */
            if (!(beside & 1))
                continue;
            antialias_change(row + x0 + i, x0 + i, y, AA_ARGS, count, changed, new_values);
        }
        return;
    }
    for (int x = x0; x < MIN_OF(x0 + AA_SPAN, width); ++x)
        antialias_change(row + x, x, y, AA_ARGS, count, changed, new_values);
}

/* antialias_changes' values over `color`, the work-items striding over them. */
__kernel void antialias_write(__global const int *count, __global const int *changed,
                              __global const REAL *new_values, const int channels,
                              __global REAL *color)
{
    const int n = *count;
    for (int k = get_global_id(0); k < n; k += get_global_size(0))
        for (int c = 0; c < channels; ++c)
            color[changed[k] * channels + c] = new_values[k * channels + c];
}

/* antialias_forward's gradient: to each pixel's colour, and from each pixel's pairs
 * with its right and upper neighbours to the two ends of the crossing edge:
 * grad[(2 p + pair) 2 + end] the clip coordinates' gradient of row rows[...] of pos
 * (rows -1, grad unwritten, where the pair blends nothing). */
__kernel void antialias_backward(AA_PARAMS, __global const REAL *g_out, const REAL boost,
                                 __global REAL *g_color, __global int *rows,
                                 __global REAL *grad)
{
    AA_PIXEL
    for (int c = 0; c < channels; ++c)
        g_color[p * channels + c] = g_out[p * channels + c];
    EACH_PAIR_OF(p, {
        const Pair pr = pair_at(a_, down_, PAIR_ARGS);
        if (pr.valid) {
            const REAL sign = p == a_ ? -pr.alpha : pr.alpha;
            for (int c = 0; c < channels; ++c)
                g_color[p * channels + c] += sign * g_out[pr.target * channels + c];
        }
    })
    const REAL half_w = (REAL)0.5 * width, half_h = (REAL)0.5 * height;
    for (int down = 0; down < 2; ++down) {
        const int slot = (2 * p + down) * 2;
        rows[slot] = rows[slot + 1] = -1;
        if (down ? y + 1 >= height : x + 1 >= width)
            continue;
        if (ids[down ? p + width : p + 1] == ids[p])
            continue;
        const Pair pr = pair_at(p, down, PAIR_ARGS);
        if (!pr.valid || !pr.inside)
            continue;
        const int b = down ? p + width : p + 1;
        REAL g_alpha = 0;
        for (int c = 0; c < channels; ++c)
            g_alpha += g_out[pr.target * channels + c]
                       * (color[b * channels + c] - color[p * channels + c]);
        const REAL g_at = -pr.ds * g_alpha * boost;
        /* at = ds (x1 y2 - y1 x2) / (y2 - y1) in the pair's axes */
        const REAL x1 = pr.p[0][0], y1 = pr.p[0][1], x2 = pr.p[1][0], y2 = pr.p[1][1];
        const REAL ey = y2 - y1, n = x1 * y2 - y1 * x2;
        const REAL g[2][2] = {{pr.ds * y2 / ey, pr.ds * (n - x2 * ey) / (ey * ey)},
                              {-pr.ds * y1 / ey, pr.ds * (x1 * ey - n) / (ey * ey)}};
        for (int e = 0; e < 2; ++e) {
            /* back to screen x, y, then to clip x, y, w: s = x / w W / 2 - f */
            const REAL gx = g_at * (down ? g[e][1] : g[e][0]);
            const REAL gy = g_at * (down ? g[e][0] : g[e][1]);
            const REAL4 v = pr.end[e];
            rows[slot + e] = pr.vertex[e];
            STORE4((REAL4)(gx * half_w / v.w, y_sign * gy * half_h / v.w, 0,
                            -(gx * v.x * half_w + y_sign * gy * v.y * half_h) / (v.w * v.w)),
                    slot + e, grad);
        }
    }
}
