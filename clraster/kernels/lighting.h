/* The lighting model, shared by every shading mode and every lane width (a template,
 * included once per width LW after lane_ops.h):
 *   colour = albedo * (ambient + sum_l radiance_l * diffuse * max(N.L, 0))
 *          + sum_l radiance_l * specular * s ** shininess        (only where N.L > 0)
 * with albedo = the base colour, times the texture where there is one, and
 * s = max(R.V, 0) (SPEC_PHONG) or max(N.H, 0) (SPEC_BLINN); SPEC_NONE compiles no
 * specular term (features.h).
 *
 * The light buffer holds two float4 per light, point lights first: (position or unit
 * vector towards the light, 0), (radiance rgb, 0). A material is a float8 whose
 * components modes.h names (MAT_BASE, MAT_AMBIENT, ...). */
#include "features.h"

/* The two terms of the colour: colour = albedo * diffuse + specular. */
typedef struct {
    vec3L diffuse, specular;
} FN(Lit);

/* A material's fields on every lane. */
typedef struct {
    vec3L base;
    floatL ambient, diffuse, specular, shininess;
} FN(Material);

#define MAT_LANE(k) const float8 m##k = materials[LANEL(mat, k)];
#define MAT_BASE_X(k) m##k.s0
#define MAT_BASE_Y(k) m##k.s1
#define MAT_BASE_Z(k) m##k.s2
#define MAT_AMBIENT_OF(k) m##k.MAT_AMBIENT
#define MAT_DIFFUSE_OF(k) m##k.MAT_DIFFUSE
#define MAT_SPECULAR_OF(k) m##k.MAT_SPECULAR
#define MAT_SHININESS_OF(k) m##k.MAT_SHININESS
/* Each lane's material `mat`; one load where every lane has the same one. */
INLINE FN(Material) FN(load_material)(__global const float8 *materials, const intL mat,
                                      const bool same_material)
{
    FN(Material) r;
    if (same_material) {
        const float8 m = materials[LANEL(mat, 0)];
        r.base = FN(splat3)(m.MAT_BASE);
        r.ambient = (floatL)(m.MAT_AMBIENT);
        r.diffuse = (floatL)(m.MAT_DIFFUSE);
        r.specular = (floatL)(m.MAT_SPECULAR);
        r.shininess = (floatL)(m.MAT_SHININESS);
        return r;
    }
    EACH_LANEL(MAT_LANE)
    r.base.x = (floatL)(LANESL(MAT_BASE_X));
    r.base.y = (floatL)(LANESL(MAT_BASE_Y));
    r.base.z = (floatL)(LANESL(MAT_BASE_Z));
    r.ambient = (floatL)(LANESL(MAT_AMBIENT_OF));
    r.diffuse = (floatL)(LANESL(MAT_DIFFUSE_OF));
    r.specular = (floatL)(LANESL(MAT_SPECULAR_OF));
    r.shininess = (floatL)(LANESL(MAT_SHININESS_OF));
    return r;
}
#undef MAT_LANE
#undef MAT_BASE_X
#undef MAT_BASE_Y
#undef MAT_BASE_Z
#undef MAT_AMBIENT_OF
#undef MAT_DIFFUSE_OF
#undef MAT_SPECULAR_OF
#undef MAT_SHININESS_OF

/* x ** y for x in [0, 1], y >= 0, as exp2(y log2 x): several times faster than pow
 * on PoCL (whose pow handles every sign and special case). x ** 0 is 1. Since
 * ln x <= x - 1, x ** y <= exp(-y (1 - x)): past y (1 - x) > 17 the result is below
 * 5e-8, under a float32 step of any visible colour, and is returned as 0 without
 * the logarithm and the power where every lane is past it (most pixels, away from
 * the highlight). */
INLINE floatL FN(spec_pow)(const floatL x, const floatL y)
{
    const floatL zero = (floatL)(0.0f);
    const intL cut = y * (1.0f - x) > 17.0f;
    if (FN(all_lanes)(cut))
        return zero;
    const floatL at_zero = SELECT(zero, (floatL)(1.0f), y == 0.0f);
    return SELECT(SELECT(at_zero, FN(exp2_of)(y * FN(log2_of)(x)), x > 0.0f), zero, cut);
}

/* Light points p with unit normals n (already turned towards the side being lit),
 * seen from `eye`. n_point, n_dir and specular are constants in a specialized build. */
INLINE FN(Lit) FN(light)(const vec3L p, const vec3L n, const float3 eye, const FN(Material) m,
                         __global const float4 *lights, const int n_point, const int n_dir,
                         const int specular)
{
    const floatL zero = (floatL)(0.0f);
    FN(Lit) lit = {{m.ambient, m.ambient, m.ambient}, {zero, zero, zero}};
#if HAS_SPECULAR(SPEC_PHONG) || HAS_SPECULAR(SPEC_BLINN)
    const vec3L v = FN(normalize3)(FN(sub3)(FN(splat3)(eye), p));
#endif
    for (int i = 0; i < n_point + n_dir; ++i) {
        const vec3L to_light = FN(splat3)(lights[2 * i].xyz);
        const vec3L l = i < n_point ? FN(normalize3)(FN(sub3)(to_light, p)) : to_light;
        const floatL ndl = FN(dot3)(n, l);
        const intL lit_side = ndl > 0.0f;
        if (!FN(any_lane)(lit_side))
            continue;
        const float3 radiance = lights[2 * i + 1].xyz;
        const floatL d = SELECT(zero, m.diffuse * ndl, lit_side);
        lit.diffuse.x += radiance.x * d;
        lit.diffuse.y += radiance.y * d;
        lit.diffuse.z += radiance.z * d;
#if HAS_SPECULAR(SPEC_PHONG) || HAS_SPECULAR(SPEC_BLINN)
        floatL x = zero;
#if HAS_SPECULAR(SPEC_PHONG)
        if (specular == SPEC_PHONG)  /* R.V, R = 2 (N.L) N - L */
            x = FN(dot3)(FN(sub3)(FN(scale3)(2.0f * ndl, n), l), v);
#endif
#if HAS_SPECULAR(SPEC_BLINN)
        if (specular == SPEC_BLINN)  /* N.H, H the unit half vector */
            x = FN(dot3)(n, FN(normalize3)(FN(add3)(l, v)));
#endif
        const floatL s = SELECT(zero, m.specular * FN(spec_pow)(MAX_OF(x, 0.0f), m.shininess),
                                lit_side);
        lit.specular.x += radiance.x * s;
        lit.specular.y += radiance.y * s;
        lit.specular.z += radiance.z * s;
#endif
    }
    return lit;
}
