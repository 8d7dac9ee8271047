"""Render options: every option of a frame, its type, its default and its check, once.

`RenderOptions` is what render() and render_batch() take (as the record or as
keywords), what the reference renders with, what jobs files and the benchmark's
variants set, and what `clraster render`'s flags and --help are generated from.
Adding an option is one field here plus the stages and kernels that use it.

The resolution is not an option: it is the frame's size, handed beside them (jobs
files require it; the CLI has its own default).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

from . import validate
from .modes import (
    AA_MODES,
    CULL_MODES,
    DEFAULT_OUTPUTS,
    FILTERS,
    INTERPOLATIONS,
    MAX_LAYERS,
    MSAA_COUNTS,
    OUTPUTS,
    SHADINGS,
    SPECULAR_MODELS,
)


def _option(default: Any, help: str, choices: tuple | None = None,
            cli: bool = True) -> Any:
    """A field with what the CLI and the docs say of it: its help, its allowed names
    (None: any value its check takes), whether `clraster render` has a flag for it."""
    return field(default=default, metadata={"help": help, "choices": choices, "cli": cli})


def check_outputs(outputs: object) -> tuple[str, ...]:
    """`outputs` as distinct channel names in their canonical order (modes.OUTPUTS)."""
    if isinstance(outputs, str) or not isinstance(outputs, tuple | list) or not outputs:
        raise ValueError(f"outputs: expected a non-empty list of channel names (from "
                         f"{', '.join(OUTPUTS)}), got {outputs!r}")
    for name in outputs:
        validate.choice("outputs", name, OUTPUTS)
    if len(set(outputs)) != len(outputs):
        raise ValueError(f"outputs: {list(outputs)} names a channel twice")
    return tuple(o for o in OUTPUTS if o in outputs)


@dataclass(frozen=True)
class RenderOptions:
    """How a frame is rendered (each field checked when the record is made)."""

    shading: str = _option("phong", "shading method: lit once per face (flat), per vertex "
                           "(gouraud) or per pixel (phong)", SHADINGS)
    interpolation: str = _option("perspective", "how attributes are interpolated across a "
                                 "triangle (scanline, mean_value: across a whole polygon)",
                                 INTERPOLATIONS)
    spp: int = _option(1, "samples per pixel, a square number (a regular grid)")
    aa: str = _option("none", "edge antialiasing after shading: analytic blends each "
                      "silhouette edge's two pixels by how much of each it covers (Laine "
                      "et al. 2020, nvdiffrast's antialias); on the samples with spp",
                      AA_MODES)
    msaa: int = _option(1, "multisample antialiasing: samples per pixel at the standard "
                        "positions (Direct3D's and Vulkan's), tested for coverage and depth, "
                        "the colour shaded once per pixel for each triangle covering any; with "
                        "spp, per supersample", MSAA_COUNTS)
    layers: int = _option(4, "transparent surfaces (alpha_mode blend) kept a pixel, nearest "
                          "first, laid over the opaque ones in depth order; farther ones are "
                          f"dropped and counted (Frame.dropped_layers); 1 to {MAX_LAYERS}")
    tile_size: int = _option(validate.DEFAULT_TILE_SIZE, "binning tile side in pixels",
                             validate.TILE_SIZES)
    cull: str = _option("none", "faces not drawn", CULL_MODES)
    specular_model: str = _option("phong", "R.V (phong) or N.H (blinn)", SPECULAR_MODELS)
    filter: str | None = _option(None, "texture filter for every textured material (None: "
                                 "each material's own)", FILTERS)
    ubershader: bool = _option(False, "one program with every feature compiled in, chosen at "
                               "run time (the benchmark's baseline; same image)", cli=False)
    outputs: tuple[str, ...] = _option(DEFAULT_OUTPUTS, "channels to make and read back, "
                                       f"from {', '.join(OUTPUTS)}")

    def __post_init__(self) -> None:
        validate.choice("shading", self.shading, SHADINGS)
        validate.choice("interpolation", self.interpolation, INTERPOLATIONS)
        validate.choice("cull", self.cull, CULL_MODES)
        validate.choice("specular_model", self.specular_model, SPECULAR_MODELS)
        validate.choice("aa", self.aa, AA_MODES)
        if self.filter is not None:
            validate.choice("filter", self.filter, FILTERS)
        spp = validate.positive_int("spp", self.spp, maximum=256)
        if math.isqrt(spp) ** 2 != spp:
            raise ValueError(f"spp: {spp} is not a square number (allowed: 1, 4, 9, 16, "
                             "..., 256)")
        if isinstance(self.msaa, bool) or self.msaa not in MSAA_COUNTS:
            raise ValueError(f"msaa: {self.msaa!r} is not one of "
                             f"{', '.join(map(str, MSAA_COUNTS))} (samples per pixel)")
        object.__setattr__(self, "msaa", int(self.msaa))
        object.__setattr__(self, "layers", validate.positive_int("layers", self.layers,
                                                                 maximum=MAX_LAYERS))
        if self.msaa > 1 and self.aa != "none":
            raise ValueError(f"msaa: {self.msaa} with aa={self.aa!r}: both antialias the "
                             "edges; choose one (msaa=1 or aa='none')")
        if not isinstance(self.ubershader, bool):
            raise TypeError(f"ubershader: expected True or False, got {self.ubershader!r}")
        object.__setattr__(self, "spp", spp)
        object.__setattr__(self, "tile_size", validate.tile_size(self.tile_size))
        object.__setattr__(self, "outputs", check_outputs(self.outputs))

    @classmethod
    def of(cls, options: RenderOptions | None = None, where: str = "render",
           **overrides: Any) -> RenderOptions:
        """`options` (default: the defaults) with `overrides` by name; an unknown name
        is an error naming the allowed ones."""
        unknown = sorted(set(overrides) - set(NAMES))
        if unknown:
            raise TypeError(f"{where}: unknown option '{unknown[0]}' (allowed: "
                            f"{', '.join(NAMES)})")
        if options is not None and not isinstance(options, RenderOptions):
            raise TypeError(f"{where}: options: expected a clraster.RenderOptions, got "
                            f"{type(options).__name__}")
        # The same options every frame of a loop: checked once (0.05 ms a frame); types
        # in the key, since True == 1 hashes alike, yet only one is allowed.
        key = tuple((name, type(value), value) for name, value in sorted(overrides.items()))
        try:
            hash(key)
        except TypeError:  # an unhashable value (a list of outputs, say): checked anew
            return dataclasses.replace(options or cls(), **overrides)
        return _options_of(options, key)

    def __hash__(self) -> int:
        """The fields' hash, kept: a frame's job is looked up by its options (hashing
        some 25 fields each frame cost about 5 us)."""
        held = self.__dict__.get("_hash")
        if held is None:
            held = self.__dict__["_hash"] = hash(tuple(getattr(self, name) for name in NAMES))
        return held

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the kept hash: a string's hash differs between processes."""
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    def changed(self) -> dict[str, Any]:
        """The options that differ from the defaults, by name."""
        default = RenderOptions()
        return {name: getattr(self, name) for name in NAMES
                if getattr(self, name) != getattr(default, name)}


@functools.lru_cache(maxsize=256)
def _options_of(options: RenderOptions | None, overrides: tuple) -> RenderOptions:
    return dataclasses.replace(options or RenderOptions(),
                               **{name: value for name, _, value in overrides})


FIELDS = dataclasses.fields(RenderOptions)
NAMES = tuple(f.name for f in FIELDS)
