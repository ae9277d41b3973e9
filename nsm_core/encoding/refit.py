"""Decoded slot edges → a SewingPattern: new vertices and curvature on a template's structure.

Each slot edge is a polyline of m decoded points (cm, canonical layout). A slot edge that
is a run of several panel edges is split where the template's run splits, at the same
arc-length fractions, so a skirt's hip point stays at the same share of its side. Curved
edges get the control point(s) that fit the decoded piece best; straight edges stay
straight, so the pattern keeps the template's edge kinds, stitches and labels.
"""

from __future__ import annotations

import itertools
from math import comb

import numpy as np

from ..panels import Registry, load_registry, slots_of
from ..pattern.geometry import abs_to_rel, edge_length
from ..pattern.model import Edge, Panel, SewingPattern
from ..uv.frames import is_mirrored

_DENSE = 257  # curve points of the arc-length table when fitting


def _bezier(p0: np.ndarray, p1: np.ndarray, ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (len(t), 2) of the Bézier p0, ctrl (k, 2), p1 (degree k+1) at parameters t."""
    pts = np.concatenate([p0[None], ctrl, p1[None]])
    n = len(pts) - 1
    t = t[:, None]
    coef = [comb(n, i) * t**i * (1 - t) ** (n - i) for i in range(n + 1)]
    return sum(c * p for c, p in zip(coef, pts, strict=True))


def _at_arc_fractions(p0: np.ndarray, p1: np.ndarray, ctrl: np.ndarray, s: np.ndarray
                      ) -> np.ndarray:
    """Points (k, 2) of a Bézier at arc-length fractions s (k,) ∈ [0, 1]."""
    tt = np.linspace(0.0, 1.0, _DENSE)
    curve = _bezier(p0, p1, ctrl, tt)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    if cum[-1] <= 0:
        return np.repeat(p0[None], len(s), axis=0)
    return _bezier(p0, p1, ctrl, np.interp(s * cum[-1], cum, tt))


def _fit_bezier(p0: np.ndarray, p1: np.ndarray, q: np.ndarray, s: np.ndarray, k: int
                ) -> np.ndarray:
    """Control points (k, 2) cm of the Bézier p0→p1 whose points at arc-length fractions
    s (n,) best match q (n, 2) cm (least squares).

    Starts from the linear least-squares fit with t = s (exact for a constant-speed curve),
    then solves the arc-length-parametrised problem, where a fixed-point iteration on t
    would converge only linearly.
    """
    from scipy.optimize import least_squares

    a = np.stack([comb(k + 1, i) * s**i * (1 - s) ** (k + 1 - i) for i in range(1, k + 1)], 1)
    r = q - ((1 - s) ** (k + 1))[:, None] * p0 - (s ** (k + 1))[:, None] * p1
    if len(q) >= k and np.linalg.matrix_rank(a) == k:
        ctrl0 = np.linalg.lstsq(a, r, rcond=None)[0]
    else:
        ctrl0 = p0 + np.outer(np.arange(1, k + 1) / (k + 1), p1 - p0)
    if len(q) * 2 < 2 * k:
        return ctrl0
    scale = max(float(np.linalg.norm(p1 - p0)), 1e-9)

    def resid(x: np.ndarray) -> np.ndarray:
        ctrl = x.reshape(k, 2) * scale
        return ((_at_arc_fractions(p0, p1, ctrl, s) - q) / scale).ravel()

    sol = least_squares(resid, (ctrl0 / scale).ravel(), method="lm", xtol=1e-12, ftol=1e-12)
    return sol.x.reshape(k, 2) * scale


def fit_quadratic(p0: np.ndarray, p1: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Absolute control point (2,) cm of the quadratic Bézier p0→p1 through samples q (k, 2)
    at arc-length fractions s (k,)."""
    return _fit_bezier(p0, p1, q, s, 1)[0]


def fit_cubic(p0: np.ndarray, p1: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Absolute control points (2, 2) cm of the cubic Bézier p0→p1 through q (k, 2) at s (k,)."""
    return _fit_bezier(p0, p1, q, s, 2)


def fit_circle(p0: np.ndarray, p1: np.ndarray, mid: np.ndarray) -> tuple[float, bool, bool]:
    """(radius cm, large_arc, right) of the circular arc p0→p1 through `mid` (2,) cm."""
    chord = p1 - p0
    d = float(np.hypot(*chord))
    cross = lambda u, v: float(u[0] * v[1] - u[1] * v[0])  # noqa: E731
    side_mid = cross(chord, mid - p0)
    if d == 0.0 or abs(side_mid) < 1e-6 * d * d:
        # (Nearly) straight: a huge radius on the left gives a flat small arc.
        return (1e4 * max(d, 1.0), False, False)
    # Circumcentre of p0, mid, p1.
    a, b = mid - p0, p1 - p0
    den = 2 * cross(a, b)
    c = p0 + np.array([b[1] * (a @ a) - a[1] * (b @ b), a[0] * (b @ b) - b[0] * (a @ a)]) / den
    r = float(np.hypot(*(c - p0)))
    side_c = cross(chord, c - p0)
    large = bool(side_c * side_mid > 0)  # centre and arc on the same side: more than half
    return (r, large, bool(side_mid < 0))  # `right`: the arc bulges right (geometry.arc_geometry)


def _refit_edge(panel: Panel, edge: Edge, q: np.ndarray, s: np.ndarray) -> None:
    """Set the curvature of `edge` (endpoints already moved) from decoded points q (k, 2) cm
    strictly inside it, at arc-length fractions s (k,) of the edge."""
    if edge.kind == "straight":
        return
    p0, p1 = panel.vertices[edge.start], panel.vertices[edge.end]
    if np.linalg.norm(p1 - p0) < 1e-9:
        return  # relative control points of a zero-length edge mean nothing: keep them
    if edge.kind == "quadratic":
        edge.control = (abs_to_rel(p0, p1, fit_quadratic(p0, p1, q, s)),)
    elif edge.kind == "cubic":
        c1, c2 = fit_cubic(p0, p1, q, s)
        edge.control = (abs_to_rel(p0, p1, c1), abs_to_rel(p0, p1, c2))
    elif edge.kind == "circle":
        mid = np.array([np.interp(0.5, s, q[:, 0]), np.interp(0.5, s, q[:, 1])])
        edge.control = fit_circle(p0, p1, mid)


def _at_index(poly: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Points (k, 2) at continuous sample indices u (k,) of a polyline (m, 2), linearly."""
    idx = np.arange(len(poly))
    return np.stack([np.interp(u, idx, poly[:, 0]), np.interp(u, idx, poly[:, 1])], axis=1)


def _split_point(poly: np.ndarray, u: float) -> np.ndarray:
    """The point (2,) at continuous sample index u of a decoded slot edge (m, 2).

    A split inside a run usually is a corner (a V neckline, a hip point): a chord between
    the samples either side would cut it. Extrapolating each side's last segment to u and
    averaging lands on a corner between straight pieces exactly, and is as good as the
    chord on a smooth curve.
    """
    m = len(poly)
    i = int(np.floor(u + 1e-9))
    t = u - i
    if t < 1e-9 or i >= m - 1:
        return poly[min(i, m - 1)].copy()
    if i - 1 < 0 or i + 2 > m - 1:
        return (1 - t) * poly[i] + t * poly[i + 1]
    left = poly[i] + t * (poly[i] - poly[i - 1])
    right = poly[i + 1] - (1 - t) * (poly[i + 2] - poly[i + 1])
    return (left + right) / 2


def split_slot_edge(poly: np.ndarray, fractions: np.ndarray
                    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Split a decoded slot edge (m, 2) cm at arc-length fractions (n+1,) from 0 to 1.

    The m samples are uniform in arc length, so sample i sits at fraction i/(m−1): the
    split points are interpolated in sample-index space, which tracks arc length better
    than the chordal length of the polyline does. Per piece: (start (2,), end (2,),
    interior points (k, 2)) and their fractions (k,) of the piece — the decoded samples
    strictly inside it, or 5 interpolated ones when fewer than 3 fall inside.
    """
    m = len(poly)
    out = []
    u_all = np.arange(m, dtype=np.float64)
    for a, b in itertools.pairwise(fractions):
        ua, ub = a * (m - 1), b * (m - 1)
        ends = [_split_point(poly, ua), _split_point(poly, ub)]
        inside = (u_all > ua + 1e-6) & (u_all < ub - 1e-6)
        u = u_all[inside] if inside.sum() >= 3 and ub > ua else np.linspace(ua, ub, 7)[1:-1]
        s = (u - ua) / (ub - ua) if ub > ua else np.linspace(0, 1, len(u) + 2)[1:-1]
        out.append((ends[0], ends[1], np.column_stack([_at_index(poly, u), s])))
    return out


def pattern_from_slot_edges(slot_edges: dict[str, np.ndarray], template: SewingPattern,
                            present: set[str] | None = None, reg: Registry | None = None
                            ) -> SewingPattern:
    """A copy of `template` whose panels follow decoded slot edges {slot: (l, m, 2) cm}.

    Slot edges are in the canonical layout; mirrored (clockwise) template panels get them
    mirrored back. Raises EncodingError when a template panel's slot is not decoded.
    """
    from ..errors import EncodingError

    reg = reg or load_registry()
    out = template.copy()
    for name, a in slots_of(template, reg).items():
        if a.slot not in slot_edges or (present is not None and a.group not in present):
            raise EncodingError(f"γ has no '{a.group}' group for the template's panel "
                                f"'{name}' (slot {a.slot})")
        src = template.panels[name]
        panel = out.panels[name]
        e = np.asarray(slot_edges[a.slot], dtype=np.float64)
        if e.shape[:1] != (len(a.runs),):
            raise EncodingError(f"slot {a.slot}: {len(e)} decoded slot edges, the template "
                                f"panel '{name}' has {len(a.runs)}")
        if is_mirrored(src):
            e = e * np.array([-1.0, 1.0])
        pieces: dict[int, tuple] = {}
        for j, run in enumerate(a.runs):
            lengths = np.array([edge_length(src, src.edges[k]) for k in run])
            total = lengths.sum()
            fr = (np.concatenate([[0.0], np.cumsum(lengths)]) / total if total > 0
                  else np.linspace(0.0, 1.0, len(run) + 1))
            fr[-1] = 1.0
            pieces.update(zip(run, split_slot_edge(e[j], fr), strict=True))
        for ei, (start, _, _) in pieces.items():
            panel.vertices[panel.edges[ei].start] = start
        for ei, (_, _, qs) in pieces.items():
            _refit_edge(panel, panel.edges[ei], qs[:, :2], qs[:, 2])
    return out
