/* The lighting model, shared by every shading mode:
 *   colour = albedo * (ambient + sum_l radiance_l * diffuse * max(N.L, 0))
 *          + sum_l radiance_l * specular * s ** shininess        (only where N.L > 0)
 * albedo = base colour, times the texture where there is one.
 * with s = max(R.V, 0) (Phong, SPECULAR_PHONG) or max(N.H, 0) (Blinn-Phong,
 * SPECULAR_BLINN); neither defined: no specular term is compiled in.
 *
 * Build options: N_POINT_LIGHTS, N_DIR_LIGHTS. The light buffer holds two float4
 * per light, point lights first: (position or unit vector towards the light, 0),
 * (radiance rgb, 0). A material is a float8: base rgb, ambient, diffuse, specular,
 * shininess, unused. */
#ifndef CLRASTER_LIGHTING_H
#define CLRASTER_LIGHTING_H

#ifndef N_POINT_LIGHTS
#define N_POINT_LIGHTS 0
#endif
#ifndef N_DIR_LIGHTS
#define N_DIR_LIGHTS 0
#endif
#define N_LIGHTS (N_POINT_LIGHTS + N_DIR_LIGHTS)

/* The two terms of the colour: colour = albedo * diffuse + specular. */
typedef struct {
    float3 diffuse;
    float3 specular;
} Lit;

/* n: unit normal, already turned towards the side being lit. */
inline Lit light_point(const float3 p, const float3 n, const float3 eye, const float8 m,
                       __global const float4 *lights)
{
    float3 diffuse = (float3)(m.s3);
    float3 specular = (float3)(0.0f);
#if defined(SPECULAR_PHONG) || defined(SPECULAR_BLINN)
    const float3 v = normalize(eye - p);
#endif
#pragma unroll
    for (int i = 0; i < N_LIGHTS; ++i) {
        const float3 l = i < N_POINT_LIGHTS ? normalize(lights[2 * i].xyz - p)
                                            : lights[2 * i].xyz;
        const float ndl = dot(n, l);
        if (ndl <= 0.0f)
            continue;
        const float3 radiance = lights[2 * i + 1].xyz;
        diffuse += radiance * (m.s4 * ndl);
#if defined(SPECULAR_PHONG)
        const float s = fmax(dot(2.0f * ndl * n - l, v), 0.0f);
        specular += radiance * (m.s5 * pow(s, m.s6));
#elif defined(SPECULAR_BLINN)
        const float s = fmax(dot(n, normalize(l + v)), 0.0f);
        specular += radiance * (m.s5 * pow(s, m.s6));
#endif
    }
    Lit lit = {diffuse, specular};
    return lit;
}

#endif
