"""Micro-benchmarks of each stage: `pytest bench/ --benchmark-only`.

They time one stage at a time on the example scenes at 1920x1080 (pytest-benchmark
calibrates the rounds); the report of `clraster bench` is the end-to-end view."""

from __future__ import annotations

import pytest

import clraster as cr


@pytest.fixture(scope="session")
def ctx() -> cr.Context:
    return cr.Context()
