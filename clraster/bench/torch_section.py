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
    p3d = section.get("pytorch3d")
    lines += [f"nvdiffrast's cube sample at {section['size']}x{section['size']} (two renders, "
              "target and guess, and a backward pass a step) with `clraster.torch`, with "
              + (f"PyTorch3D {p3d} (medians of {section['pytorch3d_steps']} steps: its "
                 "steps take seconds)" if p3d else
                 "PyTorch3D (not installed where this report ran: `pip install "
                 "torch==2.11.0 easypytorch3d==0.7.9.post1` adds it)")
              + " and with the four operations in plain PyTorch (medians of "
              f"{section['steps']} steps, rounds alternating with clraster.torch's); "
              "`clraster/bench/torch_fit.py` says how each peer is written and set; torch "
              f"{section['torch']}, {section['threads']} threads each.", "",
              "| implementation | ms a step | min-max ms | / clraster.torch |",
              "|---|---:|---:|---:|"]
    ours = section["rows"][0]["median_ms"]
    for row in section["rows"]:
        lines.append(f"| {row['implementation']} | {fmt(row['median_ms'])} | "
                     f"{fmt(row['min_ms'])}-{fmt(row['max_ms'])} | "
                     f"{fmt(row['median_ms'] / ours)} |")
    return lines + [""]
