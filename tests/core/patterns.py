"""Small hand-built patterns for tests (no template library needed)."""

from __future__ import annotations

import numpy as np

from nsm_core.pattern import Edge, EdgeRef, Panel, SewingPattern, Stitch


def square_panel(name: str, size: float = 20.0, z: float = 0.0) -> Panel:
    """A CCW square (size cm) with edges bottom, right, top, left."""
    v = np.array([[0, 0], [size, 0], [size, size], [0, size]], dtype=float)
    edges = [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)]
    return Panel(name, v, edges, translation=np.array([0, 0, z]))


def two_squares() -> SewingPattern:
    """Two squares sewn along their left/right sides."""
    a, b = square_panel("a", z=5), square_panel("b", z=-5)
    b.rotation = np.array([0.0, 180.0, 0.0])
    return SewingPattern("two_squares", {"a": a, "b": b},
                         [Stitch(EdgeRef("a", 1), EdgeRef("b", 3)),
                          Stitch(EdgeRef("a", 3), EdgeRef("b", 1))])


def curvy_panel() -> Panel:
    """A panel with one edge of each kind: straight, quadratic, cubic, circle."""
    v = np.array([[0, 0], [30, 0], [30, 30], [0, 30]], dtype=float)
    edges = [Edge(0, 1, "quadratic", ((0.5, -0.2),)),
             Edge(1, 2, "cubic", ((0.3, -0.1), (0.7, 0.1))),
             Edge(2, 3, "circle", (20.0, False, True)),
             Edge(3, 0)]
    return Panel("curvy", v, edges, translation=np.array([1.0, 2.0, 3.0]),
                 rotation=np.array([10.0, 20.0, 30.0]), label="test")
