"""Stitch rules, written once: which way two stitched edges pair, and how many samples each gets.

The box mesh (drape), the baked training data (model) and the readout all sew the same
seams, so they must agree on both facts; each calls this module instead of its own copy.

Pairing direction. Korosteleva & Lee's convention: two counter-clockwise panel loops meet
with opposite directions, so sample a[i] pairs b[n−1−i]; a GarmentCode `right_wrong` seam
runs the same way (a[i] pairs b[i]). The convention holds unless the placed 3D endpoints
clearly say otherwise: the other pairing wins only when its endpoint distance is below
`AMBIGUOUS` times the convention's. On the reference templates no seam pairs forward.

Sample counts. Both sides of a stitch get the same number of points (endpoints included),
the larger of the two sides' needs at the given spacing, so the samples pair one to one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import StitchError
from .geometry import edge_length, edge_sample_count, place_points, sample_edge
from .model import EdgeRef, Panel, SewingPattern

__all__ = ["AMBIGUOUS", "check_stitches", "edge_sample_count", "pairing_reversed",
           "sample_counts", "stitch_reversed"]

AMBIGUOUS = 0.8  # the non-conventional pairing must be this much closer (endpoint cm) to win


def pairing_reversed(pa: np.ndarray, pb: np.ndarray, right_wrong: bool = False) -> bool:
    """Whether a[i] pairs b[n−1−i], from the placed 3D samples pa, pb (n, 3) cm of two sides.

    Only the first and last rows (the edges' endpoints) are read.
    """
    pa, pb = np.asarray(pa, dtype=np.float64), np.asarray(pb, dtype=np.float64)
    rev = np.linalg.norm(pa[0] - pb[-1]) + np.linalg.norm(pa[-1] - pb[0])
    fwd = np.linalg.norm(pa[0] - pb[0]) + np.linalg.norm(pa[-1] - pb[-1])
    if right_wrong:
        return bool(rev < AMBIGUOUS * fwd)
    return not bool(fwd < AMBIGUOUS * rev)


def stitch_reversed(pattern: SewingPattern) -> list[bool]:
    """Per stitch of `pattern`: does a[i] pair b[n−1−i]? (`pairing_reversed` on the placement)."""
    out = []
    for s in pattern.stitches:
        pa, pb = (place_points(pattern.panels[r.panel],
                               sample_edge(pattern.panels[r.panel],
                                           pattern.panels[r.panel].edges[r.edge], 2))
                  for r in s.sides())
        out.append(pairing_reversed(pa, pb, s.right_wrong))
    return out


def check_stitches(pattern: SewingPattern) -> None:
    """Raise StitchError when a stitch names a missing panel or edge, sews an edge to
    itself, or an edge is stitched twice."""
    seen: set[EdgeRef] = set()
    for s in pattern.stitches:
        for ref in s.sides():
            if ref in seen:
                raise StitchError("edge is stitched twice", panel=ref.panel, edge=ref.edge)
            panel = pattern.panels.get(ref.panel)
            if panel is None:
                raise StitchError("stitch names a missing panel", panel=ref.panel)
            if not 0 <= ref.edge < len(panel.edges):
                raise StitchError("stitch names a missing edge", panel=ref.panel, edge=ref.edge)
            seen.add(ref)
        if s.a == s.b:
            raise StitchError("edge is stitched to itself", panel=s.a.panel, edge=s.a.edge)


def sample_counts(pattern: SewingPattern, spacing: float, minimum: int = 2,
                  every_edge: bool = False,
                  lengths: Callable[[Panel], Sequence[float]] | None = None
                  ) -> dict[EdgeRef, int]:
    """Samples per edge (endpoints included) at `spacing` cm: equal on both sides of each
    stitch (the larger need). Only stitched edges unless `every_edge`.

    `lengths(panel)` gives a panel's edge lengths in cm (default: computed; pass a memo).
    """
    def length_of(ref: EdgeRef) -> float:
        panel = pattern.panels[ref.panel]
        if lengths is not None:
            return float(lengths(panel)[ref.edge])
        return edge_length(panel, panel.edges[ref.edge])

    counts: dict[EdgeRef, int] = {}
    if every_edge:
        for name, panel in pattern.panels.items():
            ls = lengths(panel) if lengths is not None else [edge_length(panel, e)
                                                             for e in panel.edges]
            for i, length in enumerate(ls):
                counts[EdgeRef(name, i)] = edge_sample_count(length, spacing, minimum)
    for s in pattern.stitches:
        n = max(counts[r] if r in counts else edge_sample_count(length_of(r), spacing, minimum)
                for r in s.sides())
        counts[s.a] = counts[s.b] = n
    return counts
