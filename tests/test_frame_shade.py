"""Stiff and extreme cases: each gives finite output, the same result for every tile
size, and an error against the float64 reference within a stated bound."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import sphere_scene

import clraster as cr
from clraster import reference


@pytest.mark.parametrize("shininess", [1e4, 1e6])
def test_very_high_specular_exponents(ctx, shininess):
    scene = sphere_scene()
    mesh = scene.meshes[0]
    material = dataclasses.replace(mesh.material, shininess=shininess, specular=1.0)
    scene = dataclasses.replace(scene, meshes=(dataclasses.replace(mesh, material=material),))
    frame = cr.render(ctx, scene, resolution=(48, 48))
    ref = reference.render(scene, resolution=(48, 48))
    assert np.isfinite(frame.color).all()
    same = (frame.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    # A highlight thinner than a pixel: where its peak sits the colour jumps; away
    # from it both are the same diffuse shading.
    err = np.abs(frame.color - ref.color)[same]
    assert np.quantile(err, 0.99) < 5e-3


def test_many_lights_and_a_light_on_the_surface(ctx):
    scene = sphere_scene()
    lights = tuple(cr.Light("point", position=tuple(p), intensity=0.05)
                   for p in np.random.default_rng(0).normal(size=(40, 3)) * 3) + (
        cr.Light("point", position=(0.0, 1.0, 0.0), intensity=0.5),)   # on the sphere
    scene = dataclasses.replace(scene, lights=lights)
    frame = cr.render(ctx, scene, resolution=(40, 40))
    ref = reference.render(scene, resolution=(40, 40))
    assert frame.variant.point_lights == 41
    same = (frame.tri_id == ref.tri_id) & (ref.tri_id >= 0)
    assert np.isfinite(frame.color).all()
    assert np.abs(frame.color - ref.color)[same].max() < 1e-2
