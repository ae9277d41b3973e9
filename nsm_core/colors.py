"""Colours shared by the 2D pattern views, SVG export and the 3D viewport."""

from __future__ import annotations

import colorsys

# Hand-picked so neighbouring panels differ; cycles for patterns with more panels.
_PANEL = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1",
          "#ff9da7", "#9c755f", "#86bcb6", "#d37295", "#a0cbe8", "#8cd17d", "#f1ce63"]


def panel_color(index: int) -> str:
    """Hex colour '#rrggbb' of the panel at `index` in panel order."""
    return _PANEL[index % len(_PANEL)]


def panel_rgb(index: int) -> tuple[float, float, float]:
    """Panel colour as (r, g, b) in [0, 1]."""
    h = panel_color(index).lstrip("#")
    return tuple(int(h[i:i + 2], 16) / 255 for i in (0, 2, 4))  # type: ignore[return-value]


def stitch_color(index: int) -> str:
    """Hex colour of stitch `index`: golden-angle hues, saturated and dark enough on white."""
    r, g, b = colorsys.hsv_to_rgb((index * 0.618034) % 1.0, 0.85, 0.8)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
