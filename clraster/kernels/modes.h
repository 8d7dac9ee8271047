/* Generated from clraster/modes.py by `python -m clraster.kernels.generate`;
 * do not edit.
 * Every mode number and device struct the host and the kernels share. */
#ifndef CLRASTER_MODES_H
#define CLRASTER_MODES_H

#define SHADE_FLAT 0
#define SHADE_GOURAUD 1
#define SHADE_PHONG 2

#define SPEC_NONE 0
#define SPEC_PHONG 1
#define SPEC_BLINN 2

#define CULL_NONE 0
#define CULL_BACK 1
#define CULL_FRONT 2

#define FILTER_NEAREST 0
#define FILTER_BILINEAR 1
#define FILTER_NEAREST_MIP 2
#define FILTER_BILINEAR_MIP 3
#define FILTER_TRILINEAR 4
#define FILTER_ANISO 5

#define WRAP_REPEAT 0
#define WRAP_CLAMP 1
#define WRAP_MIRROR 2

#define SURFACE_PLANE 0
#define SURFACE_BOX 1
#define SURFACE_CYLINDER 2
#define SURFACE_SPHERE 3

#define RAY_REFLECTED 0
#define RAY_NORMAL 1
#define RAY_CENTROID 2
#define RAY_SURFACE_NORMAL 3

#define ALPHA_OPAQUE 0
#define ALPHA_MASK 1
#define ALPHA_BLEND 2

#define SUBPIXEL_BITS 8
#define SUBPIXEL 256
#define HALF_PIXEL 128
#define FACE_DROPPED 3
#define DEPTH_CAP 0x1p64  /* double: vertex.cl */

#define SAMPLE_DX_1 0
#define SAMPLE_DY_1 0
#define SAMPLE_DX_2 64, -64
#define SAMPLE_DY_2 64, -64
#define SAMPLE_DX_4 -32, 96, -96, 32
#define SAMPLE_DY_4 -96, -32, 32, 96
#define SAMPLE_DX_8 16, -16, 80, -48, -80, -112, 48, 112
#define SAMPLE_DY_8 -48, 48, 16, -80, 80, -16, 112, -112
#define SAMPLE_DX_16 16, -16, -48, 64, -80, 32, 80, 48, -32, 0, -64, -96, -128, 112, 96, -112
#define SAMPLE_DY_16 16, -48, 32, -16, -32, 80, 48, -80, 96, -112, -96, 64, 0, -64, 112, -128
#define SAMPLE_TABLE_(axis, n) SAMPLE_##axis##_##n
#define SAMPLE_TABLE(axis, n) SAMPLE_TABLE_(axis, n)
#define SAMPLES_MOST 16

#define MAT_AMBIENT s3
#define MAT_DIFFUSE s4
#define MAT_SPECULAR s5
#define MAT_SHININESS s6
#define MAT_ALPHA_CUTOFF s7
#define MAT_BASE s012

#define LIT_FLOATS_TEXTURED 6
#define LIT_FLOATS_PLAIN 3

#define POLY_SCANLINE 1
#define POLY_MEAN_VALUE 2
#define MAX_POLYGON_CORNERS 16

#define MAPPING_ROWS 9
#define UV_ROW_S 7
#define UV_ROW_T 8

/* A texel of the atlas: float4 RGBA, or with TEXELS_UNORM16 (every texture of
 * the scene from an image of at most 8 bits a channel: frame/variant.py's
 * unorm_texels) four 16-bit unorm channels in a ulong, red in the lowest bits:
 * half the bytes, one 64-bit load a lane (kernels/texture.h). */
#ifdef TEXELS_UNORM16
#define TEXEL ulong
#else
#define TEXEL float4
#endif
#define TEXEL_UNORM_MAX 65535

#define AA_SPAN 16

typedef struct {
    long k[3];
    int a[3];
    int b[3];
    int bbox[4];
    float zb;
    float dz[3];
    float inv_area;
    float inv_w[3];
    int orig_id;
    int clip_index;
    int frac;
} RasterTri;

typedef struct {
    int x;
    int y;
    float depth_hi;
    float depth_lo;
    float inv_w;
    int pad[3];
} ScreenVertex;

#endif
