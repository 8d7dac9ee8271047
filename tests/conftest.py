"""Shared fixtures: one Context per OpenCL device present, and small test scenes."""

from __future__ import annotations

import dataclasses

import pytest

import clraster as cr

_DEVICES = cr.list_devices()


@pytest.fixture(scope="session", params=[d.index for d in _DEVICES],
                ids=[f"{d.platform}/{d.name}" for d in _DEVICES])
def ctx(request) -> cr.Context:
    """Every test that takes `ctx` runs once per OpenCL device."""
    return cr.Context(request.param)


@pytest.fixture(scope="session")
def scalar_ctx(ctx) -> cr.Context:
    """A Context on the same device that shades one pixel per work-item."""
    scalar = cr.Context(ctx.device)
    scalar.policy = dataclasses.replace(scalar.policy, vector_width=1)
    return scalar
