"""Contact sheet: a few sampled designs per template type, panels laid out flat.

    python -m nsm_core.templates.contact_sheet docs/contact_sheet.png

One row per type, `per_type` seeded samples per row, every panel drawn in its own 2D
frame at one common cm scale (so a mini and a maxi skirt look as different as they are).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..pattern.geometry import panel_outline
from ..pattern.model import SewingPattern
from . import TEMPLATE_TYPES, sample

_GAP = 6.0  # cm between panels in a cell
_ROW_WIDTH = 200.0  # cm: panels wrap to a new shelf past this width


def _layout(pattern: SewingPattern) -> list[tuple[str, np.ndarray]]:
    """Panel outlines (N, 2) cm shelf-packed left to right, top to bottom, in panel order."""
    out = []
    x = y = shelf_h = 0.0
    for name, panel in pattern.panels.items():
        o = panel_outline(panel, 16)
        lo, hi = o.min(0), o.max(0)
        w, h = hi - lo
        if x > 0 and x + w > _ROW_WIDTH:
            x, y, shelf_h = 0.0, y - shelf_h - _GAP, 0.0
        out.append((name, o - lo + np.array([x, y - h])))
        x += w + _GAP
        shelf_h = max(shelf_h, h)
    return out


def draw_contact_sheet(path: str | Path, types: Sequence[str] = TEMPLATE_TYPES,
                       per_type: int = 3, seed: int = 0, dpi: int = 90) -> Path:
    """Draw `per_type` samples of each type (rng seeded with `seed`) into a PNG/SVG at `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    rows = [[sample(t, rng) for _ in range(per_type)] for t in types]
    layouts = [[_layout(p) for p in row] for row in rows]
    # One cm scale for the whole sheet: rows get heights in proportion to their content.
    extents = [max(-o[:, 1].min() for lay in lrow for _, o in lay) + 2 * _GAP for lrow in layouts]
    width_cm = _ROW_WIDTH + 2 * _GAP
    cm_per_inch = width_cm / 4.4
    fig = plt.figure(figsize=(4.4 * per_type, sum(extents) / cm_per_inch + 0.25 * len(types)))
    grid = fig.add_gridspec(len(types), per_type, height_ratios=extents, hspace=0.25,
                            wspace=0.02, left=0.01, right=0.99, top=0.995, bottom=0.005)
    for r, (t, row, lrow) in enumerate(zip(types, rows, layouts, strict=True)):
        for c, (pat, lay) in enumerate(zip(row, lrow, strict=True)):
            ax = fig.add_subplot(grid[r, c])
            for k, (name, o) in enumerate(lay):
                closed = np.vstack([o, o[:1]])
                ax.fill(closed[:, 0], closed[:, 1], color=f"C{k % 10}", alpha=0.25, lw=0)
                ax.plot(closed[:, 0], closed[:, 1], color="k", lw=0.6)
                cx, cy = o.mean(0)
                ax.text(cx, cy, name, fontsize=5, ha="center", va="center")
            ax.set_xlim(-_GAP, _ROW_WIDTH + _GAP)
            ax.set_ylim(-extents[r] + _GAP, _GAP)
            ax.set_aspect("equal", adjustable="box", anchor="NW")
            ax.set_xticks([])
            ax.set_yticks([])
            for sp in ax.spines.values():
                sp.set_color("0.8")
            ax.set_title(t if c == 0 else pat.name.split("_")[-1], fontsize=8, loc="left",
                         pad=2)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write the contact sheet to the given path."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="docs/contact_sheet.png")
    ap.add_argument("--per-type", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(draw_contact_sheet(args.out, per_type=args.per_type, seed=args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
