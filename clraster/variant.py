"""What one render needs, as a frozen key that becomes kernel build options.

A feature the key leaves out is not compiled (`#if` in the kernels) and its host
work is skipped: flat shading uploads no normals, Phong does no per-vertex lighting,
a scene with no specular material compiles no specular term.
"""

from __future__ import annotations

from dataclasses import dataclass

from .textures import FILTERS

SHADINGS = ("flat", "gouraud", "phong")
INTERPOLATIONS = ("perspective", "screen")
SPECULAR_MODELS = ("phong", "blinn")


@dataclass(frozen=True)
class VariantKey:
    """Everything that changes which kernel code runs.

    shading: "flat", "gouraud" or "phong".
    interpolation: "perspective" or "screen" (affine in screen space, the lecture's).
    specular: "phong", "blinn", or "none" when no material or light needs it.
    point_lights, directional_lights: light counts (loops are unrolled).
    lit_sides: 1 front faces only (cull "back"), 2 back faces only (cull "front"),
        3 both, facing decided per pixel.
    tile_size: binning tile side in pixels.
    spp: samples per pixel (a square number; a regular grid).
    filters: the texture filters the scene's textured materials use (empty: no
        texture code at all); one filter is compiled alone.
    vertex_uv: some textured material interpolates per-vertex texture coordinates.
    pixel_mappings: (surface, ray) of each per-pixel mapping in use.
    """

    shading: str
    interpolation: str
    specular: str
    point_lights: int
    directional_lights: int
    lit_sides: int
    tile_size: int
    spp: int
    filters: tuple[str, ...] = ()
    vertex_uv: bool = False
    pixel_mappings: tuple[tuple[str, str], ...] = ()

    @property
    def needs_normals(self) -> bool:
        return self.shading != "flat"

    @property
    def textured(self) -> bool:
        return bool(self.filters)

    def raster_options(self) -> tuple[str, ...]:
        # Flat colours are per face: how weights are interpolated does not matter.
        return raster_options(self.tile_size,
                              self.interpolation == "screen" and self.shading != "flat")

    def lighting_options(self) -> tuple[str, ...]:
        options = [f"-DN_POINT_LIGHTS={self.point_lights}",
                   f"-DN_DIR_LIGHTS={self.directional_lights}"]
        if self.specular != "none":
            options.append(f"-DSPECULAR_{self.specular.upper()}")
        return tuple(options)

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
        return tuple(options)

    def shade_options(self) -> tuple[str, ...]:
        return (f"-DSHADING_{self.shading.upper()}", f"-DLIT_SIDES={self.lit_sides}",
                *self.lighting_options(), *self.texture_options())


def raster_options(tile_size: int, screen_weights: bool) -> tuple[str, ...]:
    """Build options of kernels/raster.cl."""
    return (f"-DTILE_SIZE={tile_size}",) + (("-DSCREEN_WEIGHTS",) if screen_weights else ())
