"""In-memory sewing pattern: panels of 2D vertices joined by edge loops, and stitches.

Units are cm everywhere. Curvature is stored as the Korosteleva & Lee specification
writes it, relative to the edge, so that moving an endpoint carries the curve along.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

EdgeKind = Literal["straight", "quadratic", "cubic", "circle"]
EDGE_KINDS: tuple[str, ...] = ("straight", "quadratic", "cubic", "circle")


@dataclass
class Edge:
    """One edge of a panel loop, from vertex `start` to vertex `end`.

    `control` depends on `kind`:
    - straight: ()
    - quadratic: ((cx, cy),) relative control point: start + cx·e + cy·perp(e)
    - cubic: ((c1x, c1y), (c2x, c2y)), both relative as above
    - circle: (radius_cm, large_arc, right); `right` puts the circle's centre on the
      right of start→end (GarmentCode's convention: SVG sweep = not right)
    """

    start: int
    end: int
    kind: EdgeKind = "straight"
    control: tuple = ()
    label: str = ""

    def copy(self) -> Edge:
        """A deep copy."""
        return Edge(self.start, self.end, self.kind, copy.deepcopy(self.control), self.label)


@dataclass
class Panel:
    """A flat piece of cloth: `vertices` (V, 2) float64 cm and an ordered loop of edges.

    A 3D point of the panel is R·[x, y, 0] + translation, R = Rz·Ry·Rx from `rotation`
    (XYZ Euler angles in degrees), translation in cm.
    """

    name: str
    vertices: np.ndarray
    edges: list[Edge]
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    label: str = ""

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 2)
        self.translation = np.asarray(self.translation, dtype=np.float64).reshape(3)
        self.rotation = np.asarray(self.rotation, dtype=np.float64).reshape(3)

    def copy(self) -> Panel:
        """A deep copy."""
        return Panel(self.name, self.vertices.copy(), [e.copy() for e in self.edges],
                     self.translation.copy(), self.rotation.copy(), self.label)

    def geometry_key(self) -> tuple:
        """A hashable digest of the 2D shape (vertices and edges; not the 3D placement)."""
        return (self.vertices.tobytes(),
                tuple((e.start, e.end, e.kind, e.control) for e in self.edges))


@dataclass(frozen=True)
class EdgeRef:
    """One side of a stitch: edge index `edge` of panel `panel`."""

    panel: str
    edge: int


@dataclass
class Stitch:
    """Two edges sewn together. GarmentCode's `right_wrong` marks a right-to-wrong seam."""

    a: EdgeRef
    b: EdgeRef
    right_wrong: bool = False

    def sides(self) -> tuple[EdgeRef, EdgeRef]:
        """Both sides, (a, b)."""
        return self.a, self.b

    def copy(self) -> Stitch:
        """A copy (EdgeRefs are immutable)."""
        return Stitch(self.a, self.b, self.right_wrong)


@dataclass
class SewingPattern:
    """A whole garment: panels (in `panel_order`), stitches and the template's extras.

    `parameters`, `parameter_order` and `constraints` of template files are kept as
    read so that saving does not lose them; NSM itself does not interpret them.
    """

    name: str = "pattern"
    panels: dict[str, Panel] = field(default_factory=dict)
    stitches: list[Stitch] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    parameter_order: list[str] = field(default_factory=list)
    constraints: dict[str, Any] = field(default_factory=dict)
    properties: dict[str, Any] = field(default_factory=dict)
    garment_type: str = ""

    @property
    def panel_order(self) -> list[str]:
        """Panel names in their file/display order."""
        return list(self.panels)

    def copy(self) -> SewingPattern:
        """A deep copy: edits on it never touch this pattern."""
        return SewingPattern(
            name=self.name,
            panels={k: p.copy() for k, p in self.panels.items()},
            stitches=[s.copy() for s in self.stitches],
            parameters=copy.deepcopy(self.parameters),
            parameter_order=list(self.parameter_order),
            constraints=copy.deepcopy(self.constraints),
            properties=copy.deepcopy(self.properties),
            garment_type=self.garment_type,
        )

    def stitch_partner(self, ref: EdgeRef) -> EdgeRef | None:
        """The edge sewn to `ref`, or None when `ref` is a free edge."""
        for s in self.stitches:
            if s.a == ref:
                return s.b
            if s.b == ref:
                return s.a
        return None

    def stitched_edges(self) -> set[EdgeRef]:
        """Every edge that takes part in some stitch."""
        out: set[EdgeRef] = set()
        for s in self.stitches:
            out.update(s.sides())
        return out
