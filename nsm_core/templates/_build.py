"""Low-level panel construction: named vertices, loops by name, stitches by vertex names.

Components describe a panel by *named* points (so that the code reads as garment
construction) plus a fixed vertex order and loop; the order and loop reproduce the
reference templates' vertex ids and edge loops exactly, which the slot registry relies
on. Stitches are then written as pairs of edges named by their two end vertices.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..pattern.geometry import abs_to_rel, edge_length, rotation_matrix
from ..pattern.model import Edge, EdgeRef, Panel, Stitch

Point = np.ndarray  # (2,) float64, cm
# Curves: (a, b) → absolute control points (one: quadratic, two: cubic) for a → b.
Curves = Mapping[tuple[str, str], Sequence[Point]]


def pt(x: float, y: float) -> Point:
    """A 2D point (2,) float64, cm."""
    return np.array([float(x), float(y)])


def mirror_x(p: Point) -> Point:
    """The point mirrored about the centre line x = 0."""
    return np.array([-p[0], p[1]])


def quad_length(p0: Point, ctrls: Sequence[Point], p1: Point) -> float:
    """Arc length (cm) of a straight/quadratic/cubic edge given absolute control points."""
    panel = Panel("_", np.array([p0, p1]), [])
    return edge_length(panel, _edge(panel.vertices, 0, 1, ctrls))


def _edge(vertices: np.ndarray, i: int, j: int, ctrls: Sequence[Point]) -> Edge:
    p0, p1 = vertices[i], vertices[j]
    rel = tuple(abs_to_rel(p0, p1, np.asarray(c, dtype=float)) for c in ctrls)
    if len(rel) == 0:
        return Edge(i, j)
    if len(rel) == 1:
        return Edge(i, j, "quadratic", rel)
    if len(rel) == 2:
        return Edge(i, j, "cubic", rel)
    raise ValueError("an edge takes at most two control points")


@dataclass
class Piece:
    """A built panel and the vertex names of its ids (so stitches can name edges)."""

    panel: Panel
    names: tuple[str, ...]
    index: dict[str, int] = field(init=False)

    def __post_init__(self) -> None:
        self.index = {n: i for i, n in enumerate(self.names)}

    def edge_between(self, a: str, b: str) -> int:
        """Index of the loop edge joining vertices `a` and `b` (either direction)."""
        ia, ib = self.index[a], self.index[b]
        for k, e in enumerate(self.panel.edges):
            if {e.start, e.end} == {ia, ib}:
                return k
        raise KeyError(f"panel '{self.panel.name}' has no edge {a}–{b}")


def make_piece(name: str, local: Mapping[str, Point], names: Sequence[str],
               loop: Sequence[int], curves: Curves, rotation: Sequence[float],
               translation: Sequence[float]) -> Piece:
    """A panel from named local points (cm), vertex-id order, loop (vertex ids) and curves.

    `curves` holds absolute local control points per directed edge (a, b); an edge built
    in the other direction gets them reversed.
    """
    verts = np.array([local[n] for n in names], dtype=np.float64)
    edges = []
    for k, i in enumerate(loop):
        j = loop[(k + 1) % len(loop)]
        a, b = names[i], names[j]
        if (a, b) in curves:
            ctrls = list(curves[(a, b)])
        elif (b, a) in curves:
            ctrls = list(curves[(b, a)])[::-1]
        else:
            ctrls = []
        edges.append(_edge(verts, i, j, ctrls))
    panel = Panel(name, verts, edges, np.asarray(translation, dtype=float),
                  np.asarray(rotation, dtype=float))
    return Piece(panel, tuple(names))


def flat_piece(name: str, world: Mapping[str, Point], names: Sequence[str],
               loop: Sequence[int], curves: Curves, rotation: Sequence[float],
               anchor: Sequence[float]) -> Piece:
    """A panel laid in a plane z = const, given in front-view world 2D (x, y) cm.

    `rotation` must map the xy-plane onto itself (0/180° turns); `anchor` is the 3D
    position of the local origin. Local 2D = R₂ᵀ·(p − anchor_xy), so the panel's 3D
    placement reproduces the world points exactly.
    """
    r2 = rotation_matrix(np.asarray(rotation, dtype=float))[:2, :2]
    a2 = np.asarray(anchor[:2], dtype=float)

    def to_local(p: Point) -> Point:
        return r2.T @ (np.asarray(p, dtype=float) - a2)

    local = {k: to_local(v) for k, v in world.items()}
    lcurves = {k: [to_local(c) for c in v] for k, v in curves.items()}
    return make_piece(name, local, names, loop, lcurves, rotation, anchor)


SeamSide = tuple[str, str, str]  # (panel, vertex a, vertex b)


def stitch_all(pieces: Mapping[str, Piece],
               seams: Iterable[tuple[SeamSide, SeamSide]]) -> list[Stitch]:
    """Stitches from seams named by (panel, vertex, vertex) on each side."""
    out = []
    for (pa, a1, a2), (pb, b1, b2) in seams:
        ea = pieces[pa].edge_between(a1, a2)
        eb = pieces[pb].edge_between(b1, b2)
        out.append(Stitch(EdgeRef(pa, ea), EdgeRef(pb, eb)))
    return out


def solve_increasing(f, target: float, lo: float, hi: float, iters: int = 60) -> float:
    """x in [lo, hi] with f(x) ≈ target for a non-decreasing f (bisection; clamps)."""
    if f(lo) >= target:
        return lo
    if f(hi) <= target:
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if f(mid) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
