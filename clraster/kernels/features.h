/* Which features a program has.
 *
 * A specialized build (the default) compiles exactly the features of one variant,
 * named by -D options: SHADING (SHADE_FLAT, SHADE_GOURAUD, SHADE_PHONG), LIT_SIDES
 * (1 front only, 2 back only, 3 both), SPECULAR (SPEC_NONE, SPEC_PHONG, SPEC_BLINN),
 * N_POINT_LIGHTS, N_DIR_LIGHTS, and SCREEN_WEIGHTS when the visibility buffer holds
 * screen-space weights. Code a variant does not use is removed by #if.
 *
 * An UBERSHADER build (-DUBERSHADER=1) compiles every feature and reads the same
 * values at run time from the kernel's `features` argument (an int8 in that order);
 * it exists only as the benchmark's baseline. HAS_* says whether code is compiled
 * in (for #if); the *_NOW values are what a kernel uses at run time, constants in a
 * specialized build. */
#ifndef CLRASTER_FEATURES_H
#define CLRASTER_FEATURES_H

#include "modes.h"

#ifndef UBERSHADER
#define UBERSHADER 0
#endif

#if UBERSHADER
#define HAS_SHADING(k) 1
#define HAS_SIDES(k) 1
#define HAS_SPECULAR(k) 1
#define SHADING_NOW (features.s0)
#define LIT_SIDES_NOW (features.s1)
#define SPECULAR_NOW (features.s2)
#define N_POINT_NOW (features.s3)
#define N_DIR_NOW (features.s4)
#define SCREEN_NOW (features.s5)
#ifndef TEXTURED
#define TEXTURED
#endif
#ifndef VERTEX_UV
#define VERTEX_UV
#endif
#ifndef PIXEL_MAPPING
#define PIXEL_MAPPING
#endif
#ifndef VERTEX_COLORS
#define VERTEX_COLORS
#endif
#ifndef NORMAL_MAP
#define NORMAL_MAP
#endif
#ifndef EMISSION
#define EMISSION
#endif
#ifndef EMISSIVE_MAP
#define EMISSIVE_MAP
#endif
#else
#define HAS_SHADING(k) (SHADING == (k))
#define HAS_SIDES(k) (LIT_SIDES == (k))
#define HAS_SPECULAR(k) (SPECULAR == (k))
#define SHADING_NOW SHADING
#define LIT_SIDES_NOW LIT_SIDES
#define SPECULAR_NOW SPECULAR
#define N_POINT_NOW N_POINT_LIGHTS
#define N_DIR_NOW N_DIR_LIGHTS
#ifdef SCREEN_WEIGHTS
#define SCREEN_NOW 1
#else
#define SCREEN_NOW 0
#endif
#endif

/* Some texture besides the base colour's is read (a normal map, an emissive one). */
#if defined(NORMAL_MAP) || defined(EMISSIVE_MAP)
#define SURFACE_MAPS
#endif

#ifndef SHADING
#define SHADING SHADE_PHONG
#endif
#ifndef LIT_SIDES
#define LIT_SIDES 3
#endif
#ifndef SPECULAR
#define SPECULAR SPEC_NONE
#endif
#ifndef N_POINT_LIGHTS
#define N_POINT_LIGHTS 0
#endif
#ifndef N_DIR_LIGHTS
#define N_DIR_LIGHTS 0
#endif

#endif
