"""Pattern edits the 2D editor sends: move a vertex or a curve control point, optionally
mirrored onto the symmetric partner.

They build a *new* pattern and never touch the one passed in, so the document can
validate the candidate before committing it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from nsm_core.pattern.geometry import abs_to_rel, control_points, rotation_matrix
from nsm_core.pattern.model import SewingPattern

if TYPE_CHECKING:  # the slot registry sits above the pattern layer: types only
    from nsm_core.panels import Registry, SlotAssignment

MIRROR_TOLERANCE_CM = 3.0  # a mirrored vertex must land this close to its partner vertex


@dataclass(frozen=True)
class HandleKey:
    """One draggable point: vertex `index` of `panel` (edge None), or control point `index`
    of edge `edge`."""

    panel: str
    index: int
    edge: int | None = None

    @property
    def is_control(self) -> bool:
        """True for a curve control point."""
        return self.edge is not None


def handle_position(pattern: SewingPattern, key: HandleKey) -> np.ndarray:
    """Panel-local position (2,) cm of a handle."""
    panel = pattern.panels[key.panel]
    if key.edge is None:
        return panel.vertices[key.index].copy()
    return control_points(panel, panel.edges[key.edge])[key.index]


def _set_handle(pattern: SewingPattern, key: HandleKey, pos: np.ndarray) -> None:
    """Move a handle of `pattern` in place (pattern is a private copy)."""
    panel = pattern.panels[key.panel]
    if key.edge is None:
        panel.vertices[key.index] = pos
        return
    edge = panel.edges[key.edge]
    p0, p1 = panel.vertices[edge.start], panel.vertices[edge.end]
    control = list(edge.control)
    control[key.index] = abs_to_rel(p0, p1, np.asarray(pos, dtype=np.float64))
    edge.control = tuple(control)


def mirror_partner(pattern: SewingPattern, slots: dict[str, SlotAssignment], reg: Registry,
                   panel: str) -> str | None:
    """The panel in the registry's mirror slot of `panel` (left ↔ right), else None."""
    a = slots.get(panel)
    if a is None:
        return None
    mirror = reg.slots[a.slot].mirror
    for name, b in slots.items():
        if b.slot == mirror and name in pattern.panels:
            return name
    return None


def vertex_correspondence(pattern: SewingPattern, a: str, b: str) -> np.ndarray | None:
    """(Va,) int index of the vertex of `b` at the x-mirrored 3D place of each vertex of `a`.

    None when the two panels are not placed as mirror images (counts differ, a vertex
    lands farther than MIRROR_TOLERANCE_CM from any partner vertex, or two land on one).
    `a == b` gives the panel's own left/right symmetry (centre-line vertices map to
    themselves).
    """
    pa, pb = pattern.panels[a], pattern.panels[b]
    if len(pa.vertices) != len(pb.vertices):
        return None
    ra, rb = rotation_matrix(pa.rotation), rotation_matrix(pb.rotation)
    wa = pa.vertices @ ra[:, :2].T + pa.translation
    wa[:, 0] *= -1.0
    wb = pb.vertices @ rb[:, :2].T + pb.translation
    d = np.linalg.norm(wa[:, None] - wb[None], axis=2)
    match = d.argmin(1)
    if d[np.arange(len(match)), match].max() > MIRROR_TOLERANCE_CM:
        return None
    if len(set(match.tolist())) != len(match):
        return None
    return match


def mirror_delta(pattern: SewingPattern, a: str, b: str, delta: np.ndarray) -> np.ndarray:
    """Panel-local displacement (2,) cm in `b` that mirrors (world x → −x) `delta` of `a`."""
    ra = rotation_matrix(pattern.panels[a].rotation)
    rb = rotation_matrix(pattern.panels[b].rotation)
    world = ra[:, :2] @ np.asarray(delta, dtype=np.float64)
    world[0] *= -1.0
    return rb[:, :2].T @ world


def mirror_handle(pattern: SewingPattern, key: HandleKey, partner: str,
                  match: np.ndarray) -> HandleKey | None:
    """The handle of `partner` that mirrors `key` (None: no such handle, or itself)."""
    if key.edge is None:
        out = HandleKey(partner, int(match[key.index]))
        return None if out == key else out
    pa, pb = pattern.panels[key.panel], pattern.panels[partner]
    ea = pa.edges[key.edge]
    ends = (int(match[ea.start]), int(match[ea.end]))
    for j, eb in enumerate(pb.edges):
        if eb.kind != ea.kind or len(eb.control) != len(ea.control):
            continue
        if (eb.start, eb.end) == ends:
            index = key.index
        elif (eb.end, eb.start) == ends:
            index = len(ea.control) - 1 - key.index  # reversed edge: cubic controls swap
        else:
            continue
        out = HandleKey(partner, index, j)
        return None if out == key else out
    return None


def move_handle(pattern: SewingPattern, key: HandleKey, pos: np.ndarray,
                mirror: tuple[str, np.ndarray] | None = None) -> SewingPattern:
    """A copy of `pattern` with handle `key` at panel-local `pos` (2,) cm.

    `mirror` = (partner panel, vertex correspondence) also moves the partner's mirrored
    handle by the mirrored displacement (symmetric editing).
    """
    out = pattern.copy()
    pos = np.asarray(pos, dtype=np.float64)
    delta = pos - handle_position(pattern, key)
    _set_handle(out, key, pos)
    if mirror is not None:
        partner, match = mirror
        other = mirror_handle(pattern, key, partner, match)
        if other is not None:
            d = mirror_delta(pattern, key.panel, partner, delta)
            if other.panel == key.panel and other.edge is None and key.edge is None \
                    and other.index == key.index:
                return out
            _set_handle(out, other, handle_position(pattern, other) + d)
    return out


def remove_panel(pattern: SewingPattern, name: str) -> SewingPattern:
    """A copy of `pattern` without panel `name` and without the stitches that sewed it."""
    if name not in pattern.panels:
        from ..errors import PatternError

        raise PatternError("no such panel", name)
    out = pattern.copy()
    del out.panels[name]
    out.stitches = [s for s in out.stitches if name not in (s.a.panel, s.b.panel)]
    return out
