"""Draw docs/arc_convention.png: GarmentCode's circle-arc flags as nsm_core reads them.

`python -m tools.arc_convention [OUT.png]`. Every curve is sampled by
`nsm_core.pattern.geometry.sample_edge`, so the picture shows what the reader does.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from nsm_core.pattern.geometry import arc_geometry, sample_edge
from nsm_core.pattern.model import Edge, Panel

OUT = Path(__file__).resolve().parents[1] / "docs" / "arc_convention.png"


def _arc(ax, large: bool, right: bool) -> None:
    p0, p1 = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    panel = Panel("a", np.array([p0, p1]), [Edge(0, 1, "circle", (7.0, large, right)), Edge(1, 0)])
    pts = sample_edge(panel, panel.edges[0], 97)
    c, _, _, _ = arc_geometry(p0, p1, 7.0, large, right)
    ax.plot(*pts.T, color="tab:blue", lw=2)
    ax.annotate("", pts[60], pts[56], arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    ax.plot([0, 10], [0, 0], ":", color="grey")
    ax.annotate("", (10, 0), (0, 0), arrowprops={"arrowstyle": "->", "color": "grey"})
    ax.plot(*c, "+", color="tab:red", ms=10)
    ax.plot(*pts[48], "o", color="tab:green")
    ax.text(0, 0.6, "start", ha="center", fontsize=8)
    ax.text(10, 0.6, "end", ha="center", fontsize=8)
    ax.set_title(f"params [7, large_arc={int(large)}, right={int(right)}]", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-6, 16)
    ax.set_ylim(-15, 15)
    ax.axis("off")


def _skirt(ax) -> None:
    """A circle-skirt panel: waist and hem arcs curve the same way, with opposite flags,
    because the loop runs along the hem left→right and back along the waist right→left."""
    r1, r2, half = 12.0, 40.0, np.radians(30.0)
    s, c = np.sin(half), np.cos(half)
    v = np.array([[-r2 * s, -r2 * c], [r2 * s, -r2 * c], [r1 * s, -r1 * c], [-r1 * s, -r1 * c]])
    panel = Panel("skirt", v, [Edge(0, 1, "circle", (r2, False, True)), Edge(1, 2),
                               Edge(2, 3, "circle", (r1, False, False)), Edge(3, 0)])
    for e, colour, text in zip(panel.edges, ("tab:blue", "k", "tab:orange", "k"),
                               ("hem: right=1", "", "waist: right=0", ""), strict=True):
        pts = sample_edge(panel, e, 65)
        ax.plot(*pts.T, color=colour, lw=2)
        if text:
            ax.text(*(pts[32] + [0, -3.5]), text, ha="center", fontsize=8, color=colour)
        ax.annotate("", pts[36], pts[30], arrowprops={"arrowstyle": "->", "color": colour})
    ax.set_title("loop order decides the flag: both arcs bulge down", fontsize=9)
    ax.set_aspect("equal")
    ax.axis("off")


def main(argv: list[str] | None = None) -> int:
    """Write the picture (default docs/arc_convention.png)."""
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else OUT
    fig, axes = plt.subplots(1, 5, figsize=(16, 3.6))
    for ax, (large, right) in zip(axes, [(False, True), (False, False), (True, True),
                                         (True, False)], strict=False):
        _arc(ax, large, right)
    _skirt(axes[4])
    fig.suptitle("GarmentCode circle arcs, y up: right=1 bulges to the right of start→end "
                 "(mid-point ● at relative y < 0); + is the centre", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
