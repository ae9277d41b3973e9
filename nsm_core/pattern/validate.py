"""Pattern validation: typed errors naming the panel and edge, warnings for soft problems."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import EmptyPatternError, GeometryError, LoopError, PatternError, StitchError
from .geometry import edge_length, sample_edge
from .model import EdgeRef, Panel, SewingPattern

STITCH_LENGTH_TOLERANCE = 0.10  # relative length mismatch of a seam before we warn
MIN_EDGE_LENGTH = 1e-3  # cm
MAX_COORDINATE = 1e5  # cm; a kilometre-wide panel is a typo, and overflows the geometry
_OUTLINE_SAMPLES = 12  # per edge, for the self-intersection test


@dataclass(frozen=True)
class PatternWarning:
    """A soft problem: the pattern is usable but probably not what the user meant."""

    message: str
    panel: str | None = None
    edge: int | None = None

    def __str__(self) -> str:
        where = f"panel '{self.panel}'" if self.panel is not None else ""
        if self.edge is not None:
            where += f", edge {self.edge}"
        return f"{where}: {self.message}" if where else self.message


def _check_loop(p: Panel) -> list[PatternError]:
    errs: list[PatternError] = []
    nv = len(p.vertices)
    if len(p.edges) < 2:
        return [LoopError("a panel needs at least two edges", p.name)]
    errs.extend(LoopError(f"vertex index {v} out of range (0..{nv - 1})", p.name, i)
                for i, e in enumerate(p.edges) for v in (e.start, e.end) if not 0 <= v < nv)
    if errs:
        return errs
    for i, e in enumerate(p.edges):
        nxt = p.edges[(i + 1) % len(p.edges)]
        if e.end != nxt.start:
            errs.append(LoopError(
                f"edges do not form one closed loop: edge {i} ends at vertex {e.end}, "
                f"edge {(i + 1) % len(p.edges)} starts at vertex {nxt.start}", p.name, i))
    starts = [e.start for e in p.edges]
    if not errs and len(set(starts)) != len(starts):
        errs.append(LoopError("the edge loop visits a vertex twice", p.name))
    if not errs and len(set(starts)) != nv:
        unused = sorted(set(range(nv)) - set(starts))
        errs.append(LoopError(f"vertices {unused} are not on the edge loop", p.name))
    return errs


def _check_finite(p: Panel) -> list[PatternError]:
    errs: list[PatternError] = []
    if not np.all(np.isfinite(p.vertices)):
        errs.append(GeometryError("vertex coordinates are NaN or infinite", p.name))
    elif np.abs(p.vertices).max(initial=0.0) > MAX_COORDINATE:
        errs.append(GeometryError(f"vertex coordinates beyond ±{MAX_COORDINATE:g} cm", p.name))
    if not (np.all(np.isfinite(p.translation)) and np.all(np.isfinite(p.rotation))):
        errs.append(GeometryError("translation/rotation are NaN or infinite", p.name))
    elif np.abs(p.translation).max() > MAX_COORDINATE:
        errs.append(GeometryError(f"translation beyond ±{MAX_COORDINATE:g} cm", p.name))
    for i, e in enumerate(p.edges):
        vals = np.asarray([v for c in e.control for v in (c if isinstance(c, tuple) else (c,))
                           if not isinstance(v, bool)], dtype=float)
        if not np.all(np.isfinite(vals)):
            errs.append(GeometryError("curvature is NaN or infinite", p.name, i))
        elif np.abs(vals).max(initial=0.0) > MAX_COORDINATE:
            errs.append(GeometryError("curvature is out of range", p.name, i))
        if e.kind == "circle" and not e.control[0] > 0:
            errs.append(GeometryError("circle radius must be positive", p.name, i))
    return errs


def _segments_cross(polygon: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent crossing segments of a closed polygon, as indices."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    n = len(a)
    d = b - a
    # Orientation tests of every segment pair at once; O(n²) with n ≈ 12·edges.
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - \
               (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    A, B = a[:, None], b[:, None]
    C, D = a[None, :], b[None, :]
    o1 = orient(A, B, C)
    o2 = orient(A, B, D)
    o3 = orient(C, D, A)
    o4 = orient(C, D, B)
    scale = float(np.abs(d).max()) ** 2 + 1e-12
    eps = 1e-9 * scale
    cross = ((o1 * o2) < -eps * eps) & ((o3 * o4) < -eps * eps)
    idx = np.arange(n)
    adjacent = (np.abs(idx[:, None] - idx[None, :]) <= 1) | \
               (np.abs(idx[:, None] - idx[None, :]) == n - 1)
    cross &= ~adjacent
    hits = np.argwhere(np.triu(cross))
    if len(hits):
        return int(hits[0, 0]), int(hits[0, 1])
    return None


def _check_geometry(p: Panel) -> tuple[list[PatternError], dict[int, float]]:
    errs: list[PatternError] = []
    lengths: dict[int, float] = {}
    for i, e in enumerate(p.edges):
        lengths[i] = edge_length(p, e)
        if not lengths[i] > MIN_EDGE_LENGTH:
            errs.append(GeometryError("zero-length edge", p.name, i))
    if errs:
        return errs, lengths
    pieces = [sample_edge(p, e, _OUTLINE_SAMPLES)[:-1] for e in p.edges]
    owner = np.concatenate([np.full(len(s), i) for i, s in enumerate(pieces)])
    hit = _segments_cross(np.concatenate(pieces))
    if hit is not None:
        ea, eb = int(owner[hit[0]]), int(owner[hit[1]])
        errs.append(GeometryError(f"self-intersecting outline: edge {ea} crosses edge {eb}",
                                  p.name, ea))
    return errs, lengths


def find_problems(pattern: SewingPattern) -> tuple[list[PatternError], list[PatternWarning]]:
    """Every error and warning of the pattern, errors first-found first."""
    errors: list[PatternError] = []
    warnings: list[PatternWarning] = []
    if not pattern.panels:
        return [EmptyPatternError("the pattern has no panels")], []
    lengths: dict[str, dict[int, float]] = {}
    for p in pattern.panels.values():
        perr = _check_finite(p) or _check_loop(p)
        if not perr:
            perr, lengths[p.name] = _check_geometry(p)
        errors.extend(perr)
    seen: dict[EdgeRef, int] = {}
    for k, s in enumerate(pattern.stitches):
        for side in s.sides():
            panel = pattern.panels.get(side.panel)
            if panel is None:
                errors.append(StitchError(f"stitch {k} names a missing panel", side.panel))
                continue
            if not 0 <= side.edge < len(panel.edges):
                errors.append(StitchError(
                    f"stitch {k} names missing edge {side.edge} "
                    f"(the panel has {len(panel.edges)})", side.panel, side.edge))
                continue
            if side in seen:
                errors.append(StitchError(f"edge stitched twice (stitches {seen[side]} and {k})",
                                          side.panel, side.edge))
            seen.setdefault(side, k)
        if s.a == s.b:
            errors.append(StitchError(f"stitch {k} sews an edge to itself", s.a.panel, s.a.edge))
            continue
        la = lengths.get(s.a.panel, {}).get(s.a.edge)
        lb = lengths.get(s.b.panel, {}).get(s.b.edge)
        if la and lb and abs(la - lb) / max(la, lb) > STITCH_LENGTH_TOLERANCE:
            warnings.append(PatternWarning(
                f"stitch {k}: seam lengths differ by {abs(la - lb) / max(la, lb):.0%} "
                f"({la:.1f} cm vs '{s.b.panel}' edge {s.b.edge} {lb:.1f} cm)",
                s.a.panel, s.a.edge))
    return errors, warnings


def validate(pattern: SewingPattern) -> list[PatternWarning]:
    """Raise the first PatternError of the pattern; return its warnings when it is valid."""
    errors, warnings = find_problems(pattern)
    if errors:
        raise errors[0]
    return warnings


def is_valid(pattern: SewingPattern) -> bool:
    """True when `validate` would not raise."""
    return not find_problems(pattern)[0]
