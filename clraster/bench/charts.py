"""The report's charts (matplotlib): error against time per scene, scaling, and the
polygon roll."""

from __future__ import annotations

from pathlib import Path

from .timing import pareto_front


def error_chart(out: Path, name: str, rows: list[dict], peer: dict | None,
                peer_msaa: dict | None = None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scored = [r for r in rows if not r["speed_only"] and r["rmse"] > 0]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    points = [(r["median_ms"], r["rmse"]) for r in scored]
    groups = sorted({r["group"] for r in scored})
    for g in groups:
        sel = [r for r in scored if r["group"] == g]
        ax.scatter([r["median_ms"] for r in sel], [r["rmse"] for r in sel], label=g, s=28)
    ax.set_xscale("log")
    ax.set_yscale("log")
    _place_labels(ax, points, [r["variant"] for r in scored])
    front = pareto_front(points)
    ax.plot([points[i][0] for i in front], [points[i][1] for i in front], "k--", lw=1,
            label="Pareto front")
    if peer is not None:
        ax.scatter([peer["median_ms"]], [peer["rmse"]], marker="x", color="red", s=60,
                   label="llvmpipe (phong)")
    if peer_msaa is not None:
        ax.scatter([peer_msaa["median_ms"]], [peer_msaa["rmse"]], marker="+", color="red",
                   s=80, label="llvmpipe MSAA 4x")
    ax.set_xlabel("median frame time (ms), log")
    ax.set_ylabel("RMSE against the reference (linear), log")
    ax.set_title(f"{name}: error against time")
    _plain_log_labels(ax)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path = out / f"{name}-error-vs-time.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    for i, r in enumerate(scored):
        r["pareto"] = i in front
    return path.name


def _plain_log_labels(ax) -> None:
    """Log axes labelled at 1, 2 and 5 times powers of ten, as plain numbers: matplotlib's
    own minor labels overlap when an axis spans less than a decade."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log" and axis.get_major_locator().__class__.__name__ != "FixedLocator":
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())


# Label offsets (points) tried in turn, so that the names of nearby points do not overlap.
LABEL_OFFSETS = [(4, 2), (4, -9), (4, 10), (4, -17), (4, 18), (-4, 2), (-4, -9), (-4, 10),
                 (4, -25), (4, 26), (-4, -17), (-4, 18)]


def _place_labels(ax, points: list[tuple[float, float]], names: list[str],
                  fontsize: float = 6) -> None:
    """Each point's name at the first offset whose box misses the boxes placed so far."""
    ax.autoscale_view()
    to_px = ax.transData.transform
    scale = ax.figure.dpi / 72  # points to pixels
    placed: list[tuple[float, float, float, float]] = []
    for (x, y), name in sorted(zip(points, names)):
        px, py = to_px((x, y))
        width, height = 0.6 * fontsize * len(name) * scale, fontsize * scale
        for dx, dy in LABEL_OFFSETS:
            left = px + dx * scale - (width if dx < 0 else 0)
            box = (left, py + dy * scale, left + width, py + dy * scale + height)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                       for b in placed):
                break
        placed.append(box)
        ax.annotate(name, (x, y), fontsize=fontsize, xytext=(dx, dy),
                    textcoords="offset points", ha="right" if dx < 0 else "left",
                    arrowprops={"arrowstyle": "-", "lw": 0.3, "alpha": 0.5}
                    if abs(dy) > 10 else None)


def scaling_chart(out: Path, result: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    tri, res, tiles = result["triangles"], result["resolution"], result["tile_size"]
    n = [r["triangles"] for r in tri]
    px = [r["resolution"][0] * r["resolution"][1] for r in res]
    panels = [
        (axes[0, 0], n, tri, "ms", "triangles (icosphere), 1280x720", "frame time (ms)",
         "time against triangles"),
        (axes[1, 0], n, tri, "mtris", "triangles (icosphere), 1280x720", "Mtriangles/s",
         "throughput against triangles"),
        (axes[0, 1], px, res, "ms", f"pixels ({result['scene']})", "frame time (ms)",
         "time against resolution"),
        (axes[1, 1], px, res, "mpix", f"pixels ({result['scene']})", "Mpixels/s",
         "throughput against resolution"),
    ]
    for ax, x, rows, quantity, xlabel, ylabel, title in panels:
        ax.plot(x, [r[f"ours_{quantity}"] for r in rows], "o-", label="clraster")
        if rows and rows[0][f"llvmpipe_{quantity}"]:
            ax.plot(x, [r[f"llvmpipe_{quantity}"] for r in rows], "s-", label="llvmpipe")
        ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel, title=title)
    ax = axes[0, 2]
    sizes = [r["tile_size"] for r in tiles]
    ax.plot(sizes, [r["ours_ms"] for r in tiles], "o-", label="clraster")
    ax.set(xscale="log", xlabel=f"tile size (px), {result['scene']} 1920x1080",
           ylabel="frame time (ms)", title="time against tile size")
    ax.set_xscale("log", base=2)
    ax.set_xticks(sizes, [str(t) for t in sizes])
    axes[1, 2].axis("off")
    for ax in axes.flat[:5]:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        _plain_log_labels(ax)
    fig.tight_layout()
    path = out / "scaling.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def polygon_chart(out: Path, rolls: list[int], values: dict[str, list[float]]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"perspective": "triangles (the quad split in two)",
             "scanline": "scanline over the quad (Gouraud's method)",
             "mean_value": "mean value coordinates over the quad"}
    fig, ax = plt.subplots(figsize=(7, 4))
    for mode, v in values.items():
        ax.plot(rolls, v, "o-", ms=3, label=names[mode])
    ax.set(xlabel="roll of the view (degrees)", ylabel="colour at a fixed point of the quad",
           title="one point of a quad as the view rolls")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "polygon-roll.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name
