"""SVG export of a sewing pattern at true scale (1 user unit = 1 cm)."""

from __future__ import annotations

import os
from xml.sax.saxutils import escape

import numpy as np

from ..colors import panel_color, stitch_color
from ..fileio import atomic_write_text
from .geometry import control_points, sample_edge
from .model import Panel, SewingPattern

GAP_CM = 6.0
ROW_WIDTH_CM = 260.0


def layout_panels(pattern: SewingPattern, gap: float = GAP_CM, row_width: float = ROW_WIDTH_CM
                  ) -> dict[str, np.ndarray]:
    """Flat-lay offsets (2,) cm per panel so that panels do not overlap, in rows."""
    offsets: dict[str, np.ndarray] = {}
    x = y = row_h = 0.0
    for name, p in pattern.panels.items():
        pts = np.concatenate([sample_edge(p, e, 9) for e in p.edges])
        lo, hi = pts.min(0), pts.max(0)
        w, h = hi - lo
        if x > 0 and x + w > row_width:
            x, y, row_h = 0.0, y - row_h - gap, 0.0
        # y grows downward row by row; panels keep their own up direction.
        offsets[name] = np.array([x - lo[0], y - hi[1]])
        x += w + gap
        row_h = max(row_h, h)
    return offsets


def _edge_path(p: Panel, i: int, off: np.ndarray, first: bool) -> str:
    e = p.edges[i]
    def f(q):
        q = q + off
        return f"{q[0]:.3f},{-q[1]:.3f}"
    start, end = p.vertices[e.start], p.vertices[e.end]
    s = f"M {f(start)} " if first else ""
    if e.kind == "quadratic":
        (c,) = control_points(p, e)
        return s + f"Q {f(c)} {f(end)}"
    if e.kind == "cubic":
        c1, c2 = control_points(p, e)
        return s + f"C {f(c1)} {f(c2)} {f(end)}"
    if e.kind == "circle":
        r, large, right = e.control
        r = max(float(r), float(np.linalg.norm(end - start)) / 2)
        # `right` is the sweep flag in y-up pattern space; SVG's y points down, which
        # mirrors the turning sense, so the flag flips.
        return s + f"A {r:.3f},{r:.3f} 0 {int(large)} {int(not right)} {f(end)}"
    return s + f"L {f(end)}"


def pattern_to_svg(pattern: SewingPattern) -> str:
    """SVG text: panels filled in their colours, names, stitched edge pairs numbered in
    matching colours."""
    offsets = layout_panels(pattern)
    body: list[str] = []
    all_pts = []
    stitch_of: dict[tuple[str, int], int] = {}
    for si, s in enumerate(pattern.stitches):
        for side in s.sides():
            stitch_of[(side.panel, side.edge)] = si
    for pi, (name, p) in enumerate(pattern.panels.items()):
        off = offsets[name]
        d = " ".join(_edge_path(p, i, off, i == 0) for i in range(len(p.edges))) + " Z"
        body.append(f'<path d="{d}" fill="{panel_color(pi)}" fill-opacity="0.35" '
                    f'stroke="#333" stroke-width="0.25"/>')
        for i, e in enumerate(p.edges):
            mid = sample_edge(p, e, 3)[1] + off
            all_pts.append(sample_edge(p, e, 9) + off)
            k = stitch_of.get((name, i))
            if k is None:
                continue
            col = stitch_color(k)
            body.append(f'<path d="{_edge_path(p, i, off, True)}" fill="none" stroke="{col}" '
                        f'stroke-width="0.9"/>')
            body.append(f'<text x="{mid[0]:.2f}" y="{-mid[1]:.2f}" font-size="3.2" '
                        f'fill="{col}" font-family="sans-serif" font-weight="bold" '
                        f'text-anchor="middle" dominant-baseline="middle">{k + 1}</text>')
        c = p.vertices.mean(0) + off
        body.append(f'<text x="{c[0]:.2f}" y="{-c[1]:.2f}" font-size="4" fill="#222" '
                    f'font-family="sans-serif" text-anchor="middle">{escape(name)}</text>')
    pts = np.concatenate(all_pts) if all_pts else np.zeros((1, 2))
    lo, hi = pts.min(0) - 5, pts.max(0) + 5
    w, h = hi[0] - lo[0], hi[1] - lo[1]
    head = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.2f}cm" height="{h:.2f}cm" '
            f'viewBox="{lo[0]:.2f} {-hi[1]:.2f} {w:.2f} {h:.2f}">\n'
            f'<title>{escape(pattern.name)} (1 unit = 1 cm)</title>\n'
            f'<rect x="{lo[0]:.2f}" y="{-hi[1]:.2f}" width="{w:.2f}" height="{h:.2f}" '
            'fill="white"/>')
    return head + "\n" + "\n".join(body) + "\n</svg>\n"


def save_svg(pattern: SewingPattern, path: str | os.PathLike) -> None:
    """Write the pattern's SVG atomically."""
    atomic_write_text(path, pattern_to_svg(pattern))
