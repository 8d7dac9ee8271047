"""report.html: report.md's content as a page that opens from disk with no network.

The Markdown (report.markdown) becomes HTML through Python-Markdown; then each scene's
chart becomes an inline SVG of error against time (each point names its variant and
links its image; the Pareto front joined), every table sorts by a click on its header,
and each scene gets a comparer: a variant's image over its reference with a slider,
and their difference. The CSS and the script are in the file; images stay beside it.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import markdown as markdown_lib

from .report import markdown

STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; max-width: 1200px; margin: 1em auto;
       padding: 0 1em; color: #222; }
table { border-collapse: collapse; font-size: 12px; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: left; }
th { background: #eee; cursor: pointer; user-select: none; }
th[data-order="up"]::after { content: " \\25b2"; }
th[data-order="down"]::after { content: " \\25bc"; }
svg.chart { background: #fafafa; border: 1px solid #ddd; }
svg.chart circle { cursor: pointer; }
svg.chart circle:hover { stroke: #000; stroke-width: 2; }
.comparer { display: inline-block; margin: 0.5em 0 1.5em; }
.comparer .pair { position: relative; display: inline-block; }
.comparer .pair img { display: block; image-rendering: pixelated; }
.comparer .pair img.over { position: absolute; left: 0; top: 0; }
.comparer input[type=range] { width: 100%; }
.comparer img.diff { margin-left: 1em; vertical-align: top; image-rendering: pixelated; }
code { background: #f3f3f3; }
"""

SCRIPT = """
// Tables sort by the clicked column (numbers as numbers); the comparers' sliders show
// a variant over its reference; their selects choose the variant.
for (const table of document.querySelectorAll("table")) {
  const head = table.querySelector("tr");
  [...head.children].forEach((th, column) => th.addEventListener("click", () => {
    const body = table.tBodies[0] || table;
    const rows = [...body.querySelectorAll("tr")].filter((r) => r !== head);
    const up = th.dataset.order !== "up";
    [...head.children].forEach((h) => delete h.dataset.order);
    th.dataset.order = up ? "up" : "down";
    const key = (r) => {
      const text = (r.children[column] || {}).textContent || "";
      const number = parseFloat(text.replace(/[*,]/g, ""));
      return isNaN(number) ? text : number;
    };
    rows.sort((a, b) => {
      const x = key(a), y = key(b);
      const order = typeof x === "number" && typeof y === "number" ? x - y
                    : String(x).localeCompare(String(y));
      return up ? order : -order;
    });
    rows.forEach((r) => body.append(r));
  }));
}
for (const comparer of document.querySelectorAll(".comparer")) {
  const over = comparer.querySelector("img.over"), under = comparer.querySelector("img.under");
  const diff = comparer.querySelector("img.diff"), slider = comparer.querySelector("input");
  const select = comparer.querySelector("select");
  const place = () => { over.style.clipPath = `inset(0 ${100 - slider.value}% 0 0)`; };
  slider.addEventListener("input", place);
  select.addEventListener("change", () => {
    const option = select.selectedOptions[0];
    over.src = option.dataset.image; under.src = option.dataset.reference;
    diff.src = option.dataset.diff;
  });
  place();
}
"""


def write_html(report: dict, out: Path) -> Path:
    """report.html beside report.md, from the same report."""
    body = markdown_lib.markdown(markdown(report), extensions=["tables"])
    for entry in report["scenes"]:
        chart = f'<img alt="error against time" src="{entry["chart"]}" />'
        if chart in body:
            body = body.replace(chart, svg_chart(entry) + comparer(entry))
    page = ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>clraster benchmark</title><link rel=\"icon\" href=\"data:,\">"
            f"<style>{STYLE}</style></head><body>{body}<script>{SCRIPT}</script>"
            "</body></html>\n")
    path = out / "report.html"
    path.write_text(page)
    return path


def svg_chart(entry: dict, width: int = 640, height: int = 360) -> str:
    """Error (RMSE, log) against frame time (ms, log) of a scene's variants: a circle
    per variant (its <title> names it, a click opens its image), the Pareto front
    joined, llvmpipe as a square."""
    rows = [r for r in entry["rows"] if r.get("rmse") is not None and r["rmse"] > 0]
    peer = entry.get("llvmpipe")
    points = [(r["median_ms"], r["rmse"]) for r in rows] + (
        [(peer["median_ms"], peer["rmse"])] if peer and peer.get("rmse") else [])
    if not points:
        return ""
    pad = 50
    xs, ys = [math.log10(p[0]) for p in points], [math.log10(p[1]) for p in points]
    x0, x1 = min(xs) - 0.05, max(xs) + 0.05
    y0, y1 = min(ys) - 0.05, max(ys) + 0.05

    def at(ms: float, rmse: float) -> tuple[float, float]:
        return (pad + (math.log10(ms) - x0) / (x1 - x0) * (width - 2 * pad),
                height - pad - (math.log10(rmse) - y0) / (y1 - y0) * (height - 2 * pad))

    parts = [f'<svg class="chart" width="{width}" height="{height}" '
             f'viewBox="0 0 {width} {height}" role="img" aria-label="error against time">',
             f'<text x="{width / 2}" y="{height - 12}" text-anchor="middle">frame time (ms, '
             f'log)</text><text x="14" y="{height / 2}" transform="rotate(-90 14 '
             f'{height / 2})" text-anchor="middle">RMSE (log)</text>']
    for decade in range(math.floor(x0), math.ceil(x1) + 1):
        for k in (1, 2, 5):
            ms = k * 10.0 ** decade
            if x0 <= math.log10(ms) <= x1:
                x, _ = at(ms, 10 ** y0)
                parts.append(f'<line x1="{x:.1f}" y1="{pad}" x2="{x:.1f}" y2="{height - pad}" '
                             f'stroke="#e4e4e4"/><text x="{x:.1f}" y="{height - pad + 14}" '
                             f'text-anchor="middle" font-size="10">{ms:g}</text>')
    front = sorted((r for r in rows if r.get("pareto")), key=lambda r: r["median_ms"])
    if len(front) > 1:
        path = " ".join(f"{x:.1f},{y:.1f}" for x, y in (at(r["median_ms"], r["rmse"])
                                                        for r in front))
        parts.append(f'<polyline points="{path}" fill="none" stroke="#c33" '
                     'stroke-dasharray="4 3"/>')
    for r in rows:
        x, y = at(r["median_ms"], r["rmse"])
        name, colour = html.escape(r["variant"]), "#c33" if r.get("pareto") else "#37c"
        parts.append(f'<a href="{html.escape(r["images"]["png"])}"><circle class="point" '
                     f'cx="{x:.1f}" cy="{y:.1f}" r="5" fill="{colour}">'
                     f'<title>{name}: {r["median_ms"]:.2f} ms, RMSE {r["rmse"]:.5f}</title>'
                     '</circle></a>')
    if peer and peer.get("rmse"):
        x, y = at(peer["median_ms"], peer["rmse"])
        parts.append(f'<a href="{html.escape(peer["images"]["png"])}"><rect x="{x - 5:.1f}" '
                     f'y="{y - 5:.1f}" width="10" height="10" fill="#999"><title>llvmpipe: '
                     f'{peer["median_ms"]:.2f} ms, RMSE {peer["rmse"]:.5f}</title></rect></a>')
    parts.append("</svg>")
    return "".join(parts)


def comparer(entry: dict) -> str:
    """A variant's image over its reference (a slider moves the edge between them), and
    their difference; a select chooses the variant."""
    rows = [r for r in entry["rows"] if "diff" in r["images"] and "reference" in r["images"]]
    if not rows:
        return ""
    first = rows[0]["images"]
    options = "".join(
        f'<option data-image="{html.escape(r["images"]["png"])}" '
        f'data-reference="{html.escape(r["images"]["reference"])}" '
        f'data-diff="{html.escape(r["images"]["diff"])}">{html.escape(r["variant"])}</option>'
        for r in rows)
    return (f'<div class="comparer"><p>variant <select>{options}</select> (left of the '
            'edge) over the reference; the difference x4 beside them</p>'
            f'<div class="pair"><img class="under" src="{html.escape(first["reference"])}" '
            f'alt="reference"><img class="over" src="{html.escape(first["png"])}" '
            f'alt="variant"></div><img class="diff" src="{html.escape(first["diff"])}" '
            'alt="difference"><input type="range" min="0" max="100" value="50" '
            'aria-label="where the variant ends and the reference begins"></div>')
