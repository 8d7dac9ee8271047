/* The lighting model, shared by every shading mode:
 *   colour = albedo * (ambient + sum_l radiance_l * diffuse * max(N.L, 0))
 *          + sum_l radiance_l * specular * s ** shininess        (only where N.L > 0)
 * with albedo = the base colour, times the texture where there is one, and
 * s = max(R.V, 0) (SPEC_PHONG) or max(N.H, 0) (SPEC_BLINN); SPEC_NONE compiles no
 * specular term (features.h).
 *
 * The light buffer holds two float4 per light, point lights first: (position or unit
 * vector towards the light, 0), (radiance rgb, 0). A material is a float8 whose
 * components modes.h names (MAT_BASE, MAT_AMBIENT, ...). */
#ifndef CLRASTER_LIGHTING_H
#define CLRASTER_LIGHTING_H

#include "features.h"
#include "inline_ops.h"

/* The two terms of the colour: colour = albedo * diffuse + specular. */
typedef struct {
    float3 diffuse;
    float3 specular;
} Lit;

/* x ** y for x in [0, 1], y >= 0, as exp2(y log2 x): several times faster than pow
 * on PoCL (whose pow handles every sign and special case). x ** 0 is 1. Since
 * ln x <= x - 1, x ** y <= exp(-y (1 - x)): past y (1 - x) > 17 the result is below
 * 5e-8, under a float32 step of any visible colour, and is returned as 0 without
 * the two transcendental calls (most pixels, away from the highlight). */
INLINE float spec_pow(const float x, const float y)
{
    if (y * (1.0f - x) > 17.0f)
        return 0.0f;
    return x > 0.0f ? exp2(y * log2(x)) : (y == 0.0f ? 1.0f : 0.0f);
}

/* n: unit normal, already turned towards the side being lit. n_point, n_dir and
 * specular are constants in a specialized build. */
INLINE Lit light_point(const float3 p, const float3 n, const float3 eye, const float8 m,
                       __global const float4 *lights, const int n_point, const int n_dir,
                       const int specular)
{
    float3 diffuse = (float3)(m.MAT_AMBIENT);
    float3 spec = (float3)(0.0f);
#if HAS_SPECULAR(SPEC_PHONG) || HAS_SPECULAR(SPEC_BLINN)
    const float3 v = normalize(eye - p);
#endif
    for (int i = 0; i < n_point + n_dir; ++i) {
        const float3 l = i < n_point ? normalize(lights[2 * i].xyz - p) : lights[2 * i].xyz;
        const float ndl = dot(n, l);
        if (ndl <= 0.0f)
            continue;
        const float3 radiance = lights[2 * i + 1].xyz;
        diffuse += radiance * (m.MAT_DIFFUSE * ndl);
#if HAS_SPECULAR(SPEC_PHONG)
        if (specular == SPEC_PHONG)
            spec += radiance * (m.MAT_SPECULAR * spec_pow(fmax(dot(2.0f * ndl * n - l, v), 0.0f), m.MAT_SHININESS));
#endif
#if HAS_SPECULAR(SPEC_BLINN)
        if (specular == SPEC_BLINN)
            spec += radiance * (m.MAT_SPECULAR * spec_pow(fmax(dot(n, normalize(l + v)), 0.0f), m.MAT_SHININESS));
#endif
    }
    Lit lit = {diffuse, spec};
    return lit;
}

#endif
