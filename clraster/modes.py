"""Every choice a user names and the number a kernel knows it by: the one source of both.

Python code takes these tuples for validation and for kernel arguments (a choice's
number is its index); the kernels include `kernels/modes.h`, which this module
generates. `python -m clraster.kernels.generate` rewrites that header, and a test checks that
the committed header is what this module generates, so the two sides cannot drift.
Device structs are described here too, as numpy dtypes the header is generated from.
"""

from __future__ import annotations

import math

import numpy as np

SHADINGS = ("flat", "gouraud", "phong")
INTERPOLATIONS = ("perspective", "screen", "scanline", "mean_value")
# Interpolations over whole polygons (kernels/polygon.h): Gouraud's scanline method,
# and mean value coordinates (invariant under the polygon's rotation on screen).
POLYGON_INTERPOLATIONS = ("scanline", "mean_value")
MAX_POLYGON_CORNERS = 16
SPECULAR_MODELS = ("phong", "blinn")
# The specular term a kernel compiles: "none" when no material or light needs one.
SPECULARS = ("none", *SPECULAR_MODELS)
CULL_MODES = ("none", "back", "front")
# Edge antialiasing after shading (render's `aa`): none, or analytic (Laine et al. 2020,
# nvdiffrast's antialias: silhouette edges blended by their coverage of each pixel).
AA_MODES = ("none", "analytic")
# Multisample antialiasing (render's `msaa`): samples per pixel, each tested for coverage
# and depth, the colour shaded once per pixel for each triangle covering any of them.
# Their positions are the standard ones of Direct3D 11 and Vulkan
# (D3D11_STANDARD_MULTISAMPLE_PATTERN, VkPhysicalDeviceLimits::standardSampleLocations),
# in 1/16 pixel from the pixel centre, y down; exact in the raster's fixed point.
MSAA_COUNTS = (1, 2, 4, 8, 16)
SAMPLE_POSITIONS = {
    1: ((0, 0),),
    2: ((4, 4), (-4, -4)),
    4: ((-2, -6), (6, -2), (-6, 2), (2, 6)),
    8: ((1, -3), (-1, 3), (5, 1), (-3, -5), (-5, 5), (-7, -1), (3, 7), (7, -7)),
    16: ((1, 1), (-1, -3), (-3, 2), (4, -1), (-5, -2), (2, 5), (5, 3), (3, -5), (-2, 6),
         (0, -7), (-4, -6), (-6, 4), (-8, 0), (7, -4), (6, 7), (-7, -8)),
}
SAMPLE_POSITION_UNIT = 16
# Which sides of a face are lit, as a bit set (1 front, 2 back), for each cull mode.
LIT_SIDES = {"none": 3, "back": 1, "front": 2}
# render(..., outputs=...): the channels a frame can carry, in their canonical order.
OUTPUTS = ("color", "depth", "tri_id", "mesh_id", "normal", "position", "uv", "bary",
           "view_depth")
DEFAULT_OUTPUTS = ("color", "depth", "tri_id")
FILTERS = ("nearest", "bilinear", "nearest_mip", "bilinear_mip", "trilinear", "aniso")
WRAP_MODES = ("repeat", "clamp", "mirror")
SURFACES = ("plane", "box", "cylinder", "sphere")
RAYS = ("reflected", "normal", "centroid", "surface_normal")
# How a material's alpha is used (the fourth entry of its texture row): ignored, a
# cut-out, or blended over what lies behind (transparency, frame/blend.py).
ALPHA_MODES = ("opaque", "mask", "blend")
# A face's own cull mode that drops it from a raster pass (beside CULL_MODES' indices):
# the opaque pass drops the blended faces, the transparent layers the others.
FACE_DROPPED = len(CULL_MODES)
# render's `layers`: transparent surfaces kept a pixel, nearest first.
MAX_LAYERS = 32

# (C prefix, names): each name becomes `#define PREFIX_NAME index` in modes.h.
_NUMBERED = (
    ("SHADE", SHADINGS), ("SPEC", SPECULARS), ("CULL", CULL_MODES), ("FILTER", FILTERS),
    ("WRAP", WRAP_MODES), ("SURFACE", SURFACES), ("RAY", RAYS), ("ALPHA", ALPHA_MODES),
)

# Fixed point of snapped screen coordinates: 8 fractional bits (frame/clip.py
# explains the integer ranges this allows).
SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS
HALF_PIXEL = SUBPIXEL // 2
# Vertex depths (NDC z mapped to [0, 1]) are capped here: past the far plane either
# way, and small enough that setup's depth terms (kernels/raster.cl) stay finite.
DEPTH_CAP = 2.0**64

# One triangle after setup (kernels/setup.cl writes it, kernels/raster.cl reads it).
# Edge i is opposite vertex i; a x + b y + c is positive inside.
RASTER_TRI_DTYPE = np.dtype([
    # Edge e at pixel (px, py): a px + b py + k >= 0 inside (the fill rule included);
    # its value in fixed point is 256 (a px + b py + k) + its 9 bits of `frac`.
    ("k", np.int64, 3),
    ("a", np.int32, 3),        # d/dx of the edge functions (per fixed-point unit)
    ("b", np.int32, 3),        # d/dy
    ("bbox", np.int32, 4),     # inclusive pixel bounds x0, y0, x1, y1, inside the frame
    # Depth: zb + sum over e of (edge e's value) dz[e], with zb the vertex of least
    # depth and dz[e] its depth difference to vertex e over the summed edge values
    # (dz of the least vertex is 0); every term is >= 0 inside (kernels/raster.cl).
    ("zb", np.float32),
    ("dz", np.float32, 3),
    ("inv_area", np.float32),  # 1 / (the three edge values summed)
    ("inv_w", np.float32, 3),  # 1 / w per vertex, scaled so the largest is 1
    ("orig_id", np.int32),     # the input triangle (a clipped piece names its source)
    ("clip_index", np.int32),  # -1, or the row of clip_weights (3 x 3 floats)
    ("frac", np.int32),        # bits 9e to 9e + 8: edge e's value less 256 (a px + ...)
], align=True)

# A snapped vertex as setup reads it (frame/clip.py ScreenGeometry.vertices; written
# by kernels/vertex.cl or the host's clip stage): one 32-byte record, so a face's corner
# is one load of one cache line (five arrays apart it had been five loads of five
# lines: the icosphere's setup kernel at 480x270 22.8-26.4 -> 18.6-25.8 ms, three
# alternating pairs). setup.cl reads it as an int8 in this order (tests/test_modes.py).
SCREEN_VERTEX_DTYPE = np.dtype([
    ("x", np.int32),           # fixed-point screen x, y (y down, SUBPIXEL_BITS fraction)
    ("y", np.int32),
    ("depth_hi", np.float32),  # NDC z mapped to [0, 1] (at most DEPTH_CAP) as a float64
    ("depth_lo", np.float32),  # split in two float32: depth = hi + lo
    ("inv_w", np.float32),     # 1 / w
    ("pad", np.int32, 3),      # to 32 bytes: a record never straddles two cache lines
], align=True)

# A 16-bit unorm texel channel's largest value (1.0): the atlas's form where every
# texture comes from at most 8 bits a channel (frame/variant.py's unorm_texels; modes.h's
# TEXEL).
TEXEL_UNORM_MAX = 65535

# Pixels of a row one work-item of the frame's analytic antialias tests at once
# (kernels/diff.cl antialias_changes; frame/antialias.py launches a work-item each).
AA_SPAN = 16

# A material as the shading kernels read it: one float8.
MATERIAL_FIELDS = ("base_r", "base_g", "base_b", "ambient", "diffuse", "specular",
                   "shininess", "alpha_cutoff")

# Lighting records per lit point (kernels/shade.cl): with a texture the diffuse and
# specular terms stay apart (the texture scales only the first), else their sum.
LIT_FLOATS_TEXTURED = 6
LIT_FLOATS_PLAIN = 3

# A per-pixel mapping as the kernels read it (kernels/mapping.h): MAPPING_ROWS float4
# rows; row EYE_ROW holds the eye in the mesh's object space (it follows the camera),
# rows UV_ROWS the 2x3 affine map from the surface's (s, t) to the texture's.
MAPPING_ROWS = 9
EYE_ROW = 6
UV_ROWS = (7, 8)

_C_TYPES = {np.dtype(np.int64): "long", np.dtype(np.int32): "int",
            np.dtype(np.float32): "float"}


def c_struct(name: str, dtype: np.dtype) -> str:
    """A C typedef with the layout of an aligned numpy structured dtype."""
    lines = ["typedef struct {"]
    for field_name in dtype.names:
        base, _ = dtype.fields[field_name]
        shape = base.shape
        c_type = _C_TYPES[base.base]
        lines.append(f"    {c_type} {field_name}{f'[{shape[0]}]' if shape else ''};")
    lines.append(f"}} {name};")
    return "\n".join(lines)


def header() -> str:
    """The text of kernels/modes.h."""
    out = ["/* Generated from clraster/modes.py by `python -m clraster.kernels.generate`;",
           " * do not edit.",
           " * Every mode number and device struct the host and the kernels share. */",
           "#ifndef CLRASTER_MODES_H", "#define CLRASTER_MODES_H", ""]
    for prefix, names in _NUMBERED:
        out += [f"#define {prefix}_{n.upper()} {i}" for i, n in enumerate(names)]
        out.append("")
    out += [f"#define SUBPIXEL_BITS {SUBPIXEL_BITS}", f"#define SUBPIXEL {SUBPIXEL}",
            f"#define HALF_PIXEL {HALF_PIXEL}", f"#define FACE_DROPPED {FACE_DROPPED}",
            f"#define DEPTH_CAP 0x1p{int(math.log2(DEPTH_CAP))}  /* double: vertex.cl */", ""]
    # Each count's sample offsets in the raster's fixed point (x, then y), the
    # initializers of the tables of raster.cl's pass over all samples and of the shade
    # stage's centroids: SAMPLE_TABLE(DX, 4) is the x offsets of msaa 4.
    step = SUBPIXEL // SAMPLE_POSITION_UNIT
    for count, positions in SAMPLE_POSITIONS.items():
        for axis, name in enumerate("XY"):
            values = ", ".join(str(p[axis] * step) for p in positions)
            out.append(f"#define SAMPLE_D{name}_{count} {values}")
    out += ["#define SAMPLE_TABLE_(axis, n) SAMPLE_##axis##_##n",
            "#define SAMPLE_TABLE(axis, n) SAMPLE_TABLE_(axis, n)",
            f"#define SAMPLES_MOST {max(MSAA_COUNTS)}", ""]
    # Component selectors of a material's float8, e.g. m.MAT_AMBIENT.
    out += [f"#define MAT_{f.upper()} s{i}" for i, f in enumerate(MATERIAL_FIELDS[3:], 3)]
    out += ["#define MAT_BASE s012", ""]
    out += [f"#define LIT_FLOATS_TEXTURED {LIT_FLOATS_TEXTURED}",
            f"#define LIT_FLOATS_PLAIN {LIT_FLOATS_PLAIN}", ""]
    out += [f"#define POLY_{n.upper()} {i + 1}" for i, n in enumerate(POLYGON_INTERPOLATIONS)]
    out += [f"#define MAX_POLYGON_CORNERS {MAX_POLYGON_CORNERS}", ""]
    out += [f"#define MAPPING_ROWS {MAPPING_ROWS}", f"#define UV_ROW_S {UV_ROWS[0]}",
            f"#define UV_ROW_T {UV_ROWS[1]}", ""]
    out += ["/* A texel of the atlas: float4 RGBA, or with TEXELS_UNORM16 (every texture of",
            " * the scene from an image of at most 8 bits a channel: frame/variant.py's",
            " * unorm_texels) four 16-bit unorm channels in a ulong, red in the lowest bits:",
            " * half the bytes, one 64-bit load a lane (kernels/texture.h). */",
            "#ifdef TEXELS_UNORM16", "#define TEXEL ulong", "#else", "#define TEXEL float4",
            "#endif", f"#define TEXEL_UNORM_MAX {TEXEL_UNORM_MAX}", "",
            f"#define AA_SPAN {AA_SPAN}", ""]
    out += [c_struct("RasterTri", RASTER_TRI_DTYPE), "",
            c_struct("ScreenVertex", SCREEN_VERTEX_DTYPE), "", "#endif", ""]
    return "\n".join(out)
