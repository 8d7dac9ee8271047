/* Per-pixel texture-coordinate mapping with analytic screen-space derivatives.
 * The same mappings as clraster/scene/mapping.py (its docstring defines them); this is
 * the float32 per-pixel version, that one the float64 host version and oracle.
 *
 * A mapping is 7 float4 rows: (centre, radius), (third, height), (axis, 0),
 * (reference, 0), (size, 0), (centroid, 0), (eye, 0), all in object space, and
 * an int4 (surface, ray, 0, 0). Derivatives follow the chain rule: the ray's hit
 * point Q = P + t d on the implicit surface f(Q) = 0 moves by
 *   dQ = dP + dt d + t dd,   dt = -grad f . (dP + t dd) / (grad f . d),
 * and (s, t) move by the parametrization's Jacobian at Q. The angle's derivative is
 * smooth across the s = 0 / 1 seam, so the level of detail has no spike there. */
#ifndef CLRASTER_MAPPING_H
#define CLRASTER_MAPPING_H

#include "modes.h"  /* SURFACE_*, RAY_* */
#include "inline_ops.h"
#define M_TWO_PI_F 6.28318530717958647692f

/* A vector and its derivatives along screen x and y. */
typedef struct { float3 v, dx, dy; } dvec3;

INLINE dvec3 dv_normalize(const dvec3 a)
{
    const float len = length(a.v);
    dvec3 r;
    if (!(len > 0.0f)) {
        r.v = r.dx = r.dy = (float3)(0.0f);
        return r;
    }
    r.v = a.v / len;
    r.dx = (a.dx - r.v * dot(r.v, a.dx)) / len;
    r.dy = (a.dy - r.v * dot(r.v, a.dy)) / len;
    return r;
}

INLINE float3 drop_axis(const float3 v, const float3 axis) { return v - axis * dot(v, axis); }

/* The ray direction of O-mapping `ray` and its derivatives. */
INLINE dvec3 ray_direction(const int surface, const int ray, __global const float4 *m,
                           const dvec3 p, const dvec3 n)
{
    dvec3 d;
    const float3 c = m[0].xyz, axis = m[2].xyz;
    if (ray == RAY_REFLECTED) {
        dvec3 rel = p;
        rel.v = p.v - m[6].xyz;
        const dvec3 i = dv_normalize(rel);
        const float in = dot(i.v, n.v);
        d.v = i.v - 2.0f * in * n.v;
        d.dx = i.dx - 2.0f * ((dot(i.dx, n.v) + dot(i.v, n.dx)) * n.v + in * n.dx);
        d.dy = i.dy - 2.0f * ((dot(i.dy, n.v) + dot(i.v, n.dy)) * n.v + in * n.dy);
        return d;
    }
    if (ray == RAY_NORMAL)
        return n;
    dvec3 rel = p;
    if (ray == RAY_CENTROID) {
        rel.v = p.v - m[5].xyz;
        return dv_normalize(rel);
    }
    /* the intermediate surface's own normal */
    rel.v = p.v - c;
    if (surface == SURFACE_SPHERE)
        return dv_normalize(rel);
    if (surface == SURFACE_CYLINDER) {
        rel.v = drop_axis(rel.v, axis);
        rel.dx = drop_axis(rel.dx, axis);
        rel.dy = drop_axis(rel.dy, axis);
        return dv_normalize(rel);
    }
    d.dx = d.dy = (float3)(0.0f);
    if (surface == SURFACE_PLANE) {
        d.v = axis;
        return d;
    }
    /* box: the axis of the face nearest in scaled coordinates */
    const float3 scaled = (float3)(dot(rel.v, m[1].xyz), dot(rel.v, axis), dot(rel.v, m[3].xyz))
                         / (0.5f * m[4].xyz);
    const float3 mag = fabs(scaled);
    if (mag.x >= mag.y && mag.x >= mag.z)
        d.v = m[1].xyz * (scaled.x >= 0.0f ? 1.0f : -1.0f);
    else if (mag.y >= mag.z)
        d.v = axis * (scaled.y >= 0.0f ? 1.0f : -1.0f);
    else
        d.v = m[3].xyz * (scaled.z >= 0.0f ? 1.0f : -1.0f);
    return d;
}

/* The first root at or ahead of the start, else the nearest behind. */
INLINE float pick_root(const float t0, const float t1)
{
    const float lo = fmin(t0, t1), hi = fmax(t0, t1);
    return lo >= 0.0f ? lo : hi;
}

/* Ray parameter of the hit and the surface gradient there; false if it misses. */
INLINE bool intersect(const int surface, __global const float4 *m, const float3 p,
                      const float3 d, float *t_out, float3 *grad)
{
    const float3 c = m[0].xyz, axis = m[2].xyz;
    const float3 v = p - c;
    float t;
    if (surface == SURFACE_PLANE) {
        t = dot(c - p, axis) / dot(d, axis);
        *grad = axis;
    } else if (surface == SURFACE_BOX) {
        const float3 half_size = 0.5f * m[4].xyz;
        const float3 lv = (float3)(dot(v, m[1].xyz), dot(v, axis), dot(v, m[3].xyz));
        const float3 ld = (float3)(dot(d, m[1].xyz), dot(d, axis), dot(d, m[3].xyz));
        const float3 ta = (-half_size - lv) / ld, tb = (half_size - lv) / ld;
        const float3 lo = fmin(ta, tb), hi = fmax(ta, tb);
        const float t_near = fmax(fmax(lo.x, lo.y), lo.z), t_far = fmin(fmin(hi.x, hi.y), hi.z);
        if (!(t_near <= t_far))
            return false;
        t = pick_root(t_near, t_far);
        const float3 q = (lv + t * ld) / half_size;
        const float3 mag = fabs(q);
        if (mag.x >= mag.y && mag.x >= mag.z)
            *grad = m[1].xyz;
        else if (mag.y >= mag.z)
            *grad = axis;
        else
            *grad = m[3].xyz;
    } else {
        float3 vq = v, dq = d;
        if (surface == SURFACE_CYLINDER) {
            vq = drop_axis(v, axis);
            dq = drop_axis(d, axis);
        }
        const float a = dot(dq, dq), b = 2.0f * dot(vq, dq);
        const float cc = dot(vq, vq) - m[0].w * m[0].w;
        const float disc = b * b - 4.0f * a * cc;
        if (!(disc >= 0.0f) || !(a > 0.0f))
            return false;
        const float root = sqrt(disc);
        t = pick_root((-b - root) / (2.0f * a), (-b + root) / (2.0f * a));
        *grad = vq + t * dq;  /* half_size the gradient of |vq + t dq|^2 - r^2; scale is free */
    }
    *t_out = t;
    return isfinite(t);
}

/* (s, t) and its derivatives of a surface point Q (relative to the centre). */
INLINE float2 parametrize(const int surface, __global const float4 *m, const dvec3 q,
                          float2 *dst_dx, float2 *dst_dy)
{
    const float3 third = m[1].xyz, axis = m[2].xyz, ref = m[3].xyz;
    if (surface == SURFACE_PLANE) {
        const float2 inv = (float2)(1.0f / m[4].x, 1.0f / m[4].y);
        *dst_dx = (float2)(dot(q.dx, third), dot(q.dx, ref)) * inv;
        *dst_dy = (float2)(dot(q.dy, third), dot(q.dy, ref)) * inv;
        return (float2)(0.5f, 0.5f) + (float2)(dot(q.v, third), dot(q.v, ref)) * inv;
    }
    if (surface == SURFACE_BOX) {
        const float3 inv_half = 2.0f / m[4].xyz;
        const float3 l = (float3)(dot(q.v, third), dot(q.v, axis), dot(q.v, ref)) * inv_half;
        const float3 lx = (float3)(dot(q.dx, third), dot(q.dx, axis), dot(q.dx, ref)) * inv_half;
        const float3 ly = (float3)(dot(q.dy, third), dot(q.dy, axis), dot(q.dy, ref)) * inv_half;
        const float3 mag = fabs(l);
        /* (s coordinate, s sign, t coordinate, t sign) per face, as mapping.BOX_FACES */
        int su, tu;
        float ss, ts;
        if (mag.x >= mag.y && mag.x >= mag.z) {
            su = 2; tu = 1; ts = -1.0f; ss = l.x >= 0.0f ? -1.0f : 1.0f;
        } else if (mag.y >= mag.z) {
            su = 0; tu = 2; ss = 1.0f; ts = l.y >= 0.0f ? 1.0f : -1.0f;
        } else {
            su = 0; tu = 1; ts = -1.0f; ss = l.z >= 0.0f ? 1.0f : -1.0f;
        }
        const float lu = su == 0 ? l.x : l.z, lt = tu == 1 ? l.y : l.z;
        const float2 dxs = (float2)(su == 0 ? lx.x : lx.z, tu == 1 ? lx.y : lx.z);
        const float2 dys = (float2)(su == 0 ? ly.x : ly.z, tu == 1 ? ly.y : ly.z);
        const float2 k = (float2)(0.5f * ss, 0.5f * ts);
        *dst_dx = k * dxs;
        *dst_dy = k * dys;
        return (float2)(0.5f, 0.5f) + k * (float2)(lu, lt);
    }
    const float x = dot(q.v, ref), y = dot(q.v, third), z = dot(q.v, axis);
    const float dxx = dot(q.dx, ref), dxy = dot(q.dx, third), dxz = dot(q.dx, axis);
    const float dyx = dot(q.dy, ref), dyy = dot(q.dy, third), dyz = dot(q.dy, axis);
    /* Keep the derivatives finite on the axis (a pole): there the level clamps. */
    const float r2 = fmax(x * x + y * y, 1e-30f);
    float s = atan2(y, x) / M_TWO_PI_F;
    s -= floor(s);
    const float ds_dx = (x * dxy - y * dxx) / (r2 * M_TWO_PI_F);
    const float ds_dy = (x * dyy - y * dyx) / (r2 * M_TWO_PI_F);
    if (surface == SURFACE_CYLINDER) {
        const float inv_h = 1.0f / m[1].w;
        *dst_dx = (float2)(ds_dx, -dxz * inv_h);
        *dst_dy = (float2)(ds_dy, -dyz * inv_h);
        return (float2)(s, 0.5f - z * inv_h);
    }
    const float rho = sqrt(r2);
    const float den = (r2 + z * z) * M_PI_F;
    const float drho_x = (x * dxx + y * dxy) / rho, drho_y = (x * dyx + y * dyy) / rho;
    *dst_dx = (float2)(ds_dx, (z * drho_x - rho * dxz) / den);
    *dst_dy = (float2)(ds_dy, (z * drho_y - rho * dyz) / den);
    return (float2)(s, atan2(sqrt(x * x + y * y), z) / M_PI_F);
}

/* Texture coordinates of object-space point p with unit normal n (both with
 * screen derivatives) under mapping m / kind (surface, ray). */
INLINE float2 map_pixel(__global const float4 *m, const int2 kind, const dvec3 p, const dvec3 n,
                        float2 *dst_dx, float2 *dst_dy)
{
    const int surface = kind.x;
    dvec3 d = ray_direction(surface, kind.y, m, p, n);
    float t;
    float3 grad;
    if (!intersect(surface, m, p.v, d.v, &t, &grad)) {
        d = ray_direction(surface, RAY_SURFACE_NORMAL, m, p, n);
        if (!intersect(surface, m, p.v, d.v, &t, &grad)) {
            t = 0.0f;  /* the very centre: any finite answer will do */
            grad = d.v;
        }
    }
    const float g_d = dot(grad, d.v);
    const float3 ax = p.dx + t * d.dx, ay = p.dy + t * d.dy;
    const float dtx = g_d != 0.0f ? -dot(grad, ax) / g_d : 0.0f;
    const float dty = g_d != 0.0f ? -dot(grad, ay) / g_d : 0.0f;
    dvec3 q;
    q.v = p.v + t * d.v - m[0].xyz;
    q.dx = ax + dtx * d.v;
    q.dy = ay + dty * d.v;
    float2 sdx, sdy;
    const float2 st = parametrize(surface, m, q, &sdx, &sdy);
    /* the mapping's ranges and the material's texture transform: one affine map */
    const float3 ms = m[UV_ROW_S].xyz, mt = m[UV_ROW_T].xyz;
    *dst_dx = (float2)(ms.x * sdx.x + ms.y * sdx.y, mt.x * sdx.x + mt.y * sdx.y);
    *dst_dy = (float2)(ms.x * sdy.x + ms.y * sdy.y, mt.x * sdy.x + mt.y * sdy.y);
    return (float2)(ms.x * st.x + ms.y * st.y + ms.z, mt.x * st.x + mt.y * st.y + mt.z);
}

#endif
