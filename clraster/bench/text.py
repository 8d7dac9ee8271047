"""How the report writes numbers."""

from __future__ import annotations

import numpy as np


def fmt(x: float | None, digits: int = 2) -> str:
    """x to `digits` places; "-" for None, "inf" where not finite."""
    if x is None:
        return "-"
    if isinstance(x, float) and not np.isfinite(x):
        return "inf"
    return f"{x:.{digits}f}"
