"""What one render needs, as a frozen key that becomes kernel build options.

A feature the key leaves out is not compiled (`#if` in the kernels) and its host
work is skipped: flat shading uploads no normals, Phong does no per-vertex lighting,
a scene with no specular material compiles no specular term. The key is the only
carrier of the render options the stages need (tile size, filters, cull mode ...).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from .. import validate
from ..context import DevicePolicy
from ..modes import (
    DEFAULT_OUTPUTS,
    FILTERS,
    LIT_FLOATS_PLAIN,
    LIT_FLOATS_TEXTURED,
    LIT_SIDES,
    POLYGON_INTERPOLATIONS,
    SHADINGS,
    SPECULARS,
)
from ..options import RenderOptions
from ..scene.model import Scene

# The channels the raster stage's own buffers hold, one sample per pixel.
RASTER_CHANNELS = ("depth", "tri_id")


@dataclass(frozen=True)
class RasterKey:
    """What changes the clip, setup, bin and raster stages.

    tile_size: binning tile side in pixels. cull: "none", "back" or "front".
    screen_weights: write screen-space instead of perspective-correct weights.
    ubershader: pick screen_weights at run time (the benchmark's baseline).
    cutouts: some material's alpha decides visibility (alpha_mode "mask": an alpha test
        in the raster); cutout_textures: some such material has a texture (its alpha
        is read); cutout_vertex_alpha: some such mesh has vertex alpha.
    peel: the pass finds the nearest surface behind a floor and in front of a ceiling
        per pixel (transparency's layers, frame/blend.py).
    stamp_lanes: the raster kernel: one work-item per tile testing stamps of this many
        pixels (4, 8, 16: CPUs), or 0: one work-item per pixel (GPUs); both give
        identical results (context.DevicePolicy).
    samples: the stamp kernel's samples a pass: 1, or multisampling's count, every
        sample of a pixel tested in one pass (frame/msaa.py; set by the raster stage).
    sample_weights: with samples > 1, every sample's weights and depths written;
        False, the first's alone, the others' ids only (the shading of a multisampled
        frame solves their weights and reads no depth of theirs).
    unorm_texels: the atlas the alpha test reads holds 16-bit unorm texels
        (VariantKey's).
    """

    tile_size: int = validate.DEFAULT_TILE_SIZE
    cull: str = "none"
    screen_weights: bool = False
    ubershader: bool = False
    cutouts: bool = False
    cutout_textures: bool = False
    cutout_vertex_alpha: bool = False
    stamp_lanes: int = 0
    peel: bool = False
    samples: int = 1
    sample_weights: bool = True
    unorm_texels: bool = False

    @property
    def stamps(self) -> bool:
        """Whether the stamp kernel (raster_tiles_stamps) runs."""
        return self.stamp_lanes > 0

    @property
    def tile_shift(self) -> int:
        """log2 of the tile size (a power of two)."""
        return self.tile_size.bit_length() - 1

    def tiles(self, width: int, height: int) -> tuple[int, int]:
        """Tiles per row and per column of a width x height frame."""
        return -(-width // self.tile_size), -(-height // self.tile_size)

    @functools.cached_property
    def build_options(self) -> tuple[str, ...]:
        """Build options of kernels/raster.cl (made once per key: every launch asks)."""
        cutouts = tuple(option for option, wanted in (
            ("-DCUTOUTS", self.cutouts), ("-DCUTOUT_TEXTURES", self.cutout_textures),
            ("-DTEXELS_UNORM16", self.cutout_textures and self.unorm_texels),
            ("-DCUTOUT_VERTEX_ALPHA", self.cutout_vertex_alpha)) if wanted)
        peel = ("-DPEEL",) if self.peel else ()
        samples = (f"-DSAMPLES={self.samples}",) + (
            () if self.sample_weights else ("-DFIRST_PLANE_WEIGHTS",)) \
            if self.samples > 1 else ()
        stamps = (f"-DVW={self.stamp_lanes}", *peel, *samples) if self.stamps else peel
        if self.ubershader:
            return (f"-DTILE_SIZE={self.tile_size}", "-DUBERSHADER=1", *cutouts, *stamps)
        return (f"-DTILE_SIZE={self.tile_size}",) + (
            ("-DSCREEN_WEIGHTS",) if self.screen_weights else ()) + cutouts + stamps


@dataclass(frozen=True)
class VariantKey:
    """Everything that changes which kernel code runs.

    shading: "flat", "gouraud" or "phong".
    interpolation: "perspective" or "screen" (affine in screen space, to show its error).
    specular_term: the specular term compiled: "phong", "blinn", or "none" when no
        material or light needs one (the user's choice is render's specular_model;
        a material's coefficient is Material.specular).
    point_lights, directional_lights: light counts (loops are unrolled).
    cull: "none", "back" or "front" (which sides are lit follows from it).
    tile_size: binning tile side in pixels.
    spp: samples per pixel (a square number; a regular grid).
    aa: edge antialiasing after shading, "none" or "analytic" (none without colour).
    layers: transparent surfaces a pixel (render's `layers`) where some mesh blends
        (alpha_mode "blend") and colour is made; 0 otherwise (no transparency code).
    msaa: samples per pixel of multisampling (modes.SAMPLE_POSITIONS): a visibility
        plane per sample; with colour, shaded once per pixel for each triangle covering
        any of its samples (frame/msaa.py); 1: one sample at the pixel centre.
    filters: the texture filters the scene's textured materials use (empty: no
        texture code at all); one filter is compiled alone, and then every textured
        material uses it.
    vertex_uv: some textured material interpolates per-vertex texture coordinates.
    pixel_mappings: (surface, ray) of each per-pixel mapping in use.
    ubershader: build one program with every feature and pick them at run time (the
        benchmark's baseline; the other fields then become run-time values).
    vertex_colors: some mesh has vertex colours (they scale its base colour).
    vertex_alpha: with transparency, some blended mesh has vertex alpha (it scales
        the opacity).
    cutouts, cutout_textures, cutout_vertex_alpha: some mesh of alpha_mode "mask" may
        be cut (it has a texture, vertex alpha, or an opacity below its cutoff: an
        alpha test in the raster), some such has a texture, some vertex alpha.
    face_cull: some mesh culls faces of its own (Mesh.cull), or some blends (each of
        transparency's passes drops faces through the faces' own cull modes).
    outputs: the channels the frame carries (modes.OUTPUTS, in that order): without
        "color" nothing is lit or shaded; each other channel is written only if asked.
    vector_width: pixels one shading work-item shades at once, in vectors of that width
        (the device's preferred float width on CPUs); 1 shades one pixel per work-item
        (GPUs, the ubershader, interpolation over polygons; vector_shading).
    stamp_lanes: the raster kernel's form (RasterKey.stamp_lanes).
    filter_override: render's `filter` (then every textured material uses it), or None.
    normal_maps: some material has a normal map and the shading is Phong (the only
        mode that lights per pixel).
    emission: some material gives off light (Material.emissive); emissive_maps: some
        emitting material has an emissive texture.
    unorm_texels: every texture comes from an image of at most 8 bits a channel
        (Texture.unorm16_exact): the atlas holds 16-bit unorm texels (modes.h's
        TEXEL), else float4.
    """

    shading: str
    interpolation: str
    specular_term: str
    point_lights: int
    directional_lights: int
    cull: str
    tile_size: int
    spp: int
    aa: str = "none"
    msaa: int = 1
    layers: int = 0
    filters: tuple[str, ...] = ()
    vertex_uv: bool = False
    pixel_mappings: tuple[tuple[str, str], ...] = ()
    ubershader: bool = False
    vector_width: int = 1
    vertex_colors: bool = False
    cutouts: bool = False
    cutout_textures: bool = False
    cutout_vertex_alpha: bool = False
    face_cull: bool = False
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    stamp_lanes: int = 0
    filter_override: str | None = None
    normal_maps: bool = False
    emission: bool = False
    emissive_maps: bool = False
    vertex_alpha: bool = False
    unorm_texels: bool = False

    @property
    def shaded(self) -> bool:
        return "color" in self.outputs

    @property
    def spp_factor(self) -> int:
        """Samples per pixel along each axis (spp is its square)."""
        return math.isqrt(self.spp)

    @functools.cached_property
    def raster_outputs(self) -> tuple[str, ...]:
        """The channels read straight from the raster's buffers: depth and tri_id, when
        a sample is a pixel."""
        return tuple(o for o in self.outputs if o in RASTER_CHANNELS and self.spp == 1)

    @functools.cached_property
    def written_outputs(self) -> tuple[str, ...]:
        """The channels kernels/outputs.cl writes: every channel but colour that the
        raster's buffers do not give (with supersampling, depth and tri_id of the
        sample nearest each pixel centre too)."""
        return tuple(o for o in self.outputs if o != "color" and o not in self.raster_outputs)

    @property
    def smooth_normals(self) -> bool:
        """The normal channel interpolates vertex normals (else the face's)."""
        return "normal" in self.written_outputs and self.shading != "flat"

    @property
    def needs_normals(self) -> bool:
        return self.shading != "flat" and (self.shaded or "normal" in self.outputs)

    @property
    def needs_uv(self) -> bool:
        return self.textured or "uv" in self.outputs

    @property
    def pixel_mapped_uv(self) -> bool:
        """The uv channel evaluates per-pixel mappings."""
        return "uv" in self.written_outputs and bool(self.pixel_mappings)

    @functools.cached_property
    def output_options(self) -> tuple[str, ...]:
        """Build options of kernels/outputs.cl's write_outputs (written_outputs,
        smooth_normals, pixel_mapped_uv; the vector form's width)."""
        return tuple(f"-DOUT_{o.upper()}" for o in self.written_outputs) + (
            ("-DSMOOTH_NORMALS",) if self.smooth_normals else ()) + (
            ("-DPIXEL_MAPPING",) if self.pixel_mapped_uv else ()) + (
            (f"-DVW={self.vector_width}",) if self.vector_width > 1 else ())

    @property
    def textured(self) -> bool:
        return bool(self.filters)

    @property
    def lit_sides(self) -> int:
        """Bit set of the sides lit: 1 front, 2 back (3 both, facing decided per pixel)."""
        return LIT_SIDES[self.cull]

    @property
    def lit_floats(self) -> int:
        """Floats per lighting record (the kernels' LIT_FLOATS)."""
        return LIT_FLOATS_TEXTURED if self.textured or self.ubershader else LIT_FLOATS_PLAIN

    @property
    def screen_weights(self) -> bool:
        # Flat colours are per face: how weights are interpolated does not matter.
        return self.interpolation == "screen" and self.shading != "flat"

    @property
    def polygon_weights(self) -> bool:
        """Interpolation over whole polygons (kernels/polygon.h) instead of triangles."""
        return self.interpolation in POLYGON_INTERPOLATIONS and self.shading != "flat"

    @functools.cached_property
    def assembly(self) -> tuple:
        """What frame/assemble.py's arrays of a scene depend on besides its meshes
        themselves (the scene cache's key with the meshes' identities; made once, as a
        frame looks it up)."""
        return (self.needs_normals, self.needs_uv, self.textured, bool(self.pixel_mappings),
                self.filters, self.face_cull, bool(self.layers), self.polygon_weights,
                self.normal_maps)

    @functools.cached_property
    def raster(self) -> RasterKey:
        """The raster stages' key (made once per key, as the build options below: a
        frame asks at every launch)."""
        return RasterKey(tile_size=self.tile_size, cull=self.cull,
                         screen_weights=self.screen_weights, ubershader=self.ubershader,
                         cutouts=self.cutouts, cutout_textures=self.cutout_textures,
                         cutout_vertex_alpha=self.cutout_vertex_alpha,
                         stamp_lanes=self.stamp_lanes, unorm_texels=self.unorm_texels)

    @functools.cached_property
    def texture_options(self) -> tuple[str, ...]:
        if not self.textured:
            return ()
        options = ["-DTEXTURED"]
        if len(self.filters) == 1:
            options.append(f"-DTEX_FILTER={FILTERS.index(self.filters[0])}")
        if self.vertex_uv:
            options.append("-DVERTEX_UV")
        if self.pixel_mappings:
            options.append("-DPIXEL_MAPPING")
        if self.normal_maps:
            options.append("-DNORMAL_MAP")
        if self.emissive_maps:
            options.append("-DEMISSIVE_MAP")
        return tuple(options) + self.texel_options

    @property
    def texel_options(self) -> tuple[str, ...]:
        """The build option of the atlas's texel format (kernels/texture.h's TEXEL)."""
        return ("-DTEXELS_UNORM16",) if self.unorm_texels else ()

    @property
    def texels_array(self) -> str:
        """The scene buffers' name of the atlas in that format (frame/assemble.py)."""
        return "texels_unorm16" if self.unorm_texels else "texels"

    @functools.cached_property
    def shade_options(self) -> tuple[str, ...]:
        """Build options of kernels/shade.cl (features.h names them)."""
        if self.ubershader:
            return ("-DUBERSHADER=1",)
        return (f"-DSHADING={SHADINGS.index(self.shading)}", f"-DLIT_SIDES={self.lit_sides}",
                f"-DSPECULAR={SPECULARS.index(self.specular_term)}",
                f"-DN_POINT_LIGHTS={self.point_lights}",
                f"-DN_DIR_LIGHTS={self.directional_lights}", *self.texture_options) + (
                    (f"-DVW={self.vector_width}",) if self.vector_width > 1 else ()) + (
                    ("-DVERTEX_COLORS",) if self.vertex_colors else ()) + (
                    ("-DEMISSION",) if self.emission else ()) + (
                    ("-DSCREEN_WEIGHTS",) if self.screen_weights else ()) + (
                    (f"-DPOLYGON_WEIGHTS="
                     f"{POLYGON_INTERPOLATIONS.index(self.interpolation) + 1}",)
                    if self.polygon_weights else ())

    @functools.cached_property
    def runtime_features(self) -> np.ndarray:
        """The int8 `features` kernel argument: what an ubershader picks at run time
        (read-only: every launch of the key's frames passes this one array)."""
        features = np.array([SHADINGS.index(self.shading), self.lit_sides,
                             SPECULARS.index(self.specular_term), self.point_lights,
                             self.directional_lights, int(self.screen_weights), 0, 0], np.int32)
        features.flags.writeable = False
        return features


def variant_for(scene: Scene, options: RenderOptions, policy: DevicePolicy | None = None
                ) -> VariantKey:
    """The kernel variant for this scene, these options (`options.filter` overrides
    every textured material's filter) and the device's policy (None: the scalar and
    per-pixel kernels)."""
    policy = policy or DevicePolicy(vector_width=1, stamp_lanes=0)
    shading, interpolation, ubershader = options.shading, options.interpolation, \
        options.ubershader
    lights = scene.lights
    specular_used = any(m.material.specular > 0 for m in scene.meshes) and any(
        light.intensity > 0 for light in lights)
    textured = [m.material for m in scene.meshes if m.material.textured]
    normal_mapped = any(m.material.normal_texture is not None for m in scene.meshes)
    emitting = [m for m in scene.meshes if m.material.emits]
    pixel_maps = sorted({(m.mapping.surface, m.mapping.ray) for m in textured
                         if m.mapping is not None and m.mapping.in_kernel})
    filters = tuple(sorted({options.filter or m.filter for m in textured}, key=FILTERS.index))
    blended = [m.name or f"#{i}" for i, m in enumerate(scene.meshes)
               if m.material.alpha_mode == "blend"]
    # the masked meshes whose alpha can fall below their cutoff somewhere
    cutting = [m for m in scene.meshes if m.material.alpha_mode == "mask" and (
        m.material.texture is not None or m.data.alpha is not None
        or m.material.opacity < m.material.alpha_cutoff)]
    if blended and "color" in options.outputs and (options.msaa > 1 or options.aa != "none"):
        raise ValueError(f"msaa/aa: transparency (the alpha_mode 'blend' of "
                         f"{', '.join(blended)}) is not antialiased by msaa or aa yet; use spp")
    return VariantKey(
        shading=shading, interpolation=interpolation,
        specular_term=options.specular_model if specular_used else "none",
        point_lights=sum(light.kind == "point" for light in lights),
        directional_lights=sum(light.kind == "directional" for light in lights),
        cull=options.cull, tile_size=options.tile_size, spp=options.spp,
        aa=options.aa if "color" in options.outputs else "none", msaa=options.msaa,
        layers=options.layers if "color" in options.outputs and blended else 0,
        filters=filters,
        vertex_uv=any(m.mapping is None or not m.mapping.in_kernel for m in textured),
        pixel_mappings=tuple(pixel_maps), ubershader=ubershader,
        vector_width=policy.vector_width if vector_shading(ubershader, interpolation) else 1,
        vertex_colors=any(m.data.colors is not None for m in scene.meshes),
        cutouts=bool(cutting), cutout_textures=any(m.material.texture is not None
                                                   for m in cutting),
        cutout_vertex_alpha=any(m.data.alpha is not None for m in cutting),
        # transparency's passes each drop some faces, through the faces' own cull modes
        face_cull=any(m.cull != "none" for m in scene.meshes) or bool(
            blended and "color" in options.outputs), outputs=options.outputs,
        stamp_lanes=policy.stamp_lanes, filter_override=options.filter,
        normal_maps=normal_mapped and shading == "phong", emission=bool(emitting),
        emissive_maps=any(m.material.emissive_texture is not None for m in emitting),
        vertex_alpha="color" in options.outputs and any(
            m.material.alpha_mode == "blend" and m.data.alpha is not None
            for m in scene.meshes),
        # Textures from images of at most 8 bits a channel as four 16-bit unorm channels
        # (Texture.unorm16_exact): half float4's bytes and one 64-bit load a lane (the
        # textured spot's shading at 480x270 0.94 -> 0.84 ms, at 1920x1080 8.97 ->
        # 8.02; the grazing plane's 66.9 -> 42.4). The ubershader keeps float4.
        unorm_texels=bool(filters) and not ubershader and all(
            t.unorm16_exact for m in scene.meshes for t in (
                m.material.sampled_texture, m.material.normal_texture,
                m.material.emissive_texture) if t is not None))


def warn_unshown_maps(scene: Scene, options: RenderOptions) -> None:
    """Warn (at the caller's caller: render's user) where `options` light per face or
    vertex a scene whose normal maps need per-pixel lighting."""
    shading = options.shading
    if shading == "phong" or "color" not in options.outputs:
        return
    normal_mapped = [m.name or f"#{i}" for i, m in enumerate(scene.meshes)
                     if m.material.normal_texture is not None]
    if normal_mapped:
        warnings.warn(f"shading {shading!r} lights per {'face' if shading == 'flat' else 'vertex'}"
                      f": the normal maps of {', '.join(normal_mapped)} need per-pixel "
                      "lighting (shading 'phong') and are not shown", stacklevel=3)


def vector_shading(ubershader: bool, interpolation: str) -> bool:
    """Whether the vector shading kernel shades a variant: every one but the ubershader
    (the benchmark's one-pixel baseline) and interpolation over polygons (variable
    corner counts, a pixel at a time). Its lanes texture per-pixel mappings and
    several materials pixel by pixel, with the one-pixel kernel's functions."""
    return not ubershader and interpolation not in POLYGON_INTERPOLATIONS
