"""Shared fixtures: one Context per OpenCL device present, and small test scenes."""

from __future__ import annotations

import dataclasses

import pytest
from helpers import usable_devices

import clraster as cr

_DEVICES = usable_devices()


def pytest_report_header() -> list[str]:
    """The devices the tests run on, and those left out because they cannot build."""
    return [f"clraster: {'runs on' if d.problem is None else 'leaves out'} {d.describe()}"
            for d in cr.list_devices()]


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
