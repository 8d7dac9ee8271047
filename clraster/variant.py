"""What one render needs, as a frozen key that becomes kernel build options.

A feature the key leaves out is not compiled (`#if` in the kernels) and its host
work is skipped: flat shading uploads no normals, Phong does no per-vertex lighting,
a scene with no specular material compiles no specular term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .textures import FILTERS

SHADINGS = ("flat", "gouraud", "phong")
INTERPOLATIONS = ("perspective", "screen")
SPECULAR_MODELS = ("phong", "blinn")
SPECULARS = ("none", "phong", "blinn")  # the order of features.h's SPEC_* numbers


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
    ubershader: build one program with every feature and pick them at run time (the
        benchmark's baseline; the other fields then become run-time values).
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
    ubershader: bool = False

    @property
    def needs_normals(self) -> bool:
        return self.shading != "flat"

    @property
    def textured(self) -> bool:
        return bool(self.filters)

    def raster_options(self) -> tuple[str, ...]:
        if self.ubershader:
            return (f"-DTILE_SIZE={self.tile_size}", "-DUBERSHADER=1")
        return raster_options(self.tile_size, self.screen_weights)

    @property
    def screen_weights(self) -> bool:
        # Flat colours are per face: how weights are interpolated does not matter.
        return self.interpolation == "screen" and self.shading != "flat"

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
        """Build options of kernels/shade.cl (features.h names them)."""
        if self.ubershader:
            return ("-DUBERSHADER=1",)
        return (f"-DSHADING={SHADINGS.index(self.shading)}", f"-DLIT_SIDES={self.lit_sides}",
                f"-DSPECULAR={SPECULARS.index(self.specular)}",
                f"-DN_POINT_LIGHTS={self.point_lights}",
                f"-DN_DIR_LIGHTS={self.directional_lights}", *self.texture_options())

    def runtime_features(self) -> np.ndarray:
        """The int8 `features` kernel argument: what an ubershader picks at run time."""
        return np.array([SHADINGS.index(self.shading), self.lit_sides,
                         SPECULARS.index(self.specular), self.point_lights,
                         self.directional_lights, int(self.screen_weights), 0, 0], np.int32)

def raster_options(tile_size: int, screen_weights: bool) -> tuple[str, ...]:
    """Build options of kernels/raster.cl."""
    return (f"-DTILE_SIZE={tile_size}",) + (("-DSCREEN_WEIGHTS",) if screen_weights else ())
