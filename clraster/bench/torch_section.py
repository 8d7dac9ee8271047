"""The benchmark's section on clraster.torch: the cube fit against plain PyTorch
(torch_fit.py, which needs the [torch] extra: without it the section says so)."""

from __future__ import annotations

from .text import fmt


def torch_section(settings: dict) -> dict:
    """The cube fit's figures, where PyTorch is installed."""
    try:
        from .torch_fit import measure
    except ImportError as exc:
        return {"unavailable": f"PyTorch is not installed ({exc}; `pip install -e "
                               "\".[torch]\"`)"}
    return measure(settings)


def md_torch(report: dict) -> list[str]:
    """The cube fit's time per iteration."""
    section = report.get("torch")
    if not section:
        return []
    lines = ["## Differentiable rendering: the cube fit", ""]
    if "unavailable" in section:
        return lines + [f"Not run: {section['unavailable']}.", ""]
    ours, peer = section["rows"]
    lines += [f"nvdiffrast's cube sample with `clraster.torch` at {section['size']}x"
              f"{section['size']} (two renders, target and guess, and a backward pass a "
              f"step; medians of {section['steps']} steps, rounds alternating), against the "
              "same fit with the four operations in plain PyTorch (PyTorch3D, the peer the "
              "issue names, is not installable here: `clraster/bench/torch_fit.py` says "
              f"how the peer is written); torch {section['torch']}, {section['threads']} "
              "threads each.", "",
              "| implementation | ms a step | min-max ms |", "|---|---:|---:|"]
    for row in section["rows"]:
        lines.append(f"| {row['implementation']} | {fmt(row['median_ms'])} | "
                     f"{fmt(row['min_ms'])}-{fmt(row['max_ms'])} |")
    ratio = peer["median_ms"] / ours["median_ms"]
    lines += ["", f"Pure PyTorch / clraster.torch: **{ratio:.2f}**.", ""]
    return lines
